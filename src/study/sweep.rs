//! Sweeps (SPEC 6.5): the spec at every point of a grid or Latin hypercube, each point an
//! ensemble (or comparison) on the same Brownian paths, reduced point by point to the
//! statistics of SPEC 5.5 and to the Pareto front of each variant.
//!
//! What this module decides where SPEC 6.5 is silent:
//! - The members of every point form one queue, point after point, taken by `threads`
//!   workers: the cores stay busy across points, and a point's statistics are reduced (in
//!   member order, as an ensemble's) by the worker that finished its last member. The
//!   statistics do not depend on the thread count or on the order points finish in.
//! - A point's statistics have no bands (a sweep of many points would hold too many);
//!   `ms_settling_time` is still computed from them.
//! - A cancelled sweep keeps the points whose every member finished; `points` lists them
//!   in index order, each with its `index`, and the fronts are over them.
//! - `fronts` repeats the front of each variant with the means and intervals of both
//!   objectives, in increasing mean control effort.

use std::collections::BTreeMap;
use std::sync::atomic::AtomicBool;
use std::sync::Mutex;

use serde::{Deserialize, Serialize};
use serde_json::Value;
use utoipa::ToSchema;

use crate::sim::validate::sweep::SweepPoint;
use crate::sim::{Spec, Status};

use super::{pareto, Layout, MemberRun, Metric, MetricSummary, Statistics};

/// One finished point of a sweep.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct PointResult {
    /// The point's place in the sweep (row-major over the grid, or the hypercube's order).
    pub index: usize,
    /// The value of each axis at this point, by path.
    #[schema(value_type = Object)]
    pub values: BTreeMap<String, Value>,
    /// The statistics of every variant at this point (SPEC 5.5, without bands).
    pub statistics: Statistics,
}

/// A point on a variant's front, with both objectives' means and intervals.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct FrontPoint {
    /// The point's index in the sweep.
    pub index: usize,
    /// Mean output index, eq. (87), with its Student-t interval.
    pub output_index: MetricSummary,
    /// Mean control effort index, eq. (88), with its Student-t interval.
    pub control_effort_index: MetricSummary,
}

/// The result of a sweep (SPEC 6.5).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct SweepResult {
    /// The swept paths, in the order of the axes.
    pub axes: Vec<String>,
    /// Points the sweep has.
    pub requested_points: usize,
    /// The finished points, in index order.
    pub points: Vec<PointResult>,
    /// For each variant, the indices of the points on the front of mean output index
    /// against mean control effort index, in increasing effort.
    pub pareto: BTreeMap<String, Vec<usize>>,
    /// The same fronts with the means and intervals of both objectives.
    pub fronts: BTreeMap<String, Vec<FrontPoint>>,
}

impl SweepResult {
    /// The result over `points` (finished, any order).
    pub fn of(axes: Vec<String>, requested_points: usize, mut points: Vec<PointResult>) -> Self {
        points.sort_by_key(|p| p.index);
        let variants: Vec<String> = points
            .first()
            .map(|p| p.statistics.variants.keys().cloned().collect())
            .unwrap_or_default();
        let mut pareto_map = BTreeMap::new();
        let mut fronts = BTreeMap::new();
        for variant in variants {
            let summary = |p: &PointResult, metric: Metric| -> MetricSummary {
                p.statistics.variants[&variant]
                    .metric(metric)
                    .and_then(|m| m.scalar())
                    .cloned()
                    .unwrap_or_else(|| MetricSummary::of(&[]))
            };
            let objectives: Vec<(f64, f64)> = points
                .iter()
                .map(|p| {
                    let mean = |m| summary(p, m).mean.unwrap_or(f64::NAN);
                    (mean(Metric::OutputIndex), mean(Metric::ControlEffortIndex))
                })
                .collect();
            let on = pareto::front(&objectives);
            fronts.insert(
                variant.clone(),
                on.iter()
                    .map(|&i| FrontPoint {
                        index: points[i].index,
                        output_index: summary(&points[i], Metric::OutputIndex),
                        control_effort_index: summary(&points[i], Metric::ControlEffortIndex),
                    })
                    .collect(),
            );
            pareto_map.insert(variant, on.iter().map(|&i| points[i].index).collect());
        }
        SweepResult {
            axes,
            requested_points,
            points,
            pareto: pareto_map,
            fronts,
        }
    }
}

/// The end of a sweep: `completed`, or `cancelled` with the points that finished.
#[derive(Debug, Clone)]
pub struct SweepReport {
    pub status: Status,
    pub sweep: SweepResult,
}

/// The plan of a sweep (SPEC 6.7): one item per (point, member), point after point.
pub struct SweepPlan {
    axes: Vec<String>,
    points: Vec<SweepPoint>,
    layouts: Vec<Layout>,
    /// The first item of each point, and (last) the item count.
    starts: Vec<usize>,
}

impl SweepPlan {
    /// The plan of a checked sweep spec.
    pub fn new(spec: &Spec, limits: &crate::sim::Limits) -> SweepPlan {
        let points = crate::sim::validate::sweep::sweep_points(spec, limits);
        SweepPlan::of(crate::sim::validate::sweep::sweep_axes(spec), points)
    }

    /// The plan over `points`, whose swept paths `axes` names.
    pub fn of(axes: Vec<String>, points: Vec<SweepPoint>) -> SweepPlan {
        let layouts: Vec<Layout> = points.iter().map(|p| Layout::new(&p.spec)).collect();
        let mut starts = vec![0];
        for point in &points {
            starts.push(starts.last().copied().unwrap_or(0) + point.spec.member_count());
        }
        SweepPlan {
            axes,
            points,
            layouts,
            starts,
        }
    }

    pub fn axes(&self) -> &[String] {
        &self.axes
    }

    pub fn point_count(&self) -> usize {
        self.points.len()
    }

    /// The point of item `index`, and the member it is of that point.
    fn locate(&self, index: usize) -> (usize, usize) {
        let p = self.starts.partition_point(|&start| start <= index) - 1;
        (p, index - self.starts[p])
    }

    /// The items of point `p`.
    pub fn point_items(&self, p: usize) -> std::ops::Range<usize> {
        self.starts[p]..self.starts[p + 1]
    }

    /// The point of item `index`.
    pub fn point_of(&self, index: usize) -> usize {
        self.locate(index).0
    }

    /// Point `p`'s result from the results of its items, in member order.
    pub fn point_result(&self, p: usize, results: &[Option<Vec<MemberRun>>]) -> PointResult {
        PointResult {
            index: p,
            values: self.points[p].values.clone(),
            statistics: super::statistics(&self.layouts[p], results, false),
        }
    }

    /// The sweep over every point whose items all have a result in `results` (indexed
    /// by item).
    pub fn reduce(&self, results: &[Option<Vec<MemberRun>>]) -> SweepResult {
        let finished = (0..self.points.len())
            .filter_map(|p| {
                let items = &results[self.point_items(p)];
                items
                    .iter()
                    .all(Option::is_some)
                    .then(|| self.point_result(p, items))
            })
            .collect();
        SweepResult::of(self.axes.clone(), self.points.len(), finished)
    }
}

impl super::plan::Plan for SweepPlan {
    type Item = Vec<MemberRun>;

    fn items(&self) -> usize {
        self.starts.last().copied().unwrap_or(0)
    }

    fn run_item(&self, index: usize, cancel: &AtomicBool) -> Option<Vec<MemberRun>> {
        let (p, member) = self.locate(index);
        super::run_member(&self.points[p].spec, &self.layouts[p], member, cancel)
    }

    fn batch(&self) -> usize {
        crate::sim::batch::LANES
    }

    /// The members of one point side by side in a batch (SPEC 6.1: each member's results
    /// are those of its run alone); a range across points in a batch a point.
    fn run_items(
        &self,
        range: std::ops::Range<usize>,
        cancel: &AtomicBool,
    ) -> Vec<Option<Vec<MemberRun>>> {
        let mut runs = Vec::with_capacity(range.len());
        let mut index = range.start;
        while index < range.end {
            let (p, member) = self.locate(index);
            let end = self.point_items(p).end.min(range.end);
            let members = member..member + (end - index);
            let (spec, layout) = (&self.points[p].spec, &self.layouts[p]);
            runs.extend(super::run_members(spec, layout, members, cancel));
            index = end;
        }
        runs
    }

    fn encode(&self, item: &Vec<MemberRun>, out: &mut super::plan::Writer) {
        super::encode_member(item, out);
    }

    fn decode(&self, input: &mut super::plan::Reader<'_>) -> Option<Vec<MemberRun>> {
        super::decode_member(input, self.layouts.first()?.variants.len())
    }
}

/// Runs every point's members on `threads` threads (see the module's notes); `axes` names
/// the swept paths. Setting `cancel` stops the sweep between samples.
pub fn run_sweep(
    axes: Vec<String>,
    points: &[SweepPoint],
    threads: usize,
    cancel: &AtomicBool,
) -> SweepReport {
    sweep_on(
        &super::plan::InProcess { threads, cancel },
        &SweepPlan::of(axes, points.to_vec()),
        &|_, _, _| {},
    )
}

/// [`run_sweep`] on any executor (the service runs sweeps in chunks).
/// `progress(done, total, points)` is told of the member runs done, as a study's progress
/// is ([`super::plan::Progress`]), with the sweep so far whenever more of its points have
/// every member run.
pub fn sweep_on<E: super::plan::Executor>(
    executor: &E,
    plan: &SweepPlan,
    progress: &(dyn Fn(usize, usize, Option<SweepResult>) + Sync),
) -> SweepReport {
    use super::plan::Plan;
    let total = plan.items();
    let reported = Mutex::new(vec![false; plan.point_count()]);
    let ran = executor.execute(plan, &|results, done| {
        let mut reported = reported.lock().expect("reported points");
        let mut grew = false;
        for (p, seen) in reported.iter_mut().enumerate() {
            if !*seen && results[plan.point_items(p)].iter().all(Option::is_some) {
                *seen = true;
                grew = true;
            }
        }
        progress(done, total, grew.then(|| plan.reduce(results)));
    });
    SweepReport {
        status: if ran.complete {
            Status::Completed
        } else {
            Status::Cancelled
        },
        sweep: plan.reduce(&ran.results),
    }
}

/// The statistics of one spec's ensemble without bands: one point of a sweep run alone,
/// or one evaluation of a tuning run. None when cancelled.
pub fn run_point(spec: &Spec, threads: usize, cancel: &AtomicBool) -> Option<Statistics> {
    let report = super::run(spec, threads, &|_, _| {}, cancel);
    if report.status == Status::Cancelled {
        return None;
    }
    let mut statistics = report.statistics;
    statistics.bands = None;
    Some(statistics)
}

/// The scalar metrics the CSV gives a mean and interval for, then the probabilities.
const CSV_METRICS: [Metric; 6] = [
    Metric::OutputIndex,
    Metric::ControlEffortIndex,
    Metric::Ise,
    Metric::Iae,
    Metric::SettlingTime,
    Metric::MaxBlf,
];

/// One CSV row per point and variant: the axes' values (an array as `a;b;...`), the
/// variant, its members, each metric's mean and 95% interval, the probabilities of a
/// barrier crossing and of a state violation with their intervals, and whether the point
/// is on the variant's front.
pub fn sweep_csv(sweep: &SweepResult) -> String {
    use crate::csv::format_number;
    let mut header: Vec<String> = vec!["point".into()];
    header.extend(sweep.axes.iter().cloned());
    header.extend(["variant".into(), "runs".into()]);
    for metric in CSV_METRICS {
        let name = metric.name();
        header.extend([name.into(), format!("{name}_lo"), format!("{name}_hi")]);
    }
    for name in ["p_barrier_crossed", "p_state_violation"] {
        header.extend([name.into(), format!("{name}_lo"), format!("{name}_hi")]);
    }
    header.push("pareto".into());
    let mut out = header.join(",");
    out.push('\n');
    let number = |v: Option<f64>| v.map_or_else(String::new, format_number);
    for point in &sweep.points {
        for (variant, statistics) in &point.statistics.variants {
            let mut row = vec![point.index.to_string()];
            for axis in &sweep.axes {
                row.push(match &point.values[axis] {
                    Value::Array(items) => items
                        .iter()
                        .map(|v| number(v.as_f64()))
                        .collect::<Vec<_>>()
                        .join(";"),
                    value => number(value.as_f64()),
                });
            }
            row.extend([variant.clone(), point.statistics.runs.to_string()]);
            for metric in CSV_METRICS {
                let summary = statistics.metric(metric).and_then(|m| m.scalar());
                let ci = summary.and_then(|s| s.ci95);
                row.extend([
                    number(summary.and_then(|s| s.mean)),
                    number(ci.map(|c| c[0])),
                    number(ci.map(|c| c[1])),
                ]);
            }
            for proportion in [&statistics.p_barrier_crossed, &statistics.p_state_violation] {
                row.extend([
                    number(proportion.p),
                    number(proportion.ci95.map(|c| c[0])),
                    number(proportion.ci95.map(|c| c[1])),
                ]);
            }
            let on = sweep
                .pareto
                .get(variant)
                .is_some_and(|front| front.contains(&point.index));
            row.push(on.to_string());
            out.push_str(&row.join(","));
            out.push('\n');
        }
    }
    out
}

/// The mean (or probability) of a metric by its name (`sim::validate::sweep::DESIGN_METRICS`).
pub fn scalar_mean(statistics: &super::VariantStatistics, name: &str) -> Option<f64> {
    let proportion = match name {
        "p_barrier_crossed" => Some(&statistics.p_barrier_crossed),
        "p_completed" => Some(&statistics.p_completed),
        "p_diverged" => Some(&statistics.p_diverged),
        "p_state_violation" => Some(&statistics.p_state_violation),
        "p_settled" => Some(&statistics.p_settled),
        _ => None,
    };
    if let Some(proportion) = proportion {
        return proportion.p;
    }
    let metric = Metric::ALL.iter().find(|m| m.name() == name)?;
    statistics.metric(*metric)?.scalar()?.mean
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::{self, validate::sweep::sweep_points, Limits};

    fn checked(body: serde_json::Value) -> Spec {
        sim::prepare(&body, &Limits::default()).unwrap().0
    }

    /// A one-axis sweep of a spec value gives, at each point, bit for bit the statistics of
    /// the spec with that value set and run alone as an ensemble.
    /// The metric names validation accepts are exactly the scalar metrics and the
    /// probabilities that [`scalar_mean`] reads.
    #[test]
    fn design_metrics_are_the_scalar_metrics_and_the_probabilities() {
        use crate::sim::validate::sweep::DESIGN_METRICS;
        let mut names: Vec<&str> = Metric::ALL
            .iter()
            .filter(|m| m.shape() == super::super::Shape::Scalar)
            .map(|m| m.name())
            .collect();
        names.extend([
            "p_barrier_crossed",
            "p_completed",
            "p_diverged",
            "p_state_violation",
            "p_settled",
        ]);
        let mut expected = DESIGN_METRICS.to_vec();
        expected.sort_unstable();
        names.sort_unstable();
        assert_eq!(names, expected);
    }

    #[test]
    fn a_one_axis_sweep_equals_separate_runs_bit_for_bit() {
        let overrides = serde_json::json!({
            "sim": {"t_end": 1.0},
            "ensemble": {"runs": 3, "seed": 5},
            "compare": [{"name": "beta1", "overrides": {"controller": {"beta": 1.0}}}]
        });
        let mut with_sweep = overrides.clone();
        with_sweep["sweep"] =
            serde_json::json!({"axes": [{"path": "controller.lambda[0]", "values": [4.0, 9.5]}]});
        let spec = checked(serde_json::json!({"preset": "example1", "overrides": with_sweep}));
        let points = sweep_points(&spec, &Limits::default());
        let report = run_sweep(
            vec!["controller.lambda.0".into()],
            &points,
            2,
            &AtomicBool::new(false),
        );
        assert_eq!(report.status, Status::Completed);
        assert_eq!(report.sweep.points.len(), 2);
        for (point, lambda) in report.sweep.points.iter().zip([4.0, 9.5]) {
            let mut document = sim::resolve_request(
                &serde_json::json!({"preset": "example1", "overrides": overrides}),
            )
            .unwrap()
            .document;
            sim::apply_set(&mut document, &format!("controller.lambda.0={lambda}")).unwrap();
            let alone =
                sim::validate(sim::parse_document(&document).unwrap(), &Limits::default()).unwrap();
            let statistics = run_point(&alone, 1, &AtomicBool::new(false)).unwrap();
            assert_eq!(
                point.values["controller.lambda.0"],
                serde_json::json!(lambda)
            );
            assert_eq!(
                serde_json::to_string(&point.statistics).unwrap(),
                serde_json::to_string(&statistics).unwrap()
            );
        }
        // The two points differ: the axis reached the runs.
        assert_ne!(
            report.sweep.points[0].statistics,
            report.sweep.points[1].statistics
        );
        let csv = sweep_csv(&report.sweep);
        let lines: Vec<&str> = csv.lines().collect();
        assert_eq!(lines.len(), 1 + 2 * 2);
        assert!(lines[0].starts_with("point,controller.lambda.0,variant,runs,output_index,"));
        // A batch across the two points (items 1..5: members 1, 2 of the first, 0, 1 of the
        // second) is every item run alone, byte for byte (SPEC 6.1).
        use super::super::plan::{Plan, Writer};
        let plan = SweepPlan::of(vec!["controller.lambda.0".into()], points);
        let cancel = AtomicBool::new(false);
        let bytes = |item: Option<Vec<MemberRun>>| {
            let mut out = Writer(Vec::new());
            plan.encode(&item.expect("not cancelled"), &mut out);
            out.0
        };
        let batched: Vec<Vec<u8>> = plan
            .run_items(1..5, &cancel)
            .into_iter()
            .map(bytes)
            .collect();
        let alone: Vec<Vec<u8>> = (1..5).map(|k| bytes(plan.run_item(k, &cancel))).collect();
        assert_eq!(batched, alone);
    }
}
