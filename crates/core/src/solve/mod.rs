//! The paper's programs on top of the transcription: P1, the capturability LP (eq. 28),
//! and P6, the sequence of QPs that drives the angular momentum about the CoM down
//! (eqs. 30-45, 55). Every P6 iterate is dynamically feasible and handed out as it comes.

pub mod capturability;
pub mod capture_region;
pub mod gauss_newton;
pub mod infeasibility;
pub mod initial_guess;
pub mod kkt;
pub mod multipliers;
pub mod p6;
pub mod qp;
pub mod result;
pub mod riccati;
pub mod stop;
pub mod trajectory;
pub mod verify;

pub use capturability::{capturability, Capturability, CaptureAnswer};
pub use capture_region::{
    capture_region, capture_region_until, capture_region_with, CaptureRegion, CaptureRegionOptions,
    Slice, StateCoordinate,
};
pub use gauss_newton::GaussNewtonOptions;
pub use multipliers::ConeMultipliers;
pub use p6::{plan, Planner};
pub use result::{Iterate, IterationRecord, KeepIterates, PlanResult, PlanStatus, ProblemSize};
pub use stop::StopSignal;
pub use trajectory::Trajectory;
pub use verify::{verify, VerificationReport};
