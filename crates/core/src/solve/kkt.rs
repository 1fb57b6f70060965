//! The Newton system of the Gauss-Newton interior point (`gauss_newton.rs`), with the
//! inequality multipliers and slacks eliminated (condensed):
//! ```text
//! [ H + A_in' W A_in + d_x I    A_eq'  ] [dx]   [r_x]
//! [ A_eq                      -d_y I   ] [dy] = [r_y]
//! ```
//! with H the Gauss-Newton Hessian of the objective (positive semidefinite), W = Z S^-1
//! the diagonal barrier weights and d_x, d_y small static regularisations that make the
//! matrix quasi-definite, so that an LDL^T without pivoting exists for any symmetric
//! ordering. Each cone row touches the 3 or 6 components of one wrench, so A_in' W A_in
//! adds one dense block per contact and knot: the pattern is fixed and built once,
//! its values are refreshed in place at every step, and the factorisation reuses its
//! ordering and symbolic analysis.
//!
//! The factorisation is Clarabel's QDLDL (the LDL^T Clarabel itself runs, with AMD and
//! dynamic regularisation of the pivots). Iterative refinement is against the
//! unregularised matrix, so the regularisation only shapes the pivots: late in the
//! interior point W spans 20 orders of magnitude and the regularised solve alone leaves
//! residuals that stall the iteration.

use clarabel::algebra::CscMatrix;
use clarabel::qdldl::{QDLDLFactorisation, QDLDLSettingsBuilder};

/// The proximal term on x, relative to the Hessian's largest diagonal entry.
const PRIMAL_REGULARIZATION: f64 = 1e-4;
/// The -d_y of the equality block (scaled units), refined away.
const STATIC_REGULARIZATION: f64 = 1e-8;
/// QDLDL's dynamic regularisation: a pivot of the wrong sign or below `EPS` in magnitude
/// becomes `DELTA` with the right sign.
const DYNAMIC_EPS: f64 = 1e-14;
const DYNAMIC_DELTA: f64 = 1e-9;
/// Refinement steps per solve at most, and the relative residual at which it stops.
const REFINEMENT_STEPS: usize = 6;
const REFINEMENT_TOLERANCE: f64 = 1e-13;

/// One cone or box row's contribution to A_in' W A_in: K[nz] += w_row * value.
#[derive(Debug, Clone, Copy)]
struct RowPair {
    nz: usize,
    value: f64,
}

/// A factorisable Newton system of the interior point: the general sparse one here or
/// the stage-wise Riccati recursion (`riccati.rs`).
pub trait NewtonSystem {
    /// Assembles H (values in its pattern's order, times `h_scale`) and the barrier
    /// weights `w`, and factorises.
    fn factor(&mut self, h_values: &[f64], h_scale: f64, w: &[f64]) -> Result<(), String>;
    /// Solves for the right-hand side [r_x; r_y] in place, with at most
    /// `refinement_steps` steps of iterative refinement.
    fn solve(&mut self, rhs: &mut [f64], refinement_steps: usize);
    /// [`Self::solve`] for Mehrotra's predictor, whose direction only sets the
    /// centring and the corrector's second-order term: a system may take a cheaper,
    /// slightly less accurate solve for it.
    fn solve_predictor(&mut self, rhs: &mut [f64], refinement_steps: usize) {
        self.solve(rhs, refinement_steps)
    }
    fn stats(&self) -> KktStats;
}

impl NewtonSystem for CondensedKkt {
    fn factor(&mut self, h_values: &[f64], h_scale: f64, w: &[f64]) -> Result<(), String> {
        CondensedKkt::factor(self, h_values, h_scale, w)
    }
    fn solve(&mut self, rhs: &mut [f64], _refinement_steps: usize) {
        CondensedKkt::solve(self, rhs)
    }
    fn stats(&self) -> KktStats {
        self.stats
    }
}

impl NewtonSystem for super::riccati::RiccatiKkt {
    fn factor(&mut self, h_values: &[f64], h_scale: f64, w: &[f64]) -> Result<(), String> {
        super::riccati::RiccatiKkt::factor(self, h_values, h_scale, w)
    }
    fn solve(&mut self, rhs: &mut [f64], refinement_steps: usize) {
        super::riccati::RiccatiKkt::solve_refined(self, rhs, refinement_steps)
    }
    fn solve_predictor(&mut self, rhs: &mut [f64], refinement_steps: usize) {
        super::riccati::RiccatiKkt::solve_estimate(self, rhs, refinement_steps)
    }
    fn stats(&self) -> KktStats {
        self.stats
    }
}

/// Work counters, for the benches and the result's statistics.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct KktStats {
    pub factorizations: u32,
    pub solves: u32,
    pub refinement_steps: u32,
    /// Nonzeros of the matrix (upper triangle) and of its factor L.
    pub nnz_kkt: usize,
    pub nnz_factor: usize,
}

pub struct CondensedKkt {
    n: usize,
    n_eq: usize,
    /// Upper triangle of the matrix, rows ascending in each column.
    matrix: CscMatrix<f64>,
    /// K's nz index of each entry of H's pattern (the cost's P, upper triangle).
    h_map: Vec<usize>,
    /// Per inequality row, its range in `pairs`.
    row_pairs: Vec<std::ops::Range<usize>>,
    pairs: Vec<RowPair>,
    diag: Vec<usize>,
    /// The values of A_eq' in K (constant), and the static regularisation applied.
    eq_values: Vec<(usize, f64)>,
    regularization: (f64, f64),
    /// The part of the x regularisation kept as a proximal term (not refined away).
    proximal: f64,
    factor: QDLDLFactorisation<f64>,
    all: Vec<usize>,
    work: Vec<f64>,
    residual: Vec<f64>,
    pub stats: KktStats,
}

/// The sorted, deduplicated upper-triangle pattern built from (row, col) pairs.
fn pattern(n: usize, mut entries: Vec<(usize, usize)>) -> CscMatrix<f64> {
    // Column-major: sort by (col, row).
    entries.sort_unstable_by_key(|&(r, c)| (c, r));
    entries.dedup();
    let mut colptr = vec![0usize; n + 1];
    for &(_, c) in &entries {
        colptr[c + 1] += 1;
    }
    for c in 0..n {
        colptr[c + 1] += colptr[c];
    }
    let rowval = entries.iter().map(|&(r, _)| r).collect();
    let nzval = vec![0.0; entries.len()];
    CscMatrix::new(n, n, colptr, rowval, nzval)
}

fn find(m: &CscMatrix<f64>, row: usize, col: usize) -> usize {
    let (start, end) = (m.colptr[col], m.colptr[col + 1]);
    start
        + m.rowval[start..end]
            .binary_search(&row)
            .expect("entry is in the pattern")
}

impl CondensedKkt {
    /// `h` is the pattern of the Hessian (upper triangle); `a` is [A_eq; A_in] with the
    /// first `n_eq` rows the equalities.
    pub fn new(h: &CscMatrix<f64>, a: &CscMatrix<f64>, n_eq: usize) -> Result<Self, String> {
        let n = a.n;
        let m = a.m;
        let dim = n + n_eq;
        // Rows of A_in, as (col, value) lists: A is stored by columns.
        let mut ineq_rows: Vec<Vec<(usize, f64)>> = vec![Vec::new(); m - n_eq];
        let mut entries: Vec<(usize, usize)> =
            Vec::with_capacity(h.nzval.len() + 4 * a.nzval.len());
        for col in 0..n {
            for k in a.colptr[col]..a.colptr[col + 1] {
                let row = a.rowval[k];
                if row < n_eq {
                    entries.push((col, n + row));
                } else {
                    ineq_rows[row - n_eq].push((col, a.nzval[k]));
                }
            }
        }
        for col in 0..n {
            for k in h.colptr[col]..h.colptr[col + 1] {
                entries.push((h.rowval[k], col));
            }
        }
        for row in &ineq_rows {
            for (i, &(ca, _)) in row.iter().enumerate() {
                for &(cb, _) in &row[i..] {
                    entries.push((ca.min(cb), ca.max(cb)));
                }
            }
        }
        entries.extend((0..dim).map(|i| (i, i)));
        let matrix = pattern(dim, entries);

        let mut h_map = Vec::with_capacity(h.nzval.len());
        for col in 0..n {
            for k in h.colptr[col]..h.colptr[col + 1] {
                h_map.push(find(&matrix, h.rowval[k], col));
            }
        }
        let mut pairs = Vec::new();
        let mut row_pairs = Vec::with_capacity(ineq_rows.len());
        for row in &ineq_rows {
            let start = pairs.len();
            for (i, &(ca, va)) in row.iter().enumerate() {
                for &(cb, vb) in &row[i..] {
                    pairs.push(RowPair {
                        nz: find(&matrix, ca.min(cb), ca.max(cb)),
                        value: va * vb,
                    });
                }
            }
            row_pairs.push(start..pairs.len());
        }
        let mut eq_values = Vec::new();
        for col in 0..n {
            for k in a.colptr[col]..a.colptr[col + 1] {
                let row = a.rowval[k];
                if row < n_eq {
                    eq_values.push((find(&matrix, col, n + row), a.nzval[k]));
                }
            }
        }
        let diag: Vec<usize> = (0..dim).map(|i| find(&matrix, i, i)).collect();

        let mut signs = vec![1i8; dim];
        signs[n..].iter_mut().for_each(|s| *s = -1);
        let settings = QDLDLSettingsBuilder::default()
            .Dsigns(signs)
            .regularize_enable(true)
            .regularize_eps(DYNAMIC_EPS)
            .regularize_delta(DYNAMIC_DELTA)
            .logical(true)
            .build()
            .map_err(|e| format!("QDLDL settings: {e}"))?;
        // The symbolic factorisation needs nonzero values only for its checks; a logical
        // factorisation takes the pattern alone.
        let mut structural = matrix.clone();
        structural.nzval.iter_mut().for_each(|v| *v = 1.0);
        let factor = QDLDLFactorisation::new(&structural, Some(settings))
            .map_err(|e| format!("QDLDL symbolic factorisation: {e}"))?;
        let nnz = matrix.nzval.len();
        let stats = KktStats {
            nnz_kkt: nnz,
            nnz_factor: factor.nnzL(),
            ..KktStats::default()
        };
        Ok(CondensedKkt {
            n,
            n_eq,
            matrix,
            h_map,
            row_pairs,
            pairs,
            diag,
            eq_values,
            regularization: (0.0, 0.0),
            proximal: 0.0,
            factor,
            all: (0..nnz).collect(),
            work: vec![0.0; dim],
            residual: vec![0.0; dim],
            stats,
        })
    }

    pub fn dim(&self) -> usize {
        self.n + self.n_eq
    }

    /// Assembles H (values in the order of its pattern, scaled by `h_scale`) and the
    /// barrier weights `w` of the inequality rows, and factorises.
    pub fn factor(&mut self, h_values: &[f64], h_scale: f64, w: &[f64]) -> Result<(), String> {
        let nz = &mut self.matrix.nzval;
        nz.iter_mut().for_each(|v| *v = 0.0);
        for (&k, &v) in self.h_map.iter().zip(h_values) {
            nz[k] += h_scale * v;
        }
        for (range, &wi) in self.row_pairs.iter().zip(w) {
            for pair in &self.pairs[range.clone()] {
                nz[pair.nz] += wi * pair.value;
            }
        }
        for &(k, v) in &self.eq_values {
            nz[k] = v;
        }
        // A proximal term on x (relative to the Hessian's largest diagonal entry, before
        // the barrier's): it bounds the step in the directions nothing in the objective
        // or the active constraints decides (wrenches under inactive cone rows). It is
        // part of the matrix the refinement solves, so it shapes the step but not the
        // fixed point (the residual is the true one). The -d_y block is only there to
        // make the matrix quasi-definite and is refined away.
        let largest = self
            .h_map
            .iter()
            .zip(h_values)
            .filter(|(&k, _)| self.diag[..self.n].binary_search(&k).is_ok())
            .map(|(_, v)| (h_scale * v).abs())
            .fold(0.0, f64::max)
            .max(1e-300);
        let dx = (PRIMAL_REGULARIZATION * largest).max(STATIC_REGULARIZATION);
        let dy = STATIC_REGULARIZATION;
        for &k in &self.diag[..self.n] {
            nz[k] += dx;
        }
        for &k in &self.diag[self.n..] {
            nz[k] -= dy;
        }
        self.regularization = (dx, dy);
        self.proximal = PRIMAL_REGULARIZATION * largest;
        if let Some(k) = nz.iter().position(|v| !v.is_finite()) {
            return Err(format!("KKT entry {k} is not finite"));
        }
        self.factor.update_values(&self.all, nz);
        self.factor
            .refactor()
            .map_err(|e| format!("KKT factorisation failed: {e}"))?;
        if let Some(k) = self
            .factor
            .D
            .iter()
            .position(|v| !v.is_finite() || *v == 0.0)
        {
            return Err(format!(
                "KKT pivot {k} is {} ({} regularised)",
                self.factor.D[k],
                self.factor.regularize_count()
            ));
        }
        self.stats.factorizations += 1;
        Ok(())
    }

    /// y = K v with K the assembled matrix without the equality block's -d_y.
    fn multiply(&self, v: &[f64], y: &mut [f64]) {
        y.iter_mut().for_each(|x| *x = 0.0);
        let m = &self.matrix;
        for col in 0..m.n {
            let vc = v[col];
            let mut acc = 0.0;
            for k in m.colptr[col]..m.colptr[col + 1] {
                let row = m.rowval[k];
                let a = m.nzval[k];
                if row == col {
                    acc += a * vc;
                } else {
                    y[row] += a * vc;
                    acc += a * v[row];
                }
            }
            y[col] += acc;
        }
        let (dx, dy) = self.regularization;
        for (yi, vi) in y[..self.n].iter_mut().zip(&v[..self.n]) {
            *yi -= (dx - self.proximal) * vi;
        }
        for (yi, vi) in y[self.n..].iter_mut().zip(&v[self.n..]) {
            *yi += dy * vi;
        }
    }

    /// Solves K [dx; dy] = rhs in place, refined against the unregularised matrix.
    pub fn solve(&mut self, rhs: &mut [f64]) {
        let dim = self.dim();
        debug_assert_eq!(rhs.len(), dim);
        let b = rhs.to_vec();
        let scale = b.iter().fold(0.0f64, |m, v| m.max(v.abs())).max(1e-300);
        self.factor.solve(rhs);
        self.stats.solves += 1;
        for _ in 0..REFINEMENT_STEPS {
            let mut residual = std::mem::take(&mut self.residual);
            self.multiply(rhs, &mut residual);
            let mut worst = 0.0f64;
            for (r, bi) in residual.iter_mut().zip(&b) {
                *r = bi - *r;
                worst = worst.max(r.abs());
            }
            if worst <= REFINEMENT_TOLERANCE * scale {
                self.residual = residual;
                break;
            }
            self.work.copy_from_slice(&residual);
            self.residual = residual;
            self.factor.solve(&mut self.work);
            for (x, d) in rhs.iter_mut().zip(&self.work) {
                *x += d;
            }
            self.stats.refinement_steps += 1;
        }
    }
}
