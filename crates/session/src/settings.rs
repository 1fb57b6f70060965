//! The node's parameters as one typed, validated struct: the planner's settings
//! ([`PlannerSettings`]) plus the node's own (docs/settings.md). The ROS parameter
//! declarations, a scenario's `solver:` keys, `--set`, a parameters file and the
//! parameters written into recordings all take their names, types and checks from the
//! two [`SettingSpec`] tables here and in the core: there is no other list.

use crate::Scenario;
use centroidal_core::model::settings::{float_in, DescribedSettings, SettingKind, SettingSpec};
use centroidal_core::model::{PlannerSettings, SettingValue, SettingsError};
use std::collections::BTreeMap;

/// Everything the parameters control. The planner settings apply to the next solve.
#[derive(Debug, Clone, PartialEq)]
pub struct NodeSettings {
    pub planner: PlannerSettings,
    /// Most replans per second triggered by new states; 0 = replan only on new plans.
    pub replan_rate: f64,
    /// Publish every feasible iterate as it comes, not only the last one.
    pub publish_iterations: bool,
    /// Where to record the node's topics (MCAP); empty = no recording. One file at
    /// exactly this path, or numbered files `<path>_0.mcap`, `<path>_1.mcap`, ... when
    /// `record_max_bytes` or `record_max_seconds` splits them (as rosbag2 names them).
    pub record_path: String,
    /// Start a new file once the current one holds this many bytes; 0 = never.
    pub record_max_bytes: u64,
    /// Start a new file once the current one spans this many seconds; 0 = never.
    pub record_max_seconds: f64,
    /// Which knot `/centroidal/markers` shows the wrenches of: seconds from the start of
    /// each published trajectory (the last knot at or before it).
    pub marker_time: f64,
    /// Most capture regions (CoM x/y, the paper's Fig. 1) per second published on
    /// `/centroidal/capture_region` for the plan and state of the latest solve; 0 = none.
    pub capture_region_rate: f64,
    /// The node's clock is `/clock` (rosgraph_msgs/Clock) instead of the wall clock: the
    /// time of unstamped states and the reference for `clock_tolerance`.
    pub use_sim_time: bool,
    /// A new plan stamped T0 is not planned from a state older than T0 - max_state_age
    /// (s); a state in [T0 - max_state_age, T0) is planned as the state at T0.
    pub max_state_age: f64,
    /// A state stamped more than this many seconds after the node's clock is refused.
    pub clock_tolerance: f64,
}

pub const DEFAULT_REPLAN_RATE: f64 = 10.0;
/// Above this a "rate limit" would no longer limit anything the solver can keep up with.
pub const MAX_REPLAN_RATE: f64 = 1000.0;
/// Below this a replan rate would mean a period of more than a day: 0 says "never".
pub const MIN_REPLAN_RATE: f64 = 1e-5;
/// Seconds parameters (split length, marker time) above this are a typo, not a plan.
pub const MAX_SECONDS_PARAMETER: f64 = 1e7;
/// Default of `max_state_age`: a state estimator publishes at 50 Hz or more, so half a
/// second is many samples, and far less than a previous session's last state (seconds).
pub const DEFAULT_MAX_STATE_AGE: f64 = 0.5;
/// Default of `clock_tolerance`: NTP keeps machines within milliseconds, and a
/// simulator's /clock lags the stamps it produced by at most a few of its periods.
pub const DEFAULT_CLOCK_TOLERANCE: f64 = 0.5;
/// Largest `max_state_age` and `clock_tolerance`: a day. Beyond that the checks would
/// mean nothing, and every sum with a time stays far inside f64's exact range.
pub const MAX_TIME_WINDOW: f64 = 86_400.0;

/// The built-in parameter every ROS node has (one of the node's settings here).
pub const USE_SIM_TIME: &str = "use_sim_time";

impl Default for NodeSettings {
    fn default() -> Self {
        NodeSettings {
            planner: PlannerSettings::default(),
            replan_rate: DEFAULT_REPLAN_RATE,
            publish_iterations: false,
            record_path: String::new(),
            record_max_bytes: 0,
            record_max_seconds: 0.0,
            marker_time: 0.0,
            capture_region_rate: 0.0,
            use_sim_time: false,
            max_state_age: DEFAULT_MAX_STATE_AGE,
            clock_tolerance: DEFAULT_CLOCK_TOLERANCE,
        }
    }
}

fn seconds(value: &SettingValue, meaning: &str) -> Result<f64, String> {
    float_in(
        value,
        0.0,
        MAX_SECONDS_PARAMETER,
        &format!(" s ({meaning})"),
    )
}

static NODE_SETTINGS: [SettingSpec<NodeSettings>; 10] = [
    SettingSpec {
        name: "replan_rate",
        kind: SettingKind::Float,
        doc: "most replans per second triggered by new states; 0 = replan only on new plans",
        get: |s| SettingValue::Float(s.replan_rate),
        set: |s, v| {
            let rate = v.as_float()?;
            if !(rate == 0.0 || (MIN_REPLAN_RATE..=MAX_REPLAN_RATE).contains(&rate)) {
                return Err(format!(
                    "must be 0 (only replan on new plans) or in [{MIN_REPLAN_RATE:e}, {MAX_REPLAN_RATE}] per second"
                ));
            }
            s.replan_rate = rate;
            Ok(())
        },
    },
    SettingSpec {
        name: "publish_iterations",
        kind: SettingKind::Bool,
        doc: "publish every feasible iterate as it comes, not only the final one",
        get: |s| SettingValue::Bool(s.publish_iterations),
        set: |s, v| {
            s.publish_iterations = v.as_bool()?;
            Ok(())
        },
    },
    SettingSpec {
        name: "record_path",
        kind: SettingKind::Text,
        doc: "MCAP file to record the node's topics to; empty = no recording",
        get: |s| SettingValue::Text(s.record_path.clone()),
        set: |s, v| {
            s.record_path = v.as_text()?.to_string();
            Ok(())
        },
    },
    SettingSpec {
        name: "record_max_bytes",
        kind: SettingKind::Int,
        doc: "start a new recording file after this many bytes; 0 = never",
        get: |s| SettingValue::Int(i64::try_from(s.record_max_bytes).unwrap_or(i64::MAX)),
        set: |s, v| {
            let bytes = v.as_int()?;
            if bytes < 0 {
                return Err("must be >= 0 (bytes per file; 0 = no split)".into());
            }
            s.record_max_bytes = bytes as u64;
            Ok(())
        },
    },
    SettingSpec {
        name: "record_max_seconds",
        kind: SettingKind::Float,
        doc: "start a new recording file after this many seconds; 0 = never",
        get: |s| SettingValue::Float(s.record_max_seconds),
        set: |s, v| {
            s.record_max_seconds = seconds(v, "per file; 0 = no split")?;
            Ok(())
        },
    },
    SettingSpec {
        name: "marker_time",
        kind: SettingKind::Float,
        doc: "seconds into each trajectory whose wrenches /centroidal/markers shows",
        get: |s| SettingValue::Float(s.marker_time),
        set: |s, v| {
            s.marker_time = seconds(v, "from the trajectory's start")?;
            Ok(())
        },
    },
    SettingSpec {
        name: "capture_region_rate",
        kind: SettingKind::Float,
        doc: "most capture regions (CoM x/y) per second on /centroidal/capture_region, for the plan and state of the latest solve; 0 = none",
        get: |s| SettingValue::Float(s.capture_region_rate),
        set: |s, v| {
            let rate = v.as_float()?;
            if !(rate == 0.0 || (MIN_REPLAN_RATE..=MAX_REPLAN_RATE).contains(&rate)) {
                return Err(format!(
                    "must be 0 (no capture regions) or in [{MIN_REPLAN_RATE:e}, {MAX_REPLAN_RATE}] per second"
                ));
            }
            s.capture_region_rate = rate;
            Ok(())
        },
    },
    SettingSpec {
        name: USE_SIM_TIME,
        kind: SettingKind::Bool,
        doc: "the node's clock is /clock (rosgraph_msgs/Clock), not the wall clock",
        get: |s| SettingValue::Bool(s.use_sim_time),
        set: |s, v| {
            s.use_sim_time = v.as_bool()?;
            Ok(())
        },
    },
    SettingSpec {
        name: "max_state_age",
        kind: SettingKind::Float,
        doc: "a new plan stamped T0 waits for a state stamped at or after T0 - max_state_age (s); one in [T0 - max_state_age, T0) is planned as the state at T0",
        get: |s| SettingValue::Float(s.max_state_age),
        set: |s, v| {
            s.max_state_age = float_in(v, 0.0, MAX_TIME_WINDOW, " s")?;
            Ok(())
        },
    },
    SettingSpec {
        name: "clock_tolerance",
        kind: SettingKind::Float,
        doc: "a state stamped more than this many seconds after the node's clock is refused",
        get: |s| SettingValue::Float(s.clock_tolerance),
        set: |s, v| {
            s.clock_tolerance = float_in(v, 0.0, MAX_TIME_WINDOW, " s")?;
            Ok(())
        },
    },
];

/// A parameter of the node: where it lives and what it is.
#[derive(Debug, Clone, Copy)]
pub struct ParameterInfo {
    pub name: &'static str,
    pub kind: SettingKind,
    pub doc: &'static str,
    /// A planner setting (changes plans) rather than one of the node's own.
    pub planner: bool,
}

impl NodeSettings {
    /// Every parameter: the planner settings in their table's order, then the node's.
    pub fn parameters() -> impl Iterator<Item = ParameterInfo> {
        let planner = PlannerSettings::specs().iter().map(|s| ParameterInfo {
            name: s.name,
            kind: s.kind,
            doc: s.doc,
            planner: true,
        });
        let node = NODE_SETTINGS.iter().map(|s| ParameterInfo {
            name: s.name,
            kind: s.kind,
            doc: s.doc,
            planner: false,
        });
        planner.chain(node)
    }

    /// Every parameter name.
    pub fn names() -> impl Iterator<Item = &'static str> {
        Self::parameters().map(|p| p.name)
    }

    /// The node's own parameter names (not planner settings).
    pub fn node_names() -> impl Iterator<Item = &'static str> {
        NODE_SETTINGS.iter().map(|s| s.name)
    }

    pub fn is_node_only(name: &str) -> bool {
        NODE_SETTINGS.iter().any(|s| s.name == name)
    }

    /// A parameter's current value.
    pub fn get(&self, name: &str) -> Option<SettingValue> {
        match NODE_SETTINGS.iter().find(|s| s.name == name) {
            Some(spec) => Some((spec.get)(self)),
            None => self.planner.get(name),
        }
    }

    /// Validates and applies one parameter; on error nothing changes. Returns whether
    /// the value changed.
    pub fn set(&mut self, name: &str, value: &SettingValue) -> Result<bool, SettingsError> {
        let before = self.get(name);
        match NODE_SETTINGS.iter().find(|s| s.name == name) {
            Some(spec) => (spec.set)(self, value).map_err(|reason| SettingsError {
                name: name.to_string(),
                value: value.to_string(),
                reason,
            })?,
            None => self.planner.set(name, value).map_err(|mut e| {
                if e.reason.starts_with("unknown setting") {
                    let known: Vec<_> = Self::names().collect();
                    e.reason = format!("unknown setting; known: {}", known.join(", "));
                }
                e
            })?,
        }
        Ok(before != self.get(name))
    }

    /// Every parameter with its current value.
    pub fn values(&self) -> Vec<(&'static str, SettingValue)> {
        Self::names()
            .map(|n| (n, self.get(n).expect("every listed name has a value")))
            .collect()
    }

    /// Every parameter as text (texts unquoted), as the recordings' metadata stores them
    /// and [`SettingValue::parse`] reads them back.
    pub fn parameter_texts(&self) -> BTreeMap<String, String> {
        self.values()
            .into_iter()
            .map(|(n, v)| (n.to_string(), v.to_text()))
            .collect()
    }

    /// The defaults overridden by a scenario's `solver:` mapping, then by `--set NAME=VALUE`
    /// values. Node parameters are accepted (they do not change a plan); unknown names and
    /// invalid values are errors naming them.
    pub fn from_scenario(
        scenario: &Scenario,
        overrides: &[SettingOverride],
    ) -> Result<Self, String> {
        let mut settings = NodeSettings::default();
        for (name, value) in scenario.solver_values() {
            settings
                .set(&name, &value)
                .map_err(|e| format!("solver: {e}"))?;
        }
        settings.apply_overrides(overrides)?;
        Ok(settings)
    }

    /// Applies `--set NAME=VALUE` values, in order.
    pub fn apply_overrides(&mut self, overrides: &[SettingOverride]) -> Result<(), String> {
        for o in overrides {
            self.set(&o.name, &o.value)
                .map_err(|e| format!("--set: {e}"))?;
        }
        Ok(())
    }
}

/// One `--set NAME=VALUE` of the command line, parsed once, where it is read (the
/// command line's parser calls [`FromStr`](std::str::FromStr)): the name and the value
/// as a [`SettingValue`]. Whether the name exists and the value is accepted is
/// [`NodeSettings::set`]'s, when the override is applied.
#[derive(Debug, Clone, PartialEq)]
pub struct SettingOverride {
    pub name: String,
    pub value: SettingValue,
    /// As written, for the records that say which overrides were applied.
    text: String,
}

impl std::str::FromStr for SettingOverride {
    type Err = String;
    fn from_str(text: &str) -> Result<Self, String> {
        let Some((name, value)) = text.split_once('=') else {
            return Err(format!("--set {text}: expected NAME=VALUE"));
        };
        Ok(SettingOverride {
            name: name.trim().to_string(),
            value: SettingValue::parse(value),
            text: text.to_string(),
        })
    }
}

impl std::fmt::Display for SettingOverride {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.text)
    }
}

/// The planner settings of a scenario (its `solver:` keys; node parameters accepted).
pub fn planner_settings(scenario: &Scenario) -> Result<PlannerSettings, String> {
    NodeSettings::from_scenario(scenario, &[]).map(|s| s.planner)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_parameter_round_trips_through_its_text() {
        let mut s = NodeSettings::default();
        s.set("time_step", &SettingValue::Float(0.05)).unwrap();
        s.set("publish_iterations", &SettingValue::Bool(true))
            .unwrap();
        s.set("record_path", &SettingValue::Text("a b.mcap".into()))
            .unwrap();
        s.set("record_max_bytes", &SettingValue::Int(1 << 20))
            .unwrap();
        let texts = s.parameter_texts();
        assert_eq!(texts.len(), NodeSettings::names().count());
        let mut back = NodeSettings::default();
        for (name, text) in &texts {
            back.set(name, &SettingValue::parse(text))
                .unwrap_or_else(|e| panic!("{e}"));
        }
        assert_eq!(back, s);
        assert_eq!(texts["record_max_bytes"], "1048576");
        assert_eq!(texts["time_step"], "0.05");
    }

    #[test]
    fn refusals_name_the_parameter_and_change_nothing() {
        let mut s = NodeSettings::default();
        for (name, bad) in [
            ("replan_rate", SettingValue::Float(-2.0)),
            ("replan_rate", SettingValue::Float(1e-300)),
            ("replan_rate", SettingValue::Float(f64::NAN)),
            ("publish_iterations", SettingValue::Int(1)),
            ("record_max_bytes", SettingValue::Int(-1)),
            ("record_max_bytes", SettingValue::Float(1.5)),
            ("record_max_seconds", SettingValue::Float(f64::INFINITY)),
            ("marker_time", SettingValue::Float(-0.1)),
            ("time_step", SettingValue::Float(-1.0)),
            ("integrator", SettingValue::Text("rk4".into())),
            ("time_stepp", SettingValue::Float(0.1)),
        ] {
            let e = s.set(name, &bad).unwrap_err();
            assert_eq!(e.name, name);
            assert!(e.to_string().contains(name), "{e}");
            assert_eq!(s, NodeSettings::default(), "{name} changed on refusal");
        }
        assert_eq!(s.set("replan_rate", &SettingValue::Int(0)), Ok(true));
        assert_eq!(s.set("replan_rate", &SettingValue::Int(0)), Ok(false));
    }

    #[test]
    fn scenarios_take_node_parameters_and_refuse_unknown_keys() {
        let yaml = |solver: &str| {
            format!("plan: {{plan_id: p, mass: 1.0}}\nstate: {{}}\nsolver: {{{solver}}}\n")
        };
        let s =
            Scenario::parse(&yaml("time_step: 0.05, replan_rate: 5, use_sim_time: true")).unwrap();
        let settings =
            NodeSettings::from_scenario(&s, &["max_iterations=7".parse().unwrap()]).unwrap();
        assert_eq!(settings.planner.time_step, 0.05);
        assert_eq!(settings.planner.max_iterations, 7);
        assert_eq!(settings.replan_rate, 5.0);
        let s = Scenario::parse(&yaml("time_stepp: 0.05")).unwrap();
        let e = NodeSettings::from_scenario(&s, &[]).unwrap_err();
        assert!(
            e.contains("time_stepp") && e.contains("known: time_step"),
            "{e}"
        );
    }
}
