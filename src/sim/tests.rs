//! Tests of the closed loop against mathematics: the stepper's strong order, determinism,
//! barriers, the custom-plant path, and every validation rule.

use serde_json::{json, Value};

use super::*;

fn preset_document(name: &str) -> Value {
    presets::preset(name).expect("preset exists")
}

pub(super) fn build(document: &Value) -> Result<Spec, Vec<Problem>> {
    let input = parse_document(document)?;
    validate(input, &Limits::default())
}

pub(super) fn run(document: &Value) -> (Outcome, Recorder) {
    let spec = build(document).expect("valid spec");
    let mut recorder = Recorder::default();
    let outcome = simulate(&spec, &mut recorder);
    (outcome, recorder)
}

/// A test spec whose plant is given by expressions and whose controller cannot reach a
/// barrier (kb far away): the stepper alone is under test.
pub(super) fn open_loop(drift: &[&str], diffusion: &[&str], t_end: f64, dt: f64) -> Value {
    let n = drift.len();
    json!({
        "plant": {"model": "custom", "drift": drift, "diffusion": diffusion},
        "reference": {"sines": []},
        "controller": {
            "lambda": vec![1.0; n], "sigma": vec![0.0; n], "gamma": vec![1.0; n],
            "kb": vec![1e3; n],
            "networks": (0..n).map(|_| json!({"inputs": ["x1"], "width": 1.0,
                "grid": {"lo": 0.0, "hi": 0.0, "per_axis": 1}})).collect::<Vec<_>>()
        },
        "noise": {"intensity": 1.0, "seed": 1},
        "sim": {"t_end": t_end, "dt": dt, "sample_dt": t_end, "x0": vec![1.0; n]}
    })
}

/// Strong order of Euler–Maruyama on geometric Brownian motion
/// dX = mu X dt + s X dW, X(0) = 1, whose exact solution is
/// X(T) = exp((mu - s^2/2) T + s W(T)). A second channel with drift 0 and diffusion 1 on the
/// shared Brownian motion integrates W exactly, so each run carries its own W(T).
/// The mean absolute error at T = 1 over many paths must fall like dt^0.5.
#[test]
fn euler_maruyama_has_strong_order_one_half() {
    let (mu, s) = (1.5, 1.0);
    let paths = 600;
    let mut points = Vec::new();
    for level in 3..=8 {
        let dt = 0.5f64.powi(level);
        let mut document = open_loop(
            &[&format!("{mu}*x1"), "0"],
            &[&format!("{s}*x1"), "1"],
            1.0,
            dt,
        );
        document["sim"]["x0"] = json!([1.0, 0.0]);
        let mut total = 0.0;
        for seed in 0..paths {
            document["noise"]["seed"] = json!(seed);
            let (outcome, recorder) = run(&document);
            assert_eq!(outcome.status, Status::Completed);
            let x1 = *recorder.columns[2].last().unwrap();
            let w = *recorder.columns[3].last().unwrap();
            let exact = ((mu - s * s / 2.0) + s * w).exp();
            total += (x1 - exact).abs();
        }
        points.push((dt.ln(), (total / paths as f64).ln()));
    }
    let count = points.len() as f64;
    let mean_x = points.iter().map(|p| p.0).sum::<f64>() / count;
    let mean_y = points.iter().map(|p| p.1).sum::<f64>() / count;
    let slope = points
        .iter()
        .map(|p| (p.0 - mean_x) * (p.1 - mean_y))
        .sum::<f64>()
        / points.iter().map(|p| (p.0 - mean_x).powi(2)).sum::<f64>();
    assert!(
        (slope - 0.5).abs() < 0.1,
        "fitted strong order {slope}, points {points:?}"
    );
}

/// With additive noise of intensity q on dX = -X dt, the exact Euler–Maruyama recursion is
/// x_{k+1} = (1 - dt) x_k + q dW_k; intensity 0 gives (1 - dt)^N exactly.
#[test]
fn deterministic_decay_matches_the_euler_recursion() {
    let mut document = open_loop(&["-x1"], &["1"], 5.0, 0.01);
    document["noise"]["intensity"] = json!(0.0);
    let (outcome, recorder) = run(&document);
    assert_eq!(outcome.status, Status::Completed);
    let x = *recorder.columns[2].last().unwrap();
    assert!((x - 0.99f64.powi(500)).abs() < 1e-14, "{x}");
    assert_eq!(outcome.summary.steps, 501);
    assert_eq!(outcome.summary.samples, 2);
    // |z1| = 0.99^k first drops below the band 0.05 at k = 299 (0.99^298 > 0.05 > 0.99^299).
    let settling = outcome.summary.settling_time.expect("settles");
    assert!((settling - 2.99).abs() < 1e-9, "{settling}");
}

#[test]
fn noise_intensity_scales_the_increments() {
    // dX = dW scaled by q: X(T) is q times the path of intensity 1, step by step.
    let mut document = open_loop(&["0"], &["1"], 1.0, 0.01);
    let (_, unit) = run(&document);
    document["noise"]["intensity"] = json!(0.25);
    let (_, quarter) = run(&document);
    let (a, b) = (unit.columns[2][1] - 1.0, quarter.columns[2][1] - 1.0);
    assert!((b - 0.25 * a).abs() < 1e-12, "{a} {b}");
}

#[test]
fn independent_channels_get_different_increments() {
    let mut document = open_loop(&["0", "0"], &["1", "1"], 1.0, 0.01);
    let (_, shared) = run(&document);
    assert_eq!(shared.columns[2][1], shared.columns[3][1]);
    document["noise"]["channels"] = json!("independent");
    let (_, independent) = run(&document);
    assert_ne!(independent.columns[2][1], independent.columns[3][1]);
}

#[test]
fn same_spec_and_seed_give_bit_identical_runs() {
    for name in ["example1", "example2"] {
        let mut document = preset_document(name);
        document["sim"]["t_end"] = json!(20.0);
        let (a, ra) = run(&document);
        let (b, rb) = run(&document);
        assert_eq!(a.status, b.status);
        assert_eq!(ra.columns, rb.columns, "{name}: trajectories differ");
        let mut sa = a.summary.clone();
        let mut sb = b.summary.clone();
        sa.wall_ms = 0.0;
        sb.wall_ms = 0.0;
        assert_eq!(sa, sb);
        document["noise"]["seed"] = json!(2);
        let (_, rc) = run(&document);
        assert_ne!(ra.columns, rc.columns, "{name}: the seed has no effect");
    }
}

/// Deterministic runs of both examples finish, with every |z_i| inside its barrier at every
/// step (the summary's margins are minima over all steps) and in every sample.
#[test]
fn deterministic_examples_stay_inside_every_barrier() {
    for name in ["example1", "example2"] {
        let mut document = preset_document(name);
        document["noise"]["intensity"] = json!(0.0);
        let (outcome, recorder) = run(&document);
        assert_eq!(outcome.status, Status::Completed, "{name}");
        assert_eq!(outcome.summary.samples, 5001);
        assert_eq!(recorder.columns[0].len(), 5001);
        for (i, kb) in [1.1, 1.74].into_iter().enumerate() {
            assert!(
                outcome.summary.min_barrier_margin[i] > 0.0,
                "{name}: z{}",
                i + 1
            );
            let z = &recorder.columns[4 + i];
            assert!(z.iter().all(|v| v.abs() < kb));
            let max = z.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            assert!(max <= outcome.summary.max_abs_z[i]);
        }
        // The metrics are the sums of SPEC 2.6 over the recorded samples.
        let error: f64 = recorder.columns[2]
            .iter()
            .zip(&recorder.columns[1])
            .map(|(y, yd)| (y - yd).powi(2))
            .sum();
        let effort: f64 = recorder.columns.last().unwrap().iter().map(|u| u * u).sum();
        let s = &outcome.summary;
        assert!((s.output_index - error).abs() <= 1e-12 * error);
        assert!((s.control_effort_index - effort).abs() <= 1e-12 * effort);
        assert!((s.ise - error * 0.01).abs() <= 1e-12 * error);
    }
}

/// A custom plant written as the expressions of eq. (82) reproduces the built-in plant.
#[test]
fn custom_expressions_of_example1_match_the_builtin_plant() {
    let builtin = preset_document("example1");
    let mut custom = builtin.clone();
    custom["plant"] = json!({
        "model": "custom",
        "drift": ["x1^2 + 5*x2 + 0.5*sin(x1^2)", "x2^2*sin(x2^2) + 3*u + sin(u^2)"],
        "diffusion": ["sin(x1)", "cos(x1*x2)"]
    });
    let (a, _) = run(&builtin);
    let (b, _) = run(&custom);
    assert_eq!(a.status, Status::Completed);
    assert_eq!(b.status, Status::Completed);
    let close = |x: f64, y: f64| (x - y).abs() <= 1e-9 * x.abs().max(y.abs());
    assert!(close(a.summary.output_index, b.summary.output_index));
    assert!(close(
        a.summary.control_effort_index,
        b.summary.control_effort_index
    ));
    assert!(close(a.summary.iae, b.summary.iae));
    for i in 0..2 {
        assert!(close(a.summary.max_abs_x[i], b.summary.max_abs_x[i]));
        assert!(close(a.summary.max_abs_z[i], b.summary.max_abs_z[i]));
    }
}

#[test]
fn crossing_a_barrier_ends_the_run_with_the_numbers() {
    // A tight kb1 with a large reference: z1 must cross.
    let mut document = preset_document("example1");
    document["noise"]["intensity"] = json!(0.0);
    document["controller"]["kb"] = json!([0.02, 1.74]);
    document["actuator"]["fault"]["onset"] = json!(0.0);
    document["controller"]["lambda"] = json!([0.01, 0.01]);
    let (outcome, recorder) = run(&document);
    assert_eq!(outcome.status, Status::BarrierCrossed);
    let end = outcome.summary.ended_at.expect("ended_at");
    assert_eq!(end.reason, Status::BarrierCrossed);
    let channel = end.channel.unwrap();
    let kb = [0.02, 1.74][channel - 1];
    assert_eq!(end.bound, Some(kb));
    assert!(end.value.unwrap().abs() >= kb);
    assert!(end.time < 50.0);
    assert!(outcome.summary.min_barrier_margin[channel - 1] <= 0.0);
    // No sample is recorded at or after the crossing.
    assert!(recorder.columns[0].iter().all(|&t| t < end.time + 1e-12));
}

#[test]
fn state_violations_are_recorded_or_stop_the_run() {
    let mut document = preset_document("example1");
    document["noise"]["intensity"] = json!(0.0);
    document["constraints"]["kc"] = json!([0.5, 2.0]);
    let (recorded, _) = run(&document);
    assert_eq!(recorded.status, Status::Completed);
    let v = recorded
        .summary
        .state_violation
        .clone()
        .expect("a violation");
    assert_eq!(v.channel, 1);
    assert!(v.value.abs() >= 0.5);
    assert!(v.duration > 0.0 && v.duration < 50.0);
    document["sim"]["on_state_violation"] = json!("stop");
    let (stopped, _) = run(&document);
    assert_eq!(stopped.status, Status::StateViolation);
    let end = stopped.summary.ended_at.unwrap();
    assert_eq!(end.channel, Some(1));
    assert_eq!(end.bound, Some(0.5));
    assert!((end.time - v.time).abs() < 1e-12);
}

#[test]
fn observer_can_stop_the_run() {
    let spec = build(&preset_document("example1")).unwrap();
    let mut seen = 0;
    let outcome = simulate(&spec, &mut |_: &[f64]| {
        seen += 1;
        if seen == 100 {
            Flow::Stop
        } else {
            Flow::Continue
        }
    });
    assert_eq!(outcome.status, Status::Cancelled);
    assert_eq!(seen, 100);
    assert!((outcome.summary.ended_at.unwrap().time - 0.99).abs() < 1e-9);
}

#[test]
fn divergence_ends_the_run() {
    let mut document = open_loop(&["x1^2"], &["0"], 10.0, 0.01);
    document["controller"]["kb"] = json!([1e300]);
    let (outcome, _) = run(&document);
    assert!(matches!(
        outcome.status,
        Status::Diverged | Status::BarrierCrossed
    ));
    assert!(outcome.summary.ended_at.unwrap().time < 2.0);
}

#[test]
fn baseline_law_with_beta_one_runs() {
    let mut document = preset_document("example1");
    document["controller"]["beta"] = json!(1.0);
    let (outcome, _) = run(&document);
    assert_eq!(outcome.status, Status::Completed);
}

#[test]
fn general_order_runs() {
    // A chain of integrators of order 4 tracks a slow sine.
    let n = 4;
    let document = json!({
        "plant": {"model": "custom", "drift": ["x2", "x3", "x4", "u"],
                  "diffusion": ["0", "0", "0", "0.01"]},
        "reference": {"sines": [{"amplitude": 0.2, "frequency": 0.3}]},
        "controller": {
            "lambda": [1.0, 2.0, 4.0, 8.0], "sigma": vec![0.01; n], "gamma": vec![1.0; n],
            "kb": [1.0, 10.0, 100.0, 1000.0],
            "networks": (0..n).map(|j| json!({"inputs": [format!("x{}", j + 1), format!("z{}", j + 1)],
                "width": 2.0, "grid": {"lo": -2.0, "hi": 2.0, "per_axis": 3}})).collect::<Vec<_>>()
        },
        "sim": {"t_end": 10.0, "dt": 0.001, "sample_dt": 0.01, "x0": [0.0, 0.0, 0.0, 0.0]}
    });
    let (outcome, recorder) = run(&document);
    assert_eq!(recorder.columns.len(), column_names(4).len());
    assert_eq!(
        outcome.status,
        Status::Completed,
        "{:?}",
        outcome.summary.ended_at
    );
    // It tracks: the error stays well below the reference's own amplitude.
    assert!(
        outcome.summary.max_abs_z[0] < 0.1,
        "{:?}",
        outcome.summary.max_abs_z
    );
}

// ---------------------------------------------------------------------------------------
// Validation: every rule rejects a spec that breaks it, naming the field.

pub(super) fn rejected_at(document: &Value, path: &str) -> String {
    let problems = build(document).expect_err("the spec should be rejected");
    problems
        .iter()
        .find(|p| p.path == path)
        .map(|p| p.reason.clone())
        .unwrap_or_else(|| panic!("no problem at `{path}`; got {problems:?}"))
}

pub(super) fn with(base: &Value, pointer: &str, value: Value) -> Value {
    let mut document = base.clone();
    *document
        .pointer_mut(pointer)
        .unwrap_or_else(|| panic!("{pointer}")) = value;
    document
}

#[test]
fn every_rule_is_checked_with_its_path() {
    let base = preset_document("example1");
    let cases: Vec<(&str, Value, &str)> = vec![
        ("/controller/kb/1", json!(-1.0), "controller.kb[1]"),
        ("/controller/kb/0", json!(0.0), "controller.kb[0]"),
        ("/controller/lambda/0", json!(0.0), "controller.lambda[0]"),
        ("/controller/gamma/1", json!(-0.3), "controller.gamma[1]"),
        ("/controller/sigma/0", json!(-0.01), "controller.sigma[0]"),
        ("/controller/beta", json!(0.0), "controller.beta"),
        ("/controller/beta", json!(1.2), "controller.beta"),
        ("/controller/kb", json!([1.1]), "controller.kb"),
        ("/controller/theta0", json!([0.0]), "controller.theta0"),
        (
            "/controller/networks/0/width",
            json!(0.0),
            "controller.networks[0].width",
        ),
        (
            "/controller/networks/0/inputs/1",
            json!("speed"),
            "controller.networks[0].inputs[1]",
        ),
        (
            "/controller/networks/0/inputs/1",
            json!("z2"),
            "controller.networks[0].inputs[1]",
        ),
        (
            "/controller/networks/1/inputs/2",
            json!("x3"),
            "controller.networks[1].inputs[2]",
        ),
        (
            "/controller/networks/0/inputs",
            json!([]),
            "controller.networks[0].inputs",
        ),
        (
            "/controller/networks/0/grid/per_axis",
            json!(0),
            "controller.networks[0].grid.per_axis",
        ),
        (
            "/controller/networks/0/grid/hi",
            json!(-6.0),
            "controller.networks[0].grid.hi",
        ),
        (
            "/controller/networks/0",
            json!({"inputs": ["x1"], "width": 1.0, "centres": [[0.0]],
            "grid": {"lo": 0.0, "hi": 1.0, "per_axis": 2}}),
            "controller.networks[0]",
        ),
        (
            "/controller/networks/0",
            json!({"inputs": ["x1"], "width": 1.0, "centres": [[0.0, 1.0]]}),
            "controller.networks[0].centres[0]",
        ),
        (
            "/controller/networks/0",
            json!({"inputs": ["x1"], "width": 1.0}),
            "controller.networks[0]",
        ),
        ("/controller/networks", json!([]), "controller.networks"),
        ("/constraints/kc/1", json!(0.0), "constraints.kc[1]"),
        ("/constraints/kc", json!([1.5]), "constraints.kc"),
        (
            "/actuator/hysteresis/b1",
            json!(0.0),
            "actuator.hysteresis.b1",
        ),
        (
            "/actuator/hysteresis/c",
            json!(0.3),
            "actuator.hysteresis.c",
        ),
        (
            "/actuator/hysteresis/alpha",
            json!(-1.0),
            "actuator.hysteresis.alpha",
        ),
        (
            "/actuator/fault/effectiveness",
            json!("1.5"),
            "actuator.fault.effectiveness",
        ),
        (
            "/actuator/fault/effectiveness",
            json!("0.2 + x1"),
            "actuator.fault.effectiveness",
        ),
        (
            "/actuator/fault/effectiveness",
            json!("-0.1 + 0*t"),
            "actuator.fault.effectiveness",
        ),
        (
            "/actuator/fault/bias",
            json!("cos(x3)"),
            "actuator.fault.bias",
        ),
        (
            "/actuator/fault/bias",
            json!("cos(x1"),
            "actuator.fault.bias",
        ),
        ("/noise/intensity", json!(-0.1), "noise.intensity"),
        ("/sim/dt", json!(0.0), "sim.dt"),
        ("/sim/dt", json!(100.0), "sim.dt"),
        ("/sim/t_end", json!(-1.0), "sim.t_end"),
        ("/sim/sample_dt", json!(0.0015), "sim.sample_dt"),
        ("/sim/sample_dt", json!(0.0005), "sim.sample_dt"),
        ("/sim/settling_band", json!(0.0), "sim.settling_band"),
        ("/sim/x0", json!([0.0]), "sim.x0"),
        ("/sim/x0", json!([0.0, 0.5, 1.0]), "sim.x0"),
        (
            "/plant",
            json!({"model": "manipulator", "mass": 0.0}),
            "plant.mass",
        ),
        (
            "/plant",
            json!({"model": "manipulator", "length": -1.0}),
            "plant.length",
        ),
        (
            "/plant",
            json!({"model": "manipulator", "damping": -1.0}),
            "plant.damping",
        ),
        (
            "/plant",
            json!({"model": "custom", "drift": ["x3", "u"], "diffusion": ["0", "0"]}),
            "plant.drift[0]",
        ),
        (
            "/plant",
            json!({"model": "custom", "drift": ["x1 + u", "u"], "diffusion": ["0", "0"]}),
            "plant.drift[0]",
        ),
        (
            "/plant",
            json!({"model": "custom", "drift": ["x2", "u"], "diffusion": ["x2", "0"]}),
            "plant.diffusion[0]",
        ),
        (
            "/plant",
            json!({"model": "custom", "drift": ["x2", "u"], "diffusion": ["0"]}),
            "plant.diffusion",
        ),
        (
            "/plant",
            json!({"model": "custom", "drift": [], "diffusion": []}),
            "plant.drift",
        ),
        (
            "/plant",
            json!({"model": "custom", "drift": ["x2", "u +* 1"], "diffusion": ["0", "0"]}),
            "plant.drift[1]",
        ),
        ("/reference/offset", json!(5.0), "sim.x0"),
    ];
    for (pointer, value, path) in cases {
        // The last case puts z1(0) = -5 outside kb1: the feasibility check names x0.
        let reason = rejected_at(&with(&base, pointer, value.clone()), path);
        assert!(!reason.is_empty(), "{pointer} = {value}");
    }
}

#[test]
fn all_problems_are_reported_at_once() {
    let mut document = preset_document("example1");
    document["controller"]["kb"] = json!([-1.0, 0.0]);
    document["sim"]["dt"] = json!(-0.1);
    document["noise"]["intensity"] = json!(-1.0);
    let problems = build(&document).unwrap_err();
    let paths: Vec<&str> = problems.iter().map(|p| p.path.as_str()).collect();
    for path in [
        "controller.kb[0]",
        "controller.kb[1]",
        "sim.dt",
        "noise.intensity",
    ] {
        assert!(paths.contains(&path), "{path} missing from {paths:?}");
    }
    assert_eq!(
        rejected_at(
            &with(
                &preset_document("example1"),
                "/controller/kb/1",
                json!(-1.0)
            ),
            "controller.kb[1]"
        ),
        "must be > 0 (got -1)"
    );
}

#[test]
fn type_errors_and_unknown_fields_name_their_path() {
    let document = with(
        &preset_document("example1"),
        "/controller/kb",
        json!("wide"),
    );
    let problems = build(&document).unwrap_err();
    assert_eq!(problems[0].path, "controller.kb");
    let mut document = preset_document("example1");
    document["controller"]["gain"] = json!(3);
    let problems = build(&document).unwrap_err();
    assert_eq!(problems[0].path, "controller.gain");
    assert!(
        problems[0].reason.contains("unknown field"),
        "{}",
        problems[0].reason
    );
    let mut document = preset_document("example1");
    document["plant"] = json!({"model": "pendulum"});
    let problems = build(&document).unwrap_err();
    assert!(problems[0].path.starts_with("plant"), "{problems:?}");
    assert!(problems[0].reason.contains("pendulum"), "{problems:?}");
}

#[test]
fn printed_example_is_infeasible_with_the_numbers() {
    for name in ["example1-printed", "example2-printed"] {
        let problems = build(&preset_document(name)).unwrap_err();
        assert_eq!(problems.len(), 1);
        let p = &problems[0];
        assert_eq!(p.path, "sim.x0");
        assert!(p.reason.contains("z2(0) = 4.12"), "{}", p.reason);
        assert!(p.reason.contains("kb2 = 1.74"), "{}", p.reason);
    }
}

#[test]
fn transient_presets_start_off_the_reference_and_both_laws_settle() {
    for name in ["example1-transient", "example2-transient"] {
        let spec = build(&preset_document(name)).unwrap();
        assert_eq!(spec.x0, [0.2, -1.5], "{name}");
        assert_eq!(
            spec.t_end, 10.0,
            "{name}: the horizon ends at the fault onset"
        );
        for beta in [118.0 / 121.0, 1.0] {
            let mut document = preset_document(name);
            document["controller"]["beta"] = json!(beta);
            let spec = build(&document).unwrap();
            let summary = simulate(&spec, &mut ()).summary;
            // z1(0) = x1(0) - y_d(0) = 0.2 is outside the band of 0.1, so a settling time
            // exists only if the law brought |z1| into the band and kept it there 2 s.
            assert!(
                summary.max_abs_z[0] >= 0.2,
                "{name}: z1(0) = 0.2: {summary:?}"
            );
            assert!(summary.settled, "{name}, beta = {beta}: {summary:?}");
            let settling = summary.settling_time.unwrap();
            assert!(settling > 0.0 && settling < 8.0, "{name}: {settling}");
        }
    }
}

#[test]
fn warnings_of_section_2_7() {
    let spec = build(&preset_document("example1")).unwrap();
    let paths: Vec<&str> = spec.warnings.iter().map(|w| w.path.as_str()).collect();
    assert_eq!(paths, ["controller.kb[0]"]);
    let spec = build(&preset_document("example2")).unwrap();
    let paths: Vec<&str> = spec.warnings.iter().map(|w| w.path.as_str()).collect();
    assert_eq!(paths, ["controller.kb[0]", "controller.kb[1]"]);
    let mut document = preset_document("example1");
    document["constraints"]["kc"] = json!([3.0, 3.0]);
    assert!(build(&document).unwrap().warnings.is_empty());
}

#[test]
fn limits_are_named() {
    let limits = Limits {
        max_steps: 1000,
        ..Limits::default()
    };
    let input = parse_document(&preset_document("example1")).unwrap();
    let problems = validate(input, &limits).unwrap_err();
    assert_eq!(problems[0].path, "sim.dt");
    assert!(problems[0].limit);
    assert!(problems[0].reason.contains("step limit"));
    let mut document = preset_document("example1");
    document["controller"]["networks"][1]["grid"]["per_axis"] = json!(200);
    let problems = build(&document).unwrap_err();
    assert!(problems[0].limit && problems[0].reason.contains("node limit"));
    let mut document = preset_document("example1");
    document["actuator"]["fault"]["bias"] = json!("x1+".repeat(400) + "1");
    let problems = build(&document).unwrap_err();
    assert_eq!(problems[0].path, "actuator.fault.bias");
    assert!(problems[0].reason.contains("expression length limit"));
}

#[test]
fn preset_requests_and_overrides() {
    let resolved = resolve_request(&json!({"preset": "example1",
        "overrides": {"controller": {"beta": 1.0}, "noise": {"intensity": 0.0}}}))
    .unwrap();
    assert_eq!(resolved.preset.as_deref(), Some("example1"));
    assert_eq!(resolved.document["controller"]["beta"], json!(1.0));
    assert_eq!(resolved.document["controller"]["lambda"], json!([6.0, 4.0]));
    let problems = resolve_request(&json!({"preset": "example9"})).unwrap_err();
    assert_eq!(problems[0].path, "preset");
    assert!(problems[0].reason.contains("example1"));
    let problems = resolve_request(&json!({"preset": "example1", "overide": {}})).unwrap_err();
    assert_eq!(problems[0].path, "overide");
    let problems = resolve_request(&json!({"preset": "example1", "overrides": [1]})).unwrap_err();
    assert_eq!(problems[0].path, "overrides");
}

#[test]
fn set_overrides_follow_dotted_paths() {
    let mut document = preset_document("example1");
    apply_set(&mut document, "noise.intensity=0").unwrap();
    apply_set(&mut document, "controller.lambda.1=8").unwrap();
    apply_set(&mut document, "plant.model=manipulator").unwrap();
    apply_set(&mut document, "ensemble={\"runs\": 3}").unwrap();
    assert_eq!(document["noise"]["intensity"], json!(0));
    assert_eq!(document["controller"]["lambda"], json!([6.0, 8]));
    assert_eq!(document["plant"]["model"], json!("manipulator"));
    assert_eq!(document["ensemble"]["runs"], json!(3));
    assert!(apply_set(&mut document, "controller.lambda.5=1").is_err());
    assert!(apply_set(&mut document, "no-equals-sign").is_err());
}

#[test]
fn compare_variants_are_checked_as_whole_specs() {
    let mut document = preset_document("example1");
    document["compare"] = json!([{"name": "baseline", "overrides": {"controller": {"beta": 1.0}}}]);
    let spec = build(&document).unwrap();
    assert_eq!(spec.variants.len(), 1);
    assert_eq!(spec.variants[0].1.controller.beta, 1.0);
    document["compare"] = json!([{"name": "base", "overrides": {"controller": {"beta": 2.0}}}]);
    let problems = build(&document).unwrap_err();
    let paths: Vec<&str> = problems.iter().map(|p| p.path.as_str()).collect();
    assert!(paths.contains(&"compare[0].name"), "{paths:?}");
    assert!(
        paths.contains(&"compare[0].overrides.controller.beta"),
        "{paths:?}"
    );
}

/// A spec stored as JSON text and read back is the same spec, to the last bit: a job re-run
/// from the database after a restart gives the same result.
#[test]
fn specs_round_trip_through_json_text_exactly() {
    let spec = build(&preset_document("example1")).unwrap();
    let text = serde_json::to_string(&spec.input).unwrap();
    let back: SpecInput = serde_json::from_str(&text).unwrap();
    assert_eq!(back, spec.input);
    assert_eq!(back.controller.beta.to_bits(), (118.0f64 / 121.0).to_bits());
}

/// A run with one sample at each end can still be stopped between samples.
#[test]
fn observer_check_stops_a_run_between_samples() {
    struct StopAfterChecks(u32);
    impl Observer for StopAfterChecks {
        fn sample(&mut self, _: &[f64]) -> Flow {
            Flow::Continue
        }
        fn check(&mut self) -> Flow {
            self.0 -= 1;
            if self.0 == 0 {
                Flow::Stop
            } else {
                Flow::Continue
            }
        }
    }
    let mut document = preset_document("example1");
    document["sim"]["sample_dt"] = json!(50.0);
    let spec = build(&document).unwrap();
    let outcome = simulate(&spec, &mut StopAfterChecks(3));
    assert_eq!(outcome.status, Status::Cancelled);
    assert_eq!(outcome.summary.samples, 1);
    let stopped = outcome.summary.ended_at.unwrap().time;
    let expected = (3 * stepper::CHECK_EVERY - 1) as f64 * 0.001;
    assert!((stopped - expected).abs() < 1e-9, "{stopped} vs {expected}");
}

#[test]
fn numbers_in_messages_are_short() {
    assert_eq!(validate::short(0.3999999999999999), "0.4");
    assert_eq!(validate::short(1e-300), "1e-300");
    assert_eq!(validate::short(2.5e12), "2.5e12");
    assert_eq!(validate::short(-4.12022), "-4.12022");
    let reason = rejected_at(
        &with(
            &preset_document("example1"),
            "/sim/sample_dt",
            json!(1e-300),
        ),
        "sim.sample_dt",
    );
    assert!(reason.len() < 120, "{reason}");
}

/// Mean absolute error at T = 1 of `scheme` on geometric Brownian motion
/// dX = mu X dt + s X dW, X(0) = 1, exact X(T) = exp((mu - s^2/2) T + s W(T)), at
/// dt = H / 2^level for each level, every level on the same Brownian paths: the control
/// period H fixes the path intervals, and the levels bisect them (SPEC 6.1). The second
/// channel (drift 0, diffusion 1) integrates W exactly, so each run carries its W(T).
fn gbm_errors(scheme: &str, levels: std::ops::RangeInclusive<u32>, paths: u64) -> Vec<f64> {
    let (mu, s) = (1.5, 1.0);
    let coarse = 0.125;
    levels
        .map(|level| {
            let dt = coarse / f64::from(1u32 << level);
            let mut document = open_loop(
                &[&format!("{mu}*x1"), "0"],
                &[&format!("{s}*x1"), "1"],
                1.0,
                dt,
            );
            document["sim"]["x0"] = json!([1.0, 0.0]);
            document["sim"]["control_dt"] = json!(coarse);
            document["sim"]["scheme"] = json!(scheme);
            let mut total = 0.0;
            for seed in 0..paths {
                document["noise"]["seed"] = json!(seed);
                let (outcome, recorder) = run(&document);
                assert_eq!(outcome.status, Status::Completed);
                let x1 = *recorder.columns[2].last().unwrap();
                let w = *recorder.columns[3].last().unwrap();
                let exact = ((mu - s * s / 2.0) + s * w).exp();
                total += (x1 - exact).abs();
            }
            total / paths as f64
        })
        .collect()
}

/// Least-squares slope of log2(error) against -log2(dt): the observed order.
fn observed_order(errors: &[f64]) -> f64 {
    let points: Vec<(f64, f64)> = errors
        .iter()
        .enumerate()
        .map(|(level, e)| (level as f64, -e.log2()))
        .collect();
    let count = points.len() as f64;
    let mean_x = points.iter().map(|p| p.0).sum::<f64>() / count;
    let mean_y = points.iter().map(|p| p.1).sum::<f64>() / count;
    points
        .iter()
        .map(|p| (p.0 - mean_x) * (p.1 - mean_y))
        .sum::<f64>()
        / points.iter().map(|p| (p.0 - mean_x).powi(2)).sum::<f64>()
}

/// On one Brownian path per seed at every step size, Milstein's strong error falls like dt
/// (order 1) and Euler–Maruyama's like dt^0.5 (SPEC 6.2); both converge to the exact
/// solution of the same path, which only holds if the levels share the path.
#[test]
fn milstein_has_strong_order_one_and_euler_maruyama_one_half_on_one_path() {
    let levels = 2..=6;
    let milstein = gbm_errors("milstein", levels.clone(), 300);
    let euler = gbm_errors("euler_maruyama", levels, 300);
    let (p_milstein, p_euler) = (observed_order(&milstein), observed_order(&euler));
    assert!(
        (p_milstein - 1.0).abs() < 0.15,
        "Milstein order {p_milstein}: {milstein:?}"
    );
    assert!(
        (p_euler - 0.5).abs() < 0.15,
        "Euler–Maruyama order {p_euler}: {euler:?}"
    );
    // Error ratios between consecutive step sizes: 2 and sqrt(2).
    for pair in milstein.windows(2) {
        let ratio = pair[0] / pair[1];
        assert!(
            (1.6..2.5).contains(&ratio),
            "Milstein ratio {ratio}: {milstein:?}"
        );
    }
    assert!(milstein.last() < euler.last());
}

/// The classical Runge–Kutta scheme has order 4 on a smooth deterministic plant: the
/// harmonic oscillator x1' = x2, x2' = -x1 from (1, 1), exactly x1(t) = cos t + sin t.
#[test]
fn rk4_has_order_four_on_a_smooth_plant() {
    let errors: Vec<f64> = [0.1, 0.05, 0.025, 0.0125]
        .iter()
        .map(|&dt| {
            let mut document = open_loop(&["x2", "-x1"], &["0", "0"], 2.0, dt);
            document["noise"]["intensity"] = json!(0.0);
            document["sim"]["scheme"] = json!("rk4");
            let (outcome, recorder) = run(&document);
            assert_eq!(outcome.status, Status::Completed);
            let x1 = *recorder.columns[2].last().unwrap();
            (x1 - (2f64.cos() + 2f64.sin())).abs()
        })
        .collect();
    let order = observed_order(&errors);
    assert!((order - 4.0).abs() < 0.2, "order {order}: {errors:?}");
    // Euler–Maruyama on the same plant is first order, for contrast.
    let mut document = open_loop(&["x2", "-x1"], &["0", "0"], 2.0, 0.0125);
    document["noise"]["intensity"] = json!(0.0);
    let (_, recorder) = run(&document);
    let euler = (*recorder.columns[2].last().unwrap() - (2f64.cos() + 2f64.sin())).abs();
    assert!(euler > 1e3 * errors[3]);
}

/// The continuous-time controller (control_dt = 0) under rk4 at dt = 5e-3 on noise-free
/// Example 1 lands within 1e-3 (relative) of the limits of SPEC 6.2, output index 12.96043
/// and control effort 6425.40, found independently by extrapolating Euler–Maruyama runs
/// at dt = 1e-5 and 5e-6. Euler–Maruyama at dt = 1e-3 overstates both by more than 5 %.
#[test]
fn continuous_time_rk4_reaches_the_noise_free_limits() {
    let mut document = preset_document("example1");
    document["noise"]["intensity"] = json!(0.0);
    document["sim"]["control_dt"] = json!(0.0);
    document["sim"]["scheme"] = json!("rk4");
    document["sim"]["dt"] = json!(0.005);
    let (outcome, _) = run(&document);
    assert_eq!(outcome.status, Status::Completed);
    let s = &outcome.summary;
    assert!(
        (s.output_index / 12.96043 - 1.0).abs() < 1e-3,
        "{}",
        s.output_index
    );
    assert!(
        (s.control_effort_index / 6425.40 - 1.0).abs() < 1e-3,
        "{}",
        s.control_effort_index
    );
    let mut v1 = preset_document("example1");
    v1["noise"]["intensity"] = json!(0.0);
    v1["sim"]["scheme"] = json!("euler_maruyama");
    let (coarse, _) = run(&v1);
    assert!(coarse.summary.output_index > 1.05 * 12.96043);
    assert!(coarse.summary.control_effort_index > 1.05 * 6425.40);
}

/// The table of kappa at the middle stages' time t_k + dt/2 (`rk4`) holds exactly the
/// values of the effectiveness expression where the stages evaluate it: runs with the
/// table and without it agree bit for bit, with a held and a continuous-time
/// controller, and at a convergence level, whose tables are its own. Validation builds no
/// table (its cost is bounded by the size of the spec); the first run builds them. (The
/// effectiveness is not of the form a + b exp(c t), whose tables follow by recurrence and
/// hold the expression's values to rounding: `numerics::tests`.)
#[test]
fn kappa_tables_hold_the_expression_and_are_built_by_the_run() {
    for control_dt in [json!(0.001), json!(0.0)] {
        let mut document = preset_document("example1");
        document["sim"]["control_dt"] = control_dt;
        document["sim"]["t_end"] = json!(20.0);
        document["actuator"]["fault"]["effectiveness"] = json!("0.2 + 0.8/(1 + 0.2*t)");
        let spec = build(&document).expect("valid spec");
        for spec in [spec.clone(), spec.at_level(1)] {
            let fault = spec.actuator.fault.as_ref().unwrap();
            let grid = fault.tables.grid().expect("a run short enough to tabulate");
            assert!(grid.middle && grid.dt == spec.dt && grid.steps == spec.steps);
            assert!(!fault.tables.is_built(), "validation built a table");
            let mut bare = spec.clone();
            let bare_fault = bare.actuator.fault.as_mut().unwrap();
            // The same grid without the middle stages' table: those are evaluated.
            bare_fault.tables =
                crate::sim::actuator::KappaTables::new(Some(crate::sim::actuator::KappaGrid {
                    middle: false,
                    ..grid
                }));
            let (mut with, mut without) = (Recorder::default(), Recorder::default());
            let mut tabulated = simulate(&spec, &mut with);
            assert!(fault.tables.is_built(), "the run reads its tables");
            let mut evaluated = simulate(&bare, &mut without);
            tabulated.summary.wall_ms = 0.0;
            evaluated.summary.wall_ms = 0.0;
            assert_eq!(tabulated, evaluated);
            assert_eq!(with.columns, without.columns);
        }
    }
    // A level's tables are not its base's (the run passes the fault's onset at 10 s).
    let mut document = preset_document("example1");
    document["sim"]["t_end"] = json!(11.0);
    let spec = build(&document).expect("valid spec");
    simulate(&spec, &mut ());
    let fine = spec.at_level(2);
    assert!(spec.actuator.fault.as_ref().unwrap().tables.is_built());
    assert!(!fine.actuator.fault.as_ref().unwrap().tables.is_built());
}

/// control_dt = dt is the v1 loop exactly, and so is the continuous-time controller under
/// Euler–Maruyama at level 0: the same samples, bit for bit.
#[test]
fn control_dt_equal_to_dt_and_continuous_euler_are_the_v1_loop() {
    let mut document = preset_document("example1");
    document["sim"]["scheme"] = json!("euler_maruyama");
    document["sim"]["control_dt"] = Value::Null;
    let (base, v1) = run(&document);
    for control_dt in [json!(0.001), json!(0.0)] {
        let mut other = document.clone();
        other["sim"]["control_dt"] = control_dt;
        let (outcome, recorder) = run(&other);
        assert_eq!(recorder.columns, v1.columns);
        assert_eq!(outcome.summary.output_index, base.summary.output_index);
    }
}

/// Under a sampled-data controller v, rho, z and theta' are held over each control period
/// while u follows t and x through the fault model (SPEC 6.1).
#[test]
fn sampled_data_controller_holds_v_between_control_instants() {
    let mut document = preset_document("example1");
    document["sim"]["t_end"] = json!(12.0);
    document["sim"]["dt"] = json!(0.00025);
    document["sim"]["sample_dt"] = json!(0.00025);
    document["sim"]["control_dt"] = json!(0.001);
    let spec = build(&document).unwrap();
    let names = column_names(2);
    let (_, recorder) = run(&document);
    let col = |name: &str| &recorder.columns[names.iter().position(|n| n == name).unwrap()];
    let (v, u, z2, t) = (col("v"), col("u"), col("z2"), col("t"));
    assert_eq!(
        spec.numerics.control,
        numerics::Control::Sampled { every: 4 }
    );
    let mut u_moves = 0;
    for k in 0..v.len() - 1 {
        if (k + 1) % 4 != 0 {
            assert_eq!(v[k], v[k + 1], "v moved inside a period at t = {}", t[k]);
            assert_eq!(z2[k], z2[k + 1]);
            if t[k] > 10.0 && u[k] != u[k + 1] {
                u_moves += 1;
            }
        }
    }
    assert!(
        u_moves > 1000,
        "u is re-evaluated at every step after the fault: {u_moves}"
    );
}

/// A run at dt/2 refines the run at dt on the same Brownian path: for dX = dW the state
/// at every control instant is the same path value W(t_j) at every level (to rounding).
#[test]
fn finer_steps_refine_the_same_brownian_path() {
    let paths: Vec<Vec<f64>> = [0.01, 0.005, 0.0025, 0.000625]
        .iter()
        .map(|&dt| {
            let mut document = open_loop(&["0"], &["1"], 1.0, dt);
            document["sim"]["control_dt"] = json!(0.01);
            document["sim"]["sample_dt"] = json!(0.01);
            let (_, recorder) = run(&document);
            recorder.columns[2].clone()
        })
        .collect();
    for path in &paths[1..] {
        assert_eq!(path.len(), paths[0].len());
        for (a, b) in path.iter().zip(&paths[0]) {
            assert!((a - b).abs() < 1e-13, "{a} vs {b}");
        }
    }
    // And the path is a Brownian one: W(1) - 1 is not zero.
    assert!((paths[0].last().unwrap() - 1.0).abs() > 1e-6);
}

/// The numerical fields are checked with their paths (SPEC 6.1–6.3).
#[test]
fn numerics_rules_are_checked_with_their_paths() {
    let mut base = preset_document("example1");
    base["sim"]["control_dt"] = json!(0.001);
    base["sim"]["settling_dwell"] = json!(5.0);
    base["convergence"] = Value::Null;
    let reason = rejected_at(
        &with(&base, "/sim/control_dt", json!(0.003)),
        "sim.control_dt",
    );
    assert!(reason.contains("power of two"), "{reason}");
    assert!(
        reason.contains("0.0015") && reason.contains("0.00075"),
        "{reason}"
    );
    let reason = rejected_at(
        &with(&base, "/sim/control_dt", json!(0.0005)),
        "sim.control_dt",
    );
    assert!(reason.contains("power of two"), "{reason}");
    rejected_at(
        &with(&base, "/sim/control_dt", json!(-1.0)),
        "sim.control_dt",
    );
    let independent = with(&base, "/noise/channels", json!("independent"));
    let reason = rejected_at(
        &with(&independent, "/sim/scheme", json!("milstein")),
        "sim.scheme",
    );
    assert!(reason.contains("Levy areas"), "{reason}");
    for levels in [0, 9] {
        rejected_at(
            &with(&base, "/convergence", json!({"levels": levels})),
            "convergence.levels",
        );
    }
    let mut long = with(&base, "/sim/dt", json!(1e-5));
    long["sim"]["control_dt"] = json!(1e-5);
    let reason = rejected_at(
        &with(&long, "/convergence", json!({"levels": 5})),
        "convergence.levels",
    );
    assert!(reason.contains("step limit"), "{reason}");
    let reason = rejected_at(
        &with(&base, "/controller/beta", json!(0.7)),
        "controller.beta",
    );
    assert!(reason.contains("3/4"), "{reason}");
    rejected_at(
        &with(&base, "/sim/settling_dwell", json!(60.0)),
        "sim.settling_dwell",
    );
    // Milstein on a custom plant whose diffusion has no symbolic derivative.
    let mut custom = open_loop(&["0"], &["abs(x1)"], 1.0, 0.01);
    custom["sim"]["scheme"] = json!("milstein");
    rejected_at(&custom, "plant.diffusion[0]");
    // Accepted: a power of two, the continuous-time controller, Milstein on shared noise.
    for (pointer, value) in [
        ("/sim/control_dt", json!(0.008)),
        ("/sim/control_dt", json!(0.0)),
        ("/sim/scheme", json!("milstein")),
        ("/sim/scheme", json!("rk4")),
        ("/convergence", json!({"levels": 3})),
    ] {
        assert!(build(&with(&base, pointer, value)).is_ok(), "{pointer}");
    }
}

/// The diagnostics of SPEC 6.4 on Example 1: V is the barrier function of the sampled z,
/// its maximum is the summary's max_blf; d f2/d u = 3 + 2u cos(u^2) turns negative after the
/// fault and is warned about; max |alpha1| exceeds A2 = kc2 - kb2 = 0.26 and is warned about;
/// a run that is still leaving the band near t_end has not settled.
#[test]
fn diagnostics_of_the_theorem_conditions() {
    let document = preset_document("example1");
    let (outcome, recorder) = run(&document);
    let names = column_names(2);
    let col = |name: &str| &recorder.columns[names.iter().position(|n| n == name).unwrap()];
    let (z1, z2, big_v, u) = (col("z1"), col("z2"), col("V"), col("u"));
    let blf = |z: f64, kb: f64| 0.25 * (kb.powi(4) / (kb.powi(4) - z.powi(4))).ln();
    // V comes from the ln D the law computes anyway, so it is exact to an absolute
    // rounding of a few ulp of ln kb^4, not relative to a tiny V.
    for k in (0..z1.len()).step_by(97) {
        let expected = blf(z1[k], 1.1) + blf(z2[k], 1.74);
        assert!(
            (big_v[k] - expected).abs() <= 1e-14,
            "{k}: {} vs {expected}",
            big_v[k]
        );
    }
    let s = &outcome.summary;
    let sampled_max = big_v.iter().fold(0.0f64, |m, v| m.max(*v));
    assert!(s.max_blf >= sampled_max && s.max_blf > 0.0);
    let gain = s.min_control_gain.unwrap();
    let least_sampled = u
        .iter()
        .map(|u| 3.0 + 2.0 * u * (u * u).cos())
        .fold(f64::INFINITY, f64::min);
    assert!(
        gain <= least_sampled && gain < 0.0,
        "{gain} {least_sampled}"
    );
    assert!(
        s.min_control_gain_time.unwrap() >= 10.0,
        "negative only after the fault"
    );
    assert!(s
        .warnings
        .iter()
        .any(|w| w.path == "plant" && w.message.contains("Assumption 1")));
    assert!(s
        .warnings
        .iter()
        .any(|w| w.path == "controller.kb[1]" && w.message.contains("A2")));
    assert!(s.max_abs_alpha[0] > 0.26);
    assert!(!s.settled);
    assert_eq!(s.settling_time, None);
}

/// Settling needs the dwell: a decay that enters the band at 2.99 s settles when the run
/// lasts long enough after it, and not when it ends just after.
#[test]
fn settling_time_needs_the_dwell() {
    let mut document = open_loop(&["-x1"], &["1"], 5.0, 0.01);
    document["noise"]["intensity"] = json!(0.0);
    document["sim"]["settling_dwell"] = json!(2.0);
    let (outcome, _) = run(&document);
    assert!(outcome.summary.settled);
    assert!((outcome.summary.settling_time.unwrap() - 2.99).abs() < 1e-9);
    document["sim"]["settling_dwell"] = json!(2.5);
    let (outcome, _) = run(&document);
    assert!(!outcome.summary.settled);
    assert_eq!(outcome.summary.settling_time, None);
}

/// The levels of a convergence study of a continuous-time controller bisect the steps of
/// the spec's own dt (SPEC 6.1): for dX = dW the state on the level-0 grid is the same
/// path value at every level, and the steps and sample counts scale with the level.
#[test]
fn convergence_levels_of_a_continuous_controller_share_the_path() {
    let mut document = open_loop(&["0"], &["1"], 1.0, 0.01);
    document["sim"]["control_dt"] = json!(0.0);
    document["sim"]["sample_dt"] = json!(0.01);
    document["convergence"] = json!({"levels": 3});
    let spec = build(&document).unwrap();
    let mut base = Recorder::default();
    simulate(&spec.at_level(0), &mut base);
    for level in 1..=3 {
        let fine = spec.at_level(level);
        assert_eq!(fine.steps, spec.steps << level);
        assert_eq!(fine.dt, spec.dt / f64::from(1u32 << level));
        let mut recorder = Recorder::default();
        simulate(&fine, &mut recorder);
        assert_eq!(recorder.columns[0].len(), base.columns[0].len());
        for (a, b) in recorder.columns[2].iter().zip(&base.columns[2]) {
            assert!((a - b).abs() < 1e-13, "level {level}: {a} vs {b}");
        }
    }
    let mut compared = document.clone();
    compared["compare"] = json!([{"name": "b", "overrides": {}}]);
    rejected_at(&compared, "convergence");
}

/// A cancelled validation stops with a problem, whatever it checks (a study's points, the
/// fault effectiveness); the same spec, not cancelled, passes.
#[test]
fn a_cancelled_validation_stops_with_a_problem() {
    let mut document = preset_document("example1");
    document["sim"]["t_end"] = json!(2.0);
    document["ensemble"] = json!({"runs": 2, "seed": 1});
    document["sweep"] =
        json!({"axes": [{"path": "controller.lambda.0", "lo": 3.0, "hi": 12.0, "points": 20}]});
    let limits = Limits::default();
    let spec = validate(parse_document(&document).unwrap(), &limits).expect("valid");
    // 20 points x (2 members + 2 fault tables) x 2001 time points.
    assert_eq!(spec.cost, 20 * 4 * 2001);
    let cancel = Cancel::default();
    cancel.cancel();
    let problems =
        validate_with(parse_document(&document).unwrap(), &limits, &cancel).expect_err("cancelled");
    assert!(
        problems.iter().any(|p| p.reason == validate::CANCELLED),
        "{problems:?}"
    );
}
