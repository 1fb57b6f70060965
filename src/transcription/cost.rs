//! The cost of P6 (eqs. 36-45): the angular momentum about the CoM, L = L2 - m r x rdot,
//! with r x rdot linearised around the last iterate (R_k, Rdot_k) (eq. 36), plus the
//! regularisation alpha_1..alpha_4.
//!
//! The QP is posed in the step D = X - X_k. Then the linearised momentum per unit mass
//! at knot j is  L_k/m + J_j D_j  with  J_j = [I, [Rdot_k]x, -[R_k]x]  (eq. 37 in step
//! form) and L_k the exact momentum of the last iterate, so the constant part that the
//! paper's eq. 42 drops stays out of the QP and the tiny tracking terms are not swamped
//! by large constants.
//!
//! P has a fixed pattern (a dense upper 9x9 block per knot, a diagonal for the wrenches
//! when alpha_3 or alpha_4 is positive), built column by column in CSC directly, so the
//! solver's data-update path can overwrite the values between iterations.

use super::dynamics::skew;
use super::layout::{VariableLayout, COM, L2, STATE_DIM, VEL};
use super::schedule::Schedule;
use crate::model::PlannerSettings;
use clarabel::algebra::CscMatrix;
use nalgebra::{SMatrix, Vector3};

type Jacobian = SMatrix<f64, 3, STATE_DIM>;

/// Builds P and q of `1/2 D' P D + q' D` from the current iterate.
#[derive(Debug, Clone)]
pub struct AngularMomentumLinearization {
    /// Knot weights: the interval length for j < p (the cost is sum_j dt_j |L_j|^2),
    /// the last interval's for the final knot's regularisation.
    weights: Vec<f64>,
    alpha: [f64; 4],
    wrench_cols: usize,
    /// First wrench column of each knot, and the end.
    wrench_starts: Vec<usize>,
    n: usize,
    pattern: CscMatrix<f64>,
    q: Vec<f64>,
}

impl AngularMomentumLinearization {
    pub fn new(schedule: &Schedule, layout: &VariableLayout, settings: &PlannerSettings) -> Self {
        let p = schedule.last();
        let weights: Vec<f64> = (0..=p)
            .map(|j| schedule.step(j.min(p.saturating_sub(1))))
            .collect();
        let alpha = [
            settings.weight_com_tracking,
            settings.weight_velocity_tracking,
            settings.weight_wrench_tracking,
            settings.weight_wrench,
        ];
        let n = layout.n_vars();
        let n_states = layout.n_states();
        let with_wrenches = alpha[2] + alpha[3] > 0.0;
        let wrench_cols = if with_wrenches { n - n_states } else { 0 };
        let nnz = layout.knots * 45 + wrench_cols;
        let mut colptr = Vec::with_capacity(n + 1);
        let mut rowval = Vec::with_capacity(nnz);
        colptr.push(0);
        for j in 0..layout.knots {
            let base = layout.state(j);
            for a in 0..STATE_DIM {
                rowval.extend(base..=base + a);
                colptr.push(rowval.len());
            }
        }
        for col in n_states..n {
            if with_wrenches {
                rowval.push(col);
            }
            colptr.push(rowval.len());
        }
        let nzval = vec![0.0; rowval.len()];
        AngularMomentumLinearization {
            weights,
            alpha,
            wrench_cols,
            wrench_starts: (0..=layout.knots)
                .map(|j| layout.wrench_block_start(j))
                .collect(),
            n,
            pattern: CscMatrix::new(n, n, colptr, rowval, nzval),
            q: vec![0.0; n],
        }
    }

    /// The linearisation Jacobian of L / m at one knot (eq. 37 in step form).
    pub fn jacobian(com: &Vector3<f64>, vel: &Vector3<f64>) -> Jacobian {
        let mut jac = Jacobian::zeros();
        jac.fixed_view_mut::<3, 3>(0, L2)
            .copy_from(&nalgebra::Matrix3::identity());
        jac.fixed_view_mut::<3, 3>(0, COM).copy_from(&skew(vel));
        jac.fixed_view_mut::<3, 3>(0, VEL).copy_from(&(-skew(com)));
        jac
    }

    /// Refreshes P and q around the iterate `x` (scaled units, the layout's order).
    pub fn update(&mut self, x: &[f64]) {
        let knots = self.weights.len();
        let last = knots - 1;
        let mut k = 0;
        for j in 0..knots {
            let s = STATE_DIM * j;
            let l2 = Vector3::new(x[s], x[s + 1], x[s + 2]);
            let com = Vector3::new(x[s + 3], x[s + 4], x[s + 5]);
            let vel = Vector3::new(x[s + 6], x[s + 7], x[s + 8]);
            let h = self.weights[j];
            let mut block = SMatrix::<f64, STATE_DIM, STATE_DIM>::zeros();
            let mut grad = SMatrix::<f64, STATE_DIM, 1>::zeros();
            if j < last {
                // h |L_k/m + J D|^2  ->  P += 2 h J'J,  q += 2 h J' L_k/m
                let jac = Self::jacobian(&com, &vel);
                let momentum = l2 - com.cross(&vel);
                block += jac.transpose() * jac * (2.0 * h);
                grad += jac.transpose() * momentum * (2.0 * h);
            }
            for a in 0..3 {
                block[(COM + a, COM + a)] += 2.0 * h * self.alpha[0];
                block[(VEL + a, VEL + a)] += 2.0 * h * self.alpha[1];
            }
            for col in 0..STATE_DIM {
                for row in 0..=col {
                    self.pattern.nzval[k] = block[(row, col)];
                    k += 1;
                }
                self.q[s + col] = grad[col];
            }
        }
        let n_states = STATE_DIM * knots;
        for col in n_states..self.n {
            self.q[col] = 0.0;
        }
        if self.wrench_cols > 0 {
            // Wrench columns: alpha_3 |D_w|^2 + alpha_4 |w_k + D_w|^2, weighted by the
            // interval of the knot each column belongs to.
            let mut knot = 0;
            for (col, &w) in x.iter().enumerate().take(self.n).skip(n_states) {
                while knot + 1 < self.wrench_starts.len() && col >= self.wrench_starts[knot + 1] {
                    knot += 1;
                }
                let h = self.weights[knot.min(last)];
                self.pattern.nzval[k] = 2.0 * h * (self.alpha[2] + self.alpha[3]);
                self.q[col] = 2.0 * h * self.alpha[3] * w;
                k += 1;
            }
        }
        debug_assert_eq!(k, self.pattern.nzval.len());
    }

    pub fn p(&self) -> &CscMatrix<f64> {
        &self.pattern
    }

    pub fn q(&self) -> &[f64] {
        &self.q
    }
}
