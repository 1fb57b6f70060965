//! Placeholder replaced by the plotting module.
use crate::model::ContactPlan;
use crate::solve::PlanResult;
use std::path::{Path, PathBuf};

pub fn write_plots(
    dir: &Path,
    _plan: &ContactPlan,
    _result: &PlanResult,
) -> std::io::Result<Vec<PathBuf>> {
    std::fs::create_dir_all(dir)?;
    Ok(vec![])
}
