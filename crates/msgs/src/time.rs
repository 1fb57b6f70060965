//! `builtin_interfaces/Time` and `Duration`, and every conversion of a stamp the project
//! makes, in one place:
//!
//! - [`Time::ns`] / [`Time::from_ns`]: a ROS time as signed integer nanoseconds and back
//!   (saturating at the message's `int32` seconds). The node keeps every time so (docs/time.md):
//!   plan times stay exact to the nanosecond 1.7e9 s after the epoch, where an f64 of
//!   seconds resolves only 0.24 us.
//! - [`Time::plus_seconds`]: a stamp some seconds later, exact in nanoseconds (a knot's
//!   stamp from its trajectory's header and `time_from_start`).
//! - [`Time::log_time_ns`]: a stamp as an MCAP log or publish time, which is unsigned (0
//!   for a time before the epoch). This is the one conversion that is not `ns`.
//! - [`Time::seconds`] / [`Time::from_seconds`], and the same for [`Duration`]: floating
//!   seconds, for logs, knot times (`time_from_start`) and plots; rclpy's split.
//! - [`seconds_to_ns`] / [`ns_to_seconds`]: durations (settings, plan times).

use serde::{Deserialize, Serialize};

/// Nanoseconds per second.
pub const NS_PER_S: i64 = 1_000_000_000;

/// builtin_interfaces/Time
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Time {
    pub sec: i32,
    pub nanosec: u32,
}

/// builtin_interfaces/Duration
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Duration {
    pub sec: i32,
    pub nanosec: u32,
}

impl Time {
    /// Seconds as a time, rounded to the nanosecond (NaN and infinities give zero).
    pub fn from_seconds(t: f64) -> Self {
        let (sec, nanosec) = split_seconds(t);
        Time { sec, nanosec }
    }

    pub fn seconds(&self) -> f64 {
        self.sec as f64 + self.nanosec as f64 * 1e-9
    }

    /// The zero stamp, which the messages use for "no stamp" (docs/time.md).
    pub fn is_zero(&self) -> bool {
        self.sec == 0 && self.nanosec == 0
    }

    /// This time in integer nanoseconds (negative before the epoch).
    pub fn ns(&self) -> i64 {
        self.sec as i64 * NS_PER_S + self.nanosec as i64
    }

    /// Nanoseconds as a time; `sec` saturates at the `int32` range of the message.
    pub fn from_ns(ns: i64) -> Self {
        let sec = ns.div_euclid(NS_PER_S);
        let nanosec = ns.rem_euclid(NS_PER_S) as u32;
        match i32::try_from(sec) {
            Ok(sec) => Time { sec, nanosec },
            Err(_) if sec < 0 => Time {
                sec: i32::MIN,
                nanosec: 0,
            },
            Err(_) => Time {
                sec: i32::MAX,
                nanosec: 999_999_999,
            },
        }
    }

    /// The time `seconds` later, exact in nanoseconds, so that knots 1 ns apart keep
    /// distinct, increasing stamps.
    pub fn plus_seconds(&self, seconds: f64) -> Self {
        Time::from_ns(self.ns().saturating_add(seconds_to_ns(seconds)))
    }

    /// This time as an MCAP log or publish time: unsigned nanoseconds since the epoch, 0
    /// for a time before it (which MCAP cannot represent).
    pub fn log_time_ns(&self) -> u64 {
        u64::try_from(self.ns()).unwrap_or(0)
    }
}

impl Duration {
    /// Seconds as a duration, rounded to the nanosecond, split as rclpy splits it.
    pub fn from_seconds(t: f64) -> Self {
        let (sec, nanosec) = split_seconds(t);
        Duration { sec, nanosec }
    }

    pub fn seconds(&self) -> f64 {
        self.sec as f64 + self.nanosec as f64 * 1e-9
    }
}

/// Seconds as integer nanoseconds, rounded, saturating at the i64 range.
pub fn seconds_to_ns(seconds: f64) -> i64 {
    (seconds * 1e9)
        .round()
        .clamp(i64::MIN as f64, i64::MAX as f64) as i64
}

/// Integer nanoseconds as seconds.
pub fn ns_to_seconds(ns: i64) -> f64 {
    ns as f64 * 1e-9
}

/// Splits seconds into (sec, nanosec) with 0 <= nanosec < 1e9, as rclpy's Duration does
/// (negative values carry a negative `sec` and a positive `nanosec`).
fn split_seconds(t: f64) -> (i32, u32) {
    if !t.is_finite() {
        return (0, 0);
    }
    let total_ns = (t * 1e9).round();
    let total_ns = total_ns.clamp(i32::MIN as f64 * 1e9, i32::MAX as f64 * 1e9) as i64;
    let sec = total_ns.div_euclid(NS_PER_S);
    let ns = total_ns.rem_euclid(NS_PER_S);
    (sec as i32, ns as u32)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seconds_split_like_rclpy() {
        assert_eq!(
            Duration::from_seconds(1.25),
            Duration {
                sec: 1,
                nanosec: 250_000_000
            }
        );
        assert_eq!(
            Duration::from_seconds(-0.5),
            Duration {
                sec: -1,
                nanosec: 500_000_000
            }
        );
        assert_eq!(Duration::from_seconds(0.02 * 3.0).nanosec, 60_000_000);
        assert_eq!(Time::from_seconds(f64::NAN), Time::default());
    }

    #[test]
    fn nanoseconds_round_trip_and_saturate() {
        let t = Time {
            sec: 1_700_000_000,
            nanosec: 123_456_789,
        };
        assert_eq!(Time::from_ns(t.ns()), t);
        let before = Time {
            sec: -2,
            nanosec: 500_000_000,
        };
        assert_eq!(before.ns(), -1_500_000_000);
        assert_eq!(Time::from_ns(before.ns()), before);
        assert_eq!(Time::from_ns(i64::MAX).sec, i32::MAX);
        assert_eq!(Time::from_ns(i64::MIN).sec, i32::MIN);
        assert_eq!(seconds_to_ns(f64::INFINITY), i64::MAX);
        assert_eq!(seconds_to_ns(0.5), 500_000_000);
    }

    #[test]
    fn later_stamps_are_exact_and_log_times_unsigned() {
        let t = Time {
            sec: 1_700_000_000,
            nanosec: 999_999_999,
        };
        assert_eq!(
            t.plus_seconds(1e-9),
            Time {
                sec: 1_700_000_001,
                nanosec: 0
            }
        );
        assert_eq!(t.plus_seconds(-1.0).sec, 1_699_999_999);
        assert_eq!(t.log_time_ns(), t.ns() as u64);
        assert_eq!(
            Time {
                sec: -1,
                nanosec: 0
            }
            .log_time_ns(),
            0
        );
    }
}
