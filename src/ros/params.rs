//! The node's ROS parameters: every solver setting of INTERFACE.md (validated by
//! [`PlannerSettings::set`], so the node, the CLI and scenario files refuse the same
//! values with the same reasons) plus the node's own settings.
//!
//! ros2-client has no `--ros-args` parsing, so the node reads a ROS-style parameters
//! YAML itself (`--params-file`), in the format `ros2 launch` and `ros2 run` use:
//!
//! ```yaml
//! centroidal_planner:
//!   ros__parameters:
//!     time_step: 0.02
//! ```

use crate::model::settings::SettingValue;
use crate::model::PlannerSettings;
use ros2_client::ParameterValue;
use std::path::Path;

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
}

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
        }
    }
}

pub const DEFAULT_REPLAN_RATE: f64 = 10.0;
/// Above this a "rate limit" would no longer limit anything the solver can keep up with.
pub const MAX_REPLAN_RATE: f64 = 1000.0;

/// The node's own parameter names (after PlannerSettings::NAMES).
/// (Keep in step with `interface::scenario::NODE_ONLY_PARAMETERS`, which a test checks.)
pub const NODE_PARAMETER_NAMES: [&str; 6] = [
    "replan_rate",
    "publish_iterations",
    "record_path",
    "record_max_bytes",
    "record_max_seconds",
    "marker_time",
];

/// The built-in parameter every ROS node has; accepted in a parameters file.
pub const USE_SIM_TIME: &str = "use_sim_time";

impl NodeSettings {
    /// Every declared parameter name.
    pub fn names() -> impl Iterator<Item = &'static str> {
        PlannerSettings::NAMES
            .into_iter()
            .chain(NODE_PARAMETER_NAMES)
    }

    /// A parameter's current value, with the ROS type it is declared with.
    pub fn get(&self, name: &str) -> Option<ParameterValue> {
        Some(match name {
            "replan_rate" => ParameterValue::Double(self.replan_rate),
            "publish_iterations" => ParameterValue::Boolean(self.publish_iterations),
            "record_path" => ParameterValue::String(self.record_path.clone()),
            // ROS integers are signed; the limit is far below i64::MAX in practice.
            "record_max_bytes" => {
                ParameterValue::Integer(i64::try_from(self.record_max_bytes).unwrap_or(i64::MAX))
            }
            "record_max_seconds" => ParameterValue::Double(self.record_max_seconds),
            "marker_time" => ParameterValue::Double(self.marker_time),
            _ => match self.planner.get(name)? {
                SettingValue::Float(v) => ParameterValue::Double(v),
                SettingValue::Int(v) => ParameterValue::Integer(v),
                SettingValue::Text(v) => ParameterValue::String(v),
            },
        })
    }

    /// Every declared parameter with its current value.
    pub fn declarations(&self) -> Vec<(String, ParameterValue)> {
        Self::names()
            .map(|n| {
                (
                    n.to_string(),
                    self.get(n).expect("declared names have values"),
                )
            })
            .collect()
    }

    /// Validates and applies one parameter; on error nothing changes and the reason is
    /// what the setter (e.g. `ros2 param set`) sees. Returns whether the value changed.
    pub fn set(&mut self, name: &str, value: &ParameterValue) -> Result<bool, String> {
        let before = self.get(name);
        match name {
            "replan_rate" => {
                let rate = match value {
                    ParameterValue::Double(v) => *v,
                    ParameterValue::Integer(v) => *v as f64,
                    other => return Err(type_error(name, "a double", other)),
                };
                if !(rate.is_finite() && (0.0..=MAX_REPLAN_RATE).contains(&rate)) {
                    return Err(format!(
                        "replan_rate = {rate}: must be in [0, {MAX_REPLAN_RATE}] per second (0 = only replan on new plans)"
                    ));
                }
                self.replan_rate = rate;
            }
            "publish_iterations" => match value {
                ParameterValue::Boolean(b) => self.publish_iterations = *b,
                other => return Err(type_error(name, "a boolean", other)),
            },
            "record_path" => match value {
                ParameterValue::String(s) => self.record_path = s.clone(),
                other => return Err(type_error(name, "a string", other)),
            },
            "record_max_bytes" => match value {
                ParameterValue::Integer(v) if *v >= 0 => self.record_max_bytes = *v as u64,
                ParameterValue::Integer(v) => {
                    return Err(format!(
                        "record_max_bytes = {v}: must be >= 0 (bytes per file; 0 = no split)"
                    ))
                }
                other => return Err(type_error(name, "an integer", other)),
            },
            "record_max_seconds" => {
                self.record_max_seconds =
                    non_negative_seconds(name, value, "seconds per file; 0 = no split")?
            }
            "marker_time" => {
                self.marker_time =
                    non_negative_seconds(name, value, "seconds from the trajectory's start")?
            }
            _ => {
                let setting = match value {
                    ParameterValue::Double(v) => SettingValue::Float(*v),
                    ParameterValue::Integer(v) => SettingValue::Int(*v),
                    ParameterValue::String(v) => SettingValue::Text(v.clone()),
                    other => {
                        // Let PlannerSettings name the setting (or say it is unknown).
                        SettingValue::Text(format!("{other:?}"))
                    }
                };
                self.planner
                    .set(name, &setting)
                    .map_err(|e| e.to_string())?;
            }
        }
        Ok(before.as_ref() != self.get(name).as_ref())
    }

    /// Every parameter as text, for the recordings' `centroidal` metadata records: the
    /// solver settings as [`planner_parameters`](crate::record::writer::planner_parameters)
    /// writes them (what `centroidal replay` reads back), then the node's own.
    pub fn parameter_texts(&self) -> std::collections::BTreeMap<String, String> {
        let mut texts = crate::record::writer::planner_parameters(&self.planner);
        for name in NODE_PARAMETER_NAMES {
            let text = match self.get(name) {
                Some(ParameterValue::Double(v)) => v.to_string(),
                Some(ParameterValue::Integer(v)) => v.to_string(),
                Some(ParameterValue::Boolean(v)) => v.to_string(),
                Some(ParameterValue::String(v)) => v,
                _ => continue,
            };
            texts.insert(name.to_string(), text);
        }
        texts
    }
}

/// A double (an integer is taken too) that must be finite and >= 0.
fn non_negative_seconds(name: &str, value: &ParameterValue, meaning: &str) -> Result<f64, String> {
    let t = match value {
        ParameterValue::Double(v) => *v,
        ParameterValue::Integer(v) => *v as f64,
        other => return Err(type_error(name, "a double", other)),
    };
    if !(t.is_finite() && t >= 0.0) {
        return Err(format!(
            "{name} = {t}: must be a finite number >= 0 ({meaning})"
        ));
    }
    Ok(t)
}

fn type_error(name: &str, expected: &str, got: &ParameterValue) -> String {
    format!("setting {name} = {got:?}: expected {expected}")
}

/// Converts a YAML scalar of a parameters file to the type `name` is declared with
/// (integers are accepted for doubles, as `ros2 param load` does not).
fn yaml_parameter(
    name: &str,
    declared: Option<&ParameterValue>,
    value: &serde_norway::Value,
) -> Result<ParameterValue, String> {
    use serde_norway::Value;
    let v = match value {
        Value::Bool(b) => ParameterValue::Boolean(*b),
        Value::Number(n) if n.is_i64() => ParameterValue::Integer(n.as_i64().unwrap_or(0)),
        Value::Number(n) => ParameterValue::Double(n.as_f64().unwrap_or(f64::NAN)),
        Value::String(s) => ParameterValue::String(s.clone()),
        other => return Err(format!("parameter {name}: unsupported value {other:?}")),
    };
    Ok(match (declared, v) {
        (Some(ParameterValue::Double(_)), ParameterValue::Integer(i)) => {
            ParameterValue::Double(i as f64)
        }
        (_, v) => v,
    })
}

/// Reads the `ros__parameters` of this node from a ROS 2 parameters YAML and applies
/// them to `settings`. Sections for `centroidal_planner`, the fully qualified name and
/// the wildcards `/**` and `**` apply, in file order; other nodes' sections are ignored.
/// Returns `use_sim_time` if the file sets it.
pub fn apply_params_file(
    path: &Path,
    fully_qualified_name: &str,
    settings: &mut NodeSettings,
) -> Result<Option<bool>, String> {
    let name = path.display();
    let text = std::fs::read_to_string(path).map_err(|e| format!("cannot read {name}: {e}"))?;
    apply_params_yaml(&text, fully_qualified_name, settings).map_err(|e| format!("{name}: {e}"))
}

pub fn apply_params_yaml(
    text: &str,
    fully_qualified_name: &str,
    settings: &mut NodeSettings,
) -> Result<Option<bool>, String> {
    use serde_norway::Value;
    let doc: Value = serde_norway::from_str(text).map_err(|e| e.to_string())?;
    let Value::Mapping(sections) = doc else {
        return Err("expected a mapping of node names to `ros__parameters`".into());
    };
    let base_name = fully_qualified_name
        .rsplit('/')
        .next()
        .unwrap_or(fully_qualified_name);
    let mut use_sim_time = None;
    let mut matched = false;
    for (key, section) in &sections {
        let Some(key) = key.as_str() else { continue };
        // Leniently, the bare node name applies in any namespace.
        let ours = key == "/**"
            || key == "**"
            || key.trim_start_matches('/') == fully_qualified_name.trim_start_matches('/')
            || key == base_name;
        if !ours {
            continue;
        }
        matched = true;
        let Some(params) = section.get("ros__parameters") else {
            return Err(format!("{key}: expected a `ros__parameters` mapping"));
        };
        let Value::Mapping(params) = params else {
            return Err(format!("{key}.ros__parameters: expected a mapping"));
        };
        for (pname, pvalue) in params {
            let Some(pname) = pname.as_str() else {
                return Err(format!(
                    "{key}.ros__parameters: parameter names must be strings"
                ));
            };
            if pname == USE_SIM_TIME {
                match pvalue {
                    Value::Bool(b) => use_sim_time = Some(*b),
                    other => {
                        return Err(format!("{USE_SIM_TIME}: expected a boolean, got {other:?}"))
                    }
                }
                continue;
            }
            let declared = settings.get(pname);
            if declared.is_none() {
                let known: Vec<_> = NodeSettings::names().collect();
                return Err(format!(
                    "unknown parameter {pname:?}; known: {}",
                    known.join(", ")
                ));
            }
            let value = yaml_parameter(pname, declared.as_ref(), pvalue)?;
            settings.set(pname, &value)?;
        }
    }
    if !matched {
        return Err(format!(
            "no section for this node (expected `{base_name}:`, `{fully_qualified_name}:` or `/**:`)"
        ));
    }
    Ok(use_sim_time)
}

#[cfg(test)]
mod tests {
    #[test]
    fn scenarios_accept_every_node_only_parameter() {
        for name in super::NODE_PARAMETER_NAMES
            .iter()
            .chain([&super::USE_SIM_TIME])
        {
            assert!(
                crate::interface::scenario::NODE_ONLY_PARAMETERS.contains(name),
                "{name}"
            );
        }
    }

    use super::*;

    #[test]
    fn parameters_validate_with_the_settings_reasons() {
        let mut s = NodeSettings::default();
        assert_eq!(s.set("time_step", &ParameterValue::Double(0.05)), Ok(true));
        assert_eq!(s.planner.time_step, 0.05);
        let e = s
            .set("time_step", &ParameterValue::Double(-1.0))
            .unwrap_err();
        assert!(e.contains("time_step") && e.contains("> 0"), "{e}");
        assert_eq!(s.planner.time_step, 0.05);
        assert!(s
            .set("integrator", &ParameterValue::String("rk4".into()))
            .is_err());
        assert!(s.set("replan_rate", &ParameterValue::Double(-2.0)).is_err());
        assert!(s
            .set("publish_iterations", &ParameterValue::Integer(1))
            .is_err());
        assert_eq!(
            s.set("publish_iterations", &ParameterValue::Boolean(true)),
            Ok(true)
        );
        assert_eq!(
            s.set("publish_iterations", &ParameterValue::Boolean(true)),
            Ok(false)
        );
        // Every declaration round-trips through `set`.
        for (name, value) in s.declarations() {
            s.clone().set(&name, &value).unwrap();
        }
        assert!(s.set("marker_time", &ParameterValue::Double(-0.1)).is_err());
        assert!(s
            .set("marker_time", &ParameterValue::Double(f64::NAN))
            .is_err());
        assert_eq!(s.set("marker_time", &ParameterValue::Double(0.4)), Ok(true));
        assert!(s
            .set("record_max_bytes", &ParameterValue::Integer(-1))
            .is_err());
        assert!(s
            .set("record_max_bytes", &ParameterValue::Double(1.0))
            .is_err());
        assert_eq!(
            s.set("record_max_bytes", &ParameterValue::Integer(1 << 20)),
            Ok(true)
        );
        assert!(s
            .set("record_max_seconds", &ParameterValue::Double(-1.0))
            .is_err());
        assert!(s
            .set("record_max_seconds", &ParameterValue::Double(f64::INFINITY))
            .is_err());
        assert_eq!(
            s.set("record_max_seconds", &ParameterValue::Integer(30)),
            Ok(true)
        );
        assert_eq!(s.record_max_seconds, 30.0);
        assert_eq!(s.declarations().len(), PlannerSettings::NAMES.len() + 6);
        let texts = s.parameter_texts();
        assert_eq!(texts.len(), s.declarations().len());
        assert_eq!(texts["record_max_bytes"], "1048576");
        assert_eq!(texts["time_step"], "0.05");
    }

    #[test]
    fn params_yaml_applies_our_section_only() {
        let mut s = NodeSettings::default();
        let yaml = "
centroidal_planner:
  ros__parameters:
    time_step: 0.05
    max_iterations: 12
    weight_wrench: 0      # an integer for a double parameter
    integrator: euler
    publish_iterations: true
    use_sim_time: false
other_node:
  ros__parameters:
    time_step: 1.0
";
        let sim = apply_params_yaml(yaml, "/centroidal_planner", &mut s).unwrap();
        assert_eq!(sim, Some(false));
        assert_eq!(s.planner.time_step, 0.05);
        assert_eq!(s.planner.max_iterations, 12);
        assert!(s.publish_iterations);
        let bad = "centroidal_planner:\n  ros__parameters:\n    tolerance: -1.0\n";
        let e = apply_params_yaml(bad, "/centroidal_planner", &mut s).unwrap_err();
        assert!(e.contains("tolerance"), "{e}");
        let unknown = "/**:\n  ros__parameters:\n    time_stepp: 0.1\n";
        assert!(apply_params_yaml(unknown, "/x/centroidal_planner", &mut s)
            .unwrap_err()
            .contains("time_stepp"));
        assert!(apply_params_yaml("a: 1", "/centroidal_planner", &mut s).is_err());
    }
}
