//! What the `centroidal_planner` node does with the plans and states it receives, free of
//! DDS, so that the node and offline replay share one definition of it:
//!
//! - [`convert`]: messages validated into the planner's model (INVALID_PLAN names the
//!   field), and the planner's results as messages.
//! - [`scenario`]: [`Scenario`], the scenario files (docs/scenarios.md).
//! - [`topics`]: the node's name and its topic names (docs/topics.md), from
//!   `centroidal_msgs`.
//! - [`settings`]: [`NodeSettings`], the node's parameters (the planner settings plus the
//!   node's own), one typed, validated struct that every outer layer takes its names from.
//! - [`time`]: the Time rules, plan time and the remaining plan ([`time::ActivePlan`]).
//! - [`scheduler`]: when to (re)plan, from which state ([`scheduler::Scheduler`]).
//! - [`job`]: one solve, warm starts, its results published as trajectory messages.
//! - [`replay`]: `centroidal replay`, a recording's plans solved again offline with the
//!   same code.
//! - [`Log`]: where the session's log lines go (the node sends them to /rosout too).

pub mod convert;
#[cfg(test)]
mod fixtures;
pub mod job;
pub mod replay;
pub mod scenario;
pub mod scheduler;
pub mod settings;
pub mod time;

pub use centroidal_msgs::topics;
pub use scenario::Scenario;
pub use settings::{NodeSettings, SettingOverride};

/// A sink for the session's log lines.
pub trait Log {
    fn info(&self, text: &str);
    fn warn(&self, text: &str);
}

/// Log lines on stderr, tagged with the node's name (tests and offline tools).
#[derive(Debug, Clone, Copy, Default)]
pub struct StderrLog;

impl Log for StderrLog {
    fn info(&self, text: &str) {
        eprintln!("[INFO] [{}] {text}", topics::NODE_NAME);
    }
    fn warn(&self, text: &str) {
        eprintln!("[WARN] [{}] {text}", topics::NODE_NAME);
    }
}

/// Discards everything (replay, which reports in its own table).
#[derive(Debug, Clone, Copy, Default)]
pub struct SilentLog;

impl Log for SilentLog {
    fn info(&self, _: &str) {}
    fn warn(&self, _: &str) {}
}

/// A warning that a peer can trigger at any rate (bad states, a flood of refused
/// plans): the first one is logged, then at most one line per `interval` seconds with
/// the count of those not logged in between, so the log stays readable and bounded.
#[derive(Debug, Clone, Default)]
pub struct Throttle {
    last_logged: Option<f64>,
    suppressed: u64,
}

impl Throttle {
    /// Logs `text` at `now` (seconds) unless one was logged less than `interval` ago.
    pub fn warn(&mut self, now: f64, interval: f64, text: &str, log: &dyn Log) {
        if self.last_logged.is_some_and(|t| now - t < interval) {
            self.suppressed += 1;
            return;
        }
        if self.suppressed > 0 {
            log.warn(&format!(
                "{text} (and {} more like it since the last such line)",
                self.suppressed
            ));
        } else {
            log.warn(text);
        }
        self.suppressed = 0;
        self.last_logged = Some(now);
    }
}
