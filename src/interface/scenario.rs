//! Scenario files: what the node would receive (a `plan:` and a `state:` with the
//! message field names, as `ros2 topic pub` YAML), plus optional `solver:` settings.

use super::messages::{CentroidalState, ContactPlan};
use crate::model::settings::{PlannerSettings, SettingValue, SettingsError};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;

#[derive(Debug, Clone, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    pub plan: ContactPlan,
    pub state: CentroidalState,
    /// Solver settings by their ROS parameter names.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub solver: BTreeMap<String, serde_norway::Value>,
    /// Extension: gravity in the world frame, default (0, 0, -9.81).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gravity: Option<[f64; 3]>,
}

/// ROS parameters of the node that a scenario's `solver:` mapping may carry (it has
/// the node's parameter names) but that do not change a plan.
pub const NODE_ONLY_PARAMETERS: [&str; 7] = [
    "replan_rate",
    "publish_iterations",
    "record_path",
    "record_max_bytes",
    "record_max_seconds",
    "marker_time",
    "use_sim_time",
];

#[derive(Debug)]
pub enum ScenarioError {
    Io(String, std::io::Error),
    Yaml(String, serde_norway::Error),
    Setting(SettingsError),
}

impl std::fmt::Display for ScenarioError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ScenarioError::Io(p, e) => write!(f, "cannot read {p}: {e}"),
            ScenarioError::Yaml(p, e) => write!(f, "{p}: {e}"),
            ScenarioError::Setting(e) => write!(f, "solver: {e}"),
        }
    }
}

impl std::error::Error for ScenarioError {}

impl Scenario {
    pub fn load(path: &Path) -> Result<Scenario, ScenarioError> {
        let name = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| ScenarioError::Io(name.clone(), e))?;
        Self::parse(&text).map_err(|e| match e {
            ScenarioError::Yaml(_, e) => ScenarioError::Yaml(name, e),
            other => other,
        })
    }

    pub fn parse(text: &str) -> Result<Scenario, ScenarioError> {
        serde_norway::from_str(text).map_err(|e| ScenarioError::Yaml("scenario".into(), e))
    }

    /// The defaults overridden by the scenario's `solver:` mapping. Keys that are
    /// parameters of the node but not of a plan ([`NODE_ONLY_PARAMETERS`]) are accepted
    /// and left to the node; [`Scenario::node_only_settings`] lists them.
    pub fn settings(&self) -> Result<PlannerSettings, ScenarioError> {
        let mut s = PlannerSettings::default();
        for (name, value) in &self.solver {
            if NODE_ONLY_PARAMETERS.contains(&name.as_str()) {
                continue;
            }
            let v = match value {
                serde_norway::Value::Number(n) if n.is_i64() => {
                    SettingValue::Int(n.as_i64().unwrap())
                }
                serde_norway::Value::Number(n) => {
                    SettingValue::Float(n.as_f64().unwrap_or(f64::NAN))
                }
                serde_norway::Value::String(t) => SettingValue::Text(t.clone()),
                other => SettingValue::Text(format!("{other:?}")),
            };
            s.set(name, &v).map_err(ScenarioError::Setting)?;
        }
        Ok(s)
    }

    /// The `solver:` keys that only the node uses.
    pub fn node_only_settings(&self) -> Vec<&str> {
        self.solver
            .keys()
            .map(|k| k.as_str())
            .filter(|k| NODE_ONLY_PARAMETERS.contains(k))
            .collect()
    }

    pub fn gravity(&self) -> nalgebra::Vector3<f64> {
        self.gravity
            .map(nalgebra::Vector3::from)
            .unwrap_or(super::convert::STANDARD_GRAVITY)
    }
}
