//! Tests of the step-size control of `dopri5` (SPEC 6.2) against mathematics: the order of
//! the pair and the global error against the tolerance on a linear ODE with a closed form,
//! steps that land on the fault onset and samples on their grid, Example 1's indices
//! against `rk4` at a very fine step, and its validation rules.

use serde_json::{json, Value};

use super::adaptive;
use super::plant::Example1;
use super::tests::{build, open_loop, rejected_at, run, with};
use super::*;

/// The harmonic oscillator x1' = x2, x2' = -x1 from (1, 0) to t = 10 (the law is evaluated
/// but u does not enter the plant): its error against (cos t, -sin t) at t_end.
fn oscillator_error(dt: f64, rtol: f64, atol: f64) -> (f64, u64) {
    let t_end = 10.0;
    let mut document = open_loop(&["x2", "-x1"], &["0", "0"], t_end, dt);
    document["noise"]["intensity"] = json!(0.0);
    document["sim"]["x0"] = json!([1.0, 0.0]);
    document["sim"]["scheme"] = json!("dopri5");
    document["sim"]["rtol"] = json!(rtol);
    document["sim"]["atol"] = json!(atol);
    let (outcome, _) = run(&document);
    assert_eq!(
        outcome.status,
        Status::Completed,
        "{:?}",
        outcome.summary.ended_at
    );
    // No step at the floor (the plant's warnings about u are expected: u is not in it).
    let warnings = &outcome.summary.warnings;
    assert!(
        warnings.iter().all(|w| w.path != "sim.rtol"),
        "{warnings:?}"
    );
    let x = &outcome.final_state;
    let error = (x[0] - t_end.cos()).abs().max((x[1] + t_end.sin()).abs());
    (error, outcome.summary.steps)
}

/// With tolerances so loose that every step is accepted at the largest step dt, the
/// global error of the fifth-order solution falls like dt^5: each halving divides it by
/// about 32.
#[test]
fn the_pair_has_order_five_at_the_largest_step() {
    let errors: Vec<f64> = [0.2, 0.1, 0.05, 0.025]
        .iter()
        .map(|&dt| oscillator_error(dt, 0.1, 1.0).0)
        .collect();
    for pair in errors.windows(2) {
        let order = (pair[0] / pair[1]).log2();
        assert!((4.5..5.5).contains(&order), "order {order}: {errors:?}");
    }
}

/// Under step-size control the global error follows the tolerance: it stays within a
/// small multiple of it, and falls about as fast (the slope of log error against log
/// tolerance is near 1 for a pair that advances with its fifth-order solution), while
/// the steps grow like tol^(-1/5).
#[test]
fn global_error_follows_the_tolerance() {
    let tolerances = [1e-4, 1e-6, 1e-8, 1e-10];
    let runs: Vec<(f64, u64)> = tolerances
        .iter()
        .map(|&tol| oscillator_error(10.0, tol, tol))
        .collect();
    for (&tol, &(error, _)) in tolerances.iter().zip(&runs) {
        assert!(error < 50.0 * tol, "tol {tol}: error {error}");
    }
    let points: Vec<(f64, f64)> = tolerances
        .iter()
        .zip(&runs)
        .map(|(tol, (error, _))| (tol.ln(), error.ln()))
        .collect();
    let error_slope = slope(&points);
    assert!(
        (0.7..1.25).contains(&error_slope),
        "slope {error_slope}: {runs:?}"
    );
    let steps: Vec<(f64, f64)> = tolerances
        .iter()
        .zip(&runs)
        .map(|(tol, (_, steps))| (tol.ln(), (*steps as f64).ln()))
        .collect();
    let growth = -slope(&steps);
    assert!(
        (0.15..0.26).contains(&growth),
        "steps grow like tol^-{growth}: {runs:?}"
    );
}

/// The least-squares slope of y on x.
fn slope(points: &[(f64, f64)]) -> f64 {
    let count = points.len() as f64;
    let mean_x = points.iter().map(|p| p.0).sum::<f64>() / count;
    let mean_y = points.iter().map(|p| p.1).sum::<f64>() / count;
    points
        .iter()
        .map(|p| (p.0 - mean_x) * (p.1 - mean_y))
        .sum::<f64>()
        / points.iter().map(|p| (p.0 - mean_x).powi(2)).sum::<f64>()
}

/// Noise-free Example 1 with the continuous-time controller under `dopri5`.
fn example1(rtol: f64, atol: f64) -> Value {
    let mut document = presets::preset("example1").unwrap();
    document["noise"]["intensity"] = json!(0.0);
    document["sim"]["scheme"] = json!("dopri5");
    document["sim"]["control_dt"] = json!(0.0);
    document["sim"]["dt"] = json!(0.1);
    document["sim"]["rtol"] = json!(rtol);
    document["sim"]["atol"] = json!(atol);
    document
}

/// A step lands on the fault onset exactly, wherever it lies, and on t_end; no step is
/// longer than dt (stretched by at most 1 % to land); the samples are at j sample_dt
/// exactly, t_end the last.
#[test]
fn steps_land_on_the_onset_and_samples_stay_on_their_grid() {
    for onset in [10.0, 10.003, 23.456789] {
        let mut document = example1(1e-6, 1e-6);
        document["actuator"]["fault"]["onset"] = json!(onset);
        let spec = build(&document).unwrap();
        let (mut recorder, mut trace) = (Recorder::default(), Vec::new());
        let outcome = adaptive::run_traced(&spec, &Example1, &mut recorder, Some(&mut trace));
        assert_eq!(outcome.status, Status::Completed);
        assert!(trace.contains(&onset), "onset {onset}");
        assert_eq!(trace.first(), Some(&0.0));
        assert_eq!(trace.last(), Some(&50.0));
        assert_eq!(outcome.summary.steps, trace.len() as u64);
        for pair in trace.windows(2) {
            assert!(pair[1] > pair[0] && pair[1] - pair[0] <= 0.101, "{pair:?}");
        }
        let times = &recorder.columns[0];
        assert_eq!(times.len(), 5001);
        for (j, &t) in times.iter().enumerate() {
            let expected = if j == 5000 { 50.0 } else { j as f64 * 0.01 };
            assert_eq!(t.to_bits(), expected.to_bits(), "sample {j}");
        }
        // u jumps at the onset: before it u = v, from it on kappa rho + omega.
        let (v, u) = (&recorder.columns[10], &recorder.columns[12]);
        let before = times.iter().rposition(|&t| t < onset).unwrap();
        assert_eq!(u[before], v[before]);
        assert_ne!(u[before + 1], v[before + 1]);
    }
}

/// Noise-free Example 1 under `rk4` at dt = 0.01 / 64, whose indices are within 1e-6 of
/// their continuous limits (SPEC 6.2: output 12.9604272, effort 6425.40296).
fn fine_rk4() -> Summary {
    let mut reference = presets::preset("example1").unwrap();
    reference["noise"]["intensity"] = json!(0.0);
    reference["sim"]["scheme"] = json!("rk4");
    reference["sim"]["control_dt"] = json!(0.0);
    reference["sim"]["dt"] = json!(0.01 / 64.0);
    let (fine, _) = run(&reference);
    assert_eq!(fine.status, Status::Completed);
    fine.summary
}

/// The larger relative error of the two indices against the fine reference.
fn index_error(summary: &Summary, reference: &Summary) -> f64 {
    let output = (summary.output_index / reference.output_index - 1.0).abs();
    let effort = (summary.control_effort_index / reference.control_effort_index - 1.0).abs();
    output.max(effort)
}

/// Both indices of noise-free Example 1 within 0.1 % of their continuous limit at the
/// default tolerances (rtol = atol = 1e-5), and the error falls as the tolerance shrinks
/// (by more than 3 at each of 1e-3, 1e-5, 1e-6).
#[test]
fn indices_converge_as_the_tolerance_shrinks() {
    let fine = fine_rk4();
    let mut defaults = example1(1e-5, 1e-5);
    let sim = defaults["sim"].as_object_mut().unwrap();
    sim.remove("rtol");
    sim.remove("atol");
    let (outcome, _) = run(&defaults);
    assert_eq!(outcome.status, Status::Completed);
    let at_defaults = index_error(&outcome.summary, &fine);
    assert!(at_defaults < 1e-3, "at the defaults: {at_defaults:e}");
    let errors: Vec<f64> = [1e-3, 1e-5, 1e-6]
        .iter()
        .map(|&tol| {
            let (outcome, _) = run(&example1(tol, tol));
            assert_eq!(outcome.status, Status::Completed);
            index_error(&outcome.summary, &fine)
        })
        .collect();
    assert_eq!(errors[1], at_defaults);
    for pair in errors.windows(2) {
        assert!(pair[1] < pair[0] / 3.0, "{errors:?}");
    }
}

/// No step straddles an event: between two accepted points z_1 and z_2 keep their sign
/// at every sample (but within 2e-3 of a step of its ends, the tolerance to which a
/// crossing is located), and every turn of v that the samples show after the onset (a
/// sample above or below both neighbours, where the hysteresis acts on u) has an accepted
/// point between those neighbours. Without the events steps of 0.02 to 0.1 s would cross
/// z = 0 and v's turns inside.
#[test]
fn steps_end_on_the_crossings_of_z_and_the_turns_of_v() {
    let spec = build(&example1(1e-5, 1e-5)).unwrap();
    let (mut recorder, mut trace) = (Recorder::default(), Vec::new());
    let outcome = adaptive::run_traced(&spec, &Example1, &mut recorder, Some(&mut trace));
    assert_eq!(outcome.status, Status::Completed);
    let times = &recorder.columns[0];
    let (z1, z2, v) = (
        &recorder.columns[4],
        &recorder.columns[5],
        &recorder.columns[10],
    );
    let mut checked = 0;
    for step in trace.windows(2) {
        let (a, b) = (step[0], step[1]);
        let margin = 2e-3 * (b - a);
        let inside: Vec<usize> = (0..times.len())
            .filter(|&j| times[j] > a + margin && times[j] < b - margin)
            .collect();
        for z in [z1, z2] {
            let signs: Vec<bool> = inside.iter().map(|&j| z[j] > 0.0).collect();
            assert!(
                signs.windows(2).all(|w| w[0] == w[1]),
                "z changes sign inside the step [{a}, {b}]"
            );
        }
        checked += inside.len();
    }
    assert!(checked > 4000, "{checked} samples inside steps");
    let mut turns = 0;
    for j in 1..times.len() - 1 {
        if times[j - 1] <= 10.0 {
            continue;
        }
        let (before, after) = (v[j] - v[j - 1], v[j + 1] - v[j]);
        if before * after < 0.0 {
            turns += 1;
            assert!(
                trace.iter().any(|&t| t > times[j - 1] && t < times[j + 1]),
                "no step ends near the turn of v at {}",
                times[j]
            );
        }
    }
    assert!(turns > 100, "{turns} turns");
}

#[test]
fn dopri5_rules_name_their_fields() {
    let base = example1(1e-6, 1e-6);
    let reason = rejected_at(
        &with(&base, "/noise/intensity", json!(0.1)),
        "noise.intensity",
    );
    assert!(reason.contains("noise-free"), "{reason}");
    let reason = rejected_at(
        &with(&base, "/sim/control_dt", json!(0.001)),
        "sim.control_dt",
    );
    assert!(reason.contains("continuously"), "{reason}");
    rejected_at(&with(&base, "/sim/rtol", json!(0.0)), "sim.rtol");
    rejected_at(&with(&base, "/sim/rtol", json!(0.5)), "sim.rtol");
    rejected_at(&with(&base, "/sim/atol", json!(0.0)), "sim.atol");
    rejected_at(&with(&base, "/sim/sample_dt", json!(0.03)), "sim.sample_dt");
    let mut study = base.clone();
    study["convergence"] = json!({"levels": 2});
    rejected_at(&study, "convergence");
    let fixed = with(&base, "/sim/scheme", json!("rk4"));
    let reason = rejected_at(&fixed, "sim.rtol");
    assert!(reason.contains("dopri5"), "{reason}");
    rejected_at(&fixed, "sim.atol");
    // Accepted: control_dt absent, a sample_dt that dt does not divide.
    let mut absent = base.clone();
    absent["sim"].as_object_mut().unwrap().remove("control_dt");
    let spec = build(&absent).unwrap();
    assert_eq!(spec.numerics.control, numerics::Control::Continuous);
    assert!(build(&with(&base, "/sim/dt", json!(0.3))).is_ok());
}
