//! Tests of the closed loop against mathematics: the stepper's strong order, determinism,
//! barriers, the custom-plant path, and every validation rule.

use serde_json::{json, Value};

use super::*;

fn preset_document(name: &str) -> Value {
    presets::preset(name).expect("preset exists")
}

fn build(document: &Value) -> Result<Spec, Vec<Problem>> {
    let input = parse_document(document)?;
    validate(input, &Limits::default())
}

fn run(document: &Value) -> (Outcome, Recorder) {
    let spec = build(document).expect("valid spec");
    let mut recorder = Recorder::default();
    let outcome = simulate(&spec, &mut recorder);
    (outcome, recorder)
}

/// A test spec whose plant is given by expressions and whose controller cannot reach a
/// barrier (kb far away): the stepper alone is under test.
fn open_loop(drift: &[&str], diffusion: &[&str], t_end: f64, dt: f64) -> Value {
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

fn rejected_at(document: &Value, path: &str) -> String {
    let problems = build(document).expect_err("the spec should be rejected");
    problems
        .iter()
        .find(|p| p.path == path)
        .map(|p| p.reason.clone())
        .unwrap_or_else(|| panic!("no problem at `{path}`; got {problems:?}"))
}

fn with(base: &Value, pointer: &str, value: Value) -> Value {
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
