//! The cost of a sweep against one ensemble of the same number of runs (SPEC 6.5):
//!
//!   cargo bench --bench sweep
//!
//! A 20-point sweep of 50-member `example1` ensembles (1,000 runs; the axis is gamma_1,
//! which does not change the work of a step) against one 1,000-member ensemble, both on the
//! v1 loop (Euler–Maruyama, the law at every 1 ms step) on `BACKSTEP_THREADS` threads
//! (default: all), timed interleaved (ensemble, sweep, sweep, ensemble, ...) so that the
//! load of a shared machine falls on both alike. Prints each time, the medians and the
//! ratio sweep / ensemble.
//!
//! `cargo test --all-targets` runs this binary without `--bench`: then it only checks, on
//! 2-point, 2-member versions, that both complete.

use std::sync::atomic::AtomicBool;
use std::time::Instant;

use backstep::sim::{self, validate::sweep::sweep_points, Limits};
use backstep::study::{self, sweep::run_sweep};
use serde_json::json;

fn checked(overrides: serde_json::Value) -> sim::Spec {
    let body = json!({"preset": "example1", "overrides": overrides});
    sim::prepare(&body, &Limits::default()).unwrap().0
}

fn median(mut times: Vec<f64>) -> f64 {
    times.sort_by(f64::total_cmp);
    times[times.len() / 2]
}

fn main() {
    let bench = std::env::args().any(|a| a == "--bench");
    let (points, members, rounds) = if bench { (20, 50, 3) } else { (2, 2, 1) };
    let common = json!({"sim": {"scheme": "euler_maruyama"}});
    let mut ensemble = common.clone();
    ensemble["ensemble"] = json!({"runs": points * members, "seed": 1});
    let ensemble = checked(ensemble);
    let mut sweep = common;
    sweep["ensemble"] = json!({"runs": members, "seed": 1});
    sweep["sweep"] =
        json!({"axes": [{"path": "controller.gamma.0", "lo": 0.2, "hi": 0.4, "points": points}]});
    let sweep = checked(sweep);
    let points = sweep_points(&sweep, &Limits::default());
    let threads = study::default_threads();
    let cancel = AtomicBool::new(false);
    let time_ensemble = || {
        let started = Instant::now();
        let report = study::run(&ensemble, threads, &|_, _| {}, &cancel);
        assert_eq!(report.statistics.runs, ensemble.member_count());
        started.elapsed().as_secs_f64()
    };
    let time_sweep = || {
        let started = Instant::now();
        let report = run_sweep(vec!["controller.gamma.0".into()], &points, threads, &cancel);
        assert_eq!(report.sweep.points.len(), points.len());
        started.elapsed().as_secs_f64()
    };
    let (mut ensembles, mut sweeps) = (Vec::new(), Vec::new());
    for round in 0..rounds {
        if round % 2 == 0 {
            ensembles.push(time_ensemble());
            sweeps.push(time_sweep());
        } else {
            sweeps.push(time_sweep());
            ensembles.push(time_ensemble());
        }
        println!(
            "round {round}: ensemble {:.2} s, sweep {:.2} s",
            ensembles[round], sweeps[round]
        );
    }
    let (e, s) = (median(ensembles), median(sweeps));
    println!(
        "{threads} threads: {}-member ensemble {e:.2} s, {}-point sweep of {members} members {s:.2} s (medians of {rounds}); sweep / ensemble = {:.3}",
        ensemble.member_count(),
        points.len(),
        s / e
    );
}
