//! Solver settings: the ROS parameters of the node and the `solver:` keys of a scenario,
//! with the names and defaults of INTERFACE.md.

use std::fmt;

/// Discretisation of the affine dynamics (eq. 15a) over one knot interval.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Integrator {
    /// Zero-order hold on the wrenches: exact in continuous time.
    Exact,
    /// The paper's forward Euler (eqs. 20-21).
    Euler,
}

impl Integrator {
    pub fn name(&self) -> &'static str {
        match self {
            Integrator::Exact => "exact",
            Integrator::Euler => "euler",
        }
    }
}

/// How the integral of |L|^2 (eq. 30) is discretised in the P6 cost.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CostQuadrature {
    /// The paper's sum over knots, sum_j dt_j |L_j|^2 (also the reported cost).
    Knots,
    /// Simpson's rule on every interval, with the midpoint state under the held wrench:
    /// penalises momentum created between knots (wrenches alternating from one interval
    /// to the next), at the price of a denser cost matrix.
    Simpson,
}

impl CostQuadrature {
    pub fn name(&self) -> &'static str {
        match self {
            CostQuadrature::Knots => "knots",
            CostQuadrature::Simpson => "simpson",
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct PlannerSettings {
    pub time_step: f64,
    pub integrator: Integrator,
    pub max_iterations: u32,
    pub tolerance: f64,
    /// alpha_1
    pub weight_com_tracking: f64,
    /// alpha_2
    pub weight_velocity_tracking: f64,
    /// alpha_3
    pub weight_wrench_tracking: f64,
    /// alpha_4
    pub weight_wrench: f64,
    /// Plans needing more knots are refused before anything is allocated for them. The
    /// planner's heap peaks near 36 kB per knot (`cargo bench --bench planner -- sweep`),
    /// so the default bounds what one plan from a peer can take at about 180 MB.
    pub max_knots: usize,
    /// Extension of INTERFACE.md: the quadrature of the cost.
    pub cost_quadrature: CostQuadrature,
}

impl Default for PlannerSettings {
    fn default() -> Self {
        PlannerSettings {
            time_step: 0.02,
            integrator: Integrator::Exact,
            max_iterations: 30,
            tolerance: 1e-4,
            weight_com_tracking: 1e-3,
            weight_velocity_tracking: 1e-3,
            weight_wrench_tracking: 0.0,
            weight_wrench: 0.0,
            max_knots: 5_000,
            cost_quadrature: CostQuadrature::Knots,
        }
    }
}

/// A setting refused, with the name and the value.
#[derive(Debug, Clone, PartialEq)]
pub struct SettingsError {
    pub name: String,
    pub value: String,
    pub reason: String,
}

impl fmt::Display for SettingsError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "setting {} = {}: {}", self.name, self.value, self.reason)
    }
}

impl std::error::Error for SettingsError {}

/// A setting's value, independent of where it came from (YAML, `--set`, a ROS parameter).
#[derive(Debug, Clone, PartialEq)]
pub enum SettingValue {
    Float(f64),
    Int(i64),
    Text(String),
}

impl fmt::Display for SettingValue {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            SettingValue::Float(v) => write!(f, "{v}"),
            SettingValue::Int(v) => write!(f, "{v}"),
            SettingValue::Text(v) => write!(f, "{v:?}"),
        }
    }
}

impl SettingValue {
    /// Parses the text of `--set name=value`: a number where it reads as one.
    pub fn parse(text: &str) -> SettingValue {
        let t = text.trim();
        if let Ok(i) = t.parse::<i64>() {
            SettingValue::Int(i)
        } else if let Ok(f) = t.parse::<f64>() {
            SettingValue::Float(f)
        } else {
            SettingValue::Text(t.to_string())
        }
    }
}

impl PlannerSettings {
    /// Every setting name, in the order of INTERFACE.md.
    pub const NAMES: [&'static str; 10] = [
        "time_step",
        "integrator",
        "max_iterations",
        "tolerance",
        "weight_com_tracking",
        "weight_velocity_tracking",
        "weight_wrench_tracking",
        "weight_wrench",
        "max_knots",
        "cost_quadrature",
    ];

    /// The current value of a setting by name.
    pub fn get(&self, name: &str) -> Option<SettingValue> {
        Some(match name {
            "time_step" => SettingValue::Float(self.time_step),
            "integrator" => SettingValue::Text(self.integrator.name().into()),
            "max_iterations" => SettingValue::Int(self.max_iterations as i64),
            "tolerance" => SettingValue::Float(self.tolerance),
            "weight_com_tracking" => SettingValue::Float(self.weight_com_tracking),
            "weight_velocity_tracking" => SettingValue::Float(self.weight_velocity_tracking),
            "weight_wrench_tracking" => SettingValue::Float(self.weight_wrench_tracking),
            "weight_wrench" => SettingValue::Float(self.weight_wrench),
            "max_knots" => SettingValue::Int(self.max_knots as i64),
            "cost_quadrature" => SettingValue::Text(self.cost_quadrature.name().into()),
            _ => return None,
        })
    }

    /// Validates and applies one setting; on error nothing changes.
    pub fn set(&mut self, name: &str, value: &SettingValue) -> Result<(), SettingsError> {
        let err = |reason: &str| SettingsError {
            name: name.to_string(),
            value: value.to_string(),
            reason: reason.to_string(),
        };
        let float = || match value {
            SettingValue::Float(v) => Ok(*v),
            SettingValue::Int(v) => Ok(*v as f64),
            SettingValue::Text(_) => Err(err("expected a number")),
        };
        let int = || match value {
            SettingValue::Int(v) => Ok(*v),
            SettingValue::Float(v) if v.fract() == 0.0 && v.is_finite() => Ok(*v as i64),
            _ => Err(err("expected an integer")),
        };
        match name {
            "time_step" => {
                let v = float()?;
                if !(v.is_finite() && v > 0.0) {
                    return Err(err("must be a finite number > 0"));
                }
                if v < 1e-4 {
                    return Err(err("must be at least 1e-4 s"));
                }
                self.time_step = v;
            }
            "integrator" => {
                self.integrator = match value {
                    SettingValue::Text(t) if t == "exact" => Integrator::Exact,
                    SettingValue::Text(t) if t == "euler" => Integrator::Euler,
                    _ => return Err(err("must be \"exact\" or \"euler\"")),
                }
            }
            "cost_quadrature" => {
                self.cost_quadrature = match value {
                    SettingValue::Text(t) if t == "knots" => CostQuadrature::Knots,
                    SettingValue::Text(t) if t == "simpson" => CostQuadrature::Simpson,
                    _ => return Err(err("must be \"knots\" or \"simpson\"")),
                }
            }
            "max_iterations" => {
                let v = int()?;
                if !(1..=10_000).contains(&v) {
                    return Err(err("must be an integer in 1..=10000"));
                }
                self.max_iterations = v as u32;
            }
            "tolerance" => {
                let v = float()?;
                if !(v.is_finite() && v > 0.0) {
                    return Err(err("must be a finite number > 0"));
                }
                self.tolerance = v;
            }
            "weight_com_tracking"
            | "weight_velocity_tracking"
            | "weight_wrench_tracking"
            | "weight_wrench" => {
                let v = float()?;
                if !(v.is_finite() && v >= 0.0) {
                    return Err(err("must be a finite number >= 0"));
                }
                match name {
                    "weight_com_tracking" => self.weight_com_tracking = v,
                    "weight_velocity_tracking" => self.weight_velocity_tracking = v,
                    "weight_wrench_tracking" => self.weight_wrench_tracking = v,
                    _ => self.weight_wrench = v,
                }
            }
            "max_knots" => {
                let v = int()?;
                if !(2..=10_000_000).contains(&v) {
                    return Err(err("must be an integer in 2..=10000000"));
                }
                self.max_knots = v as usize;
            }
            _ => {
                return Err(SettingsError {
                    name: name.to_string(),
                    value: value.to_string(),
                    reason: format!("unknown setting; known: {}", Self::NAMES.join(", ")),
                })
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn set_validates_and_names_the_setting() {
        let mut s = PlannerSettings::default();
        s.set("time_step", &SettingValue::parse("0.01")).unwrap();
        assert_eq!(s.time_step, 0.01);
        let e = s.set("time_step", &SettingValue::parse("-1")).unwrap_err();
        assert_eq!(e.name, "time_step");
        assert_eq!(s.time_step, 0.01);
        s.set("integrator", &SettingValue::parse("euler")).unwrap();
        assert_eq!(s.integrator, Integrator::Euler);
        assert!(s.set("integrator", &SettingValue::parse("rk4")).is_err());
        assert!(s.set("no_such", &SettingValue::Int(1)).is_err());
        for name in PlannerSettings::NAMES {
            let v = s.get(name).unwrap();
            s.clone().set(name, &v).unwrap();
        }
    }
}
