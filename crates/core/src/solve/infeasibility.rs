//! Explains an infeasible plan from the solver's Farkas certificate: the dual ray z
//! with A' z = 0 and b' z < 0 is supported on a set of constraints that cannot hold
//! together, so the groups that carry most of |z| are the ones to change.

use crate::model::ContactPlan;
use crate::transcription::{GroupKind, TranscribedProblem};
use std::collections::BTreeMap;

/// A constraint group named for a person, with its share of the certificate.
#[derive(Debug, Clone, PartialEq)]
pub struct Culprit {
    pub description: String,
    pub share: f64,
}

pub fn describe(kind: GroupKind, phase: Option<usize>, plan: &ContactPlan) -> String {
    let name = |c: usize| plan.contacts.get(c).map(|c| c.name.as_str()).unwrap_or("?");
    let in_phase = phase.map(|p| format!(" in phase {p}")).unwrap_or_default();
    match kind {
        GroupKind::InitialState => "the initial state".to_string(),
        GroupKind::Dynamics => format!("the dynamics{in_phase}"),
        GroupKind::ContactWrenchCone(c) => format!("the wrench cone of '{}'{in_phase}", name(c)),
        GroupKind::FinalRest => format!(
            "the final rest condition (static balance on the contacts of phase {})",
            phase.unwrap_or(0)
        ),
        GroupKind::FinalCom => "the final CoM position (FINAL_FIXED)".to_string(),
        GroupKind::StaticWrenchCone(c) => format!("the static final wrench cone of '{}'", name(c)),
        GroupKind::ComBox => format!("the CoM box{in_phase}"),
    }
}

/// Groups ranked by their share of sum |z|, those above 5% (at least one).
pub fn culprits(problem: &TranscribedProblem, plan: &ContactPlan, z: &[f64]) -> Vec<Culprit> {
    let mut weight: BTreeMap<(GroupKind, Option<usize>), f64> = BTreeMap::new();
    let mut total = 0.0;
    for g in &problem.groups {
        let w: f64 = z[g.rows.clone()]
            .iter()
            .map(|v| v.abs())
            .filter(|v| v.is_finite())
            .sum();
        // Dynamics rows carry the certificate through time to the constraints that
        // conflict; they are the link, not the cause, so they are not ranked.
        if g.kind == GroupKind::Dynamics {
            continue;
        }
        *weight.entry((g.kind, g.phase)).or_default() += w;
        total += w;
    }
    let mut ranked: Vec<_> = weight.into_iter().filter(|(_, w)| *w > 0.0).collect();
    ranked.sort_by(|a, b| b.1.total_cmp(&a.1));
    let mut out: Vec<Culprit> = ranked
        .iter()
        .filter(|(_, w)| *w / total >= 0.05)
        .take(6)
        .map(|((kind, phase), w)| Culprit {
            description: describe(*kind, *phase, plan),
            share: w / total,
        })
        .collect();
    if out.is_empty() {
        if let Some(((kind, phase), w)) = ranked.first() {
            out.push(Culprit {
                description: describe(*kind, *phase, plan),
                share: w / total.max(f64::MIN_POSITIVE),
            });
        }
    }
    out
}

pub fn message(culprits: &[Culprit]) -> String {
    if culprits.is_empty() {
        return "the constraints admit no trajectory".to_string();
    }
    let parts: Vec<String> = culprits
        .iter()
        .map(|c| format!("{} ({:.0}%)", c.description, 100.0 * c.share))
        .collect();
    format!(
        "no dynamically feasible trajectory; the conflict involves {}",
        parts.join(", ")
    )
}
