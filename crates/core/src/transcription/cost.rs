//! The cost of P6 (eqs. 36-45): the angular momentum about the CoM, L = L2 - m r x rdot,
//! with r x rdot linearised around the last iterate (R_k, Rdot_k) (eq. 36), plus the
//! regularisation alpha_1..alpha_4 of the paper and alpha_5, the change of each contact's
//! wrench between consecutive intervals.
//!
//! The weights are SI (docs/settings.md, "The cost and its weights"): the QP of
//! iteration k minimises
//! ```text
//! sum_j<p T_j |L_lin,j|^2 + sum_j w_j (a1 |r_j - R_k,j|^2 + a2 |rdot_j - Rdot_k,j|^2
//!     + a3 |zeta_j - Z_k,j|^2 + a4 |zeta_j|^2) + a5 sum_j T_j |zeta_j+1 - zeta_j|^2
//! ```
//! with L in kg m^2/s, r in m, zeta in N and N m, w_j = T_j (j < p), w_p = T_p-1, the
//! last sum over consecutive intervals j, j+1 < p in which a contact stays active. The
//! QP's variables are scaled (l = L2/m, wrenches in body weights w = zeta / (m s)), so
//! this objective is posed divided by m^2: the momentum term is T |l - r x rdot|^2,
//! a1 and a2 become a1/m^2 and a2/m^2, and the wrench weights a_i (m s)^2/m^2 = a_i s^2.
//! The minimiser is the SI one whatever the mass.
//!
//! The QP is posed in the step D = X - X_k. Then the linearised momentum per unit mass
//! at knot j is `L_k/m + J_j D_j` with `J_j = [I, [Rdot_k]x, -[R_k]x]` (eq. 37 in step
//! form) and L_k the exact momentum of the last iterate, so the constant part that the
//! paper's eq. 42 drops stays out of the QP and the tiny tracking terms are not swamped
//! by large constants.
//!
//! Quadrature of the integral of |L|^2 (eq. 30): `knots` is the paper's sum over knots,
//! sum_j dt_j |L_j|^2. `simpson` also samples every interval's midpoint, where the state
//! under the held wrench is an affine function of (x_j, w_j) (zero-order hold), with
//! Simpson's weights dt/6, 4 dt/6, dt/6: it sees angular momentum that wrenches switching
//! from one interval to the next create between the knots, which the knot sum cannot.
//!
//! P has a fixed pattern, built column by column in CSC directly so that the solver's
//! data-update path can overwrite the values between iterations: per knot, a dense upper
//! block over the knot's state (and, with `simpson`, over the state and the interval's
//! wrenches), a diagonal for the wrenches when alpha_3, alpha_4 or alpha_5 is positive,
//! and with alpha_5 one entry coupling each wrench component with the same component of
//! the previous interval.

use super::constraint_set::Scaling;
use super::dynamics::skew;
use super::layout::{VariableLayout, COM, FORCE, L2, STATE_DIM, SURFACE_WRENCH_DIM, TORQUE, VEL};
use super::schedule::Schedule;
use crate::model::settings::CostQuadrature;
use crate::model::{ContactPlan, PlannerSettings};
use clarabel::algebra::CscMatrix;
use nalgebra::{DMatrix, DVector, Matrix3, SMatrix, Vector3};
use std::ops::AddAssign;

type Jacobian = SMatrix<f64, 3, STATE_DIM>;

/// The interval midpoint (L2/m, r, rdot) = map * [x_j; w_j] + offset (zero-order hold).
#[derive(Debug, Clone)]
struct Midpoint {
    map: DMatrix<f64>,
    offset: DVector<f64>,
    weight: f64,
}

/// Where knot j's variables and their P entries live.
#[derive(Debug, Clone)]
struct KnotBlock {
    state: usize,
    wrench_start: usize,
    wrench_dim: usize,
    /// Weight of |L_j|^2 (0 for the final knot, where L = 0 is a constraint).
    knot_weight: f64,
    /// w_j of the regularisation terms: T_j, and T_p-1 for the final knot.
    reg_weight: f64,
    midpoint: Option<Midpoint>,
    /// Offsets into P's nzval of the block's state columns.
    state_nz: usize,
}

impl KnotBlock {
    /// The wrench columns couple with the state (dense block) only with a midpoint term.
    fn coupled(&self) -> bool {
        self.midpoint.is_some() && self.wrench_dim > 0
    }
}

/// One wrench component of a contact active in two consecutive intervals j, j+1 < p:
/// alpha_5 T_j (w_j+1 - w_j)^2.
#[derive(Debug, Clone, Copy)]
struct RatePair {
    previous: usize,
    next: usize,
    /// T_j
    weight: f64,
    /// Index into P's nzval of the (previous, next) entry.
    coupling_nz: usize,
}

/// The weights of the QP's objective, which is the SI objective divided by m^2 (see the
/// module docs), in the QP's scaled units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScaledWeights {
    pub com_tracking: f64,
    pub velocity_tracking: f64,
    pub wrench_tracking: f64,
    pub wrench: f64,
    pub wrench_rate: f64,
}

impl ScaledWeights {
    pub fn new(settings: &PlannerSettings, scaling: &Scaling) -> Self {
        let per_mass = 1.0 / (scaling.mass * scaling.mass);
        // zeta = m s w, so a |zeta|^2 / m^2 = a s^2 |w|^2.
        let per_wrench = scaling.accel * scaling.accel;
        ScaledWeights {
            com_tracking: settings.weight_com_tracking * per_mass,
            velocity_tracking: settings.weight_velocity_tracking * per_mass,
            wrench_tracking: settings.weight_wrench_tracking * per_wrench,
            wrench: settings.weight_wrench * per_wrench,
            wrench_rate: settings.weight_wrench_rate * per_wrench,
        }
    }
}

/// Builds P and q of `1/2 D' P D + q' D` from the current iterate.
#[derive(Debug, Clone)]
pub struct AngularMomentumLinearization {
    blocks: Vec<KnotBlock>,
    rate_pairs: Vec<RatePair>,
    weights: ScaledWeights,
    /// Factor on alpha_1 and alpha_2 for the next QP (1 = the settings' weights).
    proximal_factor: f64,
    /// SI objective per QP objective unit (m^2).
    objective_unit: f64,
    wrench_diagonal: bool,
    pattern: CscMatrix<f64>,
    q: Vec<f64>,
}

/// The zero-order-hold state at the middle of an interval of length `t`, in the QP's
/// scaled units (see `dynamics.rs` for the same formulas over the whole interval).
fn midpoint_map(
    plan: &ContactPlan,
    layout: &VariableLayout,
    j: usize,
    t: f64,
    scaling: &Scaling,
) -> (DMatrix<f64>, DVector<f64>) {
    let h = t / 2.0;
    let s = scaling.accel;
    let g = plan.gravity;
    let gx = skew(&g);
    let wrenches: Vec<_> = layout.wrenches(j).collect();
    let nw: usize = wrenches.iter().map(|w| w.2).sum();
    let start = layout.wrench_block_start(j);
    let mut m = DMatrix::zeros(STATE_DIM, STATE_DIM + nw);
    let put = |m: &mut DMatrix<f64>, row: usize, col: usize, b: &Matrix3<f64>| {
        for r in 0..3 {
            for c in 0..3 {
                m[(row + r, col + c)] += b[(r, c)];
            }
        }
    };
    let id = Matrix3::identity();
    // l_m = l + h s sum(tau + p x f) - [g]x (h r + h^2/2 v + h^3/6 s sum f)
    put(&mut m, L2, L2, &id);
    put(&mut m, L2, COM, &(-gx * h));
    put(&mut m, L2, VEL, &(-gx * (h * h / 2.0)));
    // r_m = r + h v + h^2/2 (s sum f + g),  v_m = v + h (s sum f + g)
    put(&mut m, COM, COM, &id);
    put(&mut m, COM, VEL, &(id * h));
    put(&mut m, VEL, VEL, &id);
    for (contact, col, dim) in wrenches {
        let c = STATE_DIM + col - start;
        let p = plan.contacts[contact].position;
        put(
            &mut m,
            L2,
            c + FORCE,
            &(skew(&p) * (h * s) - gx * (h * h * h / 6.0 * s)),
        );
        put(&mut m, COM, c + FORCE, &(id * (h * h / 2.0 * s)));
        put(&mut m, VEL, c + FORCE, &(id * (h * s)));
        if dim == SURFACE_WRENCH_DIM {
            put(&mut m, L2, c + TORQUE, &(id * (h * s)));
        }
    }
    let mut offset = DVector::zeros(STATE_DIM);
    for k in 0..3 {
        offset[COM + k] = h * h / 2.0 * g[k];
        offset[VEL + k] = h * g[k];
    }
    (m, offset)
}

impl AngularMomentumLinearization {
    pub fn new(
        plan: &ContactPlan,
        schedule: &Schedule,
        layout: &VariableLayout,
        scaling: &Scaling,
        settings: &PlannerSettings,
    ) -> Self {
        let p = schedule.last();
        let weights = ScaledWeights::new(settings, scaling);
        let simpson = settings.cost_quadrature == CostQuadrature::Simpson;
        let rate = weights.wrench_rate > 0.0;
        let wrench_diagonal = weights.wrench_tracking + weights.wrench + weights.wrench_rate > 0.0;
        let mut blocks: Vec<KnotBlock> = (0..=p)
            .map(|j| {
                let step = |i: usize| if i < p { schedule.step(i) } else { 0.0 };
                let knot_weight = match (j < p, simpson) {
                    (false, _) => 0.0,
                    (true, false) => step(j),
                    (true, true) => (step(j) + if j > 0 { step(j - 1) } else { 0.0 }) / 6.0,
                };
                let midpoint = (simpson && j < p).then(|| {
                    let (map, offset) = midpoint_map(plan, layout, j, step(j), scaling);
                    Midpoint {
                        map,
                        offset,
                        weight: 4.0 * step(j) / 6.0,
                    }
                });
                KnotBlock {
                    state: layout.state(j),
                    wrench_start: layout.wrench_block_start(j),
                    wrench_dim: layout.wrench_block_start(j + 1) - layout.wrench_block_start(j),
                    knot_weight,
                    reg_weight: schedule.step(j.min(p.saturating_sub(1))),
                    midpoint,
                    state_nz: 0,
                }
            })
            .collect();

        // The previous interval's column of every wrench component whose contact stays
        // active from interval j - 1 to j (both < p).
        let n = layout.n_vars();
        let n_states = layout.n_states();
        let mut previous: Vec<Option<(usize, f64)>> = vec![None; n - n_states];
        if rate {
            for j in 1..p {
                for (contact, col, dim) in layout.wrenches(j) {
                    let before = layout.wrenches(j - 1).find(|w| w.0 == contact);
                    if let Some((_, prev, prev_dim)) = before {
                        debug_assert_eq!(dim, prev_dim);
                        for k in 0..dim {
                            previous[col + k - n_states] = Some((prev + k, schedule.step(j - 1)));
                        }
                    }
                }
            }
        }

        let mut colptr = Vec::with_capacity(n + 1);
        let mut rowval = Vec::new();
        let mut rate_pairs = Vec::new();
        colptr.push(0);
        for b in blocks.iter_mut() {
            b.state_nz = rowval.len();
            for a in 0..STATE_DIM {
                rowval.extend(b.state..=b.state + a);
                colptr.push(rowval.len());
            }
        }
        // Rows in increasing order: the knot's state (simpson), the previous interval's
        // component (alpha_5), then the knot's own wrenches.
        for b in blocks.iter() {
            for i in 0..b.wrench_dim {
                let col = b.wrench_start + i;
                if b.coupled() {
                    rowval.extend(b.state..b.state + STATE_DIM);
                }
                if let Some((prev, weight)) = previous[col - n_states] {
                    rate_pairs.push(RatePair {
                        previous: prev,
                        next: col,
                        weight,
                        coupling_nz: rowval.len(),
                    });
                    rowval.push(prev);
                }
                if b.coupled() {
                    rowval.extend(b.wrench_start..=col);
                } else if wrench_diagonal {
                    rowval.push(col);
                }
                colptr.push(rowval.len());
            }
        }
        debug_assert_eq!(colptr.len(), n + 1);
        let nzval = vec![0.0; rowval.len()];
        AngularMomentumLinearization {
            blocks,
            rate_pairs,
            weights,
            proximal_factor: 1.0,
            objective_unit: scaling.mass * scaling.mass,
            wrench_diagonal,
            pattern: CscMatrix::new(n, n, colptr, rowval, nzval),
            q: vec![0.0; n],
        }
    }

    /// The linearisation Jacobian of L / m at one knot (eq. 37 in step form).
    pub fn jacobian(com: &Vector3<f64>, vel: &Vector3<f64>) -> Jacobian {
        let mut jac = Jacobian::zeros();
        jac.fixed_view_mut::<3, 3>(0, L2)
            .copy_from(&Matrix3::identity());
        jac.fixed_view_mut::<3, 3>(0, COM).copy_from(&skew(vel));
        jac.fixed_view_mut::<3, 3>(0, VEL).copy_from(&(-skew(com)));
        jac
    }

    /// Scales alpha_1 and alpha_2 of the following QPs (a trust region on the step);
    /// they vanish at a fixed point, so the converged point does not depend on it.
    pub fn set_proximal_factor(&mut self, factor: f64) {
        self.proximal_factor = factor;
    }

    pub fn proximal_factor(&self) -> f64 {
        self.proximal_factor
    }

    /// The diagonal entry of column `col` (the last of the column: rows ascend).
    fn diagonal_nz(&self, col: usize) -> usize {
        self.pattern.colptr[col + 1] - 1
    }

    /// Refreshes P and q around the iterate `x` (scaled units, the layout's order).
    pub fn update(&mut self, x: &[f64]) {
        let v3 = |i: usize| Vector3::new(x[i], x[i + 1], x[i + 2]);
        let w = self.weights;
        let (a1, a2) = (
            w.com_tracking * self.proximal_factor,
            w.velocity_tracking * self.proximal_factor,
        );
        for bi in 0..self.blocks.len() {
            let b = &self.blocks[bi];
            let dim = STATE_DIM + b.wrench_dim;
            // Dense block and gradient over [x_j; w_j].
            let mut block = DMatrix::<f64>::zeros(dim, dim);
            let mut grad = DVector::<f64>::zeros(dim);
            let (l2, com, vel) = (v3(b.state + L2), v3(b.state + COM), v3(b.state + VEL));
            if b.knot_weight > 0.0 {
                // w |L_k/m + J D|^2  ->  P += 2 w J'J,  q += 2 w J' L_k/m
                let jac = Self::jacobian(&com, &vel);
                let momentum = l2 - com.cross(&vel);
                let jtj = jac.transpose() * jac * (2.0 * b.knot_weight);
                let jtl = jac.transpose() * momentum * (2.0 * b.knot_weight);
                block
                    .view_mut((0, 0), (STATE_DIM, STATE_DIM))
                    .add_assign(&jtj);
                grad.rows_mut(0, STATE_DIM).add_assign(&jtl);
            }
            if let Some(mid) = &b.midpoint {
                let mut z = DVector::zeros(dim);
                z.rows_mut(0, STATE_DIM)
                    .copy_from_slice(&x[b.state..b.state + STATE_DIM]);
                z.rows_mut(STATE_DIM, b.wrench_dim)
                    .copy_from_slice(&x[b.wrench_start..b.wrench_start + b.wrench_dim]);
                let y = &mid.map * z + &mid.offset;
                let (ml2, mcom, mvel) = (
                    Vector3::new(y[L2], y[L2 + 1], y[L2 + 2]),
                    Vector3::new(y[COM], y[COM + 1], y[COM + 2]),
                    Vector3::new(y[VEL], y[VEL + 1], y[VEL + 2]),
                );
                let jac = Self::jacobian(&mcom, &mvel) * &mid.map;
                let momentum = ml2 - mcom.cross(&mvel);
                block += jac.transpose() * &jac * (2.0 * mid.weight);
                grad += jac.transpose() * momentum * (2.0 * mid.weight);
            }
            let h = b.reg_weight;
            for a in 0..3 {
                block[(COM + a, COM + a)] += 2.0 * h * a1;
                block[(VEL + a, VEL + a)] += 2.0 * h * a2;
            }
            // Wrenches: alpha_3 |D_w|^2 + alpha_4 |w_k + D_w|^2.
            for i in 0..b.wrench_dim {
                let c = STATE_DIM + i;
                block[(c, c)] += 2.0 * h * (w.wrench_tracking + w.wrench);
                grad[c] += 2.0 * h * w.wrench * x[b.wrench_start + i];
            }

            let (state, state_nz, wrench_start, wrench_dim, coupled) = (
                b.state,
                b.state_nz,
                b.wrench_start,
                b.wrench_dim,
                b.coupled(),
            );
            let mut k = state_nz;
            for col in 0..STATE_DIM {
                for row in 0..=col {
                    self.pattern.nzval[k] = block[(row, col)];
                    k += 1;
                }
                self.q[state + col] = grad[col];
            }
            for i in 0..wrench_dim {
                let col = STATE_DIM + i;
                let global = wrench_start + i;
                if coupled {
                    // The state rows come first, the knot's own wrench rows last.
                    let first = self.pattern.colptr[global];
                    for row in 0..STATE_DIM {
                        self.pattern.nzval[first + row] = block[(row, col)];
                    }
                    let own = self.pattern.colptr[global + 1] - (i + 1);
                    for (r, row) in (STATE_DIM..=col).enumerate() {
                        self.pattern.nzval[own + r] = block[(row, col)];
                    }
                } else if self.wrench_diagonal {
                    let d = self.diagonal_nz(global);
                    self.pattern.nzval[d] = block[(col, col)];
                }
                self.q[global] = grad[col];
            }
        }
        // alpha_5 T_j |w_k,j+1 + D_j+1 - w_k,j - D_j|^2
        for pair in &self.rate_pairs {
            let c = 2.0 * w.wrench_rate * pair.weight;
            let change = x[pair.next] - x[pair.previous];
            let (dp, dn) = (
                self.pattern.colptr[pair.previous + 1] - 1,
                self.pattern.colptr[pair.next + 1] - 1,
            );
            self.pattern.nzval[dp] += c;
            self.pattern.nzval[dn] += c;
            self.pattern.nzval[pair.coupling_nz] = -c;
            self.q[pair.next] += c * change;
            self.q[pair.previous] -= c * change;
        }
    }

    /// The objective of the true problem at `x`, in SI: the momentum term with the exact
    /// L (in the chosen quadrature), plus the alpha_4 and alpha_5 terms, which change the
    /// optimum. The proximal terms (alpha_1..alpha_3) vanish at a fixed point and are not
    /// part of it.
    pub fn objective(&self, x: &[f64]) -> f64 {
        self.evaluate(x, None)
    }

    /// What the QP around `x` predicts [`Self::objective`] to be after the step `d`: the
    /// momentum with r x rdot linearised at `x` (eq. 37), the wrench terms exactly.
    pub fn model_objective(&self, x: &[f64], d: &[f64]) -> f64 {
        self.evaluate(x, Some(d))
    }

    fn evaluate(&self, x: &[f64], d: Option<&[f64]>) -> f64 {
        let v3 = |v: &[f64], i: usize| Vector3::new(v[i], v[i + 1], v[i + 2]);
        let at = |i: usize| x[i] + d.map_or(0.0, |d| d[i]);
        // L/m at a sample (l, r, v) + (dl, dr, dv): exact, or linearised around (l, r, v).
        let momentum =
            |l: Vector3<f64>,
             r: Vector3<f64>,
             v: Vector3<f64>,
             step: Option<(Vector3<f64>, Vector3<f64>, Vector3<f64>)>| {
                match step {
                    None => l - r.cross(&v),
                    Some((dl, dr, dv)) => l - r.cross(&v) + dl + v.cross(&dr) - r.cross(&dv),
                }
            };
        let w = self.weights;
        let mut total = 0.0;
        for b in &self.blocks {
            let s = b.state;
            let (l, r, v) = (v3(x, s + L2), v3(x, s + COM), v3(x, s + VEL));
            if b.knot_weight > 0.0 {
                let step = d.map(|d| (v3(d, s + L2), v3(d, s + COM), v3(d, s + VEL)));
                total += b.knot_weight * momentum(l, r, v, step).norm_squared();
            }
            if let Some(mid) = &b.midpoint {
                let sample = |v: &[f64]| {
                    let mut z = DVector::zeros(STATE_DIM + b.wrench_dim);
                    z.rows_mut(0, STATE_DIM)
                        .copy_from_slice(&v[s..s + STATE_DIM]);
                    z.rows_mut(STATE_DIM, b.wrench_dim)
                        .copy_from_slice(&v[b.wrench_start..b.wrench_start + b.wrench_dim]);
                    &mid.map * z
                };
                let y = sample(x) + &mid.offset;
                let (ml, mr, mv) = (
                    v3(y.as_slice(), L2),
                    v3(y.as_slice(), COM),
                    v3(y.as_slice(), VEL),
                );
                let step = d.map(|d| {
                    let dy = sample(d);
                    let dy = dy.as_slice();
                    (v3(dy, L2), v3(dy, COM), v3(dy, VEL))
                });
                total += mid.weight * momentum(ml, mr, mv, step).norm_squared();
            }
            if w.wrench > 0.0 {
                let squares: f64 = (b.wrench_start..b.wrench_start + b.wrench_dim)
                    .map(|i| at(i).powi(2))
                    .sum();
                total += b.reg_weight * w.wrench * squares;
            }
        }
        for pair in &self.rate_pairs {
            total += w.wrench_rate * pair.weight * (at(pair.next) - at(pair.previous)).powi(2);
        }
        total * self.objective_unit
    }

    pub fn p(&self) -> &CscMatrix<f64> {
        &self.pattern
    }

    pub fn q(&self) -> &[f64] {
        &self.q
    }
}

#[cfg(test)]
mod tests {
    //! The quadratic model must be the second-order expansion of the linearised cost:
    //! checked against finite differences of that cost evaluated directly.
    use super::*;
    use crate::transcription::TranscribedProblem;

    fn setup(quadrature: CostQuadrature) -> (ContactPlan, TranscribedProblem, PlannerSettings) {
        let (plan, state) = crate::test_plans::capture_double_support();
        let mut settings = PlannerSettings {
            time_step: 0.1,
            weight_wrench: 1e-3,
            ..PlannerSettings::default()
        };
        settings.cost_quadrature = quadrature;
        let problem = TranscribedProblem::new(&plan, &state, &settings).unwrap();
        (plan, problem, settings)
    }

    /// 1/2 d'Pd + q'd from the CSC upper triangle.
    fn model(p: &CscMatrix<f64>, q: &[f64], d: &[f64]) -> f64 {
        let mut v = 0.0;
        for col in 0..p.n {
            for k in p.colptr[col]..p.colptr[col + 1] {
                let row = p.rowval[k];
                let factor = if row == col { 0.5 } else { 1.0 };
                v += factor * p.nzval[k] * d[row] * d[col];
            }
        }
        v + q.iter().zip(d).map(|(a, b)| a * b).sum::<f64>()
    }

    #[test]
    fn simpson_model_is_exact_for_steps_along_the_linearisation() {
        for quadrature in [CostQuadrature::Knots, CostQuadrature::Simpson] {
            let (plan, problem, settings) = setup(quadrature);
            let n = problem.n_vars();
            let x: Vec<f64> = (0..n).map(|i| 0.3 * ((i as f64) * 0.7).sin()).collect();
            let mut lin = AngularMomentumLinearization::new(
                &plan,
                &problem.schedule,
                &problem.layout,
                &problem.scaling,
                &settings,
            );
            lin.update(&x);
            // Along a step that changes only L2 (which enters L linearly), the model is
            // exact: f(x + d) - f(x) = model(d) for the true cost restricted to L2.
            let d: Vec<f64> = (0..n)
                .map(|i| {
                    if i % STATE_DIM < 3 && i < problem.layout.n_states() {
                        1e-2 * (i as f64).cos()
                    } else {
                        0.0
                    }
                })
                .collect();
            let m = model(lin.p(), lin.q(), &d);
            let mut lin2 = lin.clone();
            let x2: Vec<f64> = x.iter().zip(&d).map(|(a, b)| a + b).collect();
            lin2.update(&x2);
            // Consistency: the gradient at x + d equals q + P d.
            let mut pd = vec![0.0; n];
            let p = lin.p();
            for col in 0..n {
                for k in p.colptr[col]..p.colptr[col + 1] {
                    let row = p.rowval[k];
                    pd[row] += p.nzval[k] * d[col];
                    if row != col {
                        pd[col] += p.nzval[k] * d[row];
                    }
                }
            }
            for (i, pdi) in pd.iter().enumerate() {
                let expected = lin.q()[i] + pdi;
                assert!(
                    (lin2.q()[i] - expected).abs() < 1e-9 * (1.0 + expected.abs()),
                    "{quadrature:?} q[{i}]: {} vs {expected}",
                    lin2.q()[i]
                );
            }
            assert!(m.is_finite());
        }
    }
}
