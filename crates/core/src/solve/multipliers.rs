//! The interior point's inequality multipliers, labelled so that a replan can start
//! from them (issue: warm starts with the multipliers, not only the trajectory).
//!
//! A replan of the remaining plan has other rows than the solve it starts from: its
//! knots start later and its first phase can have a shorter first step. What both share
//! is what a row stands for: its group (the cone of contact c, the CoM box, a static
//! final cone), the time of its knot and its place among that group's rows at that knot
//! (a contact's cone has the same rows at every knot it is active). The multipliers are
//! kept by that label and read back at the replan's knots shifted by the time offset.
//!
//! A primal warm start alone does not save Newton steps: the slacks and multipliers
//! start far inside the cone (`GaussNewtonOptions::initial_slack`), and the interior
//! point walks back to the boundary as from the cubic (measured on the shipped
//! scenarios, `examples/gn_trace.rs WARM=0.3`: 10 -> 9, 34 -> 36, 7 -> 7, 31 -> 28,
//! 28 -> 31 Newton steps cold -> warm).

use crate::transcription::constraint_set::GroupKind;
use crate::transcription::TranscribedProblem;
use std::collections::BTreeMap;

/// What one inequality row stands for: its group, its knot, its place among the
/// group's rows at that knot.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct RowLabel {
    pub kind: GroupKind,
    pub knot: usize,
    pub ordinal: usize,
}

/// Labels of the problem's inequality rows, in order. A row's knot is that of its
/// first column (every cone and box row lies within one knot's variables).
pub(crate) fn inequality_labels(problem: &TranscribedProblem) -> Vec<RowLabel> {
    let (n_eq, m) = (problem.n_eq, problem.n_ineq);
    let layout = &problem.layout;
    let mut col_knot = vec![0usize; problem.n_vars()];
    for j in 0..layout.knots {
        let s = layout.state(j);
        col_knot[s..s + crate::transcription::layout::STATE_DIM].fill(j);
        let (w0, w1) = (
            layout.wrench_block_start(j),
            layout.wrench_block_start(j + 1),
        );
        col_knot[w0..w1].fill(j);
    }
    let a = &problem.a;
    let mut knot = vec![usize::MAX; m];
    for (col, &j) in col_knot.iter().enumerate().take(a.n) {
        for k in a.colptr[col]..a.colptr[col + 1] {
            let row = a.rowval[k];
            if row >= n_eq && knot[row - n_eq] == usize::MAX {
                knot[row - n_eq] = j;
            }
        }
    }
    let mut kind = vec![GroupKind::ComBox; m];
    for g in &problem.groups {
        if g.rows.start >= n_eq {
            kind[g.rows.start - n_eq..g.rows.end - n_eq].fill(g.kind);
        }
    }
    let mut labels = Vec::with_capacity(m);
    let mut run_start = 0;
    for i in 0..m {
        if i > 0 && (kind[i] != kind[i - 1] || knot[i] != knot[i - 1]) {
            run_start = i;
        }
        labels.push(RowLabel {
            kind: kind[i],
            knot: knot[i],
            ordinal: i - run_start,
        });
    }
    labels
}

/// The multipliers z of a solve's inequality rows by group and knot time: what a replan
/// starts from ([`crate::solve::Planner::warm_start_multipliers`]).
///
/// With the `serde` feature its groups are stored as a list of `[group, knots]` pairs
/// (a group such as `{"contact_wrench_cone": 1}` cannot be a JSON key), and reading one
/// back refuses a group listed twice and knots out of time order.
#[derive(Debug, Clone, Default, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields)
)]
pub struct ConeMultipliers {
    /// Per group: its knots in time order, each with the multipliers of its rows
    /// there (scaled units, as the interior point has them).
    #[cfg_attr(feature = "serde", serde(with = "groups_as_pairs"))]
    groups: BTreeMap<GroupKind, Vec<(f64, Vec<f64>)>>,
    /// Half the smallest knot spacing: how far a replan's knot time may be from a
    /// recorded one and still read it.
    time_tolerance: f64,
}

impl ConeMultipliers {
    pub(crate) fn new(problem: &TranscribedProblem, labels: &[RowLabel], z: &[f64]) -> Self {
        let times = &problem.schedule.times;
        let mut groups: BTreeMap<GroupKind, Vec<(f64, Vec<f64>)>> = BTreeMap::new();
        for (label, &zi) in labels.iter().zip(z) {
            let Some(&t) = times.get(label.knot) else {
                continue;
            };
            let knots = groups.entry(label.kind).or_default();
            match knots.last_mut() {
                Some((last_t, values)) if *last_t == t && values.len() == label.ordinal => {
                    values.push(zi)
                }
                _ if label.ordinal == 0 => knots.push((t, vec![zi])),
                // A row out of its run's order (not produced by `inequality_labels`).
                _ => {}
            }
        }
        for knots in groups.values_mut() {
            knots.sort_by(|a, b| a.0.total_cmp(&b.0));
        }
        let spacing = times
            .windows(2)
            .map(|w| w[1] - w[0])
            .fold(f64::INFINITY, f64::min);
        ConeMultipliers {
            groups,
            time_tolerance: if spacing.is_finite() {
                0.5 * spacing
            } else {
                0.0
            },
        }
    }

    /// The multiplier recorded for the row `label` of a problem whose knot `label.knot`
    /// is at `time` (already shifted to the recorded solve's clock): None where no
    /// recorded knot of the same group is within the tolerance or it has fewer rows.
    pub(crate) fn at(&self, label: &RowLabel, time: f64) -> Option<f64> {
        let knots = self.groups.get(&label.kind)?;
        let i = knots.partition_point(|(t, _)| *t < time);
        let nearest = [i.checked_sub(1), Some(i)]
            .into_iter()
            .flatten()
            .filter_map(|k| knots.get(k))
            .min_by(|a, b| (a.0 - time).abs().total_cmp(&(b.0 - time).abs()))?;
        if (nearest.0 - time).abs() > self.time_tolerance + 1e-9 {
            return None;
        }
        nearest.1.get(label.ordinal).copied()
    }

    /// Rows recorded.
    pub fn len(&self) -> usize {
        self.groups
            .values()
            .flat_map(|k| k.iter().map(|(_, v)| v.len()))
            .sum()
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// [`ConeMultipliers::groups`] as a sequence of (group, knots) pairs.
#[cfg(feature = "serde")]
mod groups_as_pairs {
    use super::GroupKind;
    use serde::de::Error;
    use serde::{Deserialize, Deserializer, Serializer};
    use std::collections::BTreeMap;

    type Knots = Vec<(f64, Vec<f64>)>;

    pub fn serialize<S: Serializer>(
        groups: &BTreeMap<GroupKind, Knots>,
        serializer: S,
    ) -> Result<S::Ok, S::Error> {
        serializer.collect_seq(groups.iter())
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(
        deserializer: D,
    ) -> Result<BTreeMap<GroupKind, Knots>, D::Error> {
        let pairs = Vec::<(GroupKind, Knots)>::deserialize(deserializer)?;
        let mut groups = BTreeMap::new();
        for (kind, knots) in pairs {
            if !knots.windows(2).all(|w| w[0].0 <= w[1].0) {
                return Err(D::Error::custom(format!(
                    "the knots of group {kind:?} are not in time order"
                )));
            }
            if groups.insert(kind, knots).is_some() {
                return Err(D::Error::custom(format!("group {kind:?} is listed twice")));
            }
        }
        Ok(groups)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::PlannerSettings;

    /// Every cone row is read back at its own knot, and one knot later it reads the row
    /// of the same place in the same cone at the next knot (the rows' own numbering,
    /// recorded here as the multipliers, says which row was read).
    #[test]
    fn rows_are_read_back_by_group_time_and_place() {
        let (plan, state) = crate::test_plans::jump();
        let problem = TranscribedProblem::new(&plan, &state, &PlannerSettings::default()).unwrap();
        let labels = inequality_labels(&problem);
        assert_eq!(labels.len(), problem.n_ineq);
        let z: Vec<f64> = (0..labels.len()).map(|i| i as f64).collect();
        let recorded = ConeMultipliers::new(&problem, &labels, &z);
        assert_eq!(recorded.len(), labels.len());
        let times = &problem.schedule.times;
        let mut shifted = 0;
        for (i, label) in labels.iter().enumerate() {
            assert!(label.knot < problem.layout.knots, "row {i}");
            assert_eq!(recorded.at(label, times[label.knot]), Some(i as f64));
            let Some(&t_next) = times.get(label.knot + 1) else {
                continue;
            };
            // The row with the same group and place one knot later, found directly.
            let expected = labels
                .iter()
                .position(|l| {
                    l.kind == label.kind && l.knot == label.knot + 1 && l.ordinal == label.ordinal
                })
                .map(|k| k as f64);
            let read = recorded.at(label, t_next);
            if matches!(label.kind, GroupKind::ContactWrenchCone(_)) && expected.is_some() {
                shifted += 1;
            }
            assert_eq!(read, expected, "row {i} ({label:?}) one knot later");
        }
        assert!(shifted > 100, "{shifted} cone rows compared one knot later");
        // Halfway between knots is beyond the tolerance only past the last knot.
        let last = labels.last().unwrap();
        assert_eq!(recorded.at(last, times[last.knot] + 1.0), None);
    }
}
