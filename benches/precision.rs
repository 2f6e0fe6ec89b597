//! Work against precision on noise-free Example 1 (SPEC 6.1–6.2), and the cost of the held
//! controller of a sampled-data run.
//!
//!   cargo bench --bench precision
//!
//! 1. For each scheme with a continuous-time controller (`control_dt = 0`, whose limit as
//!    dt -> 0 is what SPEC 6.2 quotes: output index 12.96043, control effort 6425.40), and
//!    for the v1 loop (Euler–Maruyama with the law at every step, `control_dt = dt`), dt is
//!    halved from 0.01 (the sample period, which dt must divide) until the relative error
//!    of both indices is below 0.01 %, or until a run would pass the service's default
//!    step limit (20,000,000 steps). The reference is the Richardson extrapolation of the
//!    three finest `rk4` runs with their observed order, printed with its own error
//!    estimate and beside the figures of SPEC 6.2. Then one run at the largest dt that
//!    reaches each threshold (1 %, 0.1 %, 0.01 %) is timed by criterion, on one thread,
//!    and a table is printed: scheme, index, threshold, dt, steps, time per run, error.
//!    Runs longer than about a second are timed by the median of three plain runs
//!    instead (criterion would take ten), and say so.
//! 2. The held controller: `example1` with its noise (intensity 0.1) at control_dt = 0.001
//!    with m = 8 integration steps per control period (dt = 0.000125), `euler_maruyama`
//!    and `rk4`, against the v1 run at dt = control_dt = 0.001. Criterion times each, and
//!    interleaved rounds (v1, held Euler–Maruyama, held rk4, and the noise-free rk4 run of
//!    the 0.1 % target, `BACKSTEP_BENCH_ROUNDS` rounds, 30 by default) give each run's
//!    thread CPU time and its ratio to v1 with the quartiles of the per-round ratio: CPU
//!    time leaves out the waits for a core that wall time counts on a shared machine.
//!
//! 3. Step-size control (`dopri5`, SPEC 6.2, largest step dt = 0.1) at the tolerances
//!    rtol = atol = 1e-3 .. 1e-6 against the same reference: its steps (accepted points),
//!    thread CPU time (the median of interleaved rounds) and the error of each index,
//!    beside `rk4` at dt = 0.01 and 0.005 (the fixed step that reaches 0.1 % on both) timed
//!    in the same rounds, with the ratio of each run's time to rk4 at 0.005 (median of the
//!    rounds' ratios, with their quartiles).
//!
//! `BACKSTEP_BENCH=held` (or `=precision`, `=adaptive`) runs one of the parts only;
//! `=adaptive` computes the reference with `rk4` alone (no other sweep).
//!
//! `cargo test --all-targets` runs this binary without `--bench`: then it only checks
//! that the runs it would time complete, at the coarsest step.

use std::time::{Duration, Instant};

use backstep::sim::{self, presets::preset, Limits};
use criterion::Criterion;
use serde_json::{json, Value};

/// The relative errors whose cost is measured.
const THRESHOLDS: [f64; 3] = [1e-2, 1e-3, 1e-4];
/// The coarsest step: the sample period, which every dt must divide.
const COARSEST_DT: f64 = 0.01;
/// Runs longer than this service limit are not attempted (SPEC 5: the default max_steps).
const STEP_LIMIT: u64 = 20_000_000;
/// Halvings of the reference scheme (`rk4`): dt down to 0.01 / 2^10, 5,120,001 steps.
const REFERENCE_LEVELS: u32 = 10;
/// The limits of SPEC 6.2, as quoted there.
const SPEC_OUTPUT: f64 = 12.96043;
const SPEC_EFFORT: f64 = 6425.40;
/// Above this wall time a run is timed by three plain runs rather than by criterion.
const CRITERION_UP_TO: Duration = Duration::from_secs(1);

/// A way of stepping Example 1: the scheme and whether the law is continuous-time.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Method {
    label: &'static str,
    scheme: &'static str,
    /// None: control_dt = dt (the v1 loop); Some(0.0): the continuous-time controller.
    control_dt: Option<f64>,
}

const METHODS: [Method; 4] = [
    Method {
        label: "v1 (euler_maruyama, control_dt = dt)",
        scheme: "euler_maruyama",
        control_dt: None,
    },
    Method {
        label: "euler_maruyama",
        scheme: "euler_maruyama",
        control_dt: Some(0.0),
    },
    Method {
        label: "milstein",
        scheme: "milstein",
        control_dt: Some(0.0),
    },
    Method {
        label: "rk4",
        scheme: "rk4",
        control_dt: Some(0.0),
    },
];

/// Validation with the step limit lifted: the reference runs are long.
fn checked(document: &Value) -> sim::Spec {
    let limits = Limits {
        max_steps: u64::MAX / 4,
        ..Limits::default()
    };
    sim::validate(sim::parse_document(document).unwrap(), &limits).unwrap()
}

/// Noise-free Example 1 stepped by `method` at `dt`.
fn noise_free(method: Method, dt: f64) -> sim::Spec {
    let mut document = preset("example1").unwrap();
    document["noise"]["intensity"] = json!(0.0);
    document["sim"]["scheme"] = json!(method.scheme);
    document["sim"]["dt"] = json!(dt);
    // None is the v1 loop: the law at every step, control_dt = dt.
    document["sim"]["control_dt"] = json!(method.control_dt.unwrap_or(dt));
    checked(&document)
}

/// One run of a sweep.
#[derive(Debug, Clone)]
struct Level {
    dt: f64,
    steps: u64,
    output: f64,
    effort: f64,
    wall: Duration,
}

fn run(spec: &sim::Spec) -> (sim::Outcome, Duration) {
    let started = Instant::now();
    let outcome = sim::simulate(spec, &mut ());
    let wall = started.elapsed();
    assert_eq!(outcome.status, sim::Status::Completed);
    (outcome, wall)
}

fn level(method: Method, level: u32) -> Level {
    let dt = COARSEST_DT / f64::from(1u32 << level);
    let spec = noise_free(method, dt);
    let (outcome, wall) = run(&spec);
    Level {
        dt,
        steps: spec.steps + 1,
        output: outcome.summary.output_index,
        effort: outcome.summary.control_effort_index,
        wall,
    }
}

/// Richardson extrapolation of three values at h, h/2, h/4 with their observed order:
/// (extrapolated value, observed order).
fn richardson(coarse: f64, middle: f64, fine: f64) -> (f64, f64) {
    let ratio = (coarse - middle) / (middle - fine);
    (fine + (fine - middle) / (ratio - 1.0), ratio.log2())
}

/// A reference value: the extrapolation of the three finest levels when they converge
/// monotonically with an observed order in [0.5, 8], else the finest value. Its error is
/// the larger of its distance to the finest value and the spread of the three finest
/// (relative).
#[derive(Debug, Clone, Copy)]
struct Reference {
    value: f64,
    order: f64,
    extrapolated: bool,
    error: f64,
}

fn reference(values: &[f64]) -> Reference {
    let n = values.len();
    let (coarse, middle, fine) = (values[n - 3], values[n - 2], values[n - 1]);
    let (extrapolation, order) = richardson(coarse, middle, fine);
    let extrapolated = (0.5..=8.0).contains(&order);
    let value = if extrapolated { extrapolation } else { fine };
    let spread = coarse.max(middle).max(fine) - coarse.min(middle).min(fine);
    let error = (value - fine).abs().max(spread) / value.abs();
    Reference {
        value,
        order,
        extrapolated,
        error,
    }
}

fn relative(value: f64, reference: f64) -> f64 {
    (value / reference - 1.0).abs()
}

/// Halves dt from 0.01 until both indices are within the smallest threshold of the
/// reference, or the next run would pass the step limit, or `max_level` is done.
fn sweep(method: Method, references: Option<(f64, f64)>, max_level: u32) -> Vec<Level> {
    let mut levels = Vec::new();
    for k in 0..=max_level {
        let steps = (50.0 / (COARSEST_DT / f64::from(1u32 << k))).round() as u64;
        if steps > STEP_LIMIT {
            break;
        }
        let next = level(method, k);
        eprintln!(
            "  {:<38} dt = {:<12.6e} output {:.10} effort {:.8} ({:.0} ms)",
            method.label,
            next.dt,
            next.output,
            next.effort,
            next.wall.as_secs_f64() * 1e3
        );
        levels.push(next);
        if let Some((output, effort)) = references {
            let last = levels.last().unwrap();
            let smallest = THRESHOLDS[THRESHOLDS.len() - 1];
            if relative(last.output, output) < smallest && relative(last.effort, effort) < smallest
            {
                break;
            }
        }
    }
    levels
}

/// The time of one run: criterion's samples (the median of per-iteration times), or for a
/// long run the median of three plain runs. The flag says which.
fn time_run(
    criterion: &mut Criterion,
    name: &str,
    spec: &sim::Spec,
    wall: Duration,
) -> (f64, bool) {
    if wall > CRITERION_UP_TO {
        let mut times: Vec<f64> = (0..3).map(|_| run(spec).1.as_secs_f64()).collect();
        times.sort_by(f64::total_cmp);
        return (times[1], false);
    }
    let samples = std::cell::RefCell::new(Vec::new());
    let sample_size = 10;
    let mut group = criterion.benchmark_group("precision");
    group.sample_size(sample_size);
    group.warm_up_time(Duration::from_millis(500));
    group.measurement_time(Duration::from_secs(2));
    group.bench_function(name, |b| {
        b.iter_custom(|iters| {
            let started = Instant::now();
            for _ in 0..iters {
                let outcome = sim::simulate(spec, &mut ());
                std::hint::black_box(outcome.summary.output_index);
            }
            let elapsed = started.elapsed();
            samples.borrow_mut().push((iters, elapsed));
            elapsed
        })
    });
    group.finish();
    // The last `sample_size` calls are the measurement; the ones before are the warm-up.
    let samples = samples.into_inner();
    let mut per_run: Vec<f64> = samples[samples.len() - sample_size..]
        .iter()
        .map(|(iters, elapsed)| elapsed.as_secs_f64() / *iters as f64)
        .collect();
    per_run.sort_by(f64::total_cmp);
    (per_run[sample_size / 2], true)
}

/// The largest dt of a sweep at which an index is within `threshold` of its reference.
fn reaching(
    levels: &[Level],
    threshold: f64,
    index: impl Fn(&Level) -> f64,
    reference: f64,
) -> Option<&Level> {
    levels
        .iter()
        .find(|level| relative(index(level), reference) < threshold)
}

fn precision(criterion: &mut Criterion) {
    eprintln!(
        "reference: rk4 with the continuous-time controller, dt = 0.01 / 2^0..{REFERENCE_LEVELS}"
    );
    let rk4 = METHODS[3];
    let reference_levels = sweep(rk4, None, REFERENCE_LEVELS);
    let output = reference(
        &reference_levels
            .iter()
            .map(|l| l.output)
            .collect::<Vec<_>>(),
    );
    let effort = reference(
        &reference_levels
            .iter()
            .map(|l| l.effort)
            .collect::<Vec<_>>(),
    );
    println!();
    println!("Reference (Richardson on rk4 at dt = 0.01/2^{}..0.01/2^{REFERENCE_LEVELS}, observed order):", REFERENCE_LEVELS - 2);
    for (name, r, spec_value) in [
        ("output index", output, SPEC_OUTPUT),
        ("control effort", effort, SPEC_EFFORT),
    ] {
        println!(
            "  {name:<15} {:.9}  ({}, observed order {:.2}; error estimate {:.1e} relative; SPEC 6.2: {spec_value}, differs by {:.1e})",
            r.value,
            if r.extrapolated {
                "extrapolated"
            } else {
                "finest value: the three finest are not in the asymptotic range"
            },
            r.order,
            r.error,
            relative(spec_value, r.value)
        );
    }

    let mut rows = Vec::new();
    let mut sweeps = Vec::new();
    for method in METHODS {
        let levels = if method == rk4 {
            // The reference runs are rk4's sweep, cut where both indices reach 0.01 %.
            let mut cut = Vec::new();
            for level in &reference_levels {
                cut.push(level.clone());
                let smallest = THRESHOLDS[THRESHOLDS.len() - 1];
                if relative(level.output, output.value) < smallest
                    && relative(level.effort, effort.value) < smallest
                {
                    break;
                }
            }
            cut
        } else {
            eprintln!("sweep: {}", method.label);
            sweep(method, Some((output.value, effort.value)), 30)
        };
        sweeps.push((method, levels));
    }
    // The v1 loop and the continuous-time controller under Euler–Maruyama are one loop.
    for (v1, em) in sweeps[0].1.iter().zip(&sweeps[1].1) {
        assert_eq!(
            (v1.output, v1.effort),
            (em.output, em.effort),
            "dt = {}",
            v1.dt
        );
    }

    let mut timed: Vec<(&'static str, f64, f64, bool)> = Vec::new();
    for (method, levels) in &sweeps {
        for (index, reference_value) in [("output", output.value), ("effort", effort.value)] {
            let value = |level: &Level| {
                if index == "output" {
                    level.output
                } else {
                    level.effort
                }
            };
            for threshold in THRESHOLDS {
                let Some(level) = reaching(levels, threshold, value, reference_value) else {
                    let finest = levels.last().unwrap();
                    rows.push(format!(
                        "| {} | {index} | {} % | not reached at dt >= {:.3e} ({} steps; error there {:.2e}) | | | |",
                        method.label,
                        threshold * 100.0,
                        finest.dt,
                        finest.steps,
                        relative(value(finest), reference_value)
                    ));
                    continue;
                };
                let known = timed
                    .iter()
                    .find(|(label, dt, _, _)| *label == method.label && *dt == level.dt)
                    .map(|&(_, _, seconds, by_criterion)| (seconds, by_criterion));
                let (seconds, by_criterion) = match known {
                    Some(time) => time,
                    None => {
                        let name = format!("{} dt={:e}", method.label, level.dt);
                        let time =
                            time_run(criterion, &name, &noise_free(*method, level.dt), level.wall);
                        timed.push((method.label, level.dt, time.0, time.1));
                        time
                    }
                };
                rows.push(format!(
                    "| {} | {index} | {} % | {:.4e} | {} | {:.2}{} | {:.2e} |",
                    method.label,
                    threshold * 100.0,
                    level.dt,
                    level.steps,
                    seconds * 1e3,
                    if by_criterion { "" } else { " (3 plain runs)" },
                    relative(value(level), reference_value)
                ));
            }
        }
    }

    println!();
    println!("Sweeps (relative error against the reference):");
    println!(
        "| scheme | dt | steps | output index | error | control effort | error | one run (ms) |"
    );
    println!("|---|---|---|---|---|---|---|---|");
    for (method, levels) in &sweeps {
        for level in levels {
            println!(
                "| {} | {:.4e} | {} | {:.9} | {:.2e} | {:.6} | {:.2e} | {:.1} |",
                method.label,
                level.dt,
                level.steps,
                level.output,
                relative(level.output, output.value),
                level.effort,
                relative(level.effort, effort.value),
                level.wall.as_secs_f64() * 1e3
            );
        }
    }
    println!();
    println!("Time to reach a relative error (one run, one thread; median):");
    println!("| scheme | index | threshold | dt | steps | time per run (ms) | achieved error |");
    println!("|---|---|---|---|---|---|---|");
    for row in rows {
        println!("{row}");
    }
}

/// The v1 loop of a spec document: Euler–Maruyama with the law at every step.
fn v1(mut document: serde_json::Value) -> serde_json::Value {
    document["sim"]["scheme"] = json!("euler_maruyama");
    document["sim"]["control_dt"] = document["sim"]["dt"].clone();
    document
}

/// `example1` with its noise at control_dt = 0.001 and `m` integration steps per period.
fn held_spec(scheme: &str, m: u32) -> sim::Spec {
    let mut document = preset("example1").unwrap();
    document["sim"]["scheme"] = json!(scheme);
    document["sim"]["control_dt"] = json!(0.001);
    document["sim"]["dt"] = json!(0.001 / f64::from(m));
    checked(&document)
}

/// CPU time of the calling thread: unlike wall time it does not count the time the thread
/// waits for a core, so runs on a shared machine compare more fairly.
fn thread_cpu() -> Duration {
    let mut now = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `now` is a valid timespec for the call to write.
    let status = unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut now) };
    assert_eq!(status, 0, "clock_gettime(CLOCK_THREAD_CPUTIME_ID)");
    Duration::new(now.tv_sec as u64, now.tv_nsec as u32)
}

/// Wall and thread CPU time of one run, in seconds.
fn timed(spec: &sim::Spec) -> (f64, f64) {
    let (cpu, wall) = (thread_cpu(), Instant::now());
    let outcome = sim::simulate(spec, &mut ());
    let times = (
        wall.elapsed().as_secs_f64(),
        (thread_cpu() - cpu).as_secs_f64(),
    );
    std::hint::black_box(outcome.summary.output_index);
    times
}

fn held(criterion: &mut Criterion) {
    let runs = [
        (
            "v1 dt = control_dt = 0.001",
            checked(&v1(preset("example1").unwrap())),
        ),
        ("held euler_maruyama m = 8", held_spec("euler_maruyama", 8)),
        ("held rk4 m = 8", held_spec("rk4", 8)),
        (
            "noise-free rk4 control_dt = 0, dt = 0.01 (0.1 % output)",
            noise_free(METHODS[3], COARSEST_DT),
        ),
    ];
    let mut group = criterion.benchmark_group("held_controller");
    group.sample_size(20);
    for (name, spec) in &runs[..3] {
        group.bench_function(*name, |b| {
            b.iter(|| sim::simulate(spec, &mut ()).summary.output_index)
        });
    }
    group.finish();

    // Interleaved: every round runs each once, so load drifts hit all alike. Thread CPU
    // time leaves out the waits for a core that wall time counts on a shared machine.
    let rounds: usize = std::env::var("BACKSTEP_BENCH_ROUNDS")
        .ok()
        .and_then(|r| r.parse().ok())
        .unwrap_or(30);
    let mut wall = vec![Vec::new(); runs.len()];
    let mut cpu = vec![Vec::new(); runs.len()];
    for _ in 0..rounds {
        for (k, (_, spec)) in runs.iter().enumerate() {
            let (w, c) = timed(spec);
            wall[k].push(w);
            cpu[k].push(c);
        }
    }
    let median = |values: &[f64]| {
        let mut sorted = values.to_vec();
        sorted.sort_by(f64::total_cmp);
        sorted[sorted.len() / 2]
    };
    let least = |values: &[f64]| values.iter().copied().fold(f64::INFINITY, f64::min);
    let ratios = |times: &[Vec<f64>], k: usize| -> Vec<f64> {
        (0..rounds).map(|r| times[k][r] / times[0][r]).collect()
    };
    println!();
    println!(
        "Held controller ({rounds} interleaved rounds; thread CPU time, wall time in brackets):"
    );
    let quartiles = |values: &[f64]| {
        let mut sorted = values.to_vec();
        sorted.sort_by(f64::total_cmp);
        (sorted[sorted.len() / 4], sorted[(3 * sorted.len()) / 4])
    };
    println!("| run | steps | CPU median (ms) | CPU min (ms) | wall median (ms) | ns a step (CPU median) | ratio to v1, CPU (median of rounds [quartiles]) | ratio to v1, wall |");
    println!("|---|---|---|---|---|---|---|---|");
    for (k, (name, spec)) in runs.iter().enumerate() {
        let steps = spec.steps + 1;
        let t = median(&cpu[k]);
        let (low, high) = quartiles(&ratios(&cpu, k));
        println!(
            "| {name} | {steps} | {:.2} | {:.2} | {:.2} | {:.0} | {:.3}x [{low:.3}, {high:.3}] | {:.2}x |",
            t * 1e3,
            least(&cpu[k]) * 1e3,
            median(&wall[k]) * 1e3,
            t * 1e9 / steps as f64,
            median(&ratios(&cpu, k)),
            median(&ratios(&wall, k)),
        );
    }
}

/// Noise-free Example 1 under `dopri5` at rtol = atol = `tolerance`, steps of at most 0.1.
fn adaptive_spec(tolerance: f64) -> sim::Spec {
    let mut document = preset("example1").unwrap();
    document["noise"]["intensity"] = json!(0.0);
    document["sim"]["scheme"] = json!("dopri5");
    document["sim"]["control_dt"] = json!(0.0);
    document["sim"]["dt"] = json!(0.1);
    document["sim"]["rtol"] = json!(tolerance);
    document["sim"]["atol"] = json!(tolerance);
    checked(&document)
}

/// Part 3: step-size control against fixed-step rk4, in interleaved rounds.
fn adaptive() {
    eprintln!(
        "reference: rk4 with the continuous-time controller, dt = 0.01 / 2^0..{REFERENCE_LEVELS}"
    );
    let levels = sweep(METHODS[3], None, REFERENCE_LEVELS);
    let output = reference(&levels.iter().map(|l| l.output).collect::<Vec<_>>());
    let effort = reference(&levels.iter().map(|l| l.effort).collect::<Vec<_>>());
    let mut runs: Vec<(String, sim::Spec)> = vec![
        ("rk4 dt = 0.005".into(), noise_free(METHODS[3], 0.005)),
        ("rk4 dt = 0.01".into(), noise_free(METHODS[3], 0.01)),
    ];
    for tolerance in [1e-3, 3e-4, 1e-4, 1e-5, 1e-6] {
        runs.push((
            format!("dopri5 tol = {tolerance:e}"),
            adaptive_spec(tolerance),
        ));
    }
    let rounds: usize = std::env::var("BACKSTEP_BENCH_ROUNDS")
        .ok()
        .and_then(|r| r.parse().ok())
        .unwrap_or(30);
    let outcomes: Vec<sim::Outcome> = runs.iter().map(|(_, spec)| run(spec).0).collect();
    let mut cpu = vec![Vec::new(); runs.len()];
    for _ in 0..rounds {
        for (k, (_, spec)) in runs.iter().enumerate() {
            cpu[k].push(timed(spec).1);
        }
    }
    let sorted = |values: &[f64]| {
        let mut sorted = values.to_vec();
        sorted.sort_by(f64::total_cmp);
        sorted
    };
    println!();
    println!(
        "Step-size control against fixed steps, noise-free example1 (reference: output {:.9}, effort {:.6}; {rounds} interleaved rounds, thread CPU time):",
        output.value, effort.value
    );
    println!("| run | steps | output index | error | control effort | error | CPU median (ms) [quartiles] | ratio to rk4 dt = 0.005 (median [quartiles]) |");
    println!("|---|---|---|---|---|---|---|---|");
    for (k, ((name, _), outcome)) in runs.iter().zip(&outcomes).enumerate() {
        let s = &outcome.summary;
        let times = sorted(&cpu[k]);
        let ratios = sorted(
            &(0..rounds)
                .map(|r| cpu[k][r] / cpu[0][r])
                .collect::<Vec<_>>(),
        );
        let quartile = |values: &[f64], q: usize| values[(q * (values.len() - 1)) / 4];
        println!(
            "| {name} | {} | {:.9} | {:.2e} | {:.6} | {:.2e} | {:.2} [{:.2}, {:.2}] | {:.3} [{:.3}, {:.3}] |",
            s.steps,
            s.output_index,
            relative(s.output_index, output.value),
            s.control_effort_index,
            relative(s.control_effort_index, effort.value),
            quartile(&times, 2) * 1e3,
            quartile(&times, 1) * 1e3,
            quartile(&times, 3) * 1e3,
            quartile(&ratios, 2),
            quartile(&ratios, 1),
            quartile(&ratios, 3),
        );
    }
}

/// Under `cargo test --all-targets`: the coarsest runs complete, nothing is timed.
fn smoke() {
    for method in METHODS {
        let (outcome, _) = run(&noise_free(method, COARSEST_DT));
        assert!(outcome.summary.output_index.is_finite());
    }
    let (outcome, _) = run(&held_spec("euler_maruyama", 2));
    assert!(outcome.summary.output_index.is_finite());
    let (outcome, _) = run(&adaptive_spec(1e-5));
    assert!(outcome.summary.output_index.is_finite());
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let benchmarking = args.iter().any(|a| a == "--bench") && !args.iter().any(|a| a == "--test");
    if !benchmarking {
        smoke();
        return;
    }
    let mut criterion = Criterion::default().configure_from_args();
    // BACKSTEP_BENCH=held, =precision or =adaptive runs one part only.
    let only = std::env::var("BACKSTEP_BENCH").unwrap_or_default();
    if only.is_empty() || only == "precision" {
        precision(&mut criterion);
    }
    if only.is_empty() || only == "held" {
        held(&mut criterion);
    }
    if only.is_empty() || only == "adaptive" {
        adaptive();
    }
    criterion.final_summary();
}
