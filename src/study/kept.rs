//! A study's members kept after its statistics, to be paired again with another study's
//! members: the report compares laws whose members it has already run (the same members of
//! the same specs give the same bits, SPEC 6.1), instead of running them again.

use std::sync::atomic::AtomicBool;

use super::plan::{self, Executor};
use super::{EnsemblePlan, EnsembleReport, Layout, MemberRun, Metric, Statistics};
use crate::sim::{Spec, Status};

/// The members of a finished study: each member's runs of every variant, with the shape
/// (metrics and band grid) they were reduced on.
#[derive(Debug, Clone)]
pub struct Members {
    metrics: Vec<(Metric, Option<usize>)>,
    grid: Vec<u64>,
    variants: usize,
    runs: Vec<Option<Vec<MemberRun>>>,
}

impl Members {
    /// `metric` (its first channel for a per-channel metric) of variant `variant` (its index:
    /// 0 is `base`, then the `compare` entries) for each member; None where a member did not
    /// finish or has no value.
    pub fn metric(&self, variant: usize, metric: Metric) -> Vec<Option<f64>> {
        let Some(at) = self.metrics.iter().position(|m| m.0 == metric) else {
            return vec![None; self.runs.len()];
        };
        self.runs
            .iter()
            .map(|runs| runs.as_ref()?.get(variant)?.metrics[at])
            .collect()
    }
}

/// [`super::run`], keeping the members.
pub fn run_keeping(
    spec: &Spec,
    threads: usize,
    on_progress: &(dyn Fn(usize, &Statistics) + Sync),
    cancel: &AtomicBool,
) -> (EnsembleReport, Members) {
    let plan = EnsemblePlan::new(spec);
    let ran = plan::InProcess { threads, cancel }.execute(&plan, &|results, done| {
        on_progress(done, &plan.statistics(results, false))
    });
    let report = EnsembleReport {
        status: if ran.complete {
            Status::Completed
        } else {
            Status::Cancelled
        },
        statistics: plan.statistics(&ran.results, true),
    };
    let members = Members {
        metrics: plan.layout.metrics.clone(),
        grid: plan.layout.grid.clone(),
        variants: plan.layout.variants.len(),
        runs: ran.results,
    };
    (report, members)
}

/// The statistics (without bands) that [`super::run`] gives the comparison `spec`, from
/// members already run: variant v of `spec` is variant `parts[v].1` of `parts[v].0`,
/// member by member, so each part must have run the spec of that variant with the same
/// members. None when the parts do not fit `spec` (one part a variant, as many members, the
/// same metrics and band grid); a member that one part lacks is left out, as a cancelled
/// member is.
pub fn pair(spec: &Spec, parts: &[(&Members, usize)]) -> Option<Statistics> {
    let layout = Layout::new(spec);
    let fits = parts.len() == layout.variants.len()
        && parts.iter().all(|(members, variant)| {
            *variant < members.variants
                && members.runs.len() == layout.runs
                && members.metrics == layout.metrics
                && members.grid == layout.grid
        });
    if !fits {
        return None;
    }
    let runs: Vec<Option<Vec<MemberRun>>> = (0..layout.runs)
        .map(|k| {
            parts
                .iter()
                .map(|(members, variant)| Some(members.runs[k].as_ref()?[*variant].clone()))
                .collect()
        })
        .collect();
    Some(super::statistics(&layout, &runs, false))
}

#[cfg(test)]
mod tests {
    use std::sync::atomic::AtomicBool;

    use serde_json::{json, Value};

    use super::{pair, run_keeping};
    use crate::sim::{self, Limits};
    use crate::study::{member_spec, Metric};

    fn prepare(overrides: Value) -> sim::Spec {
        let body = json!({"preset": "example1", "overrides": overrides});
        sim::prepare(&body, &Limits::default()).unwrap().0
    }

    /// A comparison's statistics from its variants' own ensembles, paired member by member,
    /// are the comparison's own, exactly; the kept metrics are the members' run alone; parts
    /// that do not fit give None.
    #[test]
    fn paired_members_give_the_comparisons_own_statistics() {
        let other = json!({"beta": 1.0, "lambda": [7.5, 5.0]});
        let ensemble = json!({"runs": 5, "seed": 3});
        let comparison = prepare(json!({"sim": {"t_end": 1.0}, "ensemble": ensemble,
            "compare": [{"name": "other", "overrides": {"controller": other}}]}));
        let base = prepare(json!({"sim": {"t_end": 1.0}, "ensemble": ensemble}));
        let alone = prepare(json!({"sim": {"t_end": 1.0}, "ensemble": ensemble,
            "controller": other}));
        let cancel = AtomicBool::new(false);
        let quiet = |_: usize, _: &crate::study::Statistics| {};
        let mut direct = crate::study::run(&comparison, 2, &quiet, &cancel).statistics;
        direct.bands = None;
        let (_, base_members) = run_keeping(&base, 2, &quiet, &cancel);
        let (_, other_members) = run_keeping(&alone, 1, &quiet, &cancel);
        let paired = pair(&comparison, &[(&base_members, 0), (&other_members, 0)]).unwrap();
        assert_eq!(
            serde_json::to_value(&paired).unwrap(),
            serde_json::to_value(&direct).unwrap()
        );
        assert!(!paired.differences.is_empty());
        // The kept output index of each member is its run alone.
        let kept = other_members.metric(0, Metric::OutputIndex);
        for (k, value) in kept.iter().enumerate() {
            let member = member_spec(&alone, sim::BASE, k).unwrap();
            let own = sim::simulate(&member, &mut ()).summary.output_index;
            assert_eq!(*value, Some(own));
        }
        // One part for two variants, a variant a part does not have, other members.
        assert!(pair(&comparison, &[(&base_members, 0)]).is_none());
        assert!(pair(&comparison, &[(&base_members, 0), (&other_members, 1)]).is_none());
        let fewer = prepare(json!({"sim": {"t_end": 1.0}, "ensemble": {"runs": 4, "seed": 3}}));
        let (_, fewer_members) = run_keeping(&fewer, 2, &quiet, &cancel);
        assert!(pair(&comparison, &[(&fewer_members, 0), (&other_members, 0)]).is_none());
    }
}
