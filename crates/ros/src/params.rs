//! The node's ROS parameters: every [`NodeSettings`] parameter (the planner settings plus
//! the node's own, docs/settings.md), declared with the type its spec gives and
//! validated by the same checks the CLI and scenario files use, so the node refuses the
//! same values with the same reasons.
//!
//! ros2-client has no `--ros-args` parsing, so the node reads a ROS-style parameters
//! YAML itself (`--params-file`), in the format `ros2 launch` and `ros2 run` use:
//!
//! ```yaml
//! centroidal_planner:
//!   ros__parameters:
//!     time_step: 0.02
//! ```

use centroidal_core::model::{SettingKind, SettingValue};
pub use centroidal_session::settings::NodeSettings;
use ros2_client::ParameterValue;
use std::path::Path;

/// A setting value as the ROS parameter of its declared kind.
pub fn to_parameter(value: SettingValue) -> ParameterValue {
    match value {
        SettingValue::Float(v) => ParameterValue::Double(v),
        SettingValue::Int(v) => ParameterValue::Integer(v),
        SettingValue::Bool(v) => ParameterValue::Boolean(v),
        SettingValue::Text(v) => ParameterValue::String(v),
    }
}

/// A ROS parameter value as a setting value, checked against the declared kind (a
/// double parameter takes an integer, as `ros2 param set` users expect).
pub fn from_parameter(name: &str, value: &ParameterValue) -> Result<SettingValue, String> {
    let kind = NodeSettings::parameters()
        .find(|p| p.name == name)
        .map(|p| p.kind);
    let expected = |what: &str| Err(format!("setting {name} = {value:?}: expected {what}"));
    Ok(match (kind, value) {
        (Some(SettingKind::Float), ParameterValue::Double(v)) => SettingValue::Float(*v),
        (Some(SettingKind::Float), ParameterValue::Integer(v)) => SettingValue::Float(*v as f64),
        (Some(SettingKind::Float), _) => return expected("a double"),
        (Some(SettingKind::Int), ParameterValue::Integer(v)) => SettingValue::Int(*v),
        (Some(SettingKind::Int), _) => return expected("an integer"),
        (Some(SettingKind::Bool), ParameterValue::Boolean(v)) => SettingValue::Bool(*v),
        (Some(SettingKind::Bool), _) => return expected("a boolean"),
        (Some(SettingKind::Text), ParameterValue::String(v)) => SettingValue::Text(v.clone()),
        (Some(SettingKind::Text), _) => return expected("a string"),
        // Unknown: let the settings say so, with the known names.
        (None, _) => SettingValue::Text(format!("{value:?}")),
    })
}

/// Every declared parameter with its current value, for the node's declarations.
pub fn declarations(settings: &NodeSettings) -> Vec<(String, ParameterValue)> {
    settings
        .values()
        .into_iter()
        .map(|(n, v)| (n.to_string(), to_parameter(v)))
        .collect()
}

/// Validates and applies one parameter; on error nothing changes and the reason is
/// what the setter (e.g. `ros2 param set`) sees. Returns whether the value changed.
pub fn set_parameter(
    settings: &mut NodeSettings,
    name: &str,
    value: &ParameterValue,
) -> Result<bool, String> {
    let value = from_parameter(name, value)?;
    settings.set(name, &value).map_err(|e| e.to_string())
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
/// them to `settings` (`use_sim_time` included). Sections for `centroidal_planner`, the
/// fully qualified name and the wildcards `/**` and `**` apply, in file order; other
/// nodes' sections are ignored.
pub fn apply_params_file(
    path: &Path,
    fully_qualified_name: &str,
    settings: &mut NodeSettings,
) -> Result<(), String> {
    let name = path.display();
    let text = std::fs::read_to_string(path).map_err(|e| format!("cannot read {name}: {e}"))?;
    apply_params_yaml(&text, fully_qualified_name, settings).map_err(|e| format!("{name}: {e}"))
}

pub fn apply_params_yaml(
    text: &str,
    fully_qualified_name: &str,
    settings: &mut NodeSettings,
) -> Result<(), String> {
    use serde_norway::Value;
    let doc: Value = serde_norway::from_str(text).map_err(|e| e.to_string())?;
    let Value::Mapping(sections) = doc else {
        return Err("expected a mapping of node names to `ros__parameters`".into());
    };
    let base_name = fully_qualified_name
        .rsplit('/')
        .next()
        .unwrap_or(fully_qualified_name);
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
            let declared = settings.get(pname).map(to_parameter);
            if declared.is_none() {
                let known: Vec<_> = NodeSettings::names().collect();
                return Err(format!(
                    "unknown parameter {pname:?}; known: {}",
                    known.join(", ")
                ));
            }
            let value = yaml_parameter(pname, declared.as_ref(), pvalue)?;
            set_parameter(settings, pname, &value)?;
        }
    }
    if !matched {
        return Err(format!(
            "no section for this node (expected `{base_name}:`, `{fully_qualified_name}:` or `/**:`)"
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parameters_validate_with_the_settings_reasons() {
        let mut s = NodeSettings::default();
        let mut set = |name: &str, v: ParameterValue| set_parameter(&mut s, name, &v);
        assert_eq!(set("time_step", ParameterValue::Double(0.05)), Ok(true));
        let e = set("time_step", ParameterValue::Double(-1.0)).unwrap_err();
        assert!(e.contains("time_step") && e.contains("-1"), "{e}");
        assert!(set("integrator", ParameterValue::String("rk4".into())).is_err());
        assert!(set("replan_rate", ParameterValue::Double(-2.0)).is_err());
        assert!(set("publish_iterations", ParameterValue::Integer(1)).is_err());
        assert_eq!(
            set("publish_iterations", ParameterValue::Boolean(true)),
            Ok(true)
        );
        assert_eq!(
            set("publish_iterations", ParameterValue::Boolean(true)),
            Ok(false)
        );
        assert!(set("record_max_bytes", ParameterValue::Double(1.0)).is_err());
        assert_eq!(
            set("record_max_seconds", ParameterValue::Integer(30)),
            Ok(true)
        );
        let e = set("no_such", ParameterValue::Integer(1)).unwrap_err();
        assert!(
            e.contains("no_such") && e.contains("known: time_step"),
            "{e}"
        );
        assert_eq!(s.planner.time_step, 0.05);
        assert_eq!(s.record_max_seconds, 30.0);
        // Every declaration has its spec's type and round-trips through the setter.
        for (name, value) in declarations(&s) {
            set_parameter(&mut s.clone(), &name, &value).unwrap();
        }
        assert_eq!(declarations(&s).len(), NodeSettings::names().count());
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
        apply_params_yaml(yaml, "/centroidal_planner", &mut s).unwrap();
        assert!(!s.use_sim_time);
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
