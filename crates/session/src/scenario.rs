//! Scenario files: what the node would receive (a `plan:` and a `state:` with the
//! message field names, as `ros2 topic pub` YAML), plus optional `solver:` settings.

use centroidal_core::model::settings::{SettingValue, SettingsError};
use centroidal_core::model::PlanError;
use centroidal_msgs::messages::{CentroidalState, ContactPlan};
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

    /// The `solver:` mapping as setting values, in file order of the keys (sorted).
    /// Which names exist and what they accept is the settings' business
    /// (`centroidal_session::NodeSettings::from_scenario` applies them).
    pub fn solver_values(&self) -> Vec<(String, SettingValue)> {
        self.solver
            .iter()
            .map(|(name, value)| {
                let v = match value {
                    serde_norway::Value::Number(n) if n.is_i64() => {
                        SettingValue::Int(n.as_i64().unwrap_or(0))
                    }
                    serde_norway::Value::Number(n) => {
                        SettingValue::Float(n.as_f64().unwrap_or(f64::NAN))
                    }
                    serde_norway::Value::Bool(b) => SettingValue::Bool(*b),
                    serde_norway::Value::String(t) => SettingValue::Text(t.clone()),
                    other => SettingValue::Text(format!("{other:?}")),
                };
                (name.clone(), v)
            })
            .collect()
    }

    /// The plan and the state validated into the planner's model (INVALID_PLAN errors
    /// name the field and the value), with the scenario's gravity.
    pub fn validate(
        &self,
    ) -> Result<
        (
            centroidal_core::model::ContactPlan,
            centroidal_core::model::CentroidalState,
        ),
        PlanError,
    > {
        let g = self.gravity();
        if !g.iter().all(|v| v.is_finite()) {
            return Err(PlanError::new(
                "gravity",
                format!("{:?}", self.gravity),
                "must be finite",
            ));
        }
        let plan = crate::convert::contact_plan_with_gravity(&self.plan, g)?;
        let state = crate::convert::centroidal_state(&self.state)?;
        Ok((plan, state))
    }

    pub fn gravity(&self) -> nalgebra::Vector3<f64> {
        self.gravity
            .map(nalgebra::Vector3::from)
            .unwrap_or(crate::convert::STANDARD_GRAVITY)
    }
}
