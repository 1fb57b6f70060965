//! Centroidal motion planning after Garcia, Griffin & Pratt, "Convex Optimization of the
//! Full Centroidal Dynamics for Planning in Multi-Contact Scenarios": the planning core,
//! free of ROS, DDS and files.
//!
//! - [`model`]: contacts, contact wrench cones, plans, settings.
//! - [`transcription`]: the hybrid schedule and the sparse QP (eqs. 15-29, 50-56).
//! - [`solve`]: P1 (capturability LP) and the P6 QP sequence, verification.

pub mod model;
pub mod solve;
pub mod transcription;

#[cfg(test)]
pub(crate) mod test_plans;

#[cfg(feature = "serde")]
mod serde_float;

#[cfg(all(test, feature = "serde"))]
mod serde_tests;
