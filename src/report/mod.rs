//! `backstep reproduce`: the paper's Tables 1 and 2 and Figures 2-11 as paired Monte Carlo
//! comparisons of the finite-time law against beta = 1, written to `docs/REPRODUCTION.md`
//! and `docs/figures/`, for three models of each example: the v1 discrete model (whose
//! indices depend on dt), the converged sampled-data model of the presets with the
//! discretisation error of every index, and the noise-free continuous-time limit; and the
//! barrier-crossing probability against the noise intensity at two step sizes.
//!
//! Every finding is a typed [`Verdict`] on a paired difference: it holds only when the 95%
//! interval excludes 0 by more than the difference's discretisation error.

pub mod figures;

mod baselines;
mod control_period;
mod crossing;
mod document;
mod effect;
mod equal_effort;
mod error;
mod format;
mod gain_fronts;
mod paper_figures;
mod precision;
mod root;
mod transient;
mod verdict;

use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::time::Instant;

use serde_json::{json, Value};

use crate::sim::{self, Limits, Observer, Recorder, Spec};
use crate::study::kept::Members;
use crate::study::{
    self, member_spec, Channels, Difference, Metric, Statistics, VariantStatistics,
};
use crossing::CrossingSweep;
use document::{Document, ExampleFigures, ExampleSection, Representative};
pub use error::ReportError;
use format::{
    digits, halvings, ms, percent, probability, significant, with_error, with_interval, with_n,
    Estimate,
};
use precision::PairedConvergence;
use verdict::Verdict;

/// Arguments of `backstep reproduce`.
#[derive(Debug, Clone, clap::Args)]
pub struct ReproduceArgs {
    /// Paired paths per example and model (each runs the finite-time law and beta = 1).
    #[arg(long, default_value_t = 200)]
    pub runs: usize,
    /// The ensemble seed S; member k uses the noise seed derived from S and k.
    #[arg(long, default_value_t = 2025)]
    pub seed: u64,
    /// Folder for REPRODUCTION.md and figures/.
    #[arg(long, default_value = "docs")]
    pub out: PathBuf,
    /// Worker threads (default: BACKSTEP_THREADS or the available cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Paired paths of each convergence study: the first of the --runs paths (at most
    /// --runs).
    #[arg(long, default_value_t = 20)]
    pub convergence_runs: usize,
    /// Halvings L of dt in the convergence studies of the sampled-data and v1 models
    /// (dt = 1, 1/2, ..., 1/2^L ms), 1 to 8.
    #[arg(long, default_value_t = 2)]
    pub levels: u32,
    /// Coarsest step [s] of the noise-free continuous-time limit.
    #[arg(long, default_value_t = 0.0005)]
    pub limit_dt: f64,
    /// Halvings of dt in the study of the continuous-time limit, 1 to 8.
    #[arg(long, default_value_t = 3)]
    pub limit_levels: u32,
    /// Paths per noise intensity and step size in the barrier-crossing study.
    #[arg(long, default_value_t = 200)]
    pub crossing_runs: usize,
    /// Horizon [s] of the barrier-crossing study (the preset cut at this time).
    #[arg(long, default_value_t = 5.0)]
    pub crossing_horizon: f64,
    /// Paired paths of the baselines' comparison (the first of the ensemble's paths).
    #[arg(long, default_value_t = 40)]
    pub baseline_runs: usize,
    /// Paired paths of the control-period study (Tc = 2, 1, 0.5, 0.25 ms); its crossing
    /// test uses --crossing-runs paths and --crossing-horizon.
    #[arg(long, default_value_t = 20)]
    pub period_runs: usize,
    /// Paired paths of the finite-time claim's study on the transient presets (both laws,
    /// lambda scaled by 1/2, 1 and 2).
    #[arg(long, default_value_t = 20)]
    pub transient_runs: usize,
    /// Paired paths of the baselines' Pareto fronts over a gain scale (five laws at five
    /// scales).
    #[arg(long, default_value_t = 8)]
    pub front_runs: usize,
}

impl ReproduceArgs {
    /// The command line that regenerates the report with these arguments.
    fn command(&self) -> String {
        format!(
            "backstep reproduce --runs {} --seed {} --convergence-runs {} --levels {} \
             --limit-dt {} --limit-levels {} --crossing-runs {} --crossing-horizon {} \
             --baseline-runs {} --period-runs {} --transient-runs {} --front-runs {}",
            self.runs,
            self.seed,
            self.convergence_runs,
            self.levels,
            self.limit_dt,
            self.limit_levels,
            self.crossing_runs,
            self.crossing_horizon,
            self.baseline_runs,
            self.period_runs,
            self.transient_runs,
            self.front_runs
        )
    }

    /// The paths of the convergence studies.
    fn convergence_paths(&self) -> usize {
        self.convergence_runs.min(self.runs)
    }

    fn check(&self) -> Result<(), ReportError> {
        let argument = |flag, requirement: &str| {
            Err(ReportError::Argument {
                flag,
                requirement: requirement.to_string(),
            })
        };
        if self.runs < 2 {
            return argument("--runs", "must be at least 2 for intervals");
        }
        if self.convergence_runs < 1 {
            return argument("--convergence-runs", "must be at least 1");
        }
        if self.period_runs < 2 {
            return argument("--period-runs", "must be at least 2 for intervals");
        }
        if self.front_runs < 2 {
            return argument("--front-runs", "must be at least 2 for intervals");
        }
        if self.transient_runs < 2 {
            return argument("--transient-runs", "must be at least 2 for intervals");
        }
        if self.baseline_runs < 2 {
            return argument("--baseline-runs", "must be at least 2 for intervals");
        }
        if self.crossing_runs < 1 {
            return argument("--crossing-runs", "must be at least 1");
        }
        for (flag, levels) in [
            ("--levels", self.levels),
            ("--limit-levels", self.limit_levels),
        ] {
            if !(1..=8).contains(&levels) {
                return argument(flag, &format!("must be 1 to 8, not {levels}"));
            }
        }
        if !(self.crossing_horizon > 0.0 && self.crossing_horizon <= 50.0) {
            return argument("--crossing-horizon", "must be in (0, 50] s");
        }
        Ok(())
    }
}

/// One of the paper's examples and its table.
struct Example {
    preset: &'static str,
    title: &'static str,
    short: &'static str,
    table: &'static str,
    /// The paper's figure numbers for y, z1, x2, theta, v/u.
    figures: [u32; 5],
    /// (Output Index, Control Effort Index) for the proposed method and for [48].
    paper_proposed: (f64, f64),
    paper_existing: (f64, f64),
    /// The noise intensities of the barrier-crossing study.
    intensities: [f64; 5],
    /// (output, control effort) of the noise-free continuous-time limit of the finite-time
    /// law as SPEC 6.2 states it, where it does.
    spec_limit: Option<(f64, f64)>,
    /// The PID baseline's gains, as the tuner found them (SPEC 6.5).
    pid: baselines::TunedPid,
    /// The noise intensity of the control period's crossing test: one of the crossing
    /// study's where crossings are frequent but not certain.
    period_intensity: f64,
}

const EXAMPLES: [Example; 2] = [
    Example {
        preset: "example1",
        title: "Example 1: the numerical system of eq. (82)",
        short: "Example 1",
        table: "Table 1",
        figures: [2, 3, 4, 5, 6],
        paper_proposed: (7.7010, 1990.8969),
        paper_existing: (8.1984, 1917.3034),
        intensities: [0.1, 0.25, 0.5, 0.75, 1.0],
        spec_limit: Some((12.96043, 6425.40)),
        pid: baselines::TunedPid {
            kp: 46.32,
            ki: 356.6,
            kd: 3.197,
            v_max: 10.0,
            spec: "docs/tune/example1-pid.json",
            effort_bound: 6180.0,
        },
        period_intensity: 1.0,
    },
    Example {
        preset: "example2",
        title: "Example 2: the single-link manipulator of eq. (90)",
        short: "Example 2",
        table: "Table 2",
        figures: [7, 8, 9, 10, 11],
        paper_proposed: (7.2229, 3045.0747),
        paper_existing: (9.1997, 2630.9075),
        intensities: [1.0, 4.0, 8.0, 12.0, 16.0],
        spec_limit: None,
        pid: baselines::TunedPid {
            kp: 5.268,
            ki: 4.268,
            kd: 1.928,
            v_max: 10.0,
            spec: "docs/tune/example2-pid.json",
            effort_bound: 18637.0,
        },
        period_intensity: 12.0,
    },
];

/// The name of the baseline variant.
const BASELINE: &str = "beta1";

/// The step of the v1 model and the coarse step of the crossing study [s]; the presets'
/// dt and control period.
const V1_DT: f64 = 0.001;

/// A discrete model of an example.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Model {
    /// Euler–Maruyama with the law computed at every step (SPEC 2.5): its indices have no
    /// limit as dt -> 0 (SPEC 6.1).
    V1,
    /// The presets: the controller sampled every 1 ms and held, rk4 (SPEC 6.1, 6.2).
    SampledData,
}

impl Model {
    /// The `sim` overrides that make a preset this model at step dt and horizon t_end.
    fn sim(self, dt: f64, t_end: f64) -> Value {
        match self {
            Model::V1 => json!({"scheme": "euler_maruyama", "dt": dt, "control_dt": dt,
                                "t_end": t_end}),
            // The preset's own scheme and control period; only the integration step moves.
            Model::SampledData => json!({"dt": dt, "t_end": t_end}),
        }
    }

    fn short(self) -> &'static str {
        match self {
            Model::V1 => "v1",
            Model::SampledData => "sampled-data",
        }
    }
}

/// The two indices of the paper's tables.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Index {
    Output,
    Effort,
}

impl Index {
    const BOTH: [Index; 2] = [Index::Output, Index::Effort];

    fn metric(self) -> Metric {
        match self {
            Index::Output => Metric::OutputIndex,
            Index::Effort => Metric::ControlEffortIndex,
        }
    }

    /// The metric's name in summaries and convergence studies.
    fn key(self) -> &'static str {
        self.metric().name()
    }

    fn label(self) -> &'static str {
        match self {
            Index::Output => "Output Index, eq. (87)",
            Index::Effort => "Control Effort Index, eq. (88)",
        }
    }

    fn name(self) -> &'static str {
        match self {
            Index::Output => "output index",
            Index::Effort => "control effort index",
        }
    }

    /// The paper's (proposed, existing).
    fn paper(self, example: &Example) -> (f64, f64) {
        match self {
            Index::Output => (example.paper_proposed.0, example.paper_existing.0),
            Index::Effort => (example.paper_proposed.1, example.paper_existing.1),
        }
    }

    /// The paper's proposed - existing: its ordering.
    fn paper_difference(self, example: &Example) -> f64 {
        let (proposed, existing) = self.paper(example);
        proposed - existing
    }

    /// The paper's ordering (or, `reversed`, its opposite) as a statement about the
    /// finite-time law.
    fn claim(self, example: &Example, reversed: bool) -> String {
        let side = if (self.paper_difference(example) < 0.0) != reversed {
            "smaller"
        } else {
            "larger"
        };
        format!("the finite-time law has the {side} {}", self.name())
    }
}

/// Runs the reproduction; returns the process exit status.
pub fn run(args: ReproduceArgs) -> i32 {
    match reproduce(&args) {
        Ok(path) => {
            eprintln!("backstep: wrote {}", path.display());
            0
        }
        Err(message) => {
            eprintln!("backstep: reproduce: {message}");
            1
        }
    }
}

fn reproduce(args: &ReproduceArgs) -> Result<PathBuf, ReportError> {
    args.check()?;
    let figure_dir = args.out.join("figures");
    std::fs::create_dir_all(&figure_dir).map_err(ReportError::io(&figure_dir))?;
    let threads = args.threads.unwrap_or_else(study::default_threads);
    let started = Instant::now();
    let mut examples = Vec::new();
    let mut timings = Vec::new();
    for example in &EXAMPLES {
        let example_started = Instant::now();
        let results = Results::compute(example, args, threads)?;
        let section = write_example(example, &results, args, threads, &figure_dir)?;
        timings.push((example.preset, example_started.elapsed().as_secs_f64()));
        examples.push((example, results, section));
    }
    let text = Document::of(args, &examples).render()?;
    let path = args.out.join("REPRODUCTION.md");
    std::fs::write(&path, text).map_err(ReportError::io(&path))?;
    for (preset, seconds) in timings {
        eprintln!("backstep: {preset}: {seconds:.1} s on {threads} threads");
    }
    eprintln!(
        "backstep: reproduce: {:.1} s in all",
        started.elapsed().as_secs_f64()
    );
    Ok(path)
}

/// A checked spec: `preset` with the merge patch `overrides`, without the service's limit
/// on ensemble members.
fn prepare(preset: &str, overrides: &Value) -> Result<Spec, ReportError> {
    let body = json!({"preset": preset, "overrides": overrides});
    sim::prepare(&body, &report_limits())
        .map(|(spec, _)| spec)
        .map_err(|problems| ReportError::Spec {
            preset: preset.to_string(),
            problems: format!("{problems:?}"),
        })
}

/// The service's limits without its limit on ensemble members.
fn report_limits() -> Limits {
    Limits {
        max_runs: usize::MAX,
        ..Limits::default()
    }
}

/// An ensemble of `runs` paired paths of both laws: `sim` overrides, the ensemble and the
/// beta = 1 variant.
fn paired_spec(preset: &str, sim: Value, runs: usize, seed: u64) -> Result<Spec, ReportError> {
    prepare(
        preset,
        &json!({
            "sim": sim,
            "ensemble": {"runs": runs, "seed": seed},
            "compare": [{"name": BASELINE, "overrides": {"controller": {"beta": 1.0}}}]
        }),
    )
}

/// `f` of members 0..runs of `variant` of `spec`, on `threads` threads taking the next
/// batch of [`sim::batch::LANES`] members as they finish: the members of a batch run side
/// by side (`sim::simulate_seeds`), each bit for bit its run alone through `member_spec`
/// (SPEC 6.1), member k reporting to its own `observer()`; `f` gets the member's spec, its
/// outcome and its observer. The results in member order.
fn by_member<T: Send, O: Observer>(
    spec: &Spec,
    variant: &str,
    runs: usize,
    threads: usize,
    observer: impl Fn() -> O + Sync,
    f: impl Fn(&Spec, sim::Outcome, O) -> T + Sync,
) -> Vec<T> {
    use std::sync::atomic::{AtomicUsize, Ordering};
    let lanes = sim::batch::LANES;
    let batches = runs.div_ceil(lanes);
    let next = AtomicUsize::new(0);
    let out = std::sync::Mutex::new((0..runs).map(|_| None).collect::<Vec<Option<T>>>());
    std::thread::scope(|scope| {
        for _ in 0..threads.clamp(1, batches.max(1)) {
            scope.spawn(|| loop {
                let batch = next.fetch_add(1, Ordering::Relaxed);
                if batch >= batches {
                    break;
                }
                let members = batch * lanes..((batch + 1) * lanes).min(runs);
                let alone: Vec<Spec> = members
                    .clone()
                    .map(|k| member_spec(spec, variant, k).expect("member"))
                    .collect();
                let seeds: Vec<u64> = alone.iter().map(|member| member.seed).collect();
                let mut observers: Vec<O> = alone.iter().map(|_| observer()).collect();
                let outcomes = sim::simulate_seeds(&alone[0], &seeds, &mut observers);
                let values: Vec<T> = alone
                    .iter()
                    .zip(outcomes)
                    .zip(observers)
                    .map(|((member, outcome), observer)| f(member, outcome, observer))
                    .collect();
                let mut out = out.lock().expect("results");
                for (k, value) in members.zip(values) {
                    out[k] = Some(value);
                }
            });
        }
    });
    out.into_inner()
        .expect("results")
        .into_iter()
        .map(|value| value.expect("every member ran"))
        .collect()
}

/// Runs an ensemble, telling stderr how far it is.
fn run_study(spec: &Spec, threads: usize, what: &str) -> Statistics {
    run_study_keeping(spec, threads, what).0
}

/// [`run_study`], keeping the members.
fn run_study_keeping(spec: &Spec, threads: usize, what: &str) -> (Statistics, Members) {
    let cancel = AtomicBool::new(false);
    let runs = spec.member_count();
    let progress = |done: usize, _: &Statistics| {
        eprint!("\rbackstep: {what}: {done}/{runs} paths");
    };
    let (report, members) = study::kept::run_keeping(spec, threads, &progress, &cancel);
    eprintln!();
    (report.statistics, members)
}

/// Everything the report computes for one example.
struct Results {
    /// The sampled-data model as the presets run it, with its ensemble.
    spec: Spec,
    /// Its statistics (without bands) and its bands.
    sampled: Statistics,
    /// Its members, for the representative path and the comparison at equal effort.
    sampled_members: Members,
    bands: std::collections::BTreeMap<String, study::Bands>,
    /// The v1 model at dt = 1 ms.
    v1: Statistics,
    /// Convergence studies: the sampled-data model and the v1 model (on the first paths),
    /// and the noise-free continuous-time limit.
    sampled_convergence: PairedConvergence,
    v1_convergence: PairedConvergence,
    limit: PairedConvergence,
    crossing: CrossingSweep,
    /// Both laws at equal control effort (SPEC 6.5 sweeps).
    equal_effort: equal_effort::EqualEffort,
    /// The baselines of SPEC 2.4 and the networks' sensitivity.
    baselines: baselines::Baselines,
    /// Both laws at four control periods.
    control_period: control_period::ControlPeriod,
    /// The finite-time claim on the transient presets.
    transient: transient::Transient,
    /// The baselines' fronts over a gain scale.
    gain_fronts: gain_fronts::GainFronts,
}

impl Results {
    fn compute(
        example: &Example,
        args: &ReproduceArgs,
        threads: usize,
    ) -> Result<Self, ReportError> {
        let preset = example.preset;
        let spec = paired_spec(preset, json!({}), args.runs, args.seed)?;
        let (mut sampled, sampled_members) =
            run_study_keeping(&spec, threads, &format!("{preset}: sampled-data model"));
        let bands = sampled.bands.take().unwrap_or_default();
        let v1_spec = paired_spec(
            preset,
            Model::V1.sim(V1_DT, spec.t_end),
            args.runs,
            args.seed,
        )?;
        let mut v1 = run_study(&v1_spec, threads, &format!("{preset}: v1 model"));
        v1.bands = None;
        let ensemble = json!({"runs": args.convergence_paths(), "seed": args.seed});
        let sampled_convergence = PairedConvergence::run(
            preset,
            &json!({ "ensemble": ensemble }),
            args.levels,
            threads,
            "sampled-data convergence",
        )?;
        // Euler–Maruyama with the continuous-time controller is the v1 loop bit for bit, and
        // its levels share one Brownian path (SPEC 6.1): the v1 model at dt / 2^l.
        let v1_convergence = PairedConvergence::run(
            preset,
            &json!({
                "sim": {"scheme": "euler_maruyama", "dt": V1_DT, "control_dt": 0.0},
                "ensemble": ensemble
            }),
            args.levels,
            threads,
            "v1 refinement",
        )?;
        let limit = PairedConvergence::run(
            preset,
            &json!({
                "noise": {"intensity": 0.0},
                "sim": {"scheme": "rk4", "dt": args.limit_dt, "control_dt": 0.0}
            }),
            args.limit_levels,
            threads,
            "continuous-time limit",
        )?;
        let crossing = CrossingSweep::run(example, args, V1_DT, threads)?;
        let equal_effort =
            equal_effort::EqualEffort::run(example, args, threads, (&sampled, &sampled_members))?;
        let baselines = baselines::Baselines::run(example, args, threads)?;
        let control_period = control_period::ControlPeriod::run(example, args, threads)?;
        let transient = transient::Transient::run(example, args, threads)?;
        let gain_fronts = gain_fronts::GainFronts::run(example, args, threads)?;
        Ok(Results {
            gain_fronts,
            transient,
            control_period,
            baselines,
            equal_effort,
            spec,
            sampled,
            sampled_members,
            bands,
            v1,
            sampled_convergence,
            v1_convergence,
            limit,
            crossing,
        })
    }

    /// The verdicts on both indices in the three models.
    fn verdicts(&self, example: &Example) -> Result<Verdicts, ReportError> {
        let sampled = Compared::of(&self.sampled)?;
        let v1 = Compared::of(&self.v1)?;
        let of = |index: Index| -> (Verdict, Verdict, Verdict) {
            let paper = index.paper_difference(example);
            let interval = |c: &Compared| c.metric(index.metric(), None)[2].and_then(|d| d.ci95);
            let error = self.sampled_convergence.of_difference(index).error_at_dt();
            let limit = self.limit.of_difference(index);
            (
                Verdict::of(paper, interval(&sampled), Some(error)),
                Verdict::of(paper, interval(&v1), None),
                Verdict::of(
                    paper,
                    Some([limit.limit, limit.limit]),
                    Some(limit.error_of_limit()),
                ),
            )
        };
        let (output, effort) = (of(Index::Output), of(Index::Effort));
        Ok(Verdicts {
            sampled: [output.0, effort.0],
            v1: [output.1, effort.1],
            limit: [output.2, effort.2],
        })
    }
}

/// The verdicts on the paper's orderings of one example, by model, in the order of
/// [`Index::BOTH`].
struct Verdicts {
    sampled: [Verdict; 2],
    /// At the v1 model's own dt, without a discretisation error (it has no limit).
    v1: [Verdict; 2],
    limit: [Verdict; 2],
}

/// The statistics the report sets side by side: the finite-time law (`base`), the
/// baseline, and their paired difference (None if the study has no such pair).
struct Compared<'a> {
    base: &'a VariantStatistics,
    baseline: &'a VariantStatistics,
    difference: Option<&'a Difference>,
}

impl Compared<'_> {
    fn of(statistics: &Statistics) -> Result<Compared<'_>, ReportError> {
        let variant = |name: &str| {
            statistics
                .variants
                .get(name)
                .ok_or_else(|| ReportError::MissingVariant(name.to_string()))
        };
        Ok(Compared {
            base: variant(sim::BASE)?,
            baseline: variant(BASELINE)?,
            difference: statistics.differences.iter().find(|d| d.b == BASELINE),
        })
    }

    /// A metric (channel `channel` of a per-channel one) of the base, the baseline and the
    /// difference.
    fn metric(&self, metric: Metric, channel: Option<usize>) -> [Option<Estimate>; 3] {
        [
            pick(self.base.metric(metric), channel).map(Estimate::from),
            pick(self.baseline.metric(metric), channel).map(Estimate::from),
            pick(self.difference.and_then(|d| d.metric(metric)), channel).map(Estimate::from),
        ]
    }
}

/// A scalar metric's statistics, or one channel's.
fn pick<T>(statistics: Option<&Channels<T>>, channel: Option<usize>) -> Option<&T> {
    match channel {
        None => statistics?.scalar(),
        Some(i) => statistics?.channel(i),
    }
}

/// Runs the representative paths, draws the figures, keeps the statistics beside the
/// report and writes the example's section.
fn write_example(
    example: &Example,
    results: &Results,
    args: &ReproduceArgs,
    threads: usize,
    figure_dir: &Path,
) -> Result<ExampleSection, ReportError> {
    let spec = &results.spec;
    let started = Instant::now();
    // The representative path: the member whose finite-time output index is the median.
    // The sampled-data ensemble's own members (run again only should one be missing).
    let kept: Option<Vec<f64>> = results
        .sampled_members
        .metric(0, study::Metric::OutputIndex)
        .into_iter()
        .collect();
    let outputs = kept.unwrap_or_else(|| {
        by_member(
            spec,
            sim::BASE,
            args.runs,
            threads,
            || (),
            |_, outcome, ()| outcome.summary.output_index,
        )
    });
    let mut indexed: Vec<(f64, usize)> = outputs.into_iter().zip(0..).collect();
    indexed.sort_by(|a, b| a.0.total_cmp(&b.0));
    let (median_index, representative) = indexed[(indexed.len() - 1) / 2];
    let record = |variant: &str| {
        let member = member_spec(spec, variant, representative).expect("member");
        let mut recorder = Recorder::default();
        let outcome = sim::simulate(&member, &mut recorder);
        (outcome, recorder.columns)
    };
    let (base_outcome, base_columns) = record(sim::BASE);
    let (_, baseline_columns) = record(BASELINE);
    eprintln!(
        "backstep: {}: representative path: member {representative} of {} ({:.1} s)",
        example.preset,
        args.runs,
        started.elapsed().as_secs_f64()
    );
    let started = Instant::now();
    let names = sim::column_names(spec.n);
    let variant_bands = |variant: &str| {
        results.bands.get(variant).ok_or_else(|| {
            ReportError::Study(format!("{}: no bands of `{variant}`", example.preset))
        })
    };
    let written = paper_figures::draw_figures(
        example,
        spec,
        (variant_bands(sim::BASE)?, variant_bands(BASELINE)?),
        results.sampled.runs,
        &names,
        &base_columns,
        &baseline_columns,
        representative,
        figure_dir,
    )?;
    let crossing_figure = format!("{}-crossing.svg", example.preset);
    results
        .crossing
        .draw(example, &figure_dir.join(&crossing_figure))?;

    write_json(
        figure_dir,
        format!("{}-statistics.json", example.preset),
        &results.sampled,
    )?;
    write_json(
        figure_dir,
        format!("{}-v1-statistics.json", example.preset),
        &results.v1,
    )?;
    write_json(
        figure_dir,
        format!("{}-studies.json", example.preset),
        &json!({
            "sampled_data_convergence": results.sampled_convergence.to_json(),
            "v1_refinement": results.v1_convergence.to_json(),
            "continuous_limit": results.limit.to_json(),
            "crossing": results.crossing.to_json(),
        }),
    )?;
    write_json(
        figure_dir,
        format!("{}-equal-effort.json", example.preset),
        &results.equal_effort,
    )?;
    write_json(
        figure_dir,
        format!("{}-baselines.json", example.preset),
        &results.baselines,
    )?;
    write_json(
        figure_dir,
        format!("{}-control-period.json", example.preset),
        &results.control_period,
    )?;
    write_json(
        figure_dir,
        format!("{}-transient.json", example.preset),
        &results.transient,
    )?;
    write_json(
        figure_dir,
        format!("{}-gain-fronts.json", example.preset),
        &results.gain_fronts,
    )?;
    let fronts_figure = format!("{}-gain-fronts.svg", example.preset);
    results
        .gain_fronts
        .draw(example, &figure_dir.join(&fronts_figure))?;

    eprintln!(
        "backstep: {}: figures and statistics written ({:.1} s)",
        example.preset,
        started.elapsed().as_secs_f64()
    );
    document::example_section(
        example,
        results,
        args,
        &Representative {
            member: representative,
            median_index,
            summary: &base_outcome.summary,
        },
        &ExampleFigures {
            paper: &written,
            crossing: &crossing_figure,
            fronts: &fronts_figure,
        },
    )
}

/// Writes `value` as pretty JSON to `name` in `dir`.
fn write_json(dir: &Path, name: String, value: &impl serde::Serialize) -> Result<(), ReportError> {
    let path = dir.join(name);
    let text = serde_json::to_string_pretty(value).expect("json") + "\n";
    std::fs::write(&path, text).map_err(ReportError::io(&path))
}
