//! The node's ROS clock: the wall clock, or with `use_sim_time` the newest
//! `rosgraph_msgs/Clock` on `/clock`, as ROS 2 nodes keep it.
//!
//! ros2-client's own sim time subscribes to `/clock` with the type
//! `builtin_interfaces/Time`, which no simulator or `ros2 bag play --clock` publishes
//! (DDS matches on the exact type name), so the node subscribes itself with the type
//! they use.

pub use centroidal_msgs::messages::Clock;

/// The topic, as simulators publish it (with the type [`Clock`]).
pub const CLOCK_TOPIC: &str = "/clock";

/// Wall-clock time in ns since the Unix epoch.
pub fn wall_ns() -> i64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| i64::try_from(d.as_nanos()).unwrap_or(i64::MAX))
        .unwrap_or(0)
}

/// What the node's clock reads.
#[derive(Debug, Clone, Default)]
pub struct NodeClock {
    use_sim_time: bool,
    /// The newest /clock, ns; `None` until one arrives.
    sim_ns: Option<i64>,
}

impl NodeClock {
    /// The time now in ns: wall time, or the newest /clock (`None` before the first).
    pub fn now_ns(&self) -> Option<i64> {
        if self.use_sim_time {
            self.sim_ns
        } else {
            Some(wall_ns())
        }
    }

    pub fn use_sim_time(&self) -> bool {
        self.use_sim_time
    }

    /// Follows the `use_sim_time` parameter; turning it on waits for a new /clock.
    pub fn set_use_sim_time(&mut self, on: bool) {
        if on != self.use_sim_time {
            self.use_sim_time = on;
            self.sim_ns = None;
        }
    }

    /// A /clock sample; returns true when time went backwards (a simulation restarted
    /// or a bag looped), which the node treats as a new time line.
    pub fn on_clock(&mut self, clock: &Clock) -> bool {
        let t = clock.clock.ns();
        let back = self.sim_ns.is_some_and(|old| t < old);
        self.sim_ns = Some(t);
        back
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use centroidal_msgs::messages as msg;

    #[test]
    fn sim_time_follows_clock_and_notices_jumps_back() {
        let mut c = NodeClock::default();
        assert!(c.now_ns().unwrap() > 1_600_000_000_000_000_000);
        c.set_use_sim_time(true);
        assert_eq!(c.now_ns(), None);
        let at = |sec| Clock {
            clock: msg::Time { sec, nanosec: 0 },
        };
        assert!(!c.on_clock(&at(10)));
        assert_eq!(c.now_ns(), Some(10_000_000_000));
        assert!(!c.on_clock(&at(11)));
        assert!(c.on_clock(&at(2)));
        c.set_use_sim_time(false);
        assert!(c.now_ns().unwrap() > 1_600_000_000_000_000_000);
    }
}
