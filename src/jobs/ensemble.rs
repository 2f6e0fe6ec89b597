//! Monte Carlo ensembles and paired comparisons (SPEC 5.5): members run in parallel on
//! common random numbers, and their metrics and per-sample bands are reduced in member
//! order, so the statistics do not depend on the number of threads.
//!
//! What this module decides where SPEC 5.5 is silent:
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

use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Condvar, Mutex};
use std::time::{Duration, Instant};

use serde_json::{json, Map, Value};

use crate::sim::{self, Flow, Observer, Spec, Status, Summary};

/// The end of an ensemble job: `completed` or `cancelled`, and the statistics of SPEC 5.5
/// over the members that finished (all of them unless cancelled).
#[derive(Debug, Clone)]
pub struct EnsembleReport {
    pub status: Status,
    pub statistics: Value,
}

/// The largest number of band samples kept per member and variant.
pub const MAX_BAND_POINTS: usize = 1001;
/// The f32 values the bands of one ensemble may hold (128 MiB).
const BAND_BUDGET: usize = 32 << 20;
/// The shortest interval between two progress reports.
const PROGRESS_INTERVAL: Duration = Duration::from_millis(250);

/// The spec of one member of one variant (`base` or a `compare` name), runnable alone:
/// its noise seed is the member's, and it has no ensemble or comparison of its own.
/// None for an unknown variant or a member outside the ensemble.
pub fn member_spec(spec: &Spec, variant: &str, member: usize) -> Option<Spec> {
    let source = if variant == "base" {
        spec
    } else {
        &spec.variants.iter().find(|(name, _)| name == variant)?.1
    };
    let seed = match &spec.input.ensemble {
        Some(ensemble) if member < ensemble.runs => sim::member_seed(ensemble.seed, member as u64),
        None if member == 0 => spec.seed,
        _ => return None,
    };
    let mut alone = source.with_seed(seed);
    alone.input.ensemble = None;
    alone.input.compare = None;
    alone.variants.clear();
    Some(alone)
}

/// Number of members of the ensemble `spec` describes.
pub fn member_count(spec: &Spec) -> usize {
    spec.input.ensemble.as_ref().map_or(1, |e| e.runs)
}

/// What kind of ensemble `spec` describes, for the job object; None for a single run.
pub fn info(spec: &Spec) -> Option<super::store::EnsembleInfo> {
    super::live::is_ensemble(spec).then(|| super::store::EnsembleInfo {
        runs: member_count(spec),
        variants: variant_names(spec),
    })
}

/// Variant names in order: `base`, then the `compare` names.
pub fn variant_names(spec: &Spec) -> Vec<String> {
    std::iter::once("base".to_string())
        .chain(spec.variants.iter().map(|(name, _)| name.clone()))
        .collect()
}

/// Runs every member of every variant on `threads` threads and reduces the results in
/// member order. `on_progress(done, running_statistics)` is called at most four times a
/// second while members finish (the running statistics have no bands), and once at the
/// end. Setting `cancel` stops the job between samples; the report then covers the
/// members that had finished.
pub fn run_ensemble(
    spec: &Spec,
    threads: usize,
    on_progress: &(dyn Fn(usize, &Value) + Sync),
    cancel: &AtomicBool,
) -> EnsembleReport {
    let runs = member_count(spec);
    let layout = Layout::new(spec);
    let results: Mutex<Vec<Option<Vec<MemberRun>>>> = Mutex::new(vec![None; runs]);
    let next = AtomicUsize::new(0);
    let done = AtomicUsize::new(0);
    let threads = threads.clamp(1, runs.max(1));
    let active = AtomicUsize::new(threads);
    let changed = Condvar::new();

    std::thread::scope(|scope| {
        for _ in 0..threads {
            scope.spawn(|| {
                // Leaves the active count even if a member panics, so progress ends.
                let _leave = Leave {
                    active: &active,
                    changed: &changed,
                    results: &results,
                };
                loop {
                    let member = next.fetch_add(1, Ordering::Relaxed);
                    if member >= runs || cancel.load(Ordering::Relaxed) {
                        break;
                    }
                    let Some(run) = run_member(spec, &layout, member, cancel) else {
                        break;
                    };
                    results.lock().expect("results lock")[member] = Some(run);
                    done.fetch_add(1, Ordering::Release);
                    changed.notify_all();
                }
            });
        }
        // The calling thread reports progress until every worker has left.
        let mut last_report = Instant::now();
        let mut last_done = 0;
        let mut guard = results.lock().expect("results lock");
        while active.load(Ordering::Acquire) > 0 {
            let now_done = done.load(Ordering::Acquire);
            if now_done != last_done && last_report.elapsed() >= PROGRESS_INTERVAL {
                let running = statistics(&layout, &guard, false);
                drop(guard);
                on_progress(now_done, &running);
                last_report = Instant::now();
                last_done = now_done;
                guard = results.lock().expect("results lock");
            }
            guard = changed
                .wait_timeout(guard, PROGRESS_INTERVAL)
                .expect("results lock")
                .0;
        }
    });

    let results = results.into_inner().expect("results lock");
    let done = results.iter().filter(|r| r.is_some()).count();
    let status = if done == runs {
        Status::Completed
    } else {
        Status::Cancelled
    };
    let running = statistics(&layout, &results, false);
    on_progress(done, &running);
    EnsembleReport {
        status,
        statistics: statistics(&layout, &results, true),
    }
}

/// Decrements the active-worker count when a worker ends, and wakes the reporter.
struct Leave<'a> {
    active: &'a AtomicUsize,
    changed: &'a Condvar,
    results: &'a Mutex<Vec<Option<Vec<MemberRun>>>>,
}

impl Drop for Leave<'_> {
    fn drop(&mut self) {
        // Taking the lock orders the decrement with the reporter's check-then-wait.
        let _guard = self.results.lock();
        self.active.fetch_sub(1, Ordering::Release);
        self.changed.notify_all();
    }
}

/// What one member of one variant leaves for the statistics.
#[derive(Debug, Clone)]
struct MemberRun {
    status: Status,
    violated: bool,
    /// One value per [`Layout::metrics`] entry; None where the metric does not exist.
    metrics: Vec<Option<f64>>,
    /// Band values, point-major: `points x (n + 2)` of e, x1..xn, u; NaN after the end.
    band: Vec<f32>,
}

/// The shape shared by every member: metric names, variants and the band grid.
struct Layout {
    n: usize,
    variants: Vec<(String, Spec)>,
    metrics: Vec<(&'static str, Option<usize>)>,
    /// Recorded-sample indices on the band grid, increasing.
    grid: Vec<u64>,
    /// The time of each grid point.
    grid_t: Vec<f64>,
    runs: usize,
}

impl Layout {
    fn new(spec: &Spec) -> Layout {
        let n = spec.n;
        let mut variants = vec![("base".to_string(), spec.clone())];
        variants[0].1.variants.clear();
        variants.extend(spec.variants.iter().cloned());
        let mut metrics: Vec<(&'static str, Option<usize>)> = [
            "output_index",
            "control_effort_index",
            "ise",
            "iae",
            "settling_time",
            "state_violation_time",
            "state_violation_duration",
            "end_time",
        ]
        .into_iter()
        .map(|name| (name, None))
        .collect();
        for (name, count) in [
            ("max_abs_z", n),
            ("max_abs_x", n),
            ("min_barrier_margin", n),
            ("max_abs_alpha", n - 1),
        ] {
            metrics.extend((0..count).map(|i| (name, Some(i))));
        }
        let runs = member_count(spec);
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

    fn member_metrics(&self, spec: &Spec, summary: &Summary) -> Vec<Option<f64>> {
        self.metrics
            .iter()
            .map(|&(name, channel)| {
                let pick = |values: &[f64]| channel.and_then(|i| values.get(i).copied());
                match name {
                    "output_index" => Some(summary.output_index),
                    "control_effort_index" => Some(summary.control_effort_index),
                    "ise" => Some(summary.ise),
                    "iae" => Some(summary.iae),
                    "settling_time" => summary.settling_time,
                    "state_violation_time" => summary.state_violation.as_ref().map(|v| v.time),
                    "state_violation_duration" => {
                        Some(summary.state_violation.as_ref().map_or(0.0, |v| v.duration))
                    }
                    "end_time" => Some(summary.ended_at.as_ref().map_or(spec.t_end, |e| e.time)),
                    "max_abs_z" => pick(&summary.max_abs_z),
                    "max_abs_x" => pick(&summary.max_abs_x),
                    "min_barrier_margin" => pick(&summary.min_barrier_margin),
                    "max_abs_alpha" => pick(&summary.max_abs_alpha),
                    _ => None,
                }
                .filter(|v| v.is_finite())
            })
            .collect()
    }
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
    let mut runs = Vec::with_capacity(layout.variants.len());
    for (name, _) in &layout.variants {
        let alone = member_spec(spec, name, member).expect("member in range");
        let mut observer = BandObserver {
            grid: &layout.grid,
            next: 0,
            index: 0,
            n: layout.n,
            values: Vec::with_capacity(layout.grid.len() * layout.columns()),
            cancel,
        };
        let outcome = sim::simulate(&alone, &mut observer);
        if outcome.status == Status::Cancelled {
            return None;
        }
        let mut band = observer.values;
        band.resize(layout.grid.len() * layout.columns(), f32::NAN);
        runs.push(MemberRun {
            status: outcome.status,
            violated: outcome.summary.state_violation.is_some(),
            metrics: layout.member_metrics(&alone, &outcome.summary),
            band,
        });
    }
    Some(runs)
}

/// The statistics object of SPEC 5.5 over the finished members, in member order.
fn statistics(layout: &Layout, results: &[Option<Vec<MemberRun>>], with_bands: bool) -> Value {
    let finished: Vec<&Vec<MemberRun>> = results.iter().flatten().collect();
    let mut variants = Map::new();
    for (v, (name, _)) in layout.variants.iter().enumerate() {
        let runs: Vec<&MemberRun> = finished.iter().map(|m| &m[v]).collect();
        variants.insert(name.clone(), variant_statistics(layout, &runs));
    }
    let mut differences = Vec::new();
    for a in 0..layout.variants.len() {
        for b in a + 1..layout.variants.len() {
            let mut entry = Map::new();
            entry.insert("a".into(), json!(layout.variants[a].0));
            entry.insert("b".into(), json!(layout.variants[b].0));
            let fields = per_metric(layout, |m| {
                let paired: Vec<f64> = finished
                    .iter()
                    .filter_map(|runs| Some(runs[a].metrics[m]? - runs[b].metrics[m]?))
                    .collect();
                let summary = Summary1::of(&paired);
                json!({"mean": summary.mean, "sd": summary.sd, "ci95": summary.ci95, "n": summary.n})
            });
            entry.extend(fields);
            differences.push(Value::Object(entry));
        }
    }
    let mut statistics = Map::new();
    statistics.insert("runs".into(), json!(finished.len()));
    statistics.insert("requested_runs".into(), json!(layout.runs));
    statistics.insert("variants".into(), Value::Object(variants));
    statistics.insert("differences".into(), Value::Array(differences));
    if with_bands {
        let mut bands = Map::new();
        for (v, (name, _)) in layout.variants.iter().enumerate() {
            let runs: Vec<&MemberRun> = finished.iter().map(|m| &m[v]).collect();
            bands.insert(name.clone(), band_statistics(layout, &runs));
        }
        statistics.insert("bands".into(), Value::Object(bands));
    }
    Value::Object(statistics)
}

/// One JSON field per metric name; vector metrics become arrays over channels.
fn per_metric(layout: &Layout, mut value: impl FnMut(usize) -> Value) -> Map<String, Value> {
    let mut fields = Map::new();
    for (m, &(name, channel)) in layout.metrics.iter().enumerate() {
        let v = value(m);
        match channel {
            None => {
                fields.insert(name.into(), v);
            }
            Some(_) => {
                let entry = fields.entry(name).or_insert_with(|| json!([]));
                entry.as_array_mut().expect("array").push(v);
            }
        }
    }
    fields
}

fn variant_statistics(layout: &Layout, runs: &[&MemberRun]) -> Value {
    let mut fields = per_metric(layout, |m| {
        let values: Vec<f64> = runs.iter().filter_map(|r| r.metrics[m]).collect();
        Summary1::of(&values).to_json()
    });
    let total = runs.len();
    let count = |pred: &dyn Fn(&MemberRun) -> bool| runs.iter().filter(|r| pred(r)).count();
    fields.insert(
        "p_barrier_crossed".into(),
        proportion(count(&|r| r.status == Status::BarrierCrossed), total),
    );
    fields.insert(
        "p_state_violation".into(),
        proportion(count(&|r| r.violated), total),
    );
    fields.insert(
        "p_diverged".into(),
        proportion(count(&|r| r.status == Status::Diverged), total),
    );
    fields.insert(
        "p_completed".into(),
        proportion(count(&|r| r.status == Status::Completed), total),
    );
    let mut statuses = Map::new();
    for run in runs {
        let entry = statuses.entry(run.status.as_str()).or_insert(json!(0));
        *entry = json!(entry.as_u64().unwrap_or(0) + 1);
    }
    fields.insert("status_counts".into(), Value::Object(statuses));
    Value::Object(fields)
}

/// Mean and 5/50/95% quantiles per grid sample of e = y - y_d, each x_i and u, over the
/// members still running at that sample.
fn band_statistics(layout: &Layout, runs: &[&MemberRun]) -> Value {
    let columns = layout.columns();
    let points = layout.grid.len();
    let mut names = vec!["e".to_string()];
    names.extend((1..=layout.n).map(|i| format!("x{i}")));
    names.push("u".into());
    let mut out = Map::new();
    out.insert("t".into(), json!(layout.grid_t));
    let mut members = vec![0usize; points];
    let mut values = Vec::with_capacity(runs.len());
    for (c, name) in names.iter().enumerate() {
        let mut band = [
            Vec::with_capacity(points),
            Vec::with_capacity(points),
            Vec::with_capacity(points),
            Vec::with_capacity(points),
        ];
        for (p, alive) in members.iter_mut().enumerate() {
            values.clear();
            values.extend(
                runs.iter()
                    .map(|r| r.band[p * columns + c] as f64)
                    .filter(|v| v.is_finite()),
            );
            *alive = values.len();
            if values.is_empty() {
                band.iter_mut().for_each(|b| b.push(f64::NAN));
                continue;
            }
            let mean = values.iter().sum::<f64>() / values.len() as f64;
            values.sort_by(f64::total_cmp);
            band[0].push(mean);
            band[1].push(quantile(&values, 0.05));
            band[2].push(quantile(&values, 0.50));
            band[3].push(quantile(&values, 0.95));
        }
        let [mean, q05, q50, q95] = band;
        out.insert(
            name.clone(),
            json!({"mean": mean, "q05": q05, "q50": q50, "q95": q95}),
        );
    }
    out.insert("members".into(), json!(members));
    Value::Object(out)
}

/// The p-quantile of sorted values, linear between order statistics (Hyndman-Fan type 7).
pub fn quantile(sorted: &[f64], p: f64) -> f64 {
    let h = (sorted.len() - 1) as f64 * p;
    let lo = h.floor() as usize;
    let hi = (lo + 1).min(sorted.len() - 1);
    sorted[lo] + (h - lo as f64) * (sorted[hi] - sorted[lo])
}

/// Mean, standard deviation, Student-t 95% interval, min and max of a sample.
#[derive(Debug, Clone, PartialEq)]
pub struct Summary1 {
    pub n: usize,
    pub mean: Option<f64>,
    pub sd: Option<f64>,
    pub ci95: Option<[f64; 2]>,
    pub min: Option<f64>,
    pub max: Option<f64>,
}

impl Summary1 {
    pub fn of(values: &[f64]) -> Summary1 {
        let n = values.len();
        if n == 0 {
            return Summary1 {
                n,
                mean: None,
                sd: None,
                ci95: None,
                min: None,
                max: None,
            };
        }
        let mean = values.iter().sum::<f64>() / n as f64;
        let min = values.iter().copied().fold(f64::INFINITY, f64::min);
        let max = values.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let (sd, ci95) = if n >= 2 {
            let variance =
                values.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / (n - 1) as f64;
            let sd = variance.sqrt();
            let half = student_t_975(n - 1) * sd / (n as f64).sqrt();
            (sd, Some([mean - half, mean + half]))
        } else {
            (0.0, None)
        };
        Summary1 {
            n,
            mean: Some(mean),
            sd: Some(sd),
            ci95,
            min: Some(min),
            max: Some(max),
        }
    }

    fn to_json(&self) -> Value {
        json!({"mean": self.mean, "sd": self.sd, "ci95": self.ci95, "min": self.min,
               "max": self.max, "n": self.n})
    }
}

/// The 97.5% quantile of Student's t with `df` degrees of freedom: a table up to 30, then
/// the Cornish-Fisher expansion about the normal quantile (error below 1e-6 there).
pub fn student_t_975(df: usize) -> f64 {
    const TABLE: [f64; 30] = [
        12.706205, 4.302653, 3.182446, 2.776445, 2.570582, 2.446912, 2.364624, 2.306004, 2.262157,
        2.228139, 2.200985, 2.178813, 2.160369, 2.144787, 2.131450, 2.119905, 2.109816, 2.100922,
        2.093024, 2.085963, 2.079614, 2.073873, 2.068658, 2.063899, 2.059539, 2.055529, 2.051831,
        2.048407, 2.045230, 2.042272,
    ];
    if df == 0 {
        return f64::NAN;
    }
    if df <= TABLE.len() {
        return TABLE[df - 1];
    }
    let z: f64 = 1.959_963_984_540_054;
    let d = df as f64;
    let z3 = z.powi(3);
    let z5 = z.powi(5);
    let z7 = z.powi(7);
    let z9 = z.powi(9);
    z + (z3 + z) / (4.0 * d)
        + (5.0 * z5 + 16.0 * z3 + 3.0 * z) / (96.0 * d * d)
        + (3.0 * z7 + 19.0 * z5 + 17.0 * z3 - 15.0 * z) / (384.0 * d.powi(3))
        + (79.0 * z9 + 776.0 * z7 + 1482.0 * z5 - 1920.0 * z3 - 945.0 * z) / (92160.0 * d.powi(4))
}

/// A proportion k/n with its 95% Wilson score interval.
fn proportion(k: usize, n: usize) -> Value {
    match wilson(k, n) {
        Some((p, lo, hi)) => json!({"p": p, "ci95": [lo, hi], "k": k, "n": n}),
        None => json!({"p": null, "ci95": null, "k": k, "n": n}),
    }
}

/// Wilson's score interval at 95%: (p, lo, hi), None for n = 0.
pub fn wilson(k: usize, n: usize) -> Option<(f64, f64, f64)> {
    if n == 0 {
        return None;
    }
    let z: f64 = 1.959_963_984_540_054;
    let n_f = n as f64;
    let p = k as f64 / n_f;
    let denominator = 1.0 + z * z / n_f;
    let centre = (p + z * z / (2.0 * n_f)) / denominator;
    let half = z / denominator * (p * (1.0 - p) / n_f + z * z / (4.0 * n_f * n_f)).sqrt();
    Some((p, (centre - half).max(0.0), (centre + half).min(1.0)))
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

/// The bands as CSV: variant, t, members, then mean/q05/q50/q95 of e, x1..xn, u.
pub fn bands_csv(statistics: &Value) -> String {
    let mut text = String::new();
    let Some(bands) = statistics["bands"].as_object() else {
        return text;
    };
    let mut header_done = false;
    for (variant, band) in bands {
        let mut columns: Vec<(String, &Vec<Value>)> = Vec::new();
        if let Some(fields) = band.as_object() {
            for (name, value) in fields {
                if let Some(stats) = value.as_object() {
                    for q in ["mean", "q05", "q50", "q95"] {
                        if let Some(list) = stats.get(q).and_then(Value::as_array) {
                            columns.push((format!("{name}_{q}"), list));
                        }
                    }
                }
            }
        }
        // Keep e first, then x1..xn, then u, whatever the map's key order.
        let rank = |name: &str| {
            if name.starts_with("e_") {
                (0, 0)
            } else if let Some(rest) = name.strip_prefix('x') {
                (
                    1,
                    rest.split('_')
                        .next()
                        .and_then(|i| i.parse().ok())
                        .unwrap_or(0),
                )
            } else {
                (2, 0)
            }
        };
        columns.sort_by_key(|(name, _)| rank(name));
        if !header_done {
            let names: Vec<&str> = columns.iter().map(|(n, _)| n.as_str()).collect();
            text.push_str(&format!("variant,t,members,{}\n", names.join(",")));
            header_done = true;
        }
        let t = band["t"].as_array().cloned().unwrap_or_default();
        let members = band["members"].as_array().cloned().unwrap_or_default();
        for (p, time) in t.iter().enumerate() {
            let mut line = format!("{variant},{},{}", number(time), number(&members[p]));
            for (_, list) in &columns {
                line.push(',');
                line.push_str(&number(&list[p]));
            }
            line.push('\n');
            text.push_str(&line);
        }
    }
    text
}

fn number(value: &Value) -> String {
    value
        .as_f64()
        .map(crate::jobs::csv::format_number)
        .unwrap_or_default()
}
