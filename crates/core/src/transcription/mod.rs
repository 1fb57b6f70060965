//! Direct transcription of the hybrid problem P6 (eqs. 15-29, 50-56) into a sparse QP.
//!
//! One file per constraint group of the paper, one for the cost and its linearisation,
//! and one assembler (`problem.rs`). Everything is built as triplets or CSC directly:
//! memory and build time grow linearly with the number of knots.
//!
//! Units inside the QP: states per unit mass (`L2 / m`, `r`, `rdot`) and wrenches in
//! units of body weight (`w / (m g)`), so that every block is O(1) whatever the robot
//! and the solver's tolerances mean the same thing for a 5 kg quadruped and a 100 kg
//! humanoid. `Scaling` converts back.

pub mod boundary;
pub mod budget;
pub mod com_box;
pub mod cones;
pub mod constraint_set;
pub mod cost;
pub mod dynamics;
pub mod layout;
pub mod problem;
pub mod schedule;
pub mod sparse;

pub use budget::{admit, check_budget, SizeEstimate};
pub use constraint_set::{ConstraintGroup, ConstraintSet, GroupKind, Scaling};
pub use cost::AngularMomentumLinearization;
pub use layout::{VariableLayout, STATE_DIM};
pub use problem::TranscribedProblem;
pub use schedule::Schedule;
