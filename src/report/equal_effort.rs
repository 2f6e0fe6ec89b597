//! The equal-effort comparison of `backstep reproduce` (SPEC 6.5): does the finite-time
//! law's smaller output index survive when beta = 1 may spend the same control effort?
//!
//! For each example, on the report's paired paths (its `--runs` and `--seed`), in the
//! sampled-data model of the presets:
//! - the fronts of both laws over a sweep of lambda scaled by s in [1/2, 2] (7 points, log),
//!   every point on the same paths, the middle one (s = 1, the preset's lambda exactly) the
//!   report's sampled-data ensemble;
//! - the scale s* at which beta = 1 with lambda x s* has the finite-time law's mean control
//!   effort, by Brent's method in log s on the same paths: on each side of s = 1 the bracket
//!   is the first change of sign of the effort gap stepping out through the sweep's scales,
//!   then to 4 (1/4), because the effort need not grow with s; at most 14 evaluations, or until the efforts
//!   agree to 0.001 % (a looser match decides the answer where the effort is flat in s, as
//!   the arm's is near s = 1), answering the scale of the smallest gap evaluated; where both
//!   sides have a crossing, the one where beta = 1 has the smaller output index (the
//!   strongest test of the claim). Both laws at s = 1 are the report's sampled-data ensemble
//!   and beta = 1 at the sweep's scales the sweep's (the same members, not run again);
//! - the paired difference in output index, finite-time law minus beta = 1 at s*, with its
//!   95% interval, and a sentence on whether the paper's advantage survives.

use std::fmt::Write as _;
use std::sync::atomic::AtomicBool;

use serde::Serialize;
use serde_json::{json, Value};

use super::{
    prepare, root, with_interval, Estimate, Example, ReportError, ReproduceArgs, BASELINE,
};
use crate::sim::validate::sweep::{base_document, sweep_points, with_values};
use crate::sim::Spec;
use crate::study::kept::{pair, run_keeping, Members};
use crate::study::sweep::{run_point, run_sweep, PointResult, SweepResult};
use crate::study::{DifferenceSummary, Metric, MetricSummary, Statistics};

/// beta = 1's mean control effort and mean output index at a scale the sweep ran.
type Known = (f64, Option<f64>);

/// The name of beta = 1 at the equal-effort scale.
const EQUAL: &str = "beta1_equal_effort";
/// Scales of lambda swept for the fronts.
const SWEEP_SCALES: (f64, f64, usize) = (0.5, 2.0, 7);
/// The factor beyond the sweep's ends (2 and 1/2) of the last scale that seeks a bracket,
/// so s in [1/4, 4]; then the most evaluations of Brent's method in log s, the tolerance on
/// the relative effort gap, and the width in log s below which a bracket is not narrowed
/// further (a jump of the effort, not a root).
const BEYOND: f64 = 2.0;
const SEARCH_STEPS: usize = 14;
const EFFORT_TOLERANCE: f64 = 1e-5;
const LOG_SCALE_TOLERANCE: f64 = 1e-9;

/// What the comparison found for one example.
#[derive(Debug, Clone, Serialize)]
pub(super) struct EqualEffort {
    /// The preset's lambda, which every scale multiplies.
    lambda: Vec<f64>,
    /// The sweep of lambda x s for both laws.
    sweep: SweepResult,
    /// The finite-time law's mean control effort on the paths (the target).
    target: f64,
    /// Each scale of the search in its order: (s, beta = 1's mean control effort, its mean
    /// output index), s = 1 first.
    search: Vec<(f64, f64, f64)>,
    /// The equal-effort scale; None when the bracket does not hold the target.
    scale: Option<f64>,
    /// Equal-effort scales on the other side of s = 1, where beta = 1 tracks worse.
    other_scales: Vec<f64>,
    /// Both laws at s* on the same paths: base = finite-time law, `beta1_equal_effort`.
    statistics: Option<Statistics>,
}

fn mean(statistics: &Statistics, variant: &str, metric: Metric) -> Option<f64> {
    statistics
        .variants
        .get(variant)?
        .metric(metric)?
        .scalar()?
        .mean
}

fn scaled(lambda: &[f64], s: f64) -> Value {
    json!(lambda.iter().map(|l| l * s).collect::<Vec<f64>>())
}

impl EqualEffort {
    /// Runs the comparison of `example` on `threads` threads.
    pub(super) fn run(
        example: &Example,
        args: &ReproduceArgs,
        threads: usize,
        sampled: (&Statistics, &Members),
    ) -> Result<EqualEffort, ReportError> {
        let preset = example.preset;
        let ensemble = json!({"runs": args.runs, "seed": args.seed});
        let base = prepare(preset, &json!({}))?;
        let lambda = base.input.controller.lambda.clone();
        let cancel = AtomicBool::new(false);
        let (lo, hi, points) = SWEEP_SCALES;
        let sweep_spec = prepare(
            preset,
            &json!({
                "ensemble": ensemble,
                "compare": [{"name": BASELINE, "overrides": {"controller": {"beta": 1.0}}}],
                "sweep": {"axes": [{"path": "controller.lambda", "lo": scaled(&lambda, lo),
                                    "hi": scaled(&lambda, hi), "points": points, "scale": "log"}]}
            }),
        )?;
        let mut sweep_points = sweep_points(&sweep_spec, &super::report_limits());
        eprintln!(
            "backstep: {preset}: equal effort: sweep of lambda x [{lo}, {hi}], {points} points"
        );
        let axes = vec!["controller.lambda".to_string()];
        // The middle scale is s = 1, the preset's lambda itself (the log axis gives it to
        // within an ulp): both laws there are the sampled-data ensemble's members, paired
        // again, so the sweep runs the other points only.
        let middle = points / 2;
        let values = std::collections::BTreeMap::from([(axes[0].clone(), json!(lambda))]);
        let at_one = with_values(
            &base_document(&sweep_spec.input),
            &values,
            &super::report_limits(),
        )
        .map_err(|_| ReportError::study("the sweep's point s = 1 does not validate"))?;
        let paired =
            pair(&at_one, &[(sampled.1, 0), (sampled.1, 1)]).map(|statistics| PointResult {
                index: middle,
                values,
                statistics,
            });
        if paired.is_some() {
            sweep_points.remove(middle);
        }
        let mut swept = run_sweep(axes.clone(), &sweep_points, threads, &cancel)
            .sweep
            .points;
        if let Some(point) = paired {
            for other in &mut swept {
                if other.index >= middle {
                    other.index += 1;
                }
            }
            swept.push(point);
        }
        let sweep = SweepResult::of(axes, points, swept);
        // The finite-time law and beta = 1 at s = 1 on these paths are the sampled-data
        // model's ensemble of the report (the same members of the same specs, bit for bit).
        let at_base = |variant: &str, metric| mean(sampled.0, variant, metric);
        let target = at_base(crate::sim::BASE, Metric::ControlEffortIndex)
            .ok_or_else(|| ReportError::study("the finite-time law has no mean control effort"))?;
        let mut search = Vec::new();
        let at_one = (
            at_base(BASELINE, Metric::ControlEffortIndex)
                .ok_or_else(|| ReportError::study("beta = 1 has no mean control effort"))?,
            at_base(BASELINE, Metric::OutputIndex).unwrap_or(f64::INFINITY),
        );
        eprintln!(
            "backstep: {preset}: equal effort: s = 1 (the sampled-data model): effort {:.2} (target {target:.2})",
            at_one.0
        );
        search.push((1.0, at_one.0, at_one.1));
        // beta = 1 at the sweep's scales (s = lambda_1 / the preset's), in increasing s:
        // the sweep ran it on the same members, so its means are taken, not run again.
        let mut swept: Vec<(f64, f64, Option<f64>)> = sweep
            .points
            .iter()
            .filter_map(|point| {
                let s = point.values.get("controller.lambda")?[0].as_f64()? / lambda[0];
                let at = |metric| mean(&point.statistics, BASELINE, metric);
                Some((s, at(Metric::ControlEffortIndex)?, at(Metric::OutputIndex)))
            })
            .collect();
        swept.sort_by(|a, b| a.0.total_cmp(&b.0));
        // The members of each scale run here, for the comparison at s* below.
        let mut kept: Vec<(f64, Members)> = Vec::new();
        // beta = 1's mean control effort and output index at lambda x s, as `known` (the
        // sweep's) or run here.
        let mut effort_at = |s: f64, known: Option<Known>| -> Result<(f64, f64), ReportError> {
            let (effort, output, source) = match known {
                Some((effort, output)) => (effort, output, " (the sweep)"),
                None => {
                    let spec: Spec = prepare(
                        preset,
                        &json!({"ensemble": ensemble,
                                "controller": {"beta": 1.0, "lambda": scaled(&lambda, s)}}),
                    )?;
                    let (report, members) = run_keeping(&spec, threads, &|_, _| {}, &cancel);
                    kept.push((s, members));
                    let statistics = report.statistics;
                    let at = |metric| mean(&statistics, crate::sim::BASE, metric);
                    let effort = at(Metric::ControlEffortIndex)
                        .ok_or_else(|| ReportError::study("beta = 1 has no mean control effort"))?;
                    (effort, at(Metric::OutputIndex), "")
                }
            };
            let output = output.unwrap_or(f64::INFINITY);
            eprintln!("backstep: {preset}: equal effort: s = {s:.6}{source}: effort {effort:.2} (target {target:.2})");
            search.push((s, effort, output));
            Ok((effort, output))
        };
        // The effort need not grow with s (the arm's grows again as lambda falls below the
        // preset's), so on each side of s = 1 the bracket is the first change of sign of the
        // gap stepping out (the sweep's scales, then 4 or 1/4), and each side's crossing is
        // found by Brent's method in log s. Where both sides have one, the comparison is made
        // at the crossing where beta = 1 tracks better: the strongest test of the paper's
        // claim.
        let gap = |effort: f64| (effort - target) / target;
        let mut crossings: Vec<(f64, f64)> = Vec::new();
        for side in [2.0_f64, 0.5] {
            // (ln s, s, effort, output) of every scale evaluated on this side.
            let mut seen = vec![(0.0, 1.0, at_one.0, at_one.1)];
            let mut bracket = None;
            // Stepping out from s = 1: the sweep's scales on this side, then its end times
            // (over) BEYOND.
            let mut steps: Vec<(f64, Option<Known>)> = swept
                .iter()
                .filter(|point| (point.0.ln() * side.ln()) > LOG_SCALE_TOLERANCE)
                .map(|&(s, effort, output)| (s, Some((effort, output))))
                .collect();
            if side < 1.0 {
                steps.reverse();
            }
            let end = steps.last().map_or(1.0, |step| step.0);
            steps.push((
                if side > 1.0 {
                    end * BEYOND
                } else {
                    end / BEYOND
                },
                None,
            ));
            for (s, known) in steps {
                let (effort, output) = effort_at(s, known)?;
                seen.push((f64::ln(s), s, effort, output));
                if gap(effort) == 0.0 {
                    crossings.push((s, output));
                    break;
                }
                let near = seen[seen.len() - 2];
                if gap(effort).signum() != gap(near.2).signum() {
                    bracket = Some((near, seen[seen.len() - 1]));
                    break;
                }
            }
            let Some((near, far)) = bracket else {
                continue;
            };
            let found = root::brent::<ReportError>(
                (near.0, gap(near.2)),
                (far.0, gap(far.2)),
                LOG_SCALE_TOLERANCE,
                SEARCH_STEPS,
                |u| {
                    let s = u.exp();
                    let (effort, output) = effort_at(s, None)?;
                    seen.push((u, s, effort, output));
                    Ok((gap(effort), gap(effort).abs() < EFFORT_TOLERANCE))
                },
            )?;
            let (_, s, _, output) = *seen
                .iter()
                .find(|point| point.0 == found)
                .expect("the answer is a scale evaluated");
            crossings.push((s, output));
        }
        let best = crossings
            .iter()
            .copied()
            .min_by(|x, y| x.1.total_cmp(&y.1))
            .map(|(s, _)| s);
        let other_scales: Vec<f64> = crossings
            .iter()
            .map(|c| c.0)
            .filter(|&s| Some(s) != best)
            .collect();
        let scale = best;
        // Both laws at s* on the same paths: the members already run (the sampled-data
        // ensemble's finite-time law, beta = 1's at s*), paired again; run afresh only where
        // s* is a scale not run here (a sweep's end).
        let statistics = match scale {
            None => None,
            Some(s) => {
                let spec = prepare(
                    preset,
                    &json!({"ensemble": ensemble,
                            "compare": [{"name": EQUAL, "overrides": {"controller":
                                {"beta": 1.0, "lambda": scaled(&lambda, s)}}}]}),
                )?;
                let at_scale = kept.iter().find(|(scale, _)| *scale == s);
                at_scale
                    .and_then(|(_, members)| pair(&spec, &[(sampled.1, 0), (members, 0)]))
                    .or_else(|| run_point(&spec, threads, &cancel))
            }
        };
        Ok(EqualEffort {
            lambda,
            sweep,
            target,
            search,
            scale,
            other_scales,
            statistics,
        })
    }

    /// The paired difference of the output index, finite-time law minus beta = 1 at s*.
    fn difference(&self) -> Option<&DifferenceSummary> {
        let statistics = self.statistics.as_ref()?;
        let difference = statistics.differences.iter().find(|d| d.b == EQUAL)?;
        difference.metric(Metric::OutputIndex)?.scalar()
    }

    /// The plain sentence on whether the paper's advantage survives at equal effort.
    pub(super) fn sentence(&self) -> String {
        let Some(scale) = self.scale else {
            return "beta = 1 could not be brought to the finite-time law's control effort with \
                    lambda scaled within [1/4, 4], so the comparison at equal effort is not made."
                .into();
        };
        let Some(difference) = self.difference() else {
            return "The comparison at equal effort has no paired difference.".into();
        };
        let baseline = self
            .statistics
            .as_ref()
            .and_then(|s| s.variants.get(EQUAL))
            .and_then(|v| v.metric(Metric::OutputIndex))
            .and_then(|m| m.scalar());
        let size = baseline
            .and_then(|b| super::effect::Size::of(difference, b))
            .map_or(String::new(), |size| {
                format!("; {}", size.text("beta = 1's mean at equal effort"))
            });
        let tolerance = tolerance_spread(scale, self.target, &self.search).map_or(
            String::new(),
            |(_, moves)| {
                format!(
                    "; the effort tolerance on s* moves it by about {}",
                    super::significant(moves, 2)
                )
            },
        );
        let shown = format!(
            "{}{size}{tolerance}",
            with_interval(Some(Estimate::from(difference)))
        );
        match difference.ci95 {
            Some([_, upper]) if upper < 0.0 => format!(
                "The paper's advantage survives at equal effort: with lambda scaled by {scale:.3} \
                 beta = 1 spends the finite-time law's control effort and still has the larger \
                 output index (finite-time minus beta = 1: {shown})."
            ),
            Some([lower, _]) if lower > 0.0 => format!(
                "The paper's advantage does not survive at equal effort: with lambda scaled by \
                 {scale:.3}, beta = 1 spends the finite-time law's control effort and has the \
                 smaller output index (finite-time minus beta = 1: {shown})."
            ),
            _ => format!(
                "At equal effort (beta = 1 with lambda scaled by {scale:.3}) the two laws cannot \
                 be told apart on these paths (finite-time minus beta = 1: {shown})."
            ),
        }
    }

    /// The report's section on the comparison.
    pub(super) fn section(&self, runs: usize) -> String {
        let mut s = String::new();
        let _ = writeln!(s, "### 6. Equal effort\n");
        let _ = writeln!(
            s,
            "The tables above compare the laws at the paper's gains, where the finite-time law \
             also spends more control effort. Here lambda = {:?} is scaled by s for both laws \
             on the same {runs} paired paths (SPEC 6.5 sweeps); a point is on a law's front \
             when no other point of that law has both a smaller mean output index and a \
             smaller mean control effort.\n",
            self.lambda
        );
        let _ = writeln!(
            s,
            "| s | Law | Output index | Control effort | On the front |"
        );
        let _ = writeln!(s, "|---:|---|---:|---:|---|");
        for point in &self.sweep.points {
            let lambda0 = point.values["controller.lambda"][0]
                .as_f64()
                .unwrap_or(f64::NAN);
            let s_value = lambda0 / self.lambda[0];
            for (variant, name) in [(crate::sim::BASE, "finite-time"), (BASELINE, "beta = 1")] {
                let Some(statistics) = point.statistics.variants.get(variant) else {
                    continue;
                };
                let cell = |metric: Metric| {
                    let summary: Option<&MetricSummary> =
                        statistics.metric(metric).and_then(|m| m.scalar());
                    with_interval(summary.map(Estimate::from))
                };
                let on = self.sweep.pareto[variant].contains(&point.index);
                let _ = writeln!(
                    s,
                    "| {s_value:.3} | {name} | {} | {} | {} |",
                    cell(Metric::OutputIndex),
                    cell(Metric::ControlEffortIndex),
                    if on { "yes" } else { "no" }
                );
            }
        }
        let _ = writeln!(
            s,
            "\nThe finite-time law at s = 1 spends a mean control effort of {:.2}. beta = 1 at \
             s = 1, stepping out through the sweep's scales (then 4 or 1/4) to a change of sign \
             on each side, then Brent's method in log s on the same paths (beta = 1's mean \
             effort at each scale, in order):",
            self.target
        );
        let steps: Vec<String> = self
            .search
            .iter()
            .map(|(s, e, _)| format!("s = {s:.4}: {e:.2}"))
            .collect();
        let _ = writeln!(s, "{}.\n", steps.join("; "));
        if let Some((spread, moves)) = self
            .scale
            .and_then(|scale| tolerance_spread(scale, self.target, &self.search))
        {
            let _ = writeln!(
                s,
                "The search stops where the efforts agree to {} %, which leaves s* uncertain by \
                 about {} (the effort's slope between s* and the nearest other scale \
                 evaluated); across that, beta = 1's mean output index moves by about {}, an \
                 error beside the sampling interval of the difference below.\n",
                super::significant(EFFORT_TOLERANCE * 100.0, 1),
                super::significant(spread, 2),
                super::significant(moves, 2),
            );
        }
        if !self.other_scales.is_empty() {
            let others: Vec<String> = self
                .other_scales
                .iter()
                .map(|o| format!("{o:.3}"))
                .collect();
            let _ = writeln!(
                s,
                "beta = 1 also spends that effort at s = {}, where it tracks worse; the comparison \
                 below is at the scale where it tracks best.\n",
                others.join(", ")
            );
        }
        let _ = writeln!(s, "{}\n", self.sentence());
        s
    }
}

/// How far the effort tolerance leaves the equal-effort scale `scale` and beta = 1's mean
/// output index there: the effort's and the output index's slopes between `scale` and the
/// scale of `search` (s, effort, output) nearest to it in log s, times the tolerated effort
/// gap (`EFFORT_TOLERANCE` of `target`). None when `scale` was not evaluated or no other
/// scale with another effort was.
fn tolerance_spread(scale: f64, target: f64, search: &[(f64, f64, f64)]) -> Option<(f64, f64)> {
    let &(_, effort, output) = search.iter().find(|point| point.0 == scale)?;
    let &(s, e, o) = search
        .iter()
        .filter(|point| point.0 != scale && point.1 != effort && point.2.is_finite())
        .min_by(|a, b| {
            let distance = |x: f64| (x / scale).ln().abs();
            distance(a.0).total_cmp(&distance(b.0))
        })?;
    let gap = EFFORT_TOLERANCE * target;
    let per_effort = |d: f64| (d / (e - effort)).abs() * gap;
    Some((per_effort(s - scale), per_effort(o - output)))
}

#[cfg(test)]
mod tests {
    use crate::sim::{self, Limits};
    use crate::study::{self, member_spec, Metric};
    use std::sync::atomic::AtomicBool;

    /// On a linear effort 100 + 50 (s - 1) and output 10 - 20 (s - 1), the tolerated gap
    /// (1e-5 of the target 100) is 1e-3 of effort: s* moves by 1e-3 / 50 and the output by
    /// 20 times that, whichever other scale is nearest; without another scale, nothing.
    #[test]
    fn the_tolerance_spread_follows_the_slopes() {
        let point = |s: f64| (s, 100.0 + 50.0 * (s - 1.0), 10.0 - 20.0 * (s - 1.0));
        let search = [point(1.0), point(2.0), point(1.3), point(1.25)];
        let (spread, moves) = super::tolerance_spread(1.25, 100.0, &search).unwrap();
        assert!((spread - 1e-3 / 50.0).abs() < 1e-15, "{spread}");
        assert!((moves - 20.0 * 1e-3 / 50.0).abs() < 1e-14, "{moves}");
        assert_eq!(super::tolerance_spread(1.25, 100.0, &search[3..]), None);
        assert_eq!(super::tolerance_spread(1.7, 100.0, &search), None);
    }

    /// The paired difference of a comparison is the mean of the member-wise differences of
    /// the members run alone, exactly.
    #[test]
    fn the_paired_difference_is_the_mean_of_member_wise_differences() {
        let body = serde_json::json!({"preset": "example1", "overrides": {
            "sim": {"t_end": 1.0},
            "ensemble": {"runs": 4, "seed": 8},
            "compare": [{"name": "equal", "overrides": {"controller": {"beta": 1.0, "lambda": [7.5, 5.0]}}}]
        }});
        let spec = sim::prepare(&body, &Limits::default()).unwrap().0;
        let report = study::run(&spec, 2, &|_, _| {}, &AtomicBool::new(false));
        let difference = report.statistics.differences[0]
            .metric(Metric::OutputIndex)
            .unwrap()
            .scalar()
            .unwrap()
            .clone();
        let output = |variant: &str, k: usize| {
            let member = member_spec(&spec, variant, k).unwrap();
            sim::simulate(&member, &mut ()).summary.output_index
        };
        let differences: Vec<f64> = (0..4)
            .map(|k| output("base", k) - output("equal", k))
            .collect();
        let mean = differences.iter().sum::<f64>() / 4.0;
        assert_eq!(difference.mean, Some(mean));
        assert_eq!(difference.n, 4);
        assert!(differences.iter().any(|d| *d != differences[0]));
    }
}
