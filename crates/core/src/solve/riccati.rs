//! The Newton system of the Gauss-Newton interior point solved stage by stage: a
//! Riccati recursion over the knots (the structure of an optimal control problem).
//!
//! The condensed KKT system (`kkt.rs`) of P6 is that of a linear-quadratic control
//! problem: per knot j the state x_j (9) and the wrenches u_j of its active contacts,
//! a dense stage Hessian `[Q S'; S R]` (the Gauss-Newton J'J on the state, the barrier's
//! A_in' W A_in on the wrenches and the CoM box, the alpha terms, and with `simpson` the
//! midpoint's coupling of state and wrenches), the dynamics `x_j+1 + F_j x_j + G_j u_j`
//! (eq. 52), the initial state on x_0 and the final rest rows `C x_p + D u_p` on the
//! last knot. A general sparse LDL^T without pivoting is unstable on it: six of the nine
//! state directions of every knot have no curvature (only the dynamics pin them), so the
//! quasi-definite pivots range over 20 orders of magnitude and break down late in the
//! interior point. The Riccati recursion substitutes the dynamics instead of pivoting on
//! them, needs only the wrench blocks `R + G'PG` to be positive definite (the cone
//! barrier makes them so) and accepts a singular cost-to-go P: it is stable whatever the
//! state curvature, and its work is linear in the knots.
//!
//! The final rest rows: the static balance (force and moment, eq. 29) involves the last
//! knot's wrenches with full row rank and is met inside the last knot's step
//! (`LocalRows`). The rest rows on the state alone (rdot_p = 0, L2_p = 0) are met one
//! interval earlier, where the last interval's 6-D input (its aggregate wrench)
//! determines them (`PushedRows`). Where it cannot (r_p = r_f with a fixed CoM adds
//! three rows; a last interval on the general path), the rows on the state alone are
//! coupled to the whole trajectory only through their multipliers nu (6 or 9): the
//! solution is affine in nu, so each factorisation also solves for the response to each
//! component of nu and those rows are met by a small dense system (a Schur complement).
//!
//! Terms that couple two knots' variables other than through the dynamics (alpha_5's
//! wrench-rate pairs, `-c` between the same component of consecutive intervals) are
//! majorised by their diagonal (`[a -c; -c b] <= [a + c, 0; 0, b + c]`): the Newton
//! matrix is then a quasi-Newton one that is never weaker than the true Hessian, so a
//! step never overshoots in the alternating modes alpha_5 is there to remove, while the
//! gradient, and so the fixed point, stays exact. Carrying each active wrench in the
//! state instead would make the recursion's state 15 to 33 wide.
//!
//! Hand-written: no crate does a Riccati recursion for a KKT system given as sparse
//! matrices; the dense kernels are nalgebra's.

use super::kkt::KktStats;
use crate::model::ContactPlan;
use crate::transcription::constraint_set::GroupKind;
use crate::transcription::layout::STATE_DIM;
use crate::transcription::TranscribedProblem;
use clarabel::algebra::CscMatrix;
use nalgebra::{DMatrix, DVector, SMatrix, SVector};

type M9 = SMatrix<f64, 9, 9>;
type V9 = SVector<f64, 9>;
type M96 = SMatrix<f64, 9, 6>;
type M69 = SMatrix<f64, 6, 9>;
type M6 = SMatrix<f64, 6, 6>;
type V6 = SVector<f64, 6>;
/// 9 rows, one column per multiplier of the final rows.
type M9n = nalgebra::OMatrix<f64, nalgebra::U9, nalgebra::Dyn>;
/// 6 rows (a 6-D input), one column per multiplier of the final rows.
type M6n = nalgebra::OMatrix<f64, nalgebra::U6, nalgebra::Dyn>;
#[cfg(test)]
use std::ops::AddAssign;

/// C = beta C + alpha A B (`gemm_small!`) or alpha A' B (`gemm_tr_small!`), a column of
/// B at a time. nalgebra hands every product with a dynamic dimension of 5 or more to
/// matrixmultiply, whose packing buffers (allocated per call) cost more than the
/// product itself at the recursion's sizes (at most 9 x 33); its matrix-vector product
/// is a plain loop.
macro_rules! gemm_small {
    ($c:expr, $alpha:expr, $a:expr, $b:expr, $beta:expr) => {{
        let (a, b) = (&$a, &$b);
        let c = &mut $c;
        for j in 0..b.ncols() {
            c.column_mut(j).gemv($alpha, a, &b.column(j), $beta);
        }
    }};
}
macro_rules! gemm_tr_small {
    ($c:expr, $alpha:expr, $a:expr, $b:expr, $beta:expr) => {{
        let (a, b) = (&$a, &$b);
        let c = &mut $c;
        for j in 0..b.ncols() {
            c.column_mut(j).gemv_tr($alpha, a, &b.column(j), $beta);
        }
    }};
}

const NX: usize = STATE_DIM;
const NO_MIRROR: u32 = u32::MAX;
const CROSS: u32 = u32::MAX;
/// Refinement steps at most per solve (against the full matrix, cross-knot terms
/// included), and the relative residual at which it stops.
const REFINEMENT_STEPS: usize = 4;
const REFINEMENT_TOLERANCE: f64 = 1e-12;

/// Where an entry of the Hessian's pattern goes.
#[derive(Debug, Clone, Copy)]
enum Target {
    /// Row and column of knot `stage`'s dense block over [x_j; u_j].
    Stage {
        stage: usize,
        row: usize,
        col: usize,
    },
    /// Couples two knots (alpha_5's wrench-rate pairs): majorised by the diagonal.
    Cross {
        row_stage: usize,
        row: usize,
        col_stage: usize,
        col: usize,
    },
}

/// A's rows: (column, value) of row r at `entries[start[r]..start[r + 1]]`, columns
/// ascending (one flat transpose instead of a vector per row).
struct RowMajor {
    start: Vec<usize>,
    entries: Vec<(usize, f64)>,
}

impl RowMajor {
    fn new(a: &CscMatrix<f64>) -> Self {
        let mut start = vec![0usize; a.m + 1];
        for &r in &a.rowval {
            start[r + 1] += 1;
        }
        for r in 0..a.m {
            start[r + 1] += start[r];
        }
        let mut next = start.clone();
        let mut entries = vec![(0usize, 0.0); a.nzval.len()];
        for col in 0..a.n {
            for k in a.colptr[col]..a.colptr[col + 1] {
                let r = a.rowval[k];
                entries[next[r]] = (col, a.nzval[k]);
                next[r] += 1;
            }
        }
        RowMajor { start, entries }
    }

    fn row(&self, r: usize) -> &[(usize, f64)] {
        &self.entries[self.start[r]..self.start[r + 1]]
    }
}

/// One inequality row, all its columns in one knot's block.
#[derive(Debug, Clone)]
struct InequalityRow {
    stage: usize,
    /// Its (local column, coefficient) pairs in `RiccatiKkt::ineq_entries`.
    entries: std::ops::Range<usize>,
}

/// Consecutive cone rows of one contact at one knot: their contribution to the
/// contact's wrench block is A' diag(w) A, accumulated densely.
#[derive(Debug, Clone)]
struct ConeBlock {
    stage: usize,
    /// Index of the first row among the inequality rows (into w).
    first: usize,
    rows: usize,
    /// First local column (in the knot's block) and width.
    col: usize,
    dim: usize,
    /// Row-major rows x dim.
    a: Vec<f64>,
}

#[derive(Debug, Clone)]
struct Stage {
    /// First column of the state and of the wrenches in the decision vector.
    x_col: usize,
    u_col: usize,
    nu: usize,
    /// Dense Hessian over [x; u] (upper and lower both filled).
    block: DMatrix<f64>,
    /// Dynamics of the interval j -> j+1 (not for the last knot).
    f: Transition,
    /// G of the dynamics over the wrenches; for an aggregated knot B (9 x 6), with
    /// G = B Gamma (products with the true matrix go through `Aggregate`).
    g: DMatrix<f64>,
    /// Work: [x_j; u_j] of a vector, and the block's product with it.
    gather: DVector<f64>,
    scatter: DVector<f64>,
    /// Row of the interval's dynamics in A (the first of nine).
    dyn_row: usize,
    // Factorisation.
    p: M9,
    /// Cholesky factor of R + G'PG (lower), and the gain K = -M^-1 (S + G'PF).
    m_chol: DMatrix<f64>,
    gain: DMatrix<f64>,
    /// The recursion's input: the wrenches (nr = nu), or for an aggregated knot their
    /// 6-D aggregate wrench (nr = 6, `g` is then the aggregate's B of the dynamics).
    nr: usize,
    // Boxed: a knot has at most one of them, and inline they would make every stage
    // 8 kB, most of it never touched (a fresh process pays for its pages).
    agg: Option<Box<Aggregate>>,
    direct6: Option<Box<Direct6>>,
    /// The input's stage Hessian R (nr x nr) and coupling S (nr x 9).
    r_red: DMatrix<f64>,
    s_red: DMatrix<f64>,
    /// S + G'PF (nr x 9), kept for the right-hand-side passes.
    cross: DMatrix<f64>,
    /// Work: P'F (9 x 9), P'G (9 x nu).
    pf: M9,
    pg: DMatrix<f64>,
    // Per right-hand side.
    p_vec: V9,
    k_vec: DVector<f64>,
    /// The responses of x_j, u_j and of the multiplier of the row defining x_j to each
    /// multiplier of the final rows (9 x nf, nu x nf, 9 x nf), and the backward pass's
    /// cost-to-go and gain terms for them.
    resp_x: M9n,
    resp_u: DMatrix<f64>,
    resp_l: M9n,
    p_nu: M9n,
    k_nu: DMatrix<f64>,
    /// A 6-D input's (aggregate or `Direct6`) k_nu, and its response: zeta's for
    /// `Direct6`, R_zeta zeta's for an aggregate, whose wrenches' response
    /// R^-1 Gamma' R_zeta zeta is applied in the solve (`Aggregate::y`) rather than
    /// stored (nu x nf per knot).
    k6_nu: M6n,
    resp6: M6n,
}

impl Stage {
    /// The recursion input's matrices, nr = `self.nr`.
    fn alloc_input(&mut self) {
        let nr = self.nr;
        self.r_red = DMatrix::zeros(nr, nr);
        self.s_red = DMatrix::zeros(nr, NX);
        self.m_chol = DMatrix::zeros(nr, nr);
        self.gain = DMatrix::zeros(nr, NX);
        self.cross = DMatrix::zeros(nr, NX);
        self.pg = DMatrix::zeros(NX, nr);
        self.k_vec = DVector::zeros(nr);
    }
}

/// A knot whose wrenches enter the dynamics only through their aggregate
/// zeta = Gamma u = (sum f, sum (tau + p x f)) and whose stage Hessian is block-diagonal
/// per contact with no state coupling (the `knots` quadrature): the recursion runs on
/// zeta (6-D) with R_zeta = (Gamma R^-1 Gamma')^-1, and u is recovered per contact
/// (u = R^-1 (r_u + Gamma' eta)). It cuts the recursion's input from up to 24 wrench
/// components to 6.
#[derive(Debug, Clone)]
struct Aggregate {
    /// (offset in u, dimension) of each contact.
    blocks: Vec<(usize, usize)>,
    /// Gamma_c of each contact, padded to 6 x 6 with zero columns (a point contact's
    /// three), so that every contact runs in the same fixed-size kernels.
    gamma: Vec<M6>,
    /// Cholesky factors of the contacts' blocks R_c, padded with the identity.
    r_chol: Vec<M6>,
    /// R^-1 Gamma' (nu x 6), and per contact R_c^-1 Gamma_c' (padded with zero rows).
    y: DMatrix<f64>,
    y_c: Vec<M6>,
    /// Per right-hand side: t = R^-1 r_u per contact (padded with zeros) and Gamma t.
    t: Vec<V6>,
    gt: V6,
    /// The recursion on zeta in fixed-size kernels: B of the dynamics, R_zeta, the
    /// Cholesky factor of R_zeta + B'PB, S + B'PF (S = 0 here), the gain, P'B, and the
    /// right-hand side's k.
    b: M96,
    r6: M6,
    m6: M6,
    cross6: M69,
    gain6: M69,
    pg6: M96,
    k6: V6,
}

/// A knot with exactly six wrench components that is not aggregated (one surface
/// contact with the state coupled by Simpson, two point contacts): the same recursion as
/// the general path in fixed-size kernels, which nalgebra unrolls (the general path's
/// dynamically sized products run at a third of the speed at this size).
#[derive(Debug, Clone)]
struct Direct6 {
    g: M96,
    r: M6,
    s: M69,
    m6: M6,
    cross6: M69,
    gain6: M69,
    pg6: M96,
    k6: V6,
}

/// Final rows C_l x_p + D_l u_p = b_l whose D_l has full row rank (the static balance
/// of eq. 29: the last knot's wrenches can meet it for any x_p) are met inside the last
/// knot's step: for given x_p, u_p and their multipliers nu_l solve the knot's
/// equality-constrained QP, nu_l = n0 + N x_p, u_p = u0 - (R^-1 S + Y N) x_p with
/// Y = R^-1 D_l', N = (D_l Y)^-1 (C_l - D_l R^-1 S), and the cost-to-go gains
/// (C_l - D_l R^-1 S)' N. Only the rows on the state alone (rest, fixed CoM) are left
/// to the Schur complement, which halves the final rows' responses.
#[derive(Debug, Clone)]
struct LocalRows {
    rows: Vec<usize>,
    c: DMatrix<f64>,
    d: DMatrix<f64>,
    /// Y (nu x nl), the Cholesky factor of D_l Y, N (nl x 9).
    y: DMatrix<f64>,
    phi: DMatrix<f64>,
    n: DMatrix<f64>,
    /// Per right-hand side: n0; per factorisation: nu_l's response to the Schur rows'
    /// multipliers (nl x nf).
    n0: DVector<f64>,
    resp: DMatrix<f64>,
}

/// Six final rows on the state alone, C x_p = b_C (the rest conditions rdot_p = 0,
/// L2_p = 0), met one interval earlier: through the dynamics they are rows on the last
/// interval's 6-D input v (the aggregate wrench or six wrench components),
/// (C B) v = C ry - b_C - C F x_p-1, and with D = C B invertible they fix v for any
/// x_p-1: v = v0 + V x with V = -D^-1 C F. That interval then has no free input and the
/// transition F + B V, whose rows C vanish (C (F + B V) = 0), so the rows' multipliers
/// nu_C drop out of the earlier cost-to-go and follow from the input's stationarity
/// after the forward pass: D' nu_C = B' (p_p - P_p x_p) - r_v + R v + S x. It replaces
/// their Schur complement, whose responses cost six extra columns through every knot in
/// each factorisation and a product per knot in each solve.
#[derive(Debug, Clone)]
struct PushedRows {
    /// The interval (knot p - 1) and the rows in A.
    stage: usize,
    rows: Vec<usize>,
    c: M69,
    /// C as a matrix for the product with the true matrix, and the zero D on u_p.
    c_dyn: DMatrix<f64>,
    d_zero: DMatrix<f64>,
    /// (C B)^-1, V, F + B V.
    d_inv: M6,
    v: M69,
    ft: M9,
    /// Per right-hand side: v0 and the input's right-hand side r_v.
    v0: V6,
    rv: V6,
    /// nu_C's response to the multipliers of the rows left to the Schur complement.
    resp_nu: M6n,
}

/// A cross-knot entry of H (alpha_5's pairs): its index in H's values, its row and
/// column in the decision vector, and the knots and local indices of both.
struct CrossTerm {
    k: usize,
    row: usize,
    col: usize,
    row_stage: usize,
    row_local: usize,
    col_stage: usize,
    col_local: usize,
}

pub struct RiccatiKkt {
    n: usize,
    n_eq: usize,
    stages: Vec<Stage>,
    /// Per entry of H within one knot: the knot and the entry's positions in its block's
    /// column-major storage, (r, c) and (c, r) (`NO_MIRROR` on the diagonal); cross-knot
    /// entries have `CROSS` as their knot (`cross_terms` has them).
    h_slots: Vec<(u32, u32, u32)>,
    h_values: Vec<f64>,
    h_scale: f64,
    /// The cross-knot entries of H.
    cross_terms: Vec<CrossTerm>,
    ineq: Vec<InequalityRow>,
    ineq_entries: Vec<(usize, f64)>,
    /// The cone rows grouped per contact and knot (`ineq` keeps the others' entries).
    cone_blocks: Vec<ConeBlock>,
    /// Inequality rows in no cone block.
    loose_rows: Vec<usize>,
    w: Vec<f64>,
    init_row: usize,
    /// Final rows (rest and fixed CoM): their rows in A and C, D over x_p, u_p.
    final_rows: Vec<usize>,
    c: DMatrix<f64>,
    d: DMatrix<f64>,
    /// Final rows eliminated at the last knot instead (`LocalRows`): the static
    /// balance, whose wrench part has full row rank.
    local: Option<LocalRows>,
    /// The rest rows met at the last interval instead (`PushedRows`).
    pushed: Option<PushedRows>,
    /// The Schur complement's LU (the final rows' responses are in the stages).
    schur: Option<nalgebra::LU<f64, nalgebra::Dyn, nalgebra::Dyn>>,
    pub stats: KktStats,
    /// Refine against the true cross-knot coupling, with the majorised factorisation as
    /// the preconditioner (the default: the Newton step of the true Gauss-Newton matrix
    /// where 8 refinement steps reach it), instead of stopping at the majorised matrix's
    /// solution. Measured on the shipped and test scenarios: the true step takes 12-23
    /// Newton steps on every plan whose optimum keeps L != 0 (the majorised one up to 72).
    pub exact_coupling: bool,
    /// Refinement steps at most per solve (with the caller's bound).
    pub max_refinement_steps: usize,
    /// Refine by preconditioned conjugate gradients (`solve_refined`) instead of
    /// stationary refinement.
    pub conjugate_gradient: bool,
    /// Stationary refinement's residuals after the first from the cross-knot pairs
    /// alone. The first residual b - K x_0 is the full product's (but for
    /// [`Self::solve_estimate`]'s, which is the pairs' too); after it, a
    /// correction d = M^-1 r leaves the residual r - K d = (M - K) d, and M - K is the
    /// pairs and their majorising diagonal (a few entries per knot), so a further step
    /// costs one sweep and no product with the stage blocks. What that leaves out is
    /// the wrench blocks' regularisation and the recursion's rounding acting on the
    /// corrections (not on the solution, which the first residual corrects): their
    /// product, about 1e-10 of a correction. Measured (`examples/gn_trace.rs`,
    /// `COUPLING=0` for the full product at every step): the same Newton steps on the
    /// shipped scenarios but for fewer on the double wall run and the capture, costs
    /// within 0.003 %, about a fifth less CPU per Newton step.
    pub coupling_residual: bool,
    /// Stationary refinement's relaxation: sol += relaxation * M^-1 r (1 is plain
    /// iterative refinement). M^-1 K has the eigenvalue 1 on the constraint rows and
    /// lambda in (0, 1] on their null space, since M majorises K there; the iteration
    /// converges for relaxations in (0, 2), and (1 - lambda_min) per step becomes
    /// max(|1 - w lambda_min|, w - 1). Late in a solve lambda_min is a few hundredths
    /// (the residual falls 2 to 3 % per plain step, `examples/gn_trace.rs`), where
    /// w = 1.8 takes about twice the plain step along the slow modes.
    pub relaxation: f64,
    refinement_work: RefinementWork,
}

/// The refinement's vectors (right-hand side, solution, residual, correction, product),
/// each of the KKT system's dimension.
#[derive(Debug, Default)]
struct RefinementWork {
    b: Vec<f64>,
    sol: Vec<f64>,
    r: Vec<f64>,
    d: Vec<f64>,
    k: Vec<f64>,
}

impl RefinementWork {
    fn resize(&mut self, dim: usize) {
        for v in [
            &mut self.b,
            &mut self.sol,
            &mut self.r,
            &mut self.d,
            &mut self.k,
        ] {
            v.resize(dim, 0.0);
        }
    }
}

/// Wrench blocks whose cone rows are all inactive have almost no curvature (their
/// barrier weights go to 0): a shift relative to the block's largest diagonal entry
/// keeps the Cholesky factor defined. It is left out of the refinement's matrix, so it
/// does not change the solution the refinement converges to.
const WRENCH_REGULARIZATION: f64 = 1e-10;
const WRENCH_REGULARIZATION_FLOOR: f64 = 1e-13;

fn regularize(m: &mut DMatrix<f64>) {
    let largest = (0..m.nrows()).map(|i| m[(i, i)].abs()).fold(0.0, f64::max);
    let shift = (WRENCH_REGULARIZATION * largest).max(WRENCH_REGULARIZATION_FLOOR);
    for i in 0..m.nrows() {
        m[(i, i)] += shift;
    }
}

fn cholesky_in_place(m: &mut DMatrix<f64>) -> Result<(), String> {
    let n = m.nrows();
    for j in 0..n {
        let mut d = m[(j, j)];
        for k in 0..j {
            d -= m[(j, k)] * m[(j, k)];
        }
        if d.is_nan() || d <= 0.0 || !d.is_finite() {
            return Err(format!(
                "wrench block not positive definite (pivot {d:.1e})"
            ));
        }
        let d = d.sqrt();
        m[(j, j)] = d;
        for i in j + 1..n {
            let mut v = m[(i, j)];
            for k in 0..j {
                v -= m[(i, k)] * m[(j, k)];
            }
            m[(i, j)] = v / d;
        }
        for i in 0..j {
            m[(i, j)] = 0.0;
        }
    }
    Ok(())
}

/// Solves L L' X = B in place (L lower, from `cholesky_in_place`).
fn cholesky_solve(l: &DMatrix<f64>, b: &mut DMatrix<f64>) {
    l.solve_lower_triangular_unchecked_mut(b);
    l.tr_solve_lower_triangular_unchecked_mut(b);
}

fn cholesky_solve_vec(l: &DMatrix<f64>, b: &mut DVector<f64>) {
    l.solve_lower_triangular_unchecked_mut(b);
    l.tr_solve_lower_triangular_unchecked_mut(b);
}

/// Solves L L' x = b in place for a 6 x 6 lower Cholesky factor as [`chol6`] stores it
/// (the diagonal's reciprocals in place of the diagonal: the substitutions' twelve
/// dependent divisions would be most of their latency, and the sweep does three to five
/// per aggregated knot).
#[inline]
fn chol6_solve(l: &M6, b: &mut V6) {
    let a: &[f64; 36] = l.as_slice().try_into().expect("6 x 6");
    let x: &mut [f64; 6] = b.as_mut_slice().try_into().expect("6");
    for i in 0..6 {
        let mut v = x[i];
        for k in 0..i {
            v -= a[k * 6 + i] * x[k];
        }
        x[i] = v * a[i * 6 + i];
    }
    for i in (0..6).rev() {
        let mut v = x[i];
        for k in i + 1..6 {
            v -= a[i * 6 + k] * x[k];
        }
        x[i] = v * a[i * 6 + i];
    }
}

/// The lower Cholesky factor L of a 6 x 6 symmetric matrix (its lower triangle read),
/// with 1 / L_ii on the diagonal and the strict upper triangle zero; None unless
/// positive definite. Only [`chol6_solve`] reads it. Hand-written: nalgebra's
/// fixed-size Cholesky and triangular solves run through dynamically bounded loops and
/// divide, at twice the time at this size.
fn chol6(m: &M6) -> Option<M6> {
    let mut l = M6::zeros();
    chol6_into(m, &mut l).then_some(l)
}

/// [`chol6`] into `l` (no 288-byte return to copy; the factorisation's kernels call it
/// once per contact and knot); false unless positive definite.
fn chol6_into(m: &M6, l: &mut M6) -> bool {
    l.fill(0.0);
    {
        let src: &[f64; 36] = m.as_slice().try_into().expect("6 x 6");
        let a: &mut [f64; 36] = l.as_mut_slice().try_into().expect("6 x 6");
        for j in 0..6 {
            let mut d = src[j * 6 + j];
            for k in 0..j {
                d -= a[k * 6 + j] * a[k * 6 + j];
            }
            if d.is_nan() || d <= 0.0 {
                return false;
            }
            let inv = 1.0 / d.sqrt();
            a[j * 6 + j] = inv;
            for i in j + 1..6 {
                let mut v = src[j * 6 + i];
                for k in 0..j {
                    v -= a[k * 6 + i] * a[k * 6 + j];
                }
                a[j * 6 + i] = v * inv;
            }
        }
    }
    true
}

/// L L' X = B in place, a column at a time.
fn chol6_solve_columns<const C: usize>(l: &M6, b: &mut SMatrix<f64, 6, C>) {
    for j in 0..C {
        let mut col: V6 = b.fixed_view::<6, 1>(0, j).into_owned();
        chol6_solve(l, &mut col);
        b.set_column(j, &col);
    }
}

fn regularize_fixed(m: &mut M6) {
    let largest = (0..6).map(|i| m[(i, i)].abs()).fold(0.0, f64::max);
    let shift = (WRENCH_REGULARIZATION * largest).max(WRENCH_REGULARIZATION_FLOOR);
    for i in 0..6 {
        m[(i, i)] += shift;
    }
}

/// [`regularize`] on the leading `dim` x `dim` block of a padded block.
fn regularize_leading(m: &mut M6, dim: usize) {
    let largest = (0..dim).map(|i| m[(i, i)].abs()).fold(0.0, f64::max);
    let shift = (WRENCH_REGULARIZATION * largest).max(WRENCH_REGULARIZATION_FLOOR);
    for i in 0..dim {
        m[(i, i)] += shift;
    }
}

/// A stage's factors for a 6-D input (the aggregate wrench, or six wrench components),
/// written in place: returned by value they were copied twice, a tenth of the
/// factorisation.
struct Stage6<'a> {
    /// Cholesky factor of R + B'PB, S + B'PF, the gain -(R + B'PB)^-1 (S + B'PF), P'B.
    m6: &'a mut M6,
    cross6: &'a mut M69,
    gain6: &'a mut M69,
    pg6: &'a mut M96,
}

/// A' diag(w) A of a cone block's `D`-wide rows added to its wrench block (column-major
/// `data`, leading dimension `ld`).
fn add_cone_rows<const D: usize>(cb: &ConeBlock, w: &[f64], data: &mut [f64], ld: usize) {
    let mut acc = [[0.0f64; D]; D];
    for (r, a) in cb.a.chunks_exact(D).enumerate() {
        let a: &[f64; D] = a.try_into().expect("rows of D");
        let wr = w[cb.first + r];
        for (column, &aj) in acc.iter_mut().zip(a) {
            let v = wr * aj;
            for (x, &ai) in column.iter_mut().zip(a) {
                *x += v * ai;
            }
        }
    }
    for (j, column) in acc.iter().enumerate() {
        let start = (cb.col + j) * ld + cb.col;
        for (x, &v) in data[start..start + D].iter_mut().zip(column) {
            *x += v;
        }
    }
}

/// [`add_cone_rows`] for any width.
fn add_cone_rows_dyn(cb: &ConeBlock, w: &[f64], data: &mut [f64], ld: usize) {
    for r in 0..cb.rows {
        let wr = w[cb.first + r];
        let row = &cb.a[r * cb.dim..(r + 1) * cb.dim];
        for (j, &aj) in row.iter().enumerate() {
            if aj == 0.0 {
                continue;
            }
            let v = wr * aj;
            let column = &mut data[(cb.col + j) * ld + cb.col..(cb.col + j) * ld + cb.col + cb.dim];
            for (x, &ai) in column.iter_mut().zip(row) {
                *x += v * ai;
            }
        }
    }
}

/// One backward step of the recursion for a 6-D input in fixed-size kernels:
/// p = Q + F'P'F - (S + B'P'F)' (R + B'P'B)^-1 (S + B'P'F), with P' = `p_next`; `pf`
/// gets P'F. None when R + B'P'B (regularised) is not positive definite.
#[allow(clippy::too_many_arguments)]
fn stage6(
    p: &mut M9,
    pf: &mut M9,
    q: nalgebra::MatrixView<
        f64,
        nalgebra::Const<NX>,
        nalgebra::Const<NX>,
        nalgebra::U1,
        nalgebra::Dyn,
    >,
    f: &Transition,
    p_next: &M9,
    b: &M96,
    r: &M6,
    s: Option<&M69>,
    out: Stage6<'_>,
) -> bool {
    *pf = f.right_of(p_next);
    p.copy_from(&q);
    f.add_tr_mul_to(pf, p);
    out.pg6.gemm(1.0, p_next, b, 0.0);
    let mut m = *r;
    m.gemm_tr(1.0, b, &*out.pg6, 1.0);
    regularize_fixed(&mut m);
    out.cross6.gemm_tr(1.0, b, &*pf, 0.0);
    if let Some(s) = s {
        *out.cross6 += s;
    }
    if !chol6_into(&m, out.m6) {
        return false;
    }
    out.gain6.copy_from(&*out.cross6);
    chol6_solve_columns(out.m6, out.gain6);
    p.gemm_tr(-1.0, &*out.cross6, &*out.gain6, 1.0);
    out.gain6.neg_mut();
    symmetrize(p);
    true
}

/// The dynamics' F of x_j+1 + F x_j + G u_j = c (eq. 52): F = -I + N, and N has 7 of
/// its 81 entries nonzero under vertical gravity (`dynamics.rs`: T [g]x, T^2/2 [g]x and
/// -T I above the diagonal), so the recursion's products with F (P'F, F'(P'F), F'e,
/// F x) take a tenth of the dense products' work. Any F works: without that form
/// (`n` is None) the products are dense.
#[derive(Debug, Clone)]
struct Transition {
    f: M9,
    /// (row, column, value) of N = F + I.
    n: Option<Vec<(usize, usize, f64)>>,
}

impl Default for Transition {
    fn default() -> Self {
        Transition {
            f: M9::zeros(),
            n: None,
        }
    }
}

/// N with more nonzeros than this is multiplied densely.
const SPARSE_TRANSITION_ENTRIES: usize = 27;

impl Transition {
    fn find_structure(&mut self) {
        let unit_diagonal = (0..NX).all(|i| self.f[(i, i)] == -1.0);
        let entries: Vec<(usize, usize, f64)> = (0..NX)
            .flat_map(|c| (0..NX).map(move |r| (r, c)))
            .filter(|&(r, c)| r != c && self.f[(r, c)] != 0.0)
            .map(|(r, c)| (r, c, self.f[(r, c)]))
            .collect();
        self.n = (unit_diagonal && entries.len() <= SPARSE_TRANSITION_ENTRIES).then_some(entries);
    }

    /// F' e.
    fn tr_mul(&self, e: &V9) -> V9 {
        match &self.n {
            Some(n) => {
                let mut out = -e;
                for &(r, c, v) in n {
                    out[c] += v * e[r];
                }
                out
            }
            None => self.f.tr_mul(e),
        }
    }

    /// F x.
    fn mul(&self, x: &V9) -> V9 {
        match &self.n {
            Some(n) => {
                let mut out = -x;
                for &(r, c, v) in n {
                    out[r] += v * x[c];
                }
                out
            }
            None => self.f * x,
        }
    }

    /// P F.
    fn right_of(&self, p: &M9) -> M9 {
        match &self.n {
            Some(n) => {
                let mut out = -p;
                for &(r, c, v) in n {
                    for i in 0..NX {
                        out[(i, c)] += v * p[(i, r)];
                    }
                }
                out
            }
            None => p * self.f,
        }
    }

    /// out += F' M.
    fn add_tr_mul_to(&self, m: &M9, out: &mut M9) {
        match &self.n {
            Some(n) => {
                *out -= m;
                for &(r, c, v) in n {
                    for i in 0..NX {
                        out[(c, i)] += v * m[(r, i)];
                    }
                }
            }
            None => out.gemm_tr(1.0, &self.f, m, 1.0),
        }
    }
}

/// P = (P + P') / 2 against rounding.
fn symmetrize(p: &mut M9) {
    for r in 0..NX {
        for c in r + 1..NX {
            let v = 0.5 * (p[(r, c)] + p[(c, r)]);
            p[(r, c)] = v;
            p[(c, r)] = v;
        }
    }
}

/// Dimension of the aggregate wrench (sum of forces, sum of moments about the origin).
const AGGREGATE_DIM: usize = 6;

impl Aggregate {
    /// Gamma of knot j's contacts and B with G = B Gamma, when Gamma has full rank and
    /// the factorisation is exact.
    fn new(
        plan: &ContactPlan,
        layout: &crate::transcription::VariableLayout,
        j: usize,
        g: &DMatrix<f64>,
    ) -> Option<(Self, DMatrix<f64>)> {
        // Gamma Gamma' and G Gamma' summed a contact at a time in fixed-size matrices
        // (this runs once per knot in every solve's setup).
        let start = layout.wrench_block_start(j);
        let nu = g.ncols();
        let mut blocks = Vec::new();
        let mut gamma = Vec::new();
        let mut ggt = M6::zeros();
        let mut g_gt = M96::zeros();
        for (contact, col, dim) in layout.wrenches(j) {
            let skew = crate::transcription::dynamics::skew(&plan.contacts[contact].position);
            let mut gc = M6::zeros();
            for k in 0..3 {
                gc[(k, k)] = 1.0;
                for c in 0..3 {
                    gc[(3 + k, c)] = skew[(k, c)];
                }
                if dim == 6 {
                    gc[(3 + k, 3 + k)] = 1.0;
                }
            }
            let off = col - start;
            for a in 0..AGGREGATE_DIM {
                for i in 0..dim {
                    for b in 0..AGGREGATE_DIM {
                        ggt[(a, b)] += gc[(a, i)] * gc[(b, i)];
                    }
                    for r in 0..NX {
                        g_gt[(r, a)] += g[(r, off + i)] * gc[(a, i)];
                    }
                }
            }
            blocks.push((off, dim));
            gamma.push(gc);
        }
        let eig = ggt.symmetric_eigenvalues();
        let (lo, hi) = eig
            .iter()
            .fold((f64::INFINITY, 0.0f64), |(a, b), &v| (a.min(v), b.max(v)));
        if lo.is_nan() || lo <= 1e-8 * hi {
            return None;
        }
        let b = g_gt * ggt.try_inverse()?;
        // G = B Gamma exactly, contact by contact.
        let mut err = 0.0f64;
        for (gc, &(off, dim)) in gamma.iter().zip(&blocks) {
            let bg = b * gc;
            for i in 0..dim {
                for r in 0..NX {
                    err = err.max((bg[(r, i)] - g[(r, off + i)]).abs());
                }
            }
        }
        if err > 1e-12 * g.amax().max(1.0) {
            return None;
        }
        let b_bar = DMatrix::from_column_slice(NX, AGGREGATE_DIM, b.as_slice());
        let r_chol = vec![M6::identity(); gamma.len()];
        Some((
            Aggregate {
                y_c: vec![M6::zeros(); gamma.len()],
                t: vec![V6::zeros(); gamma.len()],
                blocks,
                gamma,
                r_chol,
                y: DMatrix::zeros(nu, AGGREGATE_DIM),
                gt: V6::zeros(),
                b,
                r6: M6::zeros(),
                m6: M6::zeros(),
                cross6: M69::zeros(),
                gain6: M69::zeros(),
                pg6: M96::zeros(),
                k6: V6::zeros(),
            },
            b_bar,
        ))
    }

    /// zeta = Gamma u of the knot's wrenches `u`.
    fn aggregate(&self, u: &[f64]) -> V6 {
        let mut zeta = V6::zeros();
        for (gc, &(off, dim)) in self.gamma.iter().zip(&self.blocks) {
            for i in 0..dim {
                zeta += gc.column(i) * u[off + i];
            }
        }
        zeta
    }

    /// out[first + wrenches] += Gamma' v.
    fn add_tr_product(&self, v: &V6, out: &mut DVector<f64>, first: usize) {
        for (gc, &(off, dim)) in self.gamma.iter().zip(&self.blocks) {
            for i in 0..dim {
                out[first + off + i] += gc.column(i).dot(v);
            }
        }
    }

    /// Factorises the contacts' blocks of the wrench block of `block` (the knot's
    /// block, the wrenches from row and column `first`) and returns R_zeta.
    fn factor(&mut self, block: &DMatrix<f64>, first: usize) -> Result<M6, String> {
        let mut lambda = M6::zeros();
        for (i, &(off, dim)) in self.blocks.iter().enumerate() {
            let mut rc = M6::identity();
            rc.view_mut((0, 0), (dim, dim))
                .copy_from(&block.view((first + off, first + off), (dim, dim)));
            regularize_leading(&mut rc, dim);
            let l = &mut self.r_chol[i];
            if !chol6_into(&rc, l) {
                return Err("wrench block not positive definite".to_string());
            }
            // R_c^-1 Gamma_c' (the padding's rows are zero: Gamma's padded columns are).
            let yc = &mut self.y_c[i];
            self.gamma[i].transpose_to(yc);
            chol6_solve_columns(l, yc);
            lambda.gemm(1.0, &self.gamma[i], &*yc, 1.0);
            self.y
                .view_mut((off, 0), (dim, AGGREGATE_DIM))
                .copy_from(&yc.rows(0, dim));
        }
        regularize_fixed(&mut lambda);
        let l = chol6(&lambda)
            .ok_or_else(|| "aggregate of the wrench blocks not positive definite".to_string())?;
        let mut inverse = M6::identity();
        chol6_solve_columns(&l, &mut inverse);
        Ok(inverse)
    }

    /// t = R^-1 r_u and Gamma t.
    fn reduce(&mut self, r_u: &[f64]) {
        let mut gt = V6::zeros();
        for (i, &(off, dim)) in self.blocks.iter().enumerate() {
            let mut tc = V6::zeros();
            tc.rows_mut(0, dim).copy_from_slice(&r_u[off..off + dim]);
            chol6_solve(&self.r_chol[i], &mut tc);
            gt += self.gamma[i] * tc;
            self.t[i] = tc;
        }
        self.gt = gt;
    }

    /// The wrenches u = t + R^-1 Gamma' eta, a contact at a time in fixed-size kernels.
    fn recover(&self, eta: &V6, u: &mut [f64]) {
        for (i, &(off, dim)) in self.blocks.iter().enumerate() {
            let uc = self.t[i] + self.y_c[i] * eta;
            u[off..off + dim].copy_from_slice(&uc.as_slice()[..dim]);
        }
    }
}

impl RiccatiKkt {
    /// Reads the stage structure from the transcription; refuses (Err) a problem whose
    /// rows do not have it, so that the caller can use the general solver instead.
    pub fn new(
        problem: &TranscribedProblem,
        plan: &ContactPlan,
        h: &CscMatrix<f64>,
    ) -> Result<Self, String> {
        let layout = &problem.layout;
        let knots = layout.knots;
        let a = &problem.a;
        let (n, n_eq) = (problem.n_vars(), problem.n_eq);
        // Which knot each column belongs to, and its local index in the knot's block.
        let mut col_stage = vec![(0usize, 0usize); n];
        let mut stages = Vec::with_capacity(knots);
        for j in 0..knots {
            let x_col = layout.state(j);
            let u_col = layout.wrench_block_start(j);
            let nu = layout.wrench_block_start(j + 1) - u_col;
            for k in 0..NX {
                col_stage[x_col + k] = (j, k);
            }
            for k in 0..nu {
                col_stage[u_col + k] = (j, NX + k);
            }
            stages.push(Stage {
                x_col,
                u_col,
                nu,
                block: DMatrix::zeros(NX + nu, NX + nu),
                f: Transition::default(),
                g: DMatrix::zeros(NX, nu),
                gather: DVector::zeros(NX + nu),
                scatter: DVector::zeros(NX + nu),
                dyn_row: usize::MAX,
                nr: nu,
                agg: None,
                direct6: None,
                // The input's matrices are sized below, once the input is known.
                r_red: DMatrix::zeros(0, 0),
                s_red: DMatrix::zeros(0, 0),
                p: M9::zeros(),
                m_chol: DMatrix::zeros(0, 0),
                gain: DMatrix::zeros(0, 0),
                cross: DMatrix::zeros(0, 0),
                pf: M9::zeros(),
                pg: DMatrix::zeros(0, 0),
                p_vec: V9::zeros(),
                k_vec: DVector::zeros(0),
                resp_x: M9n::zeros(0),
                resp_u: DMatrix::zeros(0, 0),
                resp_l: M9n::zeros(0),
                p_nu: M9n::zeros(0),
                k_nu: DMatrix::zeros(0, 0),
                k6_nu: M6n::zeros(0),
                resp6: M6n::zeros(0),
            });
        }
        // Where each entry of H goes (computed where needed, not stored: one entry per
        // nonzero of H would be 40 bytes of first-touch memory each).
        let h_entries =
            || (0..h.n).flat_map(|col| (h.colptr[col]..h.colptr[col + 1]).map(move |k| (k, col)));
        let target = |k: usize, col: usize| {
            let (sr, r) = col_stage[h.rowval[k]];
            let (sc, c) = col_stage[col];
            if sr == sc {
                Target::Stage {
                    stage: sr,
                    row: r,
                    col: c,
                }
            } else {
                Target::Cross {
                    row_stage: sr,
                    row: r,
                    col_stage: sc,
                    col: c,
                }
            }
        };

        // Rows of A by groups.
        let mut row_kind = vec![None; a.m];
        for g in &problem.groups {
            for r in g.rows.clone() {
                row_kind[r] = Some(g.kind);
            }
        }
        let rows = RowMajor::new(a);
        let mut init_row = usize::MAX;
        let mut final_rows = Vec::new();
        let mut dyn_rows = Vec::new();
        for (r, kind) in row_kind.iter().enumerate().take(n_eq) {
            match kind {
                Some(GroupKind::InitialState) => {
                    if init_row == usize::MAX {
                        init_row = r;
                    }
                }
                Some(GroupKind::Dynamics) => dyn_rows.push(r),
                Some(GroupKind::FinalRest) | Some(GroupKind::FinalCom) => final_rows.push(r),
                other => return Err(format!("equality row {r} of unexpected kind {other:?}")),
            }
        }
        if init_row == usize::MAX || dyn_rows.len() != NX * (knots - 1) {
            return Err("no stage structure: initial state or dynamics rows missing".into());
        }
        // The initial rows are the identity on x_0.
        for k in 0..NX {
            if rows.row(init_row + k) != [(k, 1.0)] {
                return Err(format!("initial state row {k} is not x_0[{k}] = ..."));
            }
        }
        // Dynamics of interval j: nine consecutive rows, identity on x_j+1.
        for j in 0..knots - 1 {
            let first = dyn_rows[NX * j];
            let st = &mut stages[j];
            st.dyn_row = first;
            for k in 0..NX {
                let r = first + k;
                if dyn_rows[NX * j + k] != r {
                    return Err("dynamics rows are not consecutive".into());
                }
                let mut identity = false;
                for &(col, v) in rows.row(r) {
                    let (s, local) = col_stage[col];
                    if s == j + 1 && local == k && v == 1.0 {
                        identity = true;
                    } else if s == j && local < NX {
                        st.f.f[(k, local)] = v;
                    } else if s == j {
                        st.g[(k, local - NX)] = v;
                    } else {
                        return Err(format!("dynamics row {r} touches knot {s}"));
                    }
                }
                if !identity {
                    return Err(format!("dynamics row {r} is not explicit in x_{}", j + 1));
                }
            }
            st.f.find_structure();
        }
        let last = knots - 1;
        let nf = final_rows.len();
        let mut c = DMatrix::zeros(nf, NX);
        let mut d = DMatrix::zeros(nf, stages[last].nu);
        for (i, &r) in final_rows.iter().enumerate() {
            for &(col, v) in rows.row(r) {
                let (s, local) = col_stage[col];
                if s != last {
                    return Err(format!("final row {r} touches knot {s}"));
                }
                if local < NX {
                    c[(i, local)] = v;
                } else {
                    d[(i, local - NX)] = v;
                }
            }
        }
        // The rows with a wrench part go to the last knot's step when that part has full
        // row rank; the state's rows (D = 0 there) stay with the Schur complement.
        let with_wrench: Vec<usize> = (0..nf)
            .filter(|&i| (0..d.ncols()).any(|k| d[(i, k)] != 0.0))
            .collect();
        let full_rank = !with_wrench.is_empty() && {
            let dl = d.select_rows(with_wrench.iter());
            let ddt = &dl * dl.transpose();
            let eig = ddt.symmetric_eigenvalues();
            let (lo, hi) = eig
                .iter()
                .fold((f64::INFINITY, 0.0f64), |(a, b), &v| (a.min(v), b.max(v)));
            lo > 1e-10 * hi
        };
        let (final_rows, c, d, local) = if full_rank {
            let schur: Vec<usize> = (0..nf).filter(|i| !with_wrench.contains(i)).collect();
            let nu_p = stages[last].nu;
            let nl = with_wrench.len();
            let local = LocalRows {
                rows: with_wrench.iter().map(|&i| final_rows[i]).collect(),
                c: c.select_rows(with_wrench.iter()),
                d: d.select_rows(with_wrench.iter()),
                y: DMatrix::zeros(nu_p, nl),
                phi: DMatrix::zeros(nl, nl),
                n: DMatrix::zeros(nl, NX),
                n0: DVector::zeros(nl),
                resp: DMatrix::zeros(nl, schur.len()),
            };
            (
                schur.iter().map(|&i| final_rows[i]).collect::<Vec<_>>(),
                c.select_rows(schur.iter()),
                d.select_rows(schur.iter()),
                Some(local),
            )
        } else {
            (final_rows, c, d, None)
        };
        let nf = final_rows.len();
        let mut ineq = Vec::with_capacity(a.m - n_eq);
        let mut ineq_entries = Vec::with_capacity(rows.entries.len());
        for r in n_eq..a.m {
            let row = rows.row(r);
            let stage = row.first().map_or(0, |&(col, _)| col_stage[col].0);
            if row.iter().any(|&(col, _)| col_stage[col].0 != stage) {
                return Err(format!("inequality row {r} spans two knots"));
            }
            let first = ineq_entries.len();
            ineq_entries.extend(row.iter().map(|&(col, v)| (col_stage[col].1, v)));
            ineq.push(InequalityRow {
                stage,
                entries: first..ineq_entries.len(),
            });
        }
        // Knots whose recursion can run on the aggregate wrench: no Hessian entry couples
        // their state with their wrenches or two of their contacts, no inequality row
        // spans two contacts, and G = B Gamma with Gamma of full rank.
        // The contact (its position among the knot's active ones) of each wrench column.
        let mut col_contact = vec![usize::MAX; n];
        for j in 0..knots {
            for (i, (_, col, dim)) in layout.wrenches(j).enumerate() {
                col_contact[col..col + dim].fill(i);
            }
        }
        let contact_of = |stage: usize, local: usize| col_contact[stages[stage].u_col + local - NX];
        let mut aggregatable = vec![true; knots];
        for (k, col) in h_entries() {
            if let Target::Stage { stage, row, col } = target(k, col) {
                // A state-wrench entry, or one between two contacts' wrenches.
                let state_wrench = (row < NX) != (col < NX);
                if state_wrench || (row >= NX && contact_of(stage, row) != contact_of(stage, col)) {
                    aggregatable[stage] = false;
                }
            }
        }
        for row in &ineq {
            let entries = &ineq_entries[row.entries.clone()];
            let first = entries.first().map(|e| e.0);
            let mixed = entries.iter().any(|&(local, _)| {
                let f = first.unwrap_or(local);
                (local < NX) != (f < NX)
                    || (local >= NX
                        && f >= NX
                        && contact_of(row.stage, local) != contact_of(row.stage, f))
            });
            if mixed {
                aggregatable[row.stage] = false;
            }
        }
        for (j, st) in stages.iter_mut().enumerate() {
            if j == knots - 1 {
                // The last knot has no interval: its input is its wrenches.
                st.alloc_input();
                continue;
            }
            if st.nu > AGGREGATE_DIM && aggregatable[j] {
                if let Some((agg, b_bar)) = Aggregate::new(plan, layout, j, &st.g) {
                    st.g = b_bar;
                    st.nr = AGGREGATE_DIM;
                    st.agg = Some(Box::new(agg));
                }
            }
            if st.agg.is_none() && st.nu == AGGREGATE_DIM {
                st.direct6 = Some(Box::new(Direct6 {
                    g: M96::from_column_slice(st.g.as_slice()),
                    r: M6::zeros(),
                    s: M69::zeros(),
                    m6: M6::zeros(),
                    cross6: M69::zeros(),
                    gain6: M69::zeros(),
                    pg6: M96::zeros(),
                    k6: V6::zeros(),
                }));
            }
            st.alloc_input();
        }
        // The rest rows through the last interval's 6-D input, when it determines them;
        // the others (a fixed final CoM) stay with the Schur complement.
        let mut pushed = None;
        let (mut final_rows, mut c, mut d, mut local, mut nf) = (final_rows, c, d, local, nf);
        let rest: Vec<usize> = (0..nf)
            .filter(|&i| row_kind[final_rows[i]] == Some(GroupKind::FinalRest))
            .collect();
        if rest.len() == AGGREGATE_DIM && knots >= 2 {
            let st = &stages[last - 1];
            let b = match (&st.agg, &st.direct6) {
                (Some(a), _) => Some(a.b),
                (None, Some(d6)) => Some(d6.g),
                _ => None,
            };
            let c_rest = c.select_rows(rest.iter());
            let c6 = M69::from_iterator(c_rest.iter().copied());
            if let Some(d_inv) = b.and_then(|b| {
                let dm = c6 * b;
                let eig = (dm * dm.transpose()).symmetric_eigenvalues();
                let (lo, hi) = eig
                    .iter()
                    .fold((f64::INFINITY, 0.0f64), |(a, b), &v| (a.min(v), b.max(v)));
                (lo > 1e-16 * hi).then(|| dm.try_inverse()).flatten()
            }) {
                let others: Vec<usize> = (0..nf).filter(|i| !rest.contains(i)).collect();
                pushed = Some(PushedRows {
                    stage: last - 1,
                    rows: rest.iter().map(|&i| final_rows[i]).collect(),
                    c: c6,
                    c_dyn: c_rest,
                    d_zero: DMatrix::zeros(AGGREGATE_DIM, stages[last].nu),
                    d_inv,
                    v: M69::zeros(),
                    ft: M9::zeros(),
                    v0: V6::zeros(),
                    rv: V6::zeros(),
                    resp_nu: M6n::zeros(others.len()),
                });
                final_rows = others.iter().map(|&i| final_rows[i]).collect();
                c = c.select_rows(others.iter());
                d = d.select_rows(others.iter());
                nf = others.len();
                if let Some(l) = local.as_mut() {
                    l.resp = DMatrix::zeros(l.rows.len(), nf);
                }
            }
        }
        // The final rows' responses, allocated once.
        for st in stages.iter_mut() {
            let six = st.agg.is_some() || st.direct6.is_some();
            st.resp_x = M9n::zeros(nf);
            st.resp_l = M9n::zeros(nf);
            st.p_nu = M9n::zeros(nf);
            let general = if six { 0 } else { st.nr };
            st.k_nu = DMatrix::zeros(general, nf);
            st.resp_u = DMatrix::zeros(if six { 0 } else { st.nu }, nf);
            st.k6_nu = M6n::zeros(if six { nf } else { 0 });
            st.resp6 = M6n::zeros(if six { nf } else { 0 });
        }
        let mut cone_blocks: Vec<ConeBlock> = Vec::new();
        let mut loose_rows = Vec::new();
        for (i, row) in ineq.iter().enumerate() {
            let kind = row_kind[n_eq + i];
            let contact = match kind {
                Some(GroupKind::ContactWrenchCone(c)) | Some(GroupKind::StaticWrenchCone(c)) => c,
                _ => {
                    loose_rows.push(i);
                    continue;
                }
            };
            let Some((_, col, dim)) = layout.wrenches(row.stage).find(|w| w.0 == contact) else {
                loose_rows.push(i);
                continue;
            };
            let local = NX + col - layout.wrench_block_start(row.stage);
            let entries = &ineq_entries[row.entries.clone()];
            if entries.iter().any(|&(c, _)| c < local || c >= local + dim) {
                loose_rows.push(i);
                continue;
            }
            let extend = cone_blocks
                .last()
                .is_some_and(|b| b.stage == row.stage && b.col == local && b.first + b.rows == i);
            if !extend {
                cone_blocks.push(ConeBlock {
                    stage: row.stage,
                    first: i,
                    rows: 0,
                    col: local,
                    dim,
                    a: Vec::new(),
                });
            }
            let b = cone_blocks.last_mut().expect("pushed above");
            let mut dense = [0.0; AGGREGATE_DIM];
            for &(c, v) in entries {
                dense[c - local] += v;
            }
            b.a.extend_from_slice(&dense[..dim]);
            b.rows += 1;
        }
        let mut cross_terms = Vec::new();
        let mut h_slots: Vec<(u32, u32, u32)> = Vec::with_capacity(h.nzval.len());
        for (k, col) in h_entries() {
            match target(k, col) {
                Target::Stage { stage, row, col } => {
                    let ld = NX + stages[stage].nu;
                    let mirror = if row == col {
                        NO_MIRROR
                    } else {
                        (row * ld + col) as u32
                    };
                    h_slots.push((stage as u32, (col * ld + row) as u32, mirror));
                }
                Target::Cross {
                    row_stage,
                    row: row_local,
                    col_stage,
                    col: col_local,
                } => {
                    h_slots.push((CROSS, 0, 0));
                    cross_terms.push(CrossTerm {
                        k,
                        row: h.rowval[k],
                        col,
                        row_stage,
                        row_local,
                        col_stage,
                        col_local,
                    });
                }
            }
        }
        Ok(RiccatiKkt {
            n,
            n_eq,
            cross_terms,
            stages,
            cone_blocks,
            loose_rows,
            h_slots,
            h_values: vec![0.0; h.nzval.len()],
            h_scale: 1.0,
            ineq,
            ineq_entries,
            w: vec![0.0; a.m - n_eq],
            init_row,
            final_rows,
            local,
            pushed,
            c,
            d,
            schur: None,
            stats: KktStats::default(),
            exact_coupling: true,
            max_refinement_steps: REFINEMENT_STEPS,
            conjugate_gradient: false,
            coupling_residual: true,
            relaxation: 1.0,
            refinement_work: RefinementWork::default(),
        })
    }

    pub fn dim(&self) -> usize {
        self.n + self.n_eq
    }

    /// Knots whose recursion runs on the aggregate wrench.
    pub fn aggregated_knots(&self) -> usize {
        self.stages.iter().filter(|s| s.agg.is_some()).count()
    }

    /// The stage blocks from H (values in its pattern's order, times `h_scale`) and
    /// the barrier weights.
    #[inline(never)]
    fn assemble(&mut self, h_values: &[f64], h_scale: f64, w: &[f64]) {
        self.h_values.copy_from_slice(h_values);
        self.h_scale = h_scale;
        self.w.copy_from_slice(w);
        for st in self.stages.iter_mut() {
            st.block.as_mut_slice().fill(0.0);
        }
        for (&(stage, at, mirror), &v) in self.h_slots.iter().zip(h_values) {
            if stage == CROSS {
                continue;
            }
            let b = self.stages[stage as usize].block.as_mut_slice();
            b[at as usize] += h_scale * v;
            if mirror != NO_MIRROR {
                b[mirror as usize] += h_scale * v;
            }
        }
        // [a b; b c] <= [a + |b| 0; 0 c + |b|]: a cross-knot term is majorised by its
        // diagonal.
        for t in &self.cross_terms {
            let m = (h_scale * h_values[t.k]).abs();
            self.stages[t.row_stage].block[(t.row_local, t.row_local)] += m;
            self.stages[t.col_stage].block[(t.col_local, t.col_local)] += m;
        }
        for cb in &self.cone_blocks {
            let b = &mut self.stages[cb.stage].block;
            let ld = b.nrows();
            let data = b.as_mut_slice();
            // A rectangle's or a point's rows in fixed-size loops (unrolled and
            // vectorised; the loop below, bounded at run time, took a third of the
            // assembly).
            match cb.dim {
                AGGREGATE_DIM => add_cone_rows::<AGGREGATE_DIM>(cb, w, data, ld),
                3 => add_cone_rows::<3>(cb, w, data, ld),
                _ => add_cone_rows_dyn(cb, w, data, ld),
            }
        }
        for &i in &self.loose_rows {
            let (row, wi) = (&self.ineq[i], w[i]);
            let b = &mut self.stages[row.stage].block;
            let entries = &self.ineq_entries[row.entries.clone()];
            for &(ca, va) in entries {
                for &(cb, vb) in entries {
                    b[(ca, cb)] += wi * va * vb;
                }
            }
        }
    }

    /// Assembles the stage blocks from H (values in its pattern's order, times
    /// `h_scale`) and the barrier weights, and runs the backward recursion.
    pub fn factor(&mut self, h_values: &[f64], h_scale: f64, w: &[f64]) -> Result<(), String> {
        self.assemble(h_values, h_scale, w);
        self.backward()?;
        self.stats.factorizations += 1;
        self.final_row_responses()
    }

    /// The backward recursion over the assembled stage blocks.
    #[inline(never)]
    fn backward(&mut self) -> Result<(), String> {
        let last = self.stages.len() - 1;
        // Last knot: P_p = Q - S' R^-1 S.
        {
            let st = &mut self.stages[last];
            let nu = st.nu;
            st.m_chol.copy_from(&st.block.view((NX, NX), (nu, nu)));
            regularize(&mut st.m_chol);
            cholesky_in_place(&mut st.m_chol).map_err(|e| format!("final knot: {e}"))?;
            // cross = S here; gain = R^-1 S.
            st.cross.copy_from(&st.block.view((NX, 0), (nu, NX)));
            st.gain.copy_from(&st.cross);
            cholesky_solve(&st.m_chol, &mut st.gain);
            st.p.copy_from(&st.block.view((0, 0), (NX, NX)));
            gemm_tr_small!(st.p, -1.0, st.cross, st.gain, 1.0);
            if let Some(l) = self.local.as_mut() {
                // Y = R^-1 D_l', D_l Y, E = C_l - D_l R^-1 S, N = (D_l Y)^-1 E.
                l.y.copy_from(&l.d.transpose());
                cholesky_solve(&st.m_chol, &mut l.y);
                l.phi.fill(0.0);
                gemm_small!(l.phi, 1.0, l.d, l.y, 0.0);
                cholesky_in_place(&mut l.phi)
                    .map_err(|e| format!("final knot's static balance: {e}"))?;
                let mut e = l.c.clone();
                gemm_small!(e, -1.0, l.d, st.gain, 1.0);
                l.n.copy_from(&e);
                cholesky_solve(&l.phi, &mut l.n);
                gemm_tr_small!(st.p, 1.0, e, l.n, 1.0);
                // The last knot's gain becomes R^-1 S + Y N (u_p = u0 - gain x_p).
                gemm_small!(st.gain, 1.0, l.y, l.n, 1.0);
            }
        }
        for j in (0..last).rev() {
            let (head, tail) = self.stages.split_at_mut(j + 1);
            let st = &mut head[j];
            let p_next = &tail[0].p;
            let nu = st.nu;
            if let Some(pr) = self.pushed.as_mut().filter(|pr| pr.stage == j) {
                // The input fixed by the rest rows: P = Q + S'V + V'S + V'RV + Ft'P'Ft.
                let q = st.block.fixed_view::<NX, NX>(0, 0).into_owned();
                let (b, r, s) = if let Some(agg) = st.agg.as_mut() {
                    agg.r6 = agg
                        .factor(&st.block, NX)
                        .map_err(|e| format!("knot {j}: {e}"))?;
                    (agg.b, agg.r6, M69::zeros())
                } else if let Some(d) = st.direct6.as_mut() {
                    d.r = st.block.fixed_view::<6, 6>(NX, NX).into_owned();
                    d.s = st.block.fixed_view::<6, NX>(NX, 0).into_owned();
                    (d.g, d.r, d.s)
                } else {
                    unreachable!("rows are pushed to a 6-D input only")
                };
                pr.v = -(pr.d_inv * pr.c * st.f.f);
                pr.ft = st.f.f + b * pr.v;
                let sv = s.transpose() * pr.v;
                let mut p = q + sv + sv.transpose() + pr.v.transpose() * r * pr.v;
                p += pr.ft.transpose() * (p_next * pr.ft);
                symmetrize(&mut p);
                st.p = p;
                continue;
            }
            if let Some(agg) = st.agg.as_mut() {
                agg.r6 = agg
                    .factor(&st.block, NX)
                    .map_err(|e| format!("knot {j}: {e}"))?;
                // The recursion on zeta, fixed-size (S = 0).
                let out = Stage6 {
                    m6: &mut agg.m6,
                    cross6: &mut agg.cross6,
                    gain6: &mut agg.gain6,
                    pg6: &mut agg.pg6,
                };
                let q = st.block.fixed_view::<NX, NX>(0, 0);
                if !stage6(
                    &mut st.p, &mut st.pf, q, &st.f, p_next, &agg.b, &agg.r6, None, out,
                ) {
                    return Err(format!("knot {j}: aggregate block not positive definite"));
                }
                continue;
            } else if let Some(d) = st.direct6.as_mut() {
                d.r.copy_from(&st.block.fixed_view::<6, 6>(NX, NX));
                d.s.copy_from(&st.block.fixed_view::<6, NX>(NX, 0));
                let out = Stage6 {
                    m6: &mut d.m6,
                    cross6: &mut d.cross6,
                    gain6: &mut d.gain6,
                    pg6: &mut d.pg6,
                };
                let q = st.block.fixed_view::<NX, NX>(0, 0);
                if !stage6(
                    &mut st.p,
                    &mut st.pf,
                    q,
                    &st.f,
                    p_next,
                    &d.g,
                    &d.r,
                    Some(&d.s),
                    out,
                ) {
                    return Err(format!("knot {j}: wrench block not positive definite"));
                }
                continue;
            } else if nu > 0 {
                st.r_red.copy_from(&st.block.view((NX, NX), (nu, nu)));
                st.s_red.copy_from(&st.block.view((NX, 0), (nu, NX)));
            }
            st.pf = st.f.right_of(p_next);
            st.p.copy_from(&st.block.view((0, 0), (NX, NX)));
            st.f.add_tr_mul_to(&st.pf, &mut st.p);
            if nu > 0 {
                gemm_small!(st.pg, 1.0, *p_next, st.g, 0.0);
                st.m_chol.copy_from(&st.r_red);
                gemm_tr_small!(st.m_chol, 1.0, st.g, st.pg, 1.0);
                regularize(&mut st.m_chol);
                // S + G'PF
                st.cross.copy_from(&st.s_red);
                gemm_tr_small!(st.cross, 1.0, st.g, st.pf, 1.0);
                cholesky_in_place(&mut st.m_chol).map_err(|e| format!("knot {j}: {e}"))?;
                st.gain.copy_from(&st.cross);
                cholesky_solve(&st.m_chol, &mut st.gain);
                gemm_tr_small!(st.p, -1.0, st.cross, st.gain, 1.0);
                st.gain.neg_mut();
            }
            symmetrize(&mut st.p);
        }
        Ok(())
    }

    /// The responses to the final rows' multipliers and their Schur complement.
    #[inline(never)]
    fn final_row_responses(&mut self) -> Result<(), String> {
        let last = self.stages.len() - 1;
        // Responses to the final rows' multipliers (one backward and forward pass with a
        // column per multiplier) and their Schur complement.
        let nf = self.final_rows.len();
        if nf == 0 {
            self.schur = None;
            return Ok(());
        }
        {
            let (c, d) = (&self.c, &self.d);
            let st = &mut self.stages[last];
            st.k_nu.copy_from(&d.transpose());
            st.k_nu.neg_mut();
            cholesky_solve(&st.m_chol, &mut st.k_nu);
            st.p_nu.copy_from(&c.transpose());
            st.p_nu.neg_mut();
            gemm_tr_small!(st.p_nu, -1.0, st.cross, st.k_nu, 1.0);
        }
        for j in (0..last).rev() {
            let (head, tail) = self.stages.split_at_mut(j + 1);
            let st = &mut head[j];
            let e = &tail[0].p_nu;
            if let Some(pr) = self.pushed.as_ref().filter(|pr| pr.stage == j) {
                // No input freedom (v0 = 0 without a right-hand side): p = -Ft' e.
                st.p_nu.copy_from(&(-pr.ft.transpose() * e));
                continue;
            }
            // A 6-D input's factors in fixed-size kernels, a column at a time.
            let six = match (&st.agg, &st.direct6) {
                (Some(a), _) => Some((a.b, a.m6, a.cross6)),
                (None, Some(d)) => Some((d.g, d.m6, d.cross6)),
                _ => None,
            };
            if let Some((b, m6, cross6)) = six {
                for col in 0..nf {
                    let ec: V9 = e.fixed_view::<NX, 1>(0, col).into_owned();
                    let mut k: V6 = -(b.tr_mul(&ec));
                    chol6_solve(&m6, &mut k);
                    let pc = -(st.f.tr_mul(&ec)) - cross6.tr_mul(&k);
                    st.k6_nu.set_column(col, &k);
                    st.p_nu.set_column(col, &pc);
                }
                continue;
            }
            for col in 0..nf {
                let ec: V9 = e.fixed_view::<NX, 1>(0, col).into_owned();
                st.p_nu.set_column(col, &-st.f.tr_mul(&ec));
            }
            if st.nu > 0 {
                gemm_tr_small!(st.k_nu, -1.0, st.g, *e, 0.0);
                cholesky_solve(&st.m_chol, &mut st.k_nu);
                gemm_tr_small!(st.p_nu, -1.0, st.cross, st.k_nu, 1.0);
            }
        }
        self.stages[0].resp_x.fill(0.0);
        for j in 0..=last {
            let (head, tail) = self.stages.split_at_mut(j + 1);
            let st = &mut head[j];
            st.resp_l.copy_from(&st.p_nu);
            gemm_small!(st.resp_l, -1.0, st.p, st.resp_x, 1.0);
            if let Some(pr) = self.pushed.as_ref().filter(|_| j == last) {
                // The row defining x_p carries the pushed rows' multipliers too.
                st.resp_l -= pr.c.transpose() * &pr.resp_nu;
            }
            if j == last {
                st.resp_u.copy_from(&st.k_nu);
                gemm_small!(st.resp_u, -1.0, st.gain, st.resp_x, 1.0);
                if let Some(l) = self.local.as_mut() {
                    // nu_l = N x_p (n0 has no part in the Schur rows' multipliers: their
                    // D is zero).
                    gemm_small!(l.resp, 1.0, l.n, st.resp_x, 0.0);
                }
                break;
            }
            if let Some(pr) = self.pushed.as_mut().filter(|pr| pr.stage == j) {
                let nx = &mut tail[0];
                let (b, r, s) = match (&st.agg, &st.direct6) {
                    (Some(a), _) => (a.b, a.r6, M69::zeros()),
                    (None, Some(d6)) => (d6.g, d6.r, d6.s),
                    _ => unreachable!("rows are pushed to a 6-D input only"),
                };
                for col in 0..nf {
                    let x: V9 = st.resp_x.fixed_view::<NX, 1>(0, col).into_owned();
                    let v = pr.v * x;
                    let next = -(pr.ft * x);
                    let g: V9 = nx.p_nu.fixed_view::<NX, 1>(0, col).into_owned() - nx.p * next;
                    let nu_c = pr.d_inv.transpose() * (b.transpose() * g + r * v + s * x);
                    nx.resp_x.set_column(col, &next);
                    pr.resp_nu.set_column(col, &nu_c);
                    st.resp6
                        .set_column(col, &if st.agg.is_some() { r * v } else { v });
                }
                continue;
            }
            let next = &mut tail[0].resp_x;
            let six = match (&st.agg, &st.direct6) {
                (Some(a), _) => Some((a.b, a.gain6, Some(a.r6))),
                (None, Some(d)) => Some((d.g, d.gain6, None)),
                _ => None,
            };
            if let Some((b, gain6, r6)) = six {
                for col in 0..nf {
                    let x: V9 = st.resp_x.fixed_view::<NX, 1>(0, col).into_owned();
                    let k: V6 = st.k6_nu.fixed_view::<6, 1>(0, col).into_owned();
                    let zeta = k + gain6 * x;
                    next.set_column(col, &(-st.f.mul(&x) - b * zeta));
                    // u = R^-1 Gamma' R_zeta zeta for an aggregate (the right-hand side
                    // is zero): R_zeta zeta is kept.
                    st.resp6.set_column(col, &r6.map_or(zeta, |r6| r6 * zeta));
                }
                continue;
            }
            for col in 0..nf {
                let x: V9 = st.resp_x.fixed_view::<NX, 1>(0, col).into_owned();
                next.set_column(col, &-st.f.mul(&x));
            }
            if st.nu > 0 {
                st.resp_u.copy_from(&st.k_nu);
                gemm_small!(st.resp_u, 1.0, st.gain, st.resp_x, 1.0);
                gemm_small!(*next, -1.0, st.g, st.resp_u, 1.0);
            }
        }
        let st = &self.stages[last];
        let mut phi = DMatrix::zeros(nf, nf);
        gemm_small!(phi, 1.0, self.c, st.resp_x, 0.0);
        gemm_small!(phi, 1.0, self.d, st.resp_u, 1.0);
        let lu = phi.lu();
        if nf > 0 && !lu.is_invertible() {
            return Err(
                "the final rest rows are dependent (no static balance in the last phase?)".into(),
            );
        }
        self.schur = Some(lu);
        Ok(())
    }

    /// One backward and forward pass for the right-hand side (rx, ry) with the final
    /// rows' multipliers fixed at `nu` (their rows of ry are not used); the solution
    /// [dx; dy] goes to `out`.
    fn sweep(&mut self, rx: &[f64], ry: &[f64], nu: &DVector<f64>, out: &mut [f64]) {
        let last = self.stages.len() - 1;
        let mut e = V9::zeros();
        // Backward.
        {
            let (c, d) = (&self.c, &self.d);
            let st = &mut self.stages[last];
            let nu_p = st.nu;
            st.k_vec.copy_from_slice(&rx[st.u_col..st.u_col + nu_p]);
            st.k_vec.gemv_tr(-1.0, d, nu, 1.0);
            cholesky_solve_vec(&st.m_chol, &mut st.k_vec);
            st.p_vec.copy_from_slice(&rx[st.x_col..st.x_col + NX]);
            st.p_vec.gemv_tr(-1.0, c, nu, 1.0);
            if let Some(l) = self.local.as_mut() {
                // n0 = (D_l Y)^-1 (D_l k - b_l), u0 = k - Y n0; p gets -C_l' n0.
                for (i, &r) in l.rows.iter().enumerate() {
                    l.n0[i] = -ry[r];
                }
                l.n0.gemv(1.0, &l.d, &st.k_vec, 1.0);
                cholesky_solve_vec(&l.phi, &mut l.n0);
                st.k_vec.gemv(-1.0, &l.y, &l.n0, 1.0);
                st.p_vec.gemv_tr(-1.0, &l.c, &l.n0, 1.0);
            }
            st.p_vec.gemv_tr(-1.0, &st.cross, &st.k_vec, 1.0);
        }
        for j in (0..last).rev() {
            let (head, tail) = self.stages.split_at_mut(j + 1);
            let st = &mut head[j];
            let nx = &tail[0];
            // e = p' - P' ry_j
            e.copy_from(&nx.p_vec);
            let ryj = V9::from_column_slice(&ry[st.dyn_row..st.dyn_row + NX]);
            e.gemv(-1.0, &nx.p, &ryj, 1.0);
            if let Some(pr) = self.pushed.as_mut().filter(|pr| pr.stage == j) {
                // p = rx - S'v0 + V'(r_v - R v0) - Ft'(e + P'B v0), v0 = D^-1 (C ry - b_C).
                let (b, r, s) = if let Some(agg) = st.agg.as_mut() {
                    agg.reduce(&rx[st.u_col..st.u_col + st.nu]);
                    pr.rv = agg.r6 * agg.gt;
                    (agg.b, agg.r6, M69::zeros())
                } else if let Some(d) = st.direct6.as_ref() {
                    pr.rv = V6::from_column_slice(&rx[st.u_col..st.u_col + AGGREGATE_DIM]);
                    (d.g, d.r, d.s)
                } else {
                    unreachable!("rows are pushed to a 6-D input only")
                };
                let b_c = V6::from_iterator(pr.rows.iter().map(|&row| ry[row]));
                pr.v0 = pr.d_inv * (pr.c * ryj - b_c);
                let mut p = V9::from_column_slice(&rx[st.x_col..st.x_col + NX]);
                p -= s.transpose() * pr.v0;
                p += pr.v.transpose() * (pr.rv - r * pr.v0);
                p -= pr.ft.transpose() * (e + nx.p * (b * pr.v0));
                st.p_vec = p;
                continue;
            }
            st.p_vec.copy_from_slice(&rx[st.x_col..st.x_col + NX]);
            st.p_vec -= st.f.tr_mul(&e);
            if let Some(agg) = st.agg.as_mut() {
                // k = (R_zeta + B'PB)^-1 (R_zeta Gamma R^-1 r_u - B'e)
                agg.reduce(&rx[st.u_col..st.u_col + st.nu]);
                let mut k = agg.r6 * agg.gt - agg.b.transpose() * e;
                chol6_solve(&agg.m6, &mut k);
                st.p_vec.gemv_tr(-1.0, &agg.cross6, &k, 1.0);
                agg.k6 = k;
                continue;
            }
            if let Some(d) = st.direct6.as_mut() {
                let ru = V6::from_column_slice(&rx[st.u_col..st.u_col + AGGREGATE_DIM]);
                let mut k = ru - d.g.transpose() * e;
                chol6_solve(&d.m6, &mut k);
                st.p_vec.gemv_tr(-1.0, &d.cross6, &k, 1.0);
                d.k6 = k;
                continue;
            }
            if st.nu > 0 {
                st.k_vec.copy_from_slice(&rx[st.u_col..st.u_col + st.nu]);
                st.k_vec.gemv_tr(-1.0, &st.g, &e, 1.0);
                cholesky_solve_vec(&st.m_chol, &mut st.k_vec);
                // p_j = rx_x - F'e - (S + G'P'F)' k
                st.p_vec.gemv_tr(-1.0, &st.cross, &st.k_vec, 1.0);
            }
        }
        // Forward.
        out.fill(0.0);
        let (dx, dy) = out.split_at_mut(self.n);
        let mut x = V9::from_column_slice(&ry[self.init_row..self.init_row + NX]);
        let mut next = V9::zeros();
        let mut lambda = V9::zeros();
        for j in 0..=last {
            let st = &self.stages[j];
            dx[st.x_col..st.x_col + NX].copy_from_slice(x.as_slice());
            if j == 0 {
                lambda.copy_from(&st.p_vec);
                lambda.gemv(-1.0, &st.p, &x, 1.0);
                dy[self.init_row..self.init_row + NX].copy_from_slice(lambda.as_slice());
            }
            let u = &mut dx[st.u_col..st.u_col + st.nu];
            if j == last {
                // u_p = R^-1 (rx_u - D' nu) - R^-1 S x_p
                let mut v = st.k_vec.clone();
                v.gemv(-1.0, &st.gain, &x, 1.0);
                u.copy_from_slice(v.as_slice());
                break;
            }
            next.copy_from_slice(&ry[st.dyn_row..st.dyn_row + NX]);
            next -= st.f.mul(&x);
            if let Some(pr) = self.pushed.as_ref().filter(|pr| pr.stage == j) {
                let v = pr.v0 + pr.v * x;
                let (b, r, s) = if let Some(agg) = &st.agg {
                    // u = t + R^-1 Gamma' R_zeta (v - Gamma t)
                    agg.recover(&(agg.r6 * (v - agg.gt)), u);
                    (agg.b, agg.r6, M69::zeros())
                } else if let Some(d) = &st.direct6 {
                    u.copy_from_slice(v.as_slice());
                    (d.g, d.r, d.s)
                } else {
                    unreachable!("rows are pushed to a 6-D input only")
                };
                next -= b * v;
                // The costate at x_p without the rows, then nu_C from the input's
                // stationarity, D' nu_C = B'g - r_v + R v + S x.
                let nx = &self.stages[j + 1];
                let g = nx.p_vec - nx.p * next;
                let nu_c = pr.d_inv.transpose() * (b.transpose() * g - pr.rv + r * v + s * x);
                lambda = g - pr.c.transpose() * nu_c;
                dy[st.dyn_row..st.dyn_row + NX].copy_from_slice(lambda.as_slice());
                for (i, &row) in pr.rows.iter().enumerate() {
                    dy[row] = nu_c[i];
                }
                std::mem::swap(&mut x, &mut next);
                continue;
            }
            if let Some(agg) = &st.agg {
                let zeta = agg.k6 + agg.gain6 * x;
                next.gemv(-1.0, &agg.b, &zeta, 1.0);
                // u = t + R^-1 Gamma' R_zeta (zeta - Gamma t)
                agg.recover(&(agg.r6 * (zeta - agg.gt)), u);
            } else if let Some(d) = &st.direct6 {
                let uv = d.k6 + d.gain6 * x;
                next.gemv(-1.0, &d.g, &uv, 1.0);
                u.copy_from_slice(uv.as_slice());
            } else if st.nu > 0 {
                let mut uv = st.k_vec.clone();
                uv.gemv(1.0, &st.gain, &x, 1.0);
                next.gemv(-1.0, &st.g, &uv, 1.0);
                u.copy_from_slice(uv.as_slice());
            }
            // The multiplier of the row defining x_j+1.
            let nx = &self.stages[j + 1];
            lambda.copy_from(&nx.p_vec);
            lambda.gemv(-1.0, &nx.p, &next, 1.0);
            dy[st.dyn_row..st.dyn_row + NX].copy_from_slice(lambda.as_slice());
            std::mem::swap(&mut x, &mut next);
        }
        for (i, &r) in self.final_rows.iter().enumerate() {
            dy[r] = nu[i];
        }
        if let Some(l) = &self.local {
            // nu_l = n0 + N x_p.
            let st = &self.stages[last];
            let xp = V9::from_column_slice(&dx[st.x_col..st.x_col + NX]);
            let mut nl = l.n0.clone();
            nl.gemv(1.0, &l.n, &xp, 1.0);
            for (i, &r) in l.rows.iter().enumerate() {
                dy[r] = nl[i];
            }
        }
    }

    /// Solves the stage-wise system once, into `out`.
    fn solve_stagewise(&mut self, rhs: &[f64], out: &mut [f64]) {
        let (rx, ry) = rhs.split_at(self.n);
        let nf = self.final_rows.len();
        let zero = DVector::zeros(nf);
        self.sweep(rx, ry, &zero, out);
        if nf == 0 {
            return;
        }
        let (dx, dy) = out.split_at_mut(self.n);
        let st = self.stages.last().expect("at least one knot");
        let xp = nalgebra::DVectorView::from_slice(&dx[st.x_col..st.x_col + NX], NX);
        let up = nalgebra::DVectorView::from_slice(&dx[st.u_col..st.u_col + st.nu], st.nu);
        let target = DVector::from_iterator(nf, self.final_rows.iter().map(|&r| ry[r]));
        let residual = target - (&self.c * xp + &self.d * up);
        let nu = self
            .schur
            .as_ref()
            .and_then(|lu| lu.solve(&residual))
            .unwrap_or_else(|| DVector::zeros(nf));
        for (j, st) in self.stages.iter().enumerate() {
            nalgebra::DVectorViewMut::from_slice(&mut dx[st.x_col..st.x_col + NX], NX)
                .gemv(1.0, &st.resp_x, &nu, 1.0);
            if st.nu > 0 {
                let mut u = nalgebra::DVectorViewMut::from_slice(
                    &mut dx[st.u_col..st.u_col + st.nu],
                    st.nu,
                );
                match (&st.agg, &st.direct6) {
                    (Some(agg), _) => {
                        let eta: V6 = &st.resp6 * &nu;
                        u.gemv(1.0, &agg.y, &eta, 1.0);
                    }
                    (None, Some(_)) => u.gemv(1.0, &st.resp6, &nu, 1.0),
                    _ => u.gemv(1.0, &st.resp_u, &nu, 1.0),
                }
            }
            // The multiplier of the row defining x_j: the initial rows for j = 0, else
            // the dynamics of interval j - 1.
            let row = if j == 0 {
                self.init_row
            } else {
                self.stages[j - 1].dyn_row
            };
            nalgebra::DVectorViewMut::from_slice(&mut dy[row..row + NX], NX)
                .gemv(1.0, &st.resp_l, &nu, 1.0);
        }
        for (i, &r) in self.final_rows.iter().enumerate() {
            dy[r] = nu[i];
        }
        if let Some(l) = &self.local {
            let add = &l.resp * &nu;
            for (i, &r) in l.rows.iter().enumerate() {
                dy[r] += add[i];
            }
        }
        if let Some(pr) = &self.pushed {
            let add: V6 = &pr.resp_nu * &nu;
            for (i, &r) in pr.rows.iter().enumerate() {
                dy[r] += add[i];
            }
        }
    }

    /// K v for the true matrix (with `exact_coupling`; else the majorised one that is
    /// factorised) without the wrench blocks' regularisation, from the assembled stage
    /// blocks (dense, contiguous) and the dynamics' F and G: the Hessian's sparse pattern
    /// and A are not read.
    fn multiply(&mut self, v: &[f64]) -> Vec<f64> {
        let mut out = vec![0.0; self.dim()];
        self.multiply_into(v, &mut out);
        out
    }

    /// [`Self::multiply`] into `out`.
    fn multiply_into(&mut self, v: &[f64], out: &mut [f64]) {
        let (vx, vy) = v.split_at(self.n);
        out.fill(0.0);
        let (ox, oy) = out.split_at_mut(self.n);
        let last = self.stages.len() - 1;
        for (j, st) in self.stages.iter_mut().enumerate() {
            let (x, u) = (st.x_col, st.u_col);
            st.gather.as_mut_slice()[..NX].copy_from_slice(&vx[x..x + NX]);
            st.gather.as_mut_slice()[NX..].copy_from_slice(&vx[u..u + st.nu]);
            st.scatter.gemv(1.0, &st.block, &st.gather, 0.0);
            // The rows of A_eq' that this knot's variables have: the row defining x_j
            // (identity) and, but for the last knot, the dynamics out of it (F, G).
            let def = if j == 0 { self.init_row } else { usize::MAX };
            if def != usize::MAX {
                for k in 0..NX {
                    st.scatter[k] += vy[def + k];
                }
            }
            if j < last {
                let yj = V9::from_column_slice(&vy[st.dyn_row..st.dyn_row + NX]);
                let ftx = st.f.tr_mul(&yj);
                for k in 0..NX {
                    st.scatter[k] += ftx[k];
                }
                if let Some(agg) = st.agg.as_ref() {
                    // G = B Gamma: G'y = Gamma' (B'y), a contact at a time.
                    agg.add_tr_product(&(agg.b.transpose() * yj), &mut st.scatter, NX);
                } else if st.nu > 0 {
                    let mut gu = st.scatter.rows_mut(NX, st.nu);
                    gu.gemv_tr(1.0, &st.g, &yj, 1.0);
                }
                // Dynamics rows: x_j+1 + F x_j + G u_j.
                let xj = V9::from_column_slice(&vx[x..x + NX]);
                let mut row = st.f.mul(&xj);
                if let Some(agg) = st.agg.as_ref() {
                    row += agg.b * agg.aggregate(&st.gather.as_slice()[NX..]);
                } else if st.nu > 0 {
                    row.gemv(1.0, &st.g, &st.gather.rows(NX, st.nu), 1.0);
                }
                for k in 0..NX {
                    oy[st.dyn_row + k] = row[k];
                }
            }
            ox[x..x + NX].copy_from_slice(&st.scatter.as_slice()[..NX]);
            ox[u..u + st.nu].copy_from_slice(&st.scatter.as_slice()[NX..]);
        }
        for j in 0..last {
            let (row, next) = (self.stages[j].dyn_row, self.stages[j + 1].x_col);
            for k in 0..NX {
                oy[row + k] += vx[next + k];
                ox[next + k] += vy[row + k];
            }
        }
        for k in 0..NX {
            oy[self.init_row + k] = vx[k + self.stages[0].x_col];
        }
        // Final rows: C x_p + D u_p, and their transposes (those of the Schur
        // complement and those met at the last knot alike).
        let st = &self.stages[last];
        let (xs, us) = (st.x_col..st.x_col + NX, st.u_col..st.u_col + st.nu);
        let mut groups = vec![(&self.final_rows, &self.c, &self.d)];
        if let Some(l) = &self.local {
            groups.push((&l.rows, &l.c, &l.d));
        }
        if let Some(pr) = &self.pushed {
            groups.push((&pr.rows, &pr.c_dyn, &pr.d_zero));
        }
        for (rows, c, d) in groups {
            for (i, &r) in rows.iter().enumerate() {
                let mut acc = 0.0;
                for (k, col) in xs.clone().enumerate() {
                    acc += c[(i, k)] * vx[col];
                    ox[col] += c[(i, k)] * vy[r];
                }
                for (k, col) in us.clone().enumerate() {
                    acc += d[(i, k)] * vx[col];
                    ox[col] += d[(i, k)] * vy[r];
                }
                oy[r] = acc;
            }
        }
        // The cross-knot terms: majorised by their diagonal in the blocks, which the
        // true matrix replaces by the pair itself.
        if self.exact_coupling {
            for &CrossTerm { k, row, col, .. } in &self.cross_terms {
                let a = self.h_scale * self.h_values[k];
                ox[row] += a * vx[col] - a.abs() * vx[row];
                ox[col] += a * vx[row] - a.abs() * vx[col];
            }
        }
    }

    /// [`Self::solve_stagewise`] into a new vector.
    fn stagewise(&mut self, rhs: &[f64]) -> Vec<f64> {
        let mut out = vec![0.0; self.dim()];
        self.solve_stagewise(rhs, &mut out);
        out
    }

    /// r = (M - K) d: the difference of the factorised and the true matrix is the
    /// cross-knot pairs and their majorising diagonal only.
    fn coupling_product(&self, d: &[f64], r: &mut [f64]) {
        r.iter_mut().for_each(|v| *v = 0.0);
        for &CrossTerm { k, row, col, .. } in &self.cross_terms {
            let a = self.h_scale * self.h_values[k];
            r[row] += a.abs() * d[row] - a * d[col];
            r[col] += a.abs() * d[col] - a * d[row];
        }
    }

    /// Solves K [dx; dy] = rhs in place, refined against the unregularised matrix.
    pub fn solve(&mut self, rhs: &mut [f64]) {
        self.solve_refined(rhs, REFINEMENT_STEPS)
    }

    /// [`Self::solve`] with at most `steps` refinement steps.
    ///
    /// The factorised matrix M (cross-knot terms majorised, wrench blocks regularised)
    /// and the true K share their constraint rows, so every correction M^-1 r keeps the
    /// equalities and K is positive definite on their null space. That makes M a
    /// constraint preconditioner, and conjugate gradients on K preconditioned by M
    /// (the projected CG of Gould, Hribar and Nocedal, run on the full KKT vectors)
    /// converge where stationary refinement (sol += M^-1 r) would need many more steps:
    /// its rate is 1 - lambda_min(M^-1 K), and alpha_5's smooth modes, which the
    /// majorisation doubles, put lambda_min near 1/2 or below.
    pub fn solve_refined(&mut self, rhs: &mut [f64], steps: usize) {
        self.refine(rhs, steps, true)
    }

    /// [`Self::solve_refined`] whose first residual is the cross-knot pairs' alone,
    /// (M - K) x_0, as the later ones are: it leaves out b - M x_0, the wrench blocks'
    /// regularisation and the recursion's rounding, and saves the full product with
    /// the stage blocks. For Mehrotra's predictor, whose direction only sets the
    /// centring and the second-order term; the corrector's solve, the step taken,
    /// starts from the full residual. Measured (`scripts/gn-variants.sh`, 48 plans):
    /// Newton steps 1062 -> 1029, objectives within 0.3 %, on the L != 0 plans and the
    /// fixed-CoM quadruped the same steps; 3 % less CPU per Newton step.
    pub fn solve_estimate(&mut self, rhs: &mut [f64], steps: usize) {
        self.refine(rhs, steps, false)
    }

    fn refine(&mut self, rhs: &mut [f64], steps: usize, full_first_residual: bool) {
        // The work vectors live in `self` (allocated once); taken out for the calls
        // that borrow `self`.
        let mut w = std::mem::take(&mut self.refinement_work);
        w.resize(self.dim());
        w.b.copy_from_slice(rhs);
        let scale = w.b.iter().fold(0.0f64, |m, v| m.max(v.abs())).max(1e-300);
        self.solve_stagewise(&w.b, &mut w.sol);
        self.stats.solves += 1;
        let steps = steps.min(self.max_refinement_steps);
        debug_assert!(
            self.relaxation > 0.0 && self.relaxation < 2.0,
            "refinement diverges for relaxation {} outside (0, 2)",
            self.relaxation
        );
        if steps > 0 {
            if full_first_residual || !self.coupling_residual || self.conjugate_gradient {
                self.multiply_into(&w.sol, &mut w.k);
                for ((ri, bi), ki) in w.r.iter_mut().zip(&w.b).zip(&w.k) {
                    *ri = bi - ki;
                }
            } else {
                self.coupling_product(&w.sol, &mut w.r);
            }
            if self.conjugate_gradient {
                self.conjugate_gradient(&mut w.sol, &mut w.r, steps, scale);
            } else {
                for step in 0..steps {
                    let worst = w.r.iter().fold(0.0f64, |m, v| m.max(v.abs()));
                    if worst <= REFINEMENT_TOLERANCE * scale {
                        break;
                    }
                    self.solve_stagewise(&w.r, &mut w.d);
                    // The last step is plain: it meets the constraint rows, whose
                    // residual a relaxed step only scales by (1 - w).
                    let omega = if step + 1 == steps {
                        1.0
                    } else {
                        self.relaxation
                    };
                    for (s, di) in w.sol.iter_mut().zip(&w.d) {
                        *s += omega * di;
                    }
                    self.stats.refinement_steps += 1;
                    if self.coupling_residual {
                        // r - w K d = (1 - w) r + w (M - K) d, since M d = r.
                        self.coupling_product(&w.d, &mut w.k);
                        for (ri, ki) in w.r.iter_mut().zip(&w.k) {
                            *ri = (1.0 - omega) * *ri + omega * ki;
                        }
                    } else {
                        self.multiply_into(&w.sol, &mut w.k);
                        for ((ri, bi), ki) in w.r.iter_mut().zip(&w.b).zip(&w.k) {
                            *ri = bi - ki;
                        }
                    }
                }
            }
        }
        rhs.copy_from_slice(&w.sol);
        self.refinement_work = w;
    }

    /// Preconditioned conjugate gradients on K d = r from d = 0, added to `sol`; `r`
    /// is the residual b - K sol and is kept up to date.
    fn conjugate_gradient(&mut self, sol: &mut [f64], r: &mut [f64], steps: usize, scale: f64) {
        let dot = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(x, y)| x * y).sum::<f64>();
        let worst = |v: &[f64]| v.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        if worst(r) <= REFINEMENT_TOLERANCE * scale {
            return;
        }
        let mut z = self.stagewise(r);
        self.stats.refinement_steps += 1;
        let mut rz = dot(r, &z);
        let mut p = z.clone();
        let mut kp = self.multiply(&p);
        for i in 0..steps {
            let pkp = dot(&p, &kp);
            // Both are positive in exact arithmetic (K and M are positive definite on
            // the null space the corrections stay in); rounding can end it early.
            if !(pkp > 0.0 && rz > 0.0) {
                break;
            }
            let alpha = rz / pkp;
            for ((s, ri), (pi, kpi)) in sol.iter_mut().zip(r.iter_mut()).zip(p.iter().zip(&kp)) {
                *s += alpha * pi;
                *ri -= alpha * kpi;
            }
            if i + 1 == steps || worst(r) <= REFINEMENT_TOLERANCE * scale {
                break;
            }
            z = self.stagewise(r);
            self.stats.refinement_steps += 1;
            let rz_next = dot(r, &z);
            let beta = rz_next / rz;
            rz = rz_next;
            for (pi, zi) in p.iter_mut().zip(&z) {
                *pi = zi + beta * *pi;
            }
            kp = self.multiply(&p);
        }
    }
}

#[cfg(test)]
mod tests {
    //! The recursion against a dense LU of the same KKT matrix, assembled here from the
    //! transcription's sparse matrices directly.
    use super::*;
    use crate::model::{CostQuadrature, PlannerSettings};
    use crate::transcription::{AngularMomentumLinearization, TranscribedProblem};

    fn dense_kkt(
        p: &CscMatrix<f64>,
        scale: f64,
        a: &CscMatrix<f64>,
        n_eq: usize,
        w: &[f64],
    ) -> DMatrix<f64> {
        let n = a.n;
        let mut k = DMatrix::zeros(n + n_eq, n + n_eq);
        for col in 0..n {
            for i in p.colptr[col]..p.colptr[col + 1] {
                let row = p.rowval[i];
                k[(row, col)] += scale * p.nzval[i];
                if row != col {
                    k[(col, row)] += scale * p.nzval[i];
                }
            }
        }
        let mut dense_a = DMatrix::zeros(a.m, n);
        for col in 0..n {
            for i in a.colptr[col]..a.colptr[col + 1] {
                dense_a[(a.rowval[i], col)] = a.nzval[i];
            }
        }
        let a_eq = dense_a.rows(0, n_eq);
        let a_in = dense_a.rows(n_eq, a.m - n_eq);
        let wa = DMatrix::from_diagonal(&DVector::from_column_slice(w)) * a_in;
        let h = a_in.transpose() * wa;
        k.view_mut((0, 0), (n, n)).add_assign(&h);
        k.view_mut((n, 0), (n_eq, n)).copy_from(&a_eq);
        k.view_mut((0, n), (n, n_eq)).copy_from(&a_eq.transpose());
        k
    }

    fn check(settings: PlannerSettings, tolerance: f64) -> usize {
        check_with(
            crate::test_plans::capture_double_support(),
            settings,
            tolerance,
            |_| (),
        )
        .0
    }

    /// The capture with its first 0.3 s on the left foot alone: six wrench components
    /// at those knots.
    fn single_support_first() -> (ContactPlan, crate::model::CentroidalState) {
        let (mut plan, state) = crate::test_plans::capture_double_support();
        plan.phases = vec![
            crate::model::ContactPhase {
                duration: 0.3,
                active: vec![0],
            },
            crate::model::ContactPhase {
                duration: 0.7,
                active: vec![0, 1],
            },
        ];
        (plan, state)
    }

    /// Solves one KKT system and checks it against a dense LU and the dense matrix's
    /// product (which `multiply`, the refinement's product, must equal); returns the
    /// numbers of aggregated and of fixed-size six-wrench knots, and the solution's
    /// residual in the constraint rows.
    fn check_with(
        plan_state: (ContactPlan, crate::model::CentroidalState),
        settings: PlannerSettings,
        tolerance: f64,
        configure: impl FnMut(&mut RiccatiKkt),
    ) -> (usize, usize, f64) {
        check_solve(plan_state, settings, tolerance, configure, |k, sol| {
            k.solve(sol)
        })
    }

    /// [`check_with`] through the given solve of the factorised system.
    fn check_solve(
        (plan, state): (ContactPlan, crate::model::CentroidalState),
        settings: PlannerSettings,
        tolerance: f64,
        mut configure: impl FnMut(&mut RiccatiKkt),
        solve: impl Fn(&mut RiccatiKkt, &mut [f64]),
    ) -> (usize, usize, f64) {
        let problem = TranscribedProblem::new(&plan, &state, &settings).unwrap();
        let mut cost = AngularMomentumLinearization::new(
            &plan,
            &problem.schedule,
            &problem.layout,
            &problem.scaling,
            &settings,
        );
        let n = problem.n_vars();
        let x: Vec<f64> = (0..n).map(|i| 0.3 * ((i as f64) * 0.37).sin()).collect();
        cost.update(&x);
        // Barrier weights over ten orders of magnitude, as late in an interior point.
        let w: Vec<f64> = (0..problem.n_ineq)
            .map(|i| 10f64.powf(5.0 * ((i as f64) * 1.3).sin()))
            .collect();
        let mut kkt = RiccatiKkt::new(&problem, &plan, cost.p()).unwrap();
        configure(&mut kkt);
        kkt.factor(&cost.p().nzval, 0.7, &w).unwrap();
        let dim = n + problem.n_eq;
        let rhs: Vec<f64> = (0..dim).map(|i| ((i as f64) * 0.91).cos()).collect();
        let mut sol = rhs.clone();
        solve(&mut kkt, &mut sol);
        let k = dense_kkt(cost.p(), 0.7, &problem.a, problem.n_eq, &w);
        let reference = k
            .clone()
            .lu()
            .solve(&DVector::from_column_slice(&rhs))
            .unwrap();
        let err = (DVector::from_column_slice(&sol) - &reference).amax() / reference.amax();
        assert!(
            err < tolerance,
            "relative error {err:.1e} against the dense LU"
        );
        let residual_vec = &k * DVector::from_column_slice(&sol) - DVector::from_column_slice(&rhs);
        let residual = residual_vec.amax();
        assert!(residual < tolerance * 1e3, "residual {residual:.1e}");
        let rows = residual_vec.rows(n, problem.n_eq).amax();
        let product = DVector::from_vec(kkt.multiply(&rhs));
        let dense = &k * DVector::from_column_slice(&rhs);
        let err = (&product - &dense).amax() / dense.amax();
        assert!(err < 1e-13, "product off the dense matrix's by {err:.1e}");
        let direct6 = kkt.stages.iter().filter(|s| s.direct6.is_some()).count();
        (kkt.aggregated_knots(), direct6, rows)
    }

    #[test]
    fn stagewise_solve_matches_a_dense_lu_without_cross_knot_terms() {
        for quadrature in [CostQuadrature::Knots, CostQuadrature::Simpson] {
            let settings = PlannerSettings {
                time_step: 0.05,
                weight_wrench_rate: 0.0,
                weight_wrench: 1e-4,
                cost_quadrature: quadrature,
                ..PlannerSettings::default()
            };
            let aggregated = check(settings, 1e-8);
            // Two feet (12 wrench components) at every knot but the last: with the knot
            // quadrature every one runs on the aggregate; Simpson couples state and
            // wrenches, so none does.
            match quadrature {
                CostQuadrature::Knots => assert_eq!(aggregated, 20),
                CostQuadrature::Simpson => assert_eq!(aggregated, 0),
            }
        }
    }

    #[test]
    fn refinement_brings_back_the_wrench_rate_coupling() {
        // alpha_5 large enough that the coupling matters against the barrier terms.
        let settings = PlannerSettings {
            time_step: 0.05,
            weight_wrench_rate: 1e-4,
            ..PlannerSettings::default()
        };
        assert!(check(settings, 1e-6) > 0);
    }

    #[test]
    fn refinement_by_the_full_product_reaches_the_same_solution() {
        let settings = PlannerSettings {
            time_step: 0.05,
            weight_wrench_rate: 1e-4,
            ..PlannerSettings::default()
        };
        let (plan, state) = crate::test_plans::capture_double_support();
        check_with((plan, state), settings, 1e-6, |k| {
            k.coupling_residual = false;
        });
    }

    #[test]
    fn the_predictors_estimate_reaches_the_wrench_rate_coupled_solution() {
        // Its first residual is the cross-knot pairs' alone. Measured here: 8e-8 off
        // the dense LU with the refinement, 8e-6 with none (the stage-wise solve of the
        // majorised matrix), so this fails if the estimate skips the coupling.
        let settings = PlannerSettings {
            time_step: 0.05,
            weight_wrench_rate: 1e-4,
            ..PlannerSettings::default()
        };
        check_solve(
            crate::test_plans::capture_double_support(),
            settings,
            1e-6,
            |_| {},
            |k, sol| k.solve_estimate(sol, REFINEMENT_STEPS),
        );
    }

    #[test]
    fn conjugate_gradients_reach_the_wrench_rate_coupled_solution() {
        let settings = PlannerSettings {
            time_step: 0.05,
            weight_wrench_rate: 1e-4,
            ..PlannerSettings::default()
        };
        check_with(
            crate::test_plans::capture_double_support(),
            settings,
            1e-8,
            |k| {
                k.conjugate_gradient = true;
                k.max_refinement_steps = 12;
            },
        );
    }

    #[test]
    fn over_relaxed_refinement_reaches_the_wrench_rate_coupled_solution() {
        let settings = PlannerSettings {
            time_step: 0.05,
            weight_wrench_rate: 1e-4,
            ..PlannerSettings::default()
        };
        for coupling_residual in [true, false] {
            let solve = |relaxation: f64| {
                check_with(
                    crate::test_plans::capture_double_support(),
                    settings.clone(),
                    1e-6,
                    |k| {
                        k.relaxation = relaxation;
                        k.coupling_residual = coupling_residual;
                    },
                )
                .2
            };
            // A relaxed step scales the constraint rows' residual by (1 - w); the last,
            // plain step must bring it back to the plain refinement's rounding.
            let (plain, relaxed) = (solve(1.0), solve(1.8));
            assert!(
                relaxed <= 10.0 * plain + 1e-11,
                "constraint rows' residual {relaxed:.1e}, plain refinement {plain:.1e}"
            );
        }
    }

    #[test]
    fn the_static_balance_is_met_inside_the_last_knots_step() {
        for fixed in [false, true] {
            for quadrature in [CostQuadrature::Knots, CostQuadrature::Simpson] {
                let settings = PlannerSettings {
                    time_step: 0.05,
                    weight_wrench_rate: 0.0,
                    weight_wrench: 1e-4,
                    cost_quadrature: quadrature,
                    ..PlannerSettings::default()
                };
                let (mut plan, state) = crate::test_plans::capture_double_support();
                if fixed {
                    plan.final_condition = crate::model::FinalCondition::Fixed {
                        com: state.com + nalgebra::Vector3::new(0.05, -0.02, 0.0),
                    };
                }
                // One refinement step (the regularisation's residual on the fixed CoM
                // plan is 1e-3 without it, with or without the elimination): an error
                // in the elimination would leave an O(1) error that one step does not
                // remove.
                let mut rows = (0, 0, 0);
                check_with((plan, state), settings, 1e-8, |k| {
                    k.max_refinement_steps = 1;
                    rows = (
                        k.final_rows.len(),
                        k.local.as_ref().map_or(0, |l| l.rows.len()),
                        k.pushed.as_ref().map_or(0, |p| p.rows.len()),
                    );
                });
                // The force and moment balance at the last knot; rdot_p = 0 and
                // L2_p = 0 through the last interval's aggregate wrench where its
                // recursion runs on it (not with Simpson's state coupling, whose two
                // surface contacts take the general path); a fixed CoM's three rows
                // r_p = r_f, which a 6-D input cannot meet, stay with the Schur
                // complement.
                let pushed = quadrature == CostQuadrature::Knots;
                let schur = if fixed { 3 } else { 0 };
                let expected = if pushed {
                    (schur, 6, 6)
                } else {
                    (schur + 6, 6, 0)
                };
                assert_eq!(rows, expected, "{quadrature:?}");
            }
        }
    }

    #[test]
    fn six_wrench_knots_run_in_fixed_size_kernels() {
        for quadrature in [CostQuadrature::Knots, CostQuadrature::Simpson] {
            for weight_wrench_rate in [0.0, 1e-6] {
                let settings = PlannerSettings {
                    time_step: 0.05,
                    weight_wrench_rate,
                    weight_wrench: 1e-4,
                    cost_quadrature: quadrature,
                    ..PlannerSettings::default()
                };
                // Without the coupling the recursion alone must solve it (no refinement
                // to hide an error in the kernels).
                let (tolerance, steps) = if weight_wrench_rate > 0.0 {
                    (1e-6, REFINEMENT_STEPS)
                } else {
                    (1e-6, 0)
                };
                let (_, direct6, _) =
                    check_with(single_support_first(), settings, tolerance, |k| {
                        k.max_refinement_steps = steps
                    });
                // The six knots of the 0.3 s on one foot.
                assert_eq!(direct6, 6, "{quadrature:?}, alpha_5 {weight_wrench_rate}");
            }
        }
    }
}
