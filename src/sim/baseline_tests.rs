//! The baselines of SPEC 2.4 against mathematics: the PID law on an integrator against the
//! closed forms of the linear loop (with and without its bound), the quartic law against
//! the Bernoulli equation it makes, the barrier law's limit kb -> infinity, and theta frozen
//! exactly without adaptation.

use serde_json::{json, Value};

use super::controller::ControlOutput;
use super::reference::ReferenceValue;
use super::*;

// The same spec helpers as the simulator's own tests.
use super::tests::{build, run};

fn column<'a>(recorder: &'a Recorder, n: usize, name: &str) -> &'a [f64] {
    let at = column_names(n)
        .iter()
        .position(|c| c == name)
        .unwrap_or_else(|| panic!("no column {name}"));
    &recorder.columns[at]
}

/// x1' = u without noise, y_d = 0, the law in the right-hand side (control_dt = 0) and rk4:
/// the loop is the ODE of the law alone.
fn integrator(controller: Value, x0: f64, t_end: f64, dt: f64) -> Value {
    let mut base = json!({
        "lambda": [1.0], "sigma": [0.0], "gamma": [1.0], "kb": [1.0],
        "networks": [{"inputs": ["x1"], "width": 1.0, "grid": {"lo": 0.0, "hi": 0.0, "per_axis": 1}}]
    });
    for (key, value) in controller.as_object().unwrap() {
        base[key] = value.clone();
    }
    json!({
        "plant": {"model": "custom", "drift": ["u"], "diffusion": ["0"]},
        "reference": {"sines": []},
        "controller": base,
        "noise": {"intensity": 0.0},
        "sim": {"t_end": t_end, "dt": dt, "control_dt": 0.0, "sample_dt": 0.01, "x0": [x0],
                "scheme": "rk4"}
    })
}

/// PI on x' = u with kp = 3, ki = 2: x'' + 3 x' + 2 x = 0, x(0) = 1, x'(0) = -3, so
/// x(t) = 2 e^(-2t) - e^(-t) and the integral theta1(t) = e^(-t) - e^(-2t).
#[test]
fn pid_on_an_integrator_follows_the_closed_form() {
    let document = integrator(
        json!({"law": "pid", "pid": {"kp": 3.0, "ki": 2.0, "kd": 0.0}}),
        1.0,
        5.0,
        0.001,
    );
    let (outcome, recorder) = run(&document);
    assert_eq!(outcome.status, Status::Completed);
    let (t, x, theta) = (
        column(&recorder, 1, "t"),
        column(&recorder, 1, "x1"),
        column(&recorder, 1, "theta1"),
    );
    let mut worst = 0.0f64;
    for k in 0..t.len() {
        let exact_x = 2.0 * (-2.0 * t[k]).exp() - (-t[k]).exp();
        let exact_i = (-t[k]).exp() - (-2.0 * t[k]).exp();
        worst = worst
            .max((x[k] - exact_x).abs())
            .max((theta[k] - exact_i).abs());
    }
    // rk4 at dt = 1 ms: a local error of order dt^5, about 1e-13 over the run.
    assert!(worst < 1e-10, "largest deviation {worst:e}");
    // The law is v = -(3 x + 2 theta1): v(0) = -3.
    assert_eq!(column(&recorder, 1, "v")[0], -3.0);
}

/// PI with |v| <= 1 on x' = u from x(0) = 5 (kp = ki = 1): v sits at -1 and, by the
/// anti-windup, the integral holds at 0 while it does, so x = 5 - t until x = 1 at t = 4;
/// then the linear loop x'' + x' + x = 0 from x = 1, x' = -1 gives, with s = t - 4 and
/// w = sqrt(3)/2, x = e^(-s/2) (cos ws - sin(ws)/sqrt 3) and theta1 = (2/sqrt 3) e^(-s/2) sin ws.
/// Without the anti-windup the integral would reach 12 by t = 4.
#[test]
fn pid_anti_windup_holds_the_integral_while_v_is_at_its_bound() {
    let document = integrator(
        json!({"law": "pid", "pid": {"kp": 1.0, "ki": 1.0, "kd": 0.0, "v_max": 1.0}}),
        5.0,
        12.0,
        0.001,
    );
    let (outcome, recorder) = run(&document);
    assert_eq!(outcome.status, Status::Completed);
    let (t, x, theta, v) = (
        column(&recorder, 1, "t"),
        column(&recorder, 1, "x1"),
        column(&recorder, 1, "theta1"),
        column(&recorder, 1, "v"),
    );
    let w = 3f64.sqrt() / 2.0;
    let mut worst = 0.0f64;
    for k in 0..t.len() {
        if t[k] < 3.99 {
            assert_eq!(theta[k], 0.0, "the integral moved at t = {}", t[k]);
            assert_eq!(v[k], -1.0);
            worst = worst.max((x[k] - (5.0 - t[k])).abs());
        } else if t[k] > 4.01 {
            let s = t[k] - 4.0;
            let decay = (-s / 2.0).exp();
            let exact_x = decay * ((w * s).cos() - (w * s).sin() / 3f64.sqrt());
            let exact_i = 2.0 / 3f64.sqrt() * decay * (w * s).sin();
            worst = worst
                .max((x[k] - exact_x).abs())
                .max((theta[k] - exact_i).abs());
            assert!(v[k].abs() <= 1.0);
        }
    }
    // The switch of the integral's rate inside one step costs O(dt) once.
    assert!(worst < 2e-3, "largest deviation {worst:e}");
}

/// The derivative acts on the measurement y = x1 through its filter theta2 (the reference's
/// rate does not enter), the filter starts at y(0), and the law is the formula of SPEC 2.4.
#[test]
fn pid_derivative_is_on_the_filtered_measurement() {
    let mut document = super::presets::preset("example1").unwrap();
    document["controller"]["law"] = json!("pid");
    document["controller"]["pid"] = json!({"kp": 2.0, "ki": 0.5, "kd": 0.3, "tf": 0.01});
    document["sim"]["x0"] = json!([0.2, -1.5]);
    let spec = build(&document).expect("valid");
    assert_eq!(spec.theta0, vec![0.0, 0.2]);
    let mut out = ControlOutput::new(2);
    let at = |yd_dot: f64, out: &mut ControlOutput| {
        let reference = ReferenceValue {
            yd: 0.1,
            yd_dot,
            ..ReferenceValue::default()
        };
        spec.controller
            .evaluate(&[0.4, -1.0], &[0.2, 0.35], &reference, out)
            .unwrap();
        out.v
    };
    let v = at(0.0, &mut out);
    // -(2 * 0.3 + 0.5 * 0.2 + 0.3 * (0.4 - 0.35) / 0.01) = -(0.6 + 0.1 + 1.5)
    assert!((v + 2.2).abs() < 1e-12, "v = {v}");
    assert_eq!(at(5.0, &mut out), v);
    assert!((out.theta_dot[0] - 0.3).abs() < 1e-15);
    assert!((out.theta_dot[1] - 5.0).abs() < 1e-12);
    assert_eq!((out.z[1], out.alpha[0]), (-1.0, 0.0));
}

/// The quartic law with beta = 1 and theta = 0 on x' = u is z' = -lambda z - z^3 / 2, a
/// Bernoulli equation: w = z^-2 obeys w' = 2 lambda w + 1, so
/// z(t) = ((z0^-2 + 1/(2 lambda)) e^(2 lambda t) - 1/(2 lambda))^(-1/2). It starts at z0 = 2,
/// outside kb = 1: without a barrier that is allowed and the run goes on.
#[test]
fn quartic_law_follows_its_bernoulli_closed_form_and_ignores_kb() {
    let lambda = 1.5;
    let document = integrator(
        json!({"beta": 1.0, "lambda": [lambda], "barrier": "none", "adapt": false}),
        2.0,
        3.0,
        0.001,
    );
    let (outcome, recorder) = run(&document);
    assert_eq!(outcome.status, Status::Completed);
    assert!(outcome.summary.min_barrier_margin[0] < -0.99);
    let (t, x, blf) = (
        column(&recorder, 1, "t"),
        column(&recorder, 1, "x1"),
        column(&recorder, 1, "V"),
    );
    let mut worst = 0.0f64;
    for k in 0..t.len() {
        let c = 1.0 / (2.0 * lambda);
        let exact = ((0.25 + c) * (2.0 * lambda * t[k]).exp() - c).powf(-0.5);
        worst = worst.max((x[k] - exact).abs());
        assert!((blf[k] - x[k].powi(4) / 4.0).abs() <= 1e-15 * blf[k].max(1.0));
    }
    assert!(worst < 1e-9, "largest deviation {worst:e}");
}

/// kb^4 times the barrier's terms tends to the quartic law's as kb -> infinity: with
/// beta = 1, (v + lambda z) kb^4 = (quartic v + lambda z) / (1 - (z/kb)^4) and
/// (theta' + sigma theta) kb^8 = (quartic theta' + sigma theta) / (1 - (z/kb)^4)^2 exactly.
#[test]
fn the_barrier_law_scaled_by_kb4_tends_to_the_quartic_law() {
    // sigma = 0: sigma theta would swamp the rate's kb^-8 part in rounding.
    let (z, theta, lambda, sigma) = (0.7, 0.4, 1.5, 0.0);
    let evaluate = |kb: f64, barrier: &str| {
        let document = integrator(
            json!({"beta": 1.0, "lambda": [lambda], "sigma": [sigma], "gamma": [0.3],
                   "kb": [kb], "barrier": barrier,
                   "networks": [{"inputs": ["x1"], "width": 2.0,
                                 "grid": {"lo": -1.0, "hi": 1.0, "per_axis": 3}}]}),
            0.0,
            1.0,
            0.001,
        );
        let spec = build(&document).expect("valid");
        let mut out = ControlOutput::new(1);
        spec.controller
            .evaluate(&[z], &[theta], &ReferenceValue::default(), &mut out)
            .unwrap();
        (out.v + lambda * z, out.theta_dot[0] + sigma * theta)
    };
    let (v_quartic, rate_quartic) = evaluate(1.0, "none");
    assert!(v_quartic < 0.0 && rate_quartic > 0.0);
    let mut last_gap = f64::INFINITY;
    for kb in [2.0, 4.0, 8.0, 16.0] {
        let (v, rate) = evaluate(kb, "blf");
        let q = (z / kb).powi(4);
        let v_ratio = v * kb.powi(4) / v_quartic;
        let rate_ratio = rate * kb.powi(8) / rate_quartic;
        assert!(
            (v_ratio - 1.0 / (1.0 - q)).abs() < 1e-9,
            "kb {kb}: {v_ratio}"
        );
        assert!(
            (rate_ratio - 1.0 / (1.0 - q).powi(2)).abs() < 1e-9,
            "kb {kb}: {rate_ratio}"
        );
        let gap = (v_ratio - 1.0).abs();
        assert!(gap < last_gap / 15.0, "the gap falls like kb^-4");
        last_gap = gap;
    }
}

/// Without adaptation theta stays at theta0 exactly on every sample of a noisy run, and
/// the network term still acts: theta0 = 0 gives another run.
#[test]
fn without_adaptation_theta_stays_at_theta0_exactly() {
    let mut document = super::presets::preset("example1").unwrap();
    document["sim"]["t_end"] = json!(2.0);
    document["controller"]["adapt"] = json!(false);
    document["controller"]["theta0"] = json!([0.3, 0.2]);
    let (outcome, recorder) = run(&document);
    assert_eq!(outcome.status, Status::Completed);
    for (i, value) in [(1, 0.3), (2, 0.2)] {
        let theta = column(&recorder, 2, &format!("theta{i}"));
        assert!(theta.iter().all(|&v| v == value), "theta{i} moved");
    }
    document["controller"]["theta0"] = json!([0.0, 0.0]);
    let (other, _) = run(&document);
    assert_ne!(
        other.summary.output_index.to_bits(),
        outcome.summary.output_index.to_bits()
    );
    // With adaptation theta moves.
    document["controller"]["adapt"] = json!(true);
    let (_, adapted) = run(&document);
    assert!(column(&adapted, 2, "theta2").iter().any(|&v| v != 0.0));
}

fn rejected_at(document: &Value, path: &str) -> String {
    let problems = build(document).expect_err("the spec should be rejected");
    problems
        .iter()
        .find(|p| p.path == path)
        .map(|p| p.reason.clone())
        .unwrap_or_else(|| panic!("no problem at `{path}`; got {problems:?}"))
}

#[test]
fn baseline_fields_are_checked_with_their_paths() {
    let base = super::presets::preset("example1").unwrap();
    let mut pid = base.clone();
    pid["controller"]["law"] = json!("pid");
    assert!(rejected_at(&pid, "controller.pid").contains("required"));
    for (field, value, reason) in [
        ("kp", -1.0, "must be >= 0"),
        ("ki", -0.5, "must be >= 0"),
        ("kd", -2.0, "must be >= 0"),
        ("tf", 0.0, "must be > 0"),
        ("v_max", -3.0, "must be > 0"),
    ] {
        let mut document = pid.clone();
        document["controller"]["pid"] = json!({"kp": 1.0, "ki": 1.0, "kd": 0.1});
        document["controller"]["pid"][field] = json!(value);
        let got = rejected_at(&document, &format!("controller.pid.{field}"));
        assert!(got.contains(reason), "{field}: {got}");
    }
    let mut stray = base.clone();
    stray["controller"]["pid"] = json!({"kp": 1.0, "ki": 1.0, "kd": 0.1});
    assert!(rejected_at(&stray, "controller.pid").contains("law"));
    let order_one = integrator(
        json!({"law": "pid", "pid": {"kp": 1.0, "ki": 0.0, "kd": 0.5}}),
        0.0,
        1.0,
        0.001,
    );
    assert!(rejected_at(&order_one, "controller.pid.kd").contains("order 1"));
    let mut unknown = base;
    unknown["controller"]["barrier"] = json!("log");
    let problems = build(&unknown).expect_err("unknown barrier");
    assert!(
        problems
            .iter()
            .any(|p| p.path.starts_with("controller.barrier")),
        "{problems:?}"
    );
}
