//! Stopping a solve from outside: a flag another thread sets (a superseded plan, SIGTERM)
//! or a condition it is polled with, checked between P6 iterations and at every
//! interior-point iteration inside a QP, so a long solve ends within one interior-point
//! iteration (about a millisecond at 100 knots).

use std::fmt;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

type Condition = Arc<dyn Fn() -> bool + Send + Sync>;

/// Cheap to clone: the clones share the flag, so the caller keeps one and passes one.
/// The QP solver's callback needs a `'static` check, hence shared ownership rather than
/// a borrowed `&AtomicBool`.
#[derive(Clone, Default)]
pub struct StopSignal {
    flag: Arc<AtomicBool>,
    condition: Option<Condition>,
}

impl StopSignal {
    /// A signal that stops the solve once [`StopSignal::stop`] is called on any clone.
    pub fn new() -> Self {
        Self::default()
    }

    /// A signal that also stops the solve once `condition` returns true (polled at every
    /// interior-point iteration: it must be cheap, e.g. an atomic load).
    pub fn when(condition: impl Fn() -> bool + Send + Sync + 'static) -> Self {
        StopSignal {
            flag: Arc::default(),
            condition: Some(Arc::new(condition)),
        }
    }

    pub fn stop(&self) {
        self.flag.store(true, Ordering::SeqCst);
    }

    pub fn is_stopped(&self) -> bool {
        self.flag.load(Ordering::SeqCst) || self.condition.as_ref().is_some_and(|c| c())
    }
}

impl fmt::Debug for StopSignal {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("StopSignal")
            .field("stopped", &self.is_stopped())
            .field("condition", &self.condition.is_some())
            .finish()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::atomic::AtomicU64;

    #[test]
    fn clones_share_the_flag_and_conditions_are_polled() {
        let a = StopSignal::new();
        let b = a.clone();
        assert!(!b.is_stopped());
        a.stop();
        assert!(b.is_stopped());
        let generation = Arc::new(AtomicU64::new(1));
        let g = Arc::clone(&generation);
        let s = StopSignal::when(move || g.load(Ordering::SeqCst) != 1);
        assert!(!s.is_stopped());
        generation.store(2, Ordering::SeqCst);
        assert!(s.is_stopped());
    }
}
