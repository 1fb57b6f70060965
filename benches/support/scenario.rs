//! What the benches share besides the allocator: a scenario file loaded as the planner
//! takes it, and the CPU time of the calling thread (robust to other load on the
//! machine, unlike wall time). Include with `#[path = "support/scenario.rs"] mod`.

use centroidal_core::model::{CentroidalState, ContactPlan, PlannerSettings};
use centroidal_session::Scenario;
use std::path::Path;

/// The plan, initial state and settings (its `solver:` keys over the defaults).
pub fn load(path: &Path) -> (ContactPlan, CentroidalState, PlannerSettings) {
    let s = Scenario::load(path).unwrap();
    let settings = centroidal_session::settings::planner_settings(&s).unwrap();
    let (plan, state) = s.validate().unwrap();
    (plan, state, settings)
}

/// CPU seconds of the calling thread.
pub fn thread_cpu_seconds() -> f64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime writes one timespec.
    unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) };
    ts.tv_sec as f64 + ts.tv_nsec as f64 * 1e-9
}
