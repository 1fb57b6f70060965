//! What the `centroidal_planner` node does with the plans and states it receives, free of
//! DDS, so that the node and offline replay share one definition of it:
//!
//! - [`topics`]: the node's name and the topic names of INTERFACE.md.
//! - [`settings`]: [`NodeSettings`], the node's parameters (the planner settings plus the
//!   node's own), one typed, validated struct that every outer layer takes its names from.
//! - [`planning`]: plan time and the remaining plan, when to (re)plan, warm starts, a solve
//!   published as trajectory messages.
//! - [`Log`]: where the session's log lines go (the node sends them to /rosout too).

pub mod planning;
pub mod settings;
pub mod topics;

pub use settings::NodeSettings;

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
