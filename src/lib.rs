//! Centroidal motion planning after Garcia, Griffin & Pratt, "Convex Optimization of the
//! Full Centroidal Dynamics for Planning in Multi-Contact Scenarios".
//!
//! - [`model`]: contacts, contact wrench cones, plans, settings (no I/O).
//! - [`transcription`]: the hybrid schedule and the sparse QP (eqs. 15-29, 50-56).
//! - [`solve`]: P1 (capturability LP) and the P6 QP sequence, verification.
//! - [`interface`]: the message types of `msg/` and scenario files, as plain data.
//! - [`cli`]: the `centroidal` command line.

pub mod cli;
pub mod interface;
pub mod model;
pub mod record;
pub mod ros;
pub mod solve;
pub mod transcription;
