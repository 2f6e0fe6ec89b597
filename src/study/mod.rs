//! Studies: many runs of variants of one spec on common Brownian paths, reduced to
//! statistics. Ensembles and paired comparisons (SPEC 5.5) are studies; the members run in
//! parallel, and their metrics and per-sample bands are reduced in member order, so the
//! statistics do not depend on the number of threads.
//!
//! This module knows the checked [`Spec`] and the simulator, and nothing of jobs, storage or
//! HTTP. What it decides where SPEC 5.5 is silent:
//! - Without `ensemble`, a spec (with or without `compare`) is a one-member ensemble on the
//!   spec's own noise seed; with it, member k of every variant uses `member_seed(S, k)`.
//! - A member that ends early (`barrier_crossed`, `diverged`, `state_violation`) is counted:
//!   its metrics are the ones over the samples it has, exactly as its own summary reports
//!   them, and it counts in `p_barrier_crossed` and `status_counts`. `settling_time` and
//!   `state_violation_time` exist only for members that settled or violated; each statistic
//!   says over how many members (`n`) it was taken. In the bands, a member contributes to a
//!   sample only while it runs; `bands.VARIANT.members` gives the count at each sample.
//! - The 95% interval of a mean is Student's t interval; of a probability, Wilson's score
//!   interval. A difference is a minus b, paired member by member, over members where
//!   both have the metric.
//! - Bands are kept on a grid of at most [`MAX_BAND_POINTS`] recorded samples (evenly
//!   spaced, the first and the last included), as f32, so memory stays bounded.

pub mod any_plan;
pub mod bands;
pub mod convergence;
pub mod design;
pub mod kept;
pub mod metrics;
pub mod pareto;
pub mod plan;
pub mod statistics;
pub mod sweep;
pub mod tune;

use std::collections::BTreeMap;
use std::ops::Range;
use std::sync::atomic::{AtomicBool, Ordering};

use serde_json::Value;

use crate::sim::{self, Flow, Observer, Spec, Status};

pub use bands::{bands_csv, quantile, Band, Bands};
pub use metrics::{Metric, Shape};
pub use statistics::{
    student_t_975, wilson, Channels, Difference, DifferenceSummary, MetricSummary, Proportion,
    Statistics, VariantStatistics,
};

/// The end of a study: `completed` or `cancelled`, and the statistics over the members
/// that finished (all of them unless cancelled), with their bands. [`run_ensemble`]
/// answers the statistics as their JSON value.
#[derive(Debug, Clone)]
pub struct EnsembleReport<S = Statistics> {
    pub status: Status,
    pub statistics: S,
}

/// The largest number of band samples kept per member and variant.
pub const MAX_BAND_POINTS: usize = 1001;
/// The f32 values the bands of one ensemble may hold (128 MiB).
const BAND_BUDGET: usize = 32 << 20;

/// The spec of one member of one variant (`base` or a `compare` name), runnable alone:
/// its noise seed is the member's, it has no ensemble or comparison of its own, and it is
/// marked as a member ([`Spec::member`]), so that `sim::simulate` runs it as the study's
/// batches do and it is that member bit for bit (SPEC 6.1). None for an unknown variant or
/// a member outside the ensemble.
pub fn member_spec(spec: &Spec, variant: &str, member: usize) -> Option<Spec> {
    let source = spec.variant(variant)?;
    let seed = match &spec.input.ensemble {
        Some(ensemble) if member < ensemble.runs => sim::member_seed(ensemble.seed, member as u64),
        None if member == 0 => spec.seed,
        _ => return None,
    };
    let mut alone = source.with_seed(seed);
    alone.input.ensemble = None;
    alone.input.compare = None;
    alone.variants.clear();
    alone.member = true;
    Some(alone)
}

/// Threads for runs outside the service (the command line, `reproduce`):
/// `BACKSTEP_THREADS`, else the available parallelism.
pub fn default_threads() -> usize {
    std::env::var("BACKSTEP_THREADS")
        .ok()
        .and_then(|v| v.parse().ok())
        .filter(|&t| t >= 1)
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
}

/// [`run`], with the statistics (and those of each progress report) as their JSON value,
/// as the API and the command line write them.
pub fn run_ensemble(
    spec: &Spec,
    threads: usize,
    on_progress: &(dyn Fn(usize, &Value) + Sync),
    cancel: &AtomicBool,
) -> EnsembleReport<Value> {
    let json = |statistics: &Statistics| serde_json::to_value(statistics).expect("statistics");
    let report = run(
        spec,
        threads,
        &|done, running| on_progress(done, &json(running)),
        cancel,
    );
    EnsembleReport {
        status: report.status,
        statistics: json(&report.statistics),
    }
}

/// Runs every member of every variant on `threads` threads and reduces the results in
/// member order. `on_progress(done, running_statistics)` is called at most four times a
/// second while members finish (the running statistics have no bands), and once at the
/// end. Setting `cancel` stops the study between samples; the report then covers the
/// members that had finished.
pub fn run(
    spec: &Spec,
    threads: usize,
    on_progress: &(dyn Fn(usize, &Statistics) + Sync),
    cancel: &AtomicBool,
) -> EnsembleReport {
    run_on(
        &plan::InProcess { threads, cancel },
        &EnsemblePlan::new(spec),
        on_progress,
    )
}

/// [`run`] on any executor (the service runs ensembles in chunks).
pub fn run_on<E: plan::Executor>(
    executor: &E,
    plan: &EnsemblePlan,
    on_progress: &(dyn Fn(usize, &Statistics) + Sync),
) -> EnsembleReport {
    let ran = executor.execute(plan, &|results, done| {
        on_progress(done, &plan.statistics(results, false))
    });
    EnsembleReport {
        status: if ran.complete {
            Status::Completed
        } else {
            Status::Cancelled
        },
        statistics: plan.statistics(&ran.results, true),
    }
}

/// What one member of one variant leaves for the statistics.
#[derive(Debug, Clone)]
pub struct MemberRun {
    status: Status,
    violated: bool,
    settled: bool,
    /// One value per [`Layout::metrics`] entry; None where the metric does not exist.
    metrics: Vec<Option<f64>>,
    /// Band values, point-major: `points x (n + 2)` of e, x1..xn, u; NaN after the end.
    band: Vec<f32>,
}

/// The shape shared by every member: metrics, variants and the band grid.
struct Layout {
    n: usize,
    /// `base` (without variants of its own), then the `compare` variants.
    variants: Vec<(String, Spec)>,
    /// Each metric of [`Metric::ALL`], once per channel for a per-channel metric.
    metrics: Vec<(Metric, Option<usize>)>,
    /// Recorded-sample indices on the band grid, increasing.
    grid: Vec<u64>,
    /// The time of each grid point.
    grid_t: Vec<f64>,
    runs: usize,
}

impl Layout {
    fn new(spec: &Spec) -> Layout {
        let n = spec.n;
        let mut variants = vec![(sim::BASE.to_string(), spec.clone())];
        variants[0].1.variants.clear();
        variants.extend(spec.variants.iter().cloned());
        let mut metrics = Vec::new();
        for &metric in Metric::ALL {
            match metric.shape().channels(n) {
                None => metrics.push((metric, None)),
                Some(count) => metrics.extend((0..count).map(|i| (metric, Some(i)))),
            }
        }
        let runs = spec.member_count();
        let samples = spec.sample_count() as usize;
        let columns = n + 2;
        let by_budget = BAND_BUDGET / (runs * variants.len() * columns).max(1);
        let points = samples.min(MAX_BAND_POINTS).min(by_budget.max(2)).max(1);
        let grid: Vec<u64> = if points <= 1 || samples <= 1 {
            vec![0]
        } else {
            let mut grid: Vec<u64> = (0..points)
                .map(|j| ((j as f64) * (samples - 1) as f64 / (points - 1) as f64).round() as u64)
                .collect();
            grid.dedup();
            grid
        };
        let grid_t = grid
            .iter()
            .map(|&k| (k * spec.sample_every) as f64 * spec.dt)
            .collect();
        Layout {
            n,
            variants,
            metrics,
            grid,
            grid_t,
            runs,
        }
    }

    fn columns(&self) -> usize {
        self.n + 2
    }

    fn member_metrics(&self, spec: &Spec, summary: &sim::Summary) -> Vec<Option<f64>> {
        self.metrics
            .iter()
            .map(|&(metric, channel)| metric.read(summary, spec, channel.unwrap_or(0)))
            .collect()
    }
}

/// The plan of an ensemble or comparison (SPEC 6.7): item k is member k of every variant.
pub struct EnsemblePlan {
    spec: Spec,
    layout: Layout,
}

impl EnsemblePlan {
    pub fn new(spec: &Spec) -> EnsemblePlan {
        EnsemblePlan {
            spec: spec.clone(),
            layout: Layout::new(spec),
        }
    }

    /// The statistics over the members in `results` that finished, in member order, as
    /// [`run`] reports them (with bands when `with_bands`).
    pub fn statistics(&self, results: &[Option<Vec<MemberRun>>], with_bands: bool) -> Statistics {
        statistics(&self.layout, results, with_bands)
    }
}

impl plan::Plan for EnsemblePlan {
    type Item = Vec<MemberRun>;

    fn items(&self) -> usize {
        self.layout.runs
    }

    fn run_item(&self, index: usize, cancel: &AtomicBool) -> Option<Vec<MemberRun>> {
        run_member(&self.spec, &self.layout, index, cancel)
    }

    fn batch(&self) -> usize {
        sim::batch::LANES
    }

    fn run_items(&self, range: Range<usize>, cancel: &AtomicBool) -> Vec<Option<Vec<MemberRun>>> {
        run_members(&self.spec, &self.layout, range, cancel)
    }

    fn encode(&self, item: &Vec<MemberRun>, out: &mut plan::Writer) {
        encode_member(item, out);
    }

    fn decode(&self, input: &mut plan::Reader<'_>) -> Option<Vec<MemberRun>> {
        decode_member(input, self.layout.variants.len())
    }
}

/// Member k of every variant, for storage.
fn encode_member(runs: &[MemberRun], out: &mut plan::Writer) {
    for run in runs {
        out.status(run.status);
        out.u8(u8::from(run.violated) | (u8::from(run.settled) << 1));
        out.count(run.metrics.len());
        for &metric in &run.metrics {
            out.option_f64(metric);
        }
        out.f32s(&run.band);
    }
}

fn decode_member(input: &mut plan::Reader<'_>, variants: usize) -> Option<Vec<MemberRun>> {
    (0..variants)
        .map(|_| {
            let status = input.status()?;
            let flags = input.u8()?;
            let count = input.count()?;
            let metrics = (0..count)
                .map(|_| input.option_f64())
                .collect::<Option<Vec<_>>>()?;
            Some(MemberRun {
                status,
                violated: flags & 1 != 0,
                settled: flags & 2 != 0,
                metrics,
                band: input.f32s()?,
            })
        })
        .collect()
}

/// Keeps the band columns of the grid samples and stops the run on cancellation.
struct BandObserver<'a> {
    grid: &'a [u64],
    next: usize,
    index: u64,
    n: usize,
    values: Vec<f32>,
    cancel: &'a AtomicBool,
}

impl Observer for BandObserver<'_> {
    fn sample(&mut self, sample: &[f64]) -> Flow {
        if self.grid.get(self.next) == Some(&self.index) {
            let n = self.n;
            self.values.push((sample[2] - sample[1]) as f32);
            self.values
                .extend(sample[2..2 + n].iter().map(|&x| x as f32));
            self.values.push(sample[sample.len() - 1] as f32);
            self.next += 1;
        }
        self.index += 1;
        self.check()
    }

    fn check(&mut self) -> Flow {
        if self.cancel.load(Ordering::Relaxed) {
            Flow::Stop
        } else {
            Flow::Continue
        }
    }
}

/// Runs member k of every variant; None when cancelled mid-run.
fn run_member(
    spec: &Spec,
    layout: &Layout,
    member: usize,
    cancel: &AtomicBool,
) -> Option<Vec<MemberRun>> {
    run_members(spec, layout, member..member + 1, cancel)
        .pop()
        .flatten()
}

/// Runs members `range` of every variant, side by side in a batch (SPEC 6.1: each member's
/// results are those of its run alone); None for a member cancelled mid-run.
fn run_members(
    spec: &Spec,
    layout: &Layout,
    range: Range<usize>,
    cancel: &AtomicBool,
) -> Vec<Option<Vec<MemberRun>>> {
    let mut runs: Vec<Option<Vec<MemberRun>>> = range
        .clone()
        .map(|_| Some(Vec::with_capacity(layout.variants.len())))
        .collect();
    for (name, _) in &layout.variants {
        let alone: Vec<Spec> = range
            .clone()
            .map(|member| member_spec(spec, name, member).expect("member in range"))
            .collect();
        let seeds: Vec<u64> = alone.iter().map(|member| member.seed).collect();
        let mut observers: Vec<BandObserver> = alone
            .iter()
            .map(|_| BandObserver {
                grid: &layout.grid,
                next: 0,
                index: 0,
                n: layout.n,
                values: Vec::with_capacity(layout.grid.len() * layout.columns()),
                cancel,
            })
            .collect();
        let outcomes = sim::simulate_seeds(&alone[0], &seeds, &mut observers);
        let results = outcomes.into_iter().zip(observers).zip(&alone);
        for (slot, ((outcome, observer), alone)) in runs.iter_mut().zip(results) {
            if outcome.status == Status::Cancelled {
                *slot = None;
            }
            let Some(member_runs) = slot else {
                continue;
            };
            let mut band = observer.values;
            band.resize(layout.grid.len() * layout.columns(), f32::NAN);
            member_runs.push(MemberRun {
                status: outcome.status,
                violated: outcome.summary.state_violation.is_some(),
                settled: outcome.summary.settled,
                metrics: layout.member_metrics(alone, &outcome.summary),
                band,
            });
        }
    }
    runs
}

/// The statistics over the finished members, in member order.
fn statistics(layout: &Layout, results: &[Option<Vec<MemberRun>>], with_bands: bool) -> Statistics {
    let finished: Vec<&Vec<MemberRun>> = results.iter().flatten().collect();
    let of_variant = |v: usize| -> Vec<&MemberRun> { finished.iter().map(|m| &m[v]).collect() };
    let variants = layout
        .variants
        .iter()
        .enumerate()
        .map(|(v, (name, spec))| {
            let runs = of_variant(v);
            let mut statistics = variant_statistics(layout, &runs, spec.t_end);
            statistics.ms_settling_time = ms_settling_time(layout, &runs, spec.settling_band);
            (name.clone(), statistics)
        })
        .collect();
    let mut differences = Vec::new();
    for a in 0..layout.variants.len() {
        for b in a + 1..layout.variants.len() {
            let metrics = statistics::per_metric(&layout.metrics, |m| {
                let paired: Vec<f64> = finished
                    .iter()
                    .filter_map(|runs| Some(runs[a].metrics[m]? - runs[b].metrics[m]?))
                    .collect();
                DifferenceSummary::of(&paired)
            });
            differences.push(Difference {
                a: layout.variants[a].0.clone(),
                b: layout.variants[b].0.clone(),
                metrics,
            });
        }
    }
    let bands = with_bands.then(|| {
        layout
            .variants
            .iter()
            .enumerate()
            .map(|(v, (name, _))| {
                let members: Vec<&[f32]> = of_variant(v)
                    .iter()
                    .map(|run| run.band.as_slice())
                    .collect();
                (name.clone(), Bands::of(&layout.grid_t, layout.n, &members))
            })
            .collect()
    });
    Statistics {
        bands,
        differences,
        requested_runs: layout.runs,
        runs: finished.len(),
        variants,
    }
}

/// A variant's statistics. The interval of a time (settling time, end time, first violation
/// and time outside kc) is cut to [0, t_end], where every such time lies: Student's interval
/// of a few members' mean can reach past t_end (say 2 members settling at 8 s and 9.9 s of
/// 10 s), which no run can report.
fn variant_statistics(layout: &Layout, runs: &[&MemberRun], t_end: f64) -> VariantStatistics {
    let metrics = statistics::per_metric(&layout.metrics, |m| {
        let values: Vec<f64> = runs.iter().filter_map(|r| r.metrics[m]).collect();
        let summary = MetricSummary::of(&values);
        match layout.metrics[m].0 {
            Metric::SettlingTime
            | Metric::EndTime
            | Metric::StateViolationTime
            | Metric::StateViolationDuration => summary.within(0.0, t_end),
            _ => summary,
        }
    });
    let total = runs.len();
    let count = |pred: &dyn Fn(&MemberRun) -> bool| runs.iter().filter(|r| pred(r)).count();
    let mut status_counts = BTreeMap::new();
    for run in runs {
        *status_counts
            .entry(run.status.as_str().to_string())
            .or_insert(0) += 1;
    }
    VariantStatistics {
        metrics,
        p_barrier_crossed: Proportion::of(count(&|r| r.status == Status::BarrierCrossed), total),
        p_completed: Proportion::of(count(&|r| r.status == Status::Completed), total),
        p_diverged: Proportion::of(count(&|r| r.status == Status::Diverged), total),
        p_state_violation: Proportion::of(count(&|r| r.violated), total),
        p_settled: Proportion::of(count(&|r| r.settled), total),
        ms_settling_time: None,
        status_counts,
    }
}

/// The first band-grid time after which the mean square of z_1 stays below band^2, when
/// every member ran to t_end; None otherwise (SPEC 6.4).
fn ms_settling_time(layout: &Layout, runs: &[&MemberRun], band: f64) -> Option<f64> {
    if runs.is_empty() || runs.iter().any(|r| r.status != Status::Completed) {
        return None;
    }
    let members: Vec<&[f32]> = runs.iter().map(|run| run.band.as_slice()).collect();
    let z1_ms = bands::z1_mean_square(layout.grid_t.len(), layout.n + 2, &members);
    let limit = band * band;
    // The index of the last sample at or above the limit (NaN counts as above).
    match z1_ms.iter().rposition(|v| v.is_nan() || *v >= limit) {
        None => layout.grid_t.first().copied(),
        Some(last) if last + 1 < z1_ms.len() => Some(layout.grid_t[last + 1]),
        Some(_) => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A short example 1 study with a comparison, small enough for a unit test.
    fn small_study() -> Spec {
        let body = serde_json::json!({"preset": "example1", "overrides": {
            "sim": {"t_end": 0.5},
            "ensemble": {"runs": 3, "seed": 7},
            "compare": [{"name": "beta1", "overrides": {"controller": {"beta": 1.0}}}]
        }});
        sim::prepare(&body, &sim::Limits::default()).unwrap().0
    }

    /// Members in batches (SPEC 6.1): the statistics (with bands) are byte for byte the
    /// same on one, two and three threads, whose batches hold other members, and the same
    /// as the members run one at a time, each in a batch of its own.
    #[test]
    fn batches_and_threads_do_not_change_the_statistics() {
        let body = serde_json::json!({"preset": "example1", "overrides": {
            "sim": {"t_end": 1.5},
            "ensemble": {"runs": 7, "seed": 5},
            "compare": [{"name": "beta1", "overrides": {"controller": {"beta": 1.0}}}]
        }});
        let spec = sim::prepare(&body, &sim::Limits::default()).unwrap().0;
        let cancel = AtomicBool::new(false);
        let on = |threads| {
            let report = run(&spec, threads, &|_, _| {}, &cancel);
            serde_json::to_string(&report.statistics).unwrap()
        };
        let one = on(1);
        assert_eq!(one, on(2));
        assert_eq!(one, on(3));
        let plan = EnsemblePlan::new(&spec);
        let alone: Vec<_> = (0..7)
            .map(|k| plan::Plan::run_item(&plan, k, &cancel))
            .collect();
        assert_eq!(
            one,
            serde_json::to_string(&plan.statistics(&alone, true)).unwrap()
        );
    }

    /// The mean-square band z1_ms is the mean of e^2 over the members at every grid sample
    /// (e = z_1, checked against the members' own trajectories), and ms_settling_time is
    /// the first grid time after which it stays below band^2.
    #[test]
    fn mean_square_band_and_its_settling_time() {
        let body = serde_json::json!({"preset": "example1", "overrides": {
            "sim": {"t_end": 4.0, "settling_band": 0.05},
            "noise": {"intensity": 0.1},
            "ensemble": {"runs": 4, "seed": 3}
        }});
        let spec = sim::prepare(&body, &sim::Limits::default()).unwrap().0;
        let report = run(&spec, 2, &|_, _| {}, &AtomicBool::new(false));
        let bands = &report.statistics.bands.as_ref().unwrap()["base"];
        let names = sim::column_names(2);
        let z1 = names.iter().position(|n| n == "z1").unwrap();
        let members: Vec<sim::Recorder> = (0..4)
            .map(|k| {
                let mut recorder = sim::Recorder::default();
                sim::simulate(&member_spec(&spec, "base", k).unwrap(), &mut recorder);
                recorder
            })
            .collect();
        // Bands are f32: compare to single precision.
        for (p, &t) in bands.t.iter().enumerate() {
            let k = (t / spec.sample_dt).round() as usize;
            let exact: f64 = members
                .iter()
                .map(|m| m.columns[z1][k].powi(2))
                .sum::<f64>()
                / 4.0;
            assert!(
                (bands.z1_ms[p] - exact).abs() <= 1e-6 * exact.max(1e-9),
                "{t}"
            );
        }
        let limit = 0.05 * 0.05;
        // z1 starts at 0, leaves the band while the law catches y_d up, and comes back.
        assert!(bands.z1_ms.iter().any(|v| *v >= limit));
        let settling = report.statistics.variants["base"].ms_settling_time.unwrap();
        let at = bands.t.iter().position(|&t| t == settling).unwrap();
        assert!(at > 0);
        assert!(bands.z1_ms[at..].iter().all(|v| *v < limit));
        assert!(bands.z1_ms[at - 1] >= limit);
    }

    /// Two members settling at 8 s and 9.9 s of a 10 s run: the mean is 8.95 s, and Student's
    /// half-width t_0.975(1) x sd / sqrt(2) = 12.706 x 1.3435 / 1.4142 = 12.07 s would put
    /// the interval at [-3.12, 21.02] s; cut to what a run can report, it is [0, 10] s.
    #[test]
    fn a_time_interval_is_cut_to_the_run() {
        let raw = MetricSummary::of(&[8.0, 9.9]);
        let [lo, hi] = raw.ci95.unwrap();
        assert!(
            (lo + 3.12).abs() < 0.01 && (hi - 21.02).abs() < 0.01,
            "{lo} {hi}"
        );
        let cut = raw.clone().within(0.0, 10.0);
        assert_eq!(cut.ci95, Some([0.0, 10.0]));
        assert_eq!((cut.mean, cut.sd, cut.n), (raw.mean, raw.sd, raw.n));
        // A study's time metrics lie in [0, t_end], intervals included.
        let report = run(&small_study(), 2, &|_, _| {}, &AtomicBool::new(false));
        for statistics in report.statistics.variants.values() {
            let value = serde_json::to_value(statistics).unwrap();
            for key in [
                "settling_time",
                "end_time",
                "state_violation_time",
                "state_violation_duration",
            ] {
                if let Some([lo, hi]) = value[key]["ci95"]
                    .as_array()
                    .map(|c| [c[0].as_f64().unwrap(), c[1].as_f64().unwrap()])
                {
                    assert!(
                        (0.0..=0.5).contains(&lo) && (0.0..=0.5).contains(&hi),
                        "{key}: {lo} {hi}"
                    );
                }
            }
        }
    }

    #[test]
    fn statistics_serialise_with_the_keys_of_a_json_map_and_read_back_unchanged() {
        let report = run(&small_study(), 2, &|_, _| {}, &AtomicBool::new(false));
        let statistics = report.statistics;
        assert!(statistics.bands.is_some());
        let text = serde_json::to_string(&statistics).unwrap();
        // A serde_json map orders its keys: the typed statistics write the same bytes.
        let as_map = serde_json::to_value(&statistics).unwrap().to_string();
        assert_eq!(text, as_map);
        let back: Statistics = serde_json::from_str(&text).unwrap();
        assert_eq!(serde_json::to_string(&back).unwrap(), text);
    }
}
