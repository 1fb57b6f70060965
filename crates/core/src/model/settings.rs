//! Solver settings: the ROS parameters of the node and the `solver:` keys of a scenario,
//! with the names, defaults and ranges of docs/settings.md ("Planner settings").

use std::fmt;

/// Discretisation of the affine dynamics (eq. 15a) over one knot interval.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(rename_all = "snake_case")
)]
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
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(rename_all = "snake_case")
)]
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

/// Which QP solver runs the P6 sequence.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(rename_all = "snake_case")
)]
pub enum QpSolverKind {
    /// Clarabel's interior point on the whole sparse KKT system: always available, the
    /// reference.
    Clarabel,
}

impl QpSolverKind {
    pub fn name(&self) -> &'static str {
        match self {
            QpSolverKind::Clarabel => "clarabel",
        }
    }
}

/// How P6 is solved (the `method` setting, docs/settings.md). Both converge to the same point.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(rename_all = "snake_case")
)]
pub enum Method {
    /// The paper's sequence: one QP per linearisation of r x rdot, each solved by
    /// `qp_solver` to its tolerance.
    Sequence,
    /// One primal-dual interior-point run on the true problem, relinearising r x rdot at
    /// every Newton step (Gauss-Newton Hessian); `solve::gauss_newton`.
    GaussNewton,
}

impl Method {
    pub fn name(&self) -> &'static str {
        match self {
            Method::Sequence => "sequence",
            Method::GaussNewton => "gauss_newton",
        }
    }

    /// Iterates (QPs, or Newton steps) per unit of `max_iterations`.
    pub fn steps_per_iteration(&self) -> u32 {
        match self {
            Method::Sequence => 1,
            Method::GaussNewton => NEWTON_STEPS_PER_ITERATION,
        }
    }
}

/// Newton steps of `method: gauss_newton` per unit of `max_iterations` (whose default,
/// 30, bounds the QPs of the sequence): 150 Newton steps by default. Also the stride at
/// which the node publishes its iterates with `publish_iterations`: one trajectory per
/// five Newton steps is about one per QP of the sequence, where every step would put
/// 20-40 trajectories of up to a few hundred kB on the wire for each plan.
pub const NEWTON_STEPS_PER_ITERATION: u32 = 5;

/// The default of `weight_wrench_rate` (alpha_5, SI: per N^2 s), chosen by measurement
/// (README, "Settings"; `cargo bench --bench planner -- wrench_rate`): on the scenarios
/// whose optimum keeps L != 0 it changes the converged angular_momentum_cost by at most
/// 0.03 % against alpha_5 = 0 and cuts the interval-to-interval reversals of the total
/// normal force from 24-47 to 5; 1e-7 leaves 30-35 of them, 1e-5 costs up to 2.5 %.
pub const DEFAULT_WEIGHT_WRENCH_RATE: f64 = 1e-6;

#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields)
)]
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
    /// The quadrature of the cost (beyond the paper's settings; docs/settings.md).
    pub cost_quadrature: CostQuadrature,
    /// Plans whose QP is estimated to need more heap than this (MB) are refused as
    /// INVALID_PLAN before anything is allocated for them (`transcription::budget`).
    pub max_memory_mb: f64,
    /// alpha_5: change of each contact's wrench between consecutive intervals (SI).
    pub weight_wrench_rate: f64,
    /// Wall seconds for one plan; 0 = no limit. At the deadline the best feasible
    /// iterate is the answer (ITERATION_LIMIT).
    pub max_solve_time: f64,
    pub qp_solver: QpSolverKind,
    pub method: Method,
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
            max_memory_mb: DEFAULT_MAX_MEMORY_MB,
            weight_wrench_rate: DEFAULT_WEIGHT_WRENCH_RATE,
            max_solve_time: 0.0,
            qp_solver: QpSolverKind::Clarabel,
            method: Method::GaussNewton,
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
    Bool(bool),
    Text(String),
}

impl fmt::Display for SettingValue {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            SettingValue::Float(v) => write!(f, "{v}"),
            SettingValue::Int(v) => write!(f, "{v}"),
            SettingValue::Bool(v) => write!(f, "{v}"),
            SettingValue::Text(v) => write!(f, "{v:?}"),
        }
    }
}

impl SettingValue {
    /// Parses the text of `--set name=value`: a number or a boolean where it reads as one.
    pub fn parse(text: &str) -> SettingValue {
        let t = text.trim();
        if let Ok(i) = t.parse::<i64>() {
            SettingValue::Int(i)
        } else if let Ok(f) = t.parse::<f64>() {
            SettingValue::Float(f)
        } else if let Ok(b) = t.parse::<bool>() {
            SettingValue::Bool(b)
        } else {
            SettingValue::Text(t.to_string())
        }
    }

    /// The value as plain text, as recordings store it and [`SettingValue::parse`]
    /// reads it back (texts unquoted).
    pub fn to_text(&self) -> String {
        match self {
            SettingValue::Text(t) => t.clone(),
            other => other.to_string(),
        }
    }

    /// A number (an integer is taken for a float).
    pub fn as_float(&self) -> Result<f64, String> {
        match self {
            SettingValue::Float(v) => Ok(*v),
            SettingValue::Int(v) => Ok(*v as f64),
            _ => Err("expected a number".into()),
        }
    }

    /// An integer (a float with no fractional part is taken).
    pub fn as_int(&self) -> Result<i64, String> {
        match self {
            SettingValue::Int(v) => Ok(*v),
            SettingValue::Float(v) if v.fract() == 0.0 && v.is_finite() && v.abs() < 9e15 => {
                Ok(*v as i64)
            }
            _ => Err("expected an integer".into()),
        }
    }

    pub fn as_bool(&self) -> Result<bool, String> {
        match self {
            SettingValue::Bool(v) => Ok(*v),
            _ => Err("expected a boolean".into()),
        }
    }

    pub fn as_text(&self) -> Result<&str, String> {
        match self {
            SettingValue::Text(v) => Ok(v),
            _ => Err("expected a string".into()),
        }
    }
}

/// The type a setting is declared with (the ROS parameter type).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SettingKind {
    Float,
    Int,
    Bool,
    Text,
}

/// One setting of a settings struct `S`: its name, type, documentation, and how to read
/// and validate-and-write it. A settings struct is described by one table of these, from
/// which every outer layer (ROS parameter declarations, scenario `solver:` keys, recorded
/// parameters, `--set`) takes its names: there is no second list to keep in step.
pub struct SettingSpec<S> {
    pub name: &'static str,
    pub kind: SettingKind,
    pub doc: &'static str,
    pub get: fn(&S) -> SettingValue,
    /// Validates and applies; the error is the reason (the caller adds name and value).
    pub set: fn(&mut S, &SettingValue) -> Result<(), String>,
}

/// A settings struct described by a [`SettingSpec`] table.
pub trait DescribedSettings: Sized + 'static {
    fn specs() -> &'static [SettingSpec<Self>];

    fn spec(name: &str) -> Option<&'static SettingSpec<Self>> {
        Self::specs().iter().find(|s| s.name == name)
    }

    /// The current value of a setting by name.
    fn get(&self, name: &str) -> Option<SettingValue> {
        Self::spec(name).map(|s| (s.get)(self))
    }

    /// Validates and applies one setting; on error nothing changes.
    fn set(&mut self, name: &str, value: &SettingValue) -> Result<(), SettingsError> {
        let error = |reason: String| SettingsError {
            name: name.to_string(),
            value: value.to_string(),
            reason,
        };
        let spec = Self::spec(name).ok_or_else(|| {
            let known: Vec<_> = Self::specs().iter().map(|s| s.name).collect();
            error(format!("unknown setting; known: {}", known.join(", ")))
        })?;
        (spec.set)(self, value).map_err(error)
    }
}

/// A finite float in `range` (inclusive), with the reason naming the range.
pub fn float_in(value: &SettingValue, lo: f64, hi: f64, unit: &str) -> Result<f64, String> {
    let v = value.as_float()?;
    if !(v.is_finite() && v >= lo && v <= hi) {
        return Err(format!("must be a finite number in [{lo:e}, {hi:e}]{unit}"));
    }
    Ok(v)
}

/// An integer in `lo..=hi`.
pub fn int_in(value: &SettingValue, lo: i64, hi: i64) -> Result<i64, String> {
    let v = value.as_int()?;
    if !(lo..=hi).contains(&v) {
        return Err(format!("must be an integer in {lo}..={hi}"));
    }
    Ok(v)
}

/// Upper bounds of the weights: far above any useful value, low enough that no product
/// with a time step or a squared metre overflows or swamps the momentum term to noise.
pub const MAX_WEIGHT: f64 = 1e6;

fn weight(value: &SettingValue) -> Result<f64, String> {
    float_in(value, 0.0, MAX_WEIGHT, "")
}

/// One plan's QP may take this much heap by default: a quarter of the 4 GB an onboard
/// computer of a small legged robot has, leaving the rest to the robot's stack. The
/// shipped scenarios need 3 to 60 MB.
pub const DEFAULT_MAX_MEMORY_MB: f64 = 1024.0;

static PLANNER_SETTINGS: [SettingSpec<PlannerSettings>; 15] = [
    SettingSpec {
        name: "time_step",
        kind: SettingKind::Float,
        doc: "knot spacing in s; a phase whose duration is not a multiple gets a shorter last step, so every switching time is a knot",
        get: |s| SettingValue::Float(s.time_step),
        set: |s, v| {
            s.time_step = float_in(v, 1e-4, 10.0, " s")?;
            Ok(())
        },
    },
    SettingSpec {
        name: "integrator",
        kind: SettingKind::Text,
        doc: "exact: zero-order hold on the wrenches, exact in continuous time; euler: the paper's eqs. 20-21",
        get: |s| SettingValue::Text(s.integrator.name().into()),
        set: |s, v| {
            s.integrator = match v.as_text() {
                Ok("exact") => Integrator::Exact,
                Ok("euler") => Integrator::Euler,
                _ => return Err("must be \"exact\" or \"euler\"".into()),
            };
            Ok(())
        },
    },
    SettingSpec {
        name: "max_iterations",
        kind: SettingKind::Int,
        doc: "method sequence: QPs of the P6 sequence at most; method gauss_newton: 5 x this many Newton steps at most",
        get: |s| SettingValue::Int(s.max_iterations as i64),
        set: |s, v| {
            s.max_iterations = int_in(v, 1, 10_000)? as u32;
            Ok(())
        },
    },
    SettingSpec {
        name: "tolerance",
        kind: SettingKind::Float,
        doc: "converged when max over knots of |R_k+1 - R_k| (m) falls below it",
        get: |s| SettingValue::Float(s.tolerance),
        set: |s, v| {
            let t = float_in(v, 0.0, 1.0, " m")?;
            if t <= 0.0 {
                return Err("must be > 0".into());
            }
            s.tolerance = t;
            Ok(())
        },
    },
    SettingSpec {
        name: "weight_com_tracking",
        kind: SettingKind::Float,
        doc: "alpha_1: tracking the previous CoM iterate (SI)",
        get: |s| SettingValue::Float(s.weight_com_tracking),
        set: |s, v| {
            s.weight_com_tracking = weight(v)?;
            Ok(())
        },
    },
    SettingSpec {
        name: "weight_velocity_tracking",
        kind: SettingKind::Float,
        doc: "alpha_2: tracking the previous CoM velocity iterate (SI)",
        get: |s| SettingValue::Float(s.weight_velocity_tracking),
        set: |s, v| {
            s.weight_velocity_tracking = weight(v)?;
            Ok(())
        },
    },
    SettingSpec {
        name: "weight_wrench_tracking",
        kind: SettingKind::Float,
        doc: "alpha_3: tracking the previous wrenches (SI)",
        get: |s| SettingValue::Float(s.weight_wrench_tracking),
        set: |s, v| {
            s.weight_wrench_tracking = weight(v)?;
            Ok(())
        },
    },
    SettingSpec {
        name: "weight_wrench",
        kind: SettingKind::Float,
        doc: "alpha_4: wrench magnitude (SI); changes the optimum",
        get: |s| SettingValue::Float(s.weight_wrench),
        set: |s, v| {
            s.weight_wrench = weight(v)?;
            Ok(())
        },
    },
    SettingSpec {
        name: "max_knots",
        kind: SettingKind::Int,
        doc: "plans needing more knots are refused as INVALID_PLAN before anything is allocated",
        get: |s| SettingValue::Int(s.max_knots as i64),
        set: |s, v| {
            s.max_knots = int_in(v, 2, 10_000_000)? as usize;
            Ok(())
        },
    },
    SettingSpec {
        name: "cost_quadrature",
        kind: SettingKind::Text,
        doc: "knots: the paper's sum_j dt_j |L_j|^2; simpson: also each interval's midpoint under the held wrench",
        get: |s| SettingValue::Text(s.cost_quadrature.name().into()),
        set: |s, v| {
            s.cost_quadrature = match v.as_text() {
                Ok("knots") => CostQuadrature::Knots,
                Ok("simpson") => CostQuadrature::Simpson,
                _ => return Err("must be \"knots\" or \"simpson\"".into()),
            };
            Ok(())
        },
    },
    SettingSpec {
        name: "max_memory_mb",
        kind: SettingKind::Float,
        doc: "plans whose QP is estimated to need more heap (MB) are refused as INVALID_PLAN before anything is allocated",
        get: |s| SettingValue::Float(s.max_memory_mb),
        set: |s, v| {
            s.max_memory_mb = float_in(v, 1.0, 1e7, " MB")?;
            Ok(())
        },
    },
    SettingSpec {
        name: "weight_wrench_rate",
        kind: SettingKind::Float,
        doc: "alpha_5: change of each contact's wrench between consecutive intervals while it stays active (SI, per N^2 s); removes the interval-to-interval force alternation",
        get: |s| SettingValue::Float(s.weight_wrench_rate),
        set: |s, v| {
            s.weight_wrench_rate = weight(v)?;
            Ok(())
        },
    },
    SettingSpec {
        name: "max_solve_time",
        kind: SettingKind::Float,
        doc: "seconds of wall time for one plan, 0 = no limit; at the deadline the best feasible iterate is the answer (ITERATION_LIMIT)",
        get: |s| SettingValue::Float(s.max_solve_time),
        set: |s, v| {
            s.max_solve_time = float_in(v, 0.0, MAX_SOLVE_TIME, " s")?;
            Ok(())
        },
    },
    SettingSpec {
        name: "qp_solver",
        kind: SettingKind::Text,
        doc: "which QP solver runs the P6 sequence: clarabel (the reference)",
        get: |s| SettingValue::Text(s.qp_solver.name().into()),
        set: |s, v| {
            s.qp_solver = match v.as_text() {
                Ok("clarabel") => QpSolverKind::Clarabel,
                _ => return Err("must be \"clarabel\"".into()),
            };
            Ok(())
        },
    },
    SettingSpec {
        name: "method",
        kind: SettingKind::Text,
        doc: "sequence: the paper's P6, one QP per linearisation of r x rdot, solved by qp_solver; gauss_newton: one interior-point run on the true problem, relinearised at every Newton step (max_iterations x 5 Newton steps at most)",
        get: |s| SettingValue::Text(s.method.name().into()),
        set: |s, v| {
            s.method = match v.as_text() {
                Ok("sequence") => Method::Sequence,
                Ok("gauss_newton") => Method::GaussNewton,
                _ => return Err("must be \"sequence\" or \"gauss_newton\"".into()),
            };
            Ok(())
        },
    },
];

/// Upper bound of `max_solve_time`: a day; more is a typo, and 0 says "no limit".
pub const MAX_SOLVE_TIME: f64 = 86_400.0;

impl DescribedSettings for PlannerSettings {
    fn specs() -> &'static [SettingSpec<Self>] {
        &PLANNER_SETTINGS
    }
}

impl PlannerSettings {
    /// The largest iterate index (`Iterate::iteration`) the method may reach:
    /// `max_iterations` QPs, or `max_iterations` x [`NEWTON_STEPS_PER_ITERATION`]
    /// Newton steps.
    pub fn iterate_limit(&self) -> u32 {
        self.max_iterations
            .saturating_mul(self.method.steps_per_iteration())
    }

    /// Every setting name, in the order of the table (and of docs/settings.md).
    pub fn names() -> impl Iterator<Item = &'static str> {
        PLANNER_SETTINGS.iter().map(|s| s.name)
    }

    /// The current value of a setting by name.
    pub fn get(&self, name: &str) -> Option<SettingValue> {
        DescribedSettings::get(self, name)
    }

    /// Validates and applies one setting; on error nothing changes.
    pub fn set(&mut self, name: &str, value: &SettingValue) -> Result<(), SettingsError> {
        DescribedSettings::set(self, name, value)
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
        for name in PlannerSettings::names() {
            let v = s.get(name).unwrap();
            s.clone().set(name, &v).unwrap();
        }
    }
}
