//! Where each variable lives in the decision vector X of the hybrid problem (eq. 54):
//! the states x_0..x_p, then the wrenches of the active contacts only, interval by
//! interval, then the static wrench at the final knot.

use super::schedule::Schedule;
use crate::model::ContactPlan;

/// x = [L2, r, rdot] (eq. 16).
pub const STATE_DIM: usize = 9;
pub const L2: usize = 0;
pub const COM: usize = 3;
pub const VEL: usize = 6;

/// Within a contact's wrench block: the force, then (SURFACE contacts) the torque about
/// the contact's centre.
pub const FORCE: usize = 0;
pub const TORQUE: usize = 3;
/// Wrench block sizes.
pub const POINT_WRENCH_DIM: usize = 3;
pub const SURFACE_WRENCH_DIM: usize = 6;

#[derive(Debug, Clone)]
pub struct VariableLayout {
    pub knots: usize,
    /// Start of knot j's wrench block, j = 0..=p; `wrench_start[p + 1]` is the total.
    wrench_start: Vec<usize>,
    /// Per phase: (contact index, offset within the block, dimension) of each active contact.
    phase_blocks: Vec<Vec<(usize, usize, usize)>>,
    knot_phase: Vec<usize>,
}

impl VariableLayout {
    pub fn new(plan: &ContactPlan, schedule: &Schedule) -> Self {
        let phase_blocks: Vec<Vec<(usize, usize, usize)>> = plan
            .phases
            .iter()
            .map(|phase| {
                let mut offset = 0;
                phase
                    .active
                    .iter()
                    .map(|&c| {
                        let dim = plan.contacts[c].wrench_dim();
                        let block = (c, offset, dim);
                        offset += dim;
                        block
                    })
                    .collect()
            })
            .collect();
        let knots = schedule.knots();
        let knot_phase: Vec<usize> = (0..knots).map(|j| schedule.knot_phase(j)).collect();
        let mut wrench_start = Vec::with_capacity(knots + 1);
        let mut next = STATE_DIM * knots;
        for &ph in &knot_phase {
            wrench_start.push(next);
            next += phase_blocks[ph].iter().map(|b| b.2).sum::<usize>();
        }
        wrench_start.push(next);
        VariableLayout {
            knots,
            wrench_start,
            phase_blocks,
            knot_phase,
        }
    }

    pub fn n_vars(&self) -> usize {
        self.wrench_start[self.knots]
    }

    pub fn state(&self, j: usize) -> usize {
        STATE_DIM * j
    }

    pub fn n_states(&self) -> usize {
        STATE_DIM * self.knots
    }

    /// The active contacts of knot j's wrench: (contact index, column of its first
    /// component, dimension).
    pub fn wrenches(&self, j: usize) -> impl Iterator<Item = (usize, usize, usize)> + '_ {
        let start = self.wrench_start[j];
        self.phase_blocks[self.knot_phase[j]]
            .iter()
            .map(move |&(c, off, dim)| (c, start + off, dim))
    }

    /// First column of knot j's wrench block; `j = knots` gives the total.
    pub fn wrench_block_start(&self, j: usize) -> usize {
        self.wrench_start[j]
    }

    pub fn knot_phase(&self, j: usize) -> usize {
        self.knot_phase[j]
    }
}
