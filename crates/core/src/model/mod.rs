//! The physical model of the paper, free of any I/O: contacts and their contact wrench
//! cones (eqs. 2, 15b), the contact plan with its phases (the hybrid modes of eq. 50),
//! the measured state, and the planner's settings.

pub mod cone;
pub mod contact;
pub mod plan;
pub mod settings;

pub use cone::{contact_wrench_cone, LinearCone};
pub use contact::{Contact, ContactKind};
pub use plan::{CentroidalState, ContactPhase, ContactPlan, FinalCondition, PlanError};
pub use settings::{
    CostQuadrature, DescribedSettings, Integrator, Method, PlannerSettings, QpSolverKind,
    SettingKind, SettingSpec, SettingValue, SettingsError,
};
