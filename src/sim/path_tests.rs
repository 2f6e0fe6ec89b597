//! The Brownian path's interval `sim.path_dt` (SPEC 6.1): runs with the same interval and
//! seed see one path whatever their control period, and a comparison across control
//! periods is paired path by path only when it sets it.

use serde_json::{json, Value};

use super::tests::{build, open_loop, run};
use super::*;

/// An open loop whose first state integrates the noise alone (drift 0, diffusion 1), so
/// that x1(t) - x1(0) is the run's Brownian path W(t) sampled every 10 ms, whatever the
/// controller does to the second state.
fn brownian(control_dt: f64, path_dt: Option<f64>) -> Value {
    let mut document = open_loop(&["0", "u - x2"], &["1", "0"], 1.0, 0.000_25);
    document["sim"]["sample_dt"] = json!(0.01);
    document["sim"]["control_dt"] = json!(control_dt);
    if let Some(h) = path_dt {
        document["sim"]["path_dt"] = json!(h);
    }
    document
}

fn path_of(document: &Value) -> Vec<f64> {
    let (outcome, recorder) = run(document);
    assert_eq!(outcome.status, Status::Completed);
    recorder.columns[2].clone()
}

/// With path_dt = 2 ms the control periods 2, 1, 0.5 and 0.25 ms integrate the same
/// increments: W(t) is the same to the bit at every sample. Without it each period draws its
/// path on its own intervals, and the paths differ.
#[test]
fn one_path_dt_gives_every_control_period_the_same_path() {
    let shared = path_of(&brownian(0.002, Some(0.002)));
    for control_dt in [0.001, 0.0005, 0.000_25] {
        assert_eq!(
            path_of(&brownian(control_dt, Some(0.002))),
            shared,
            "{control_dt}"
        );
    }
    // path_dt equal to the control period is the default, bit for bit.
    assert_eq!(path_of(&brownian(0.002, None)), shared);
    let own = path_of(&brownian(0.001, None));
    let differing = own.iter().zip(&shared).filter(|(a, b)| a != b).count();
    assert!(differing > own.len() / 2, "{differing} of {}", own.len());
    // The shared path is Brownian at its own scale: sum of squared 10 ms increments over
    // 1 s is the quadratic variation, 1 in expectation, sd sqrt(2/100) ~ 0.14.
    let qv: f64 = shared.windows(2).map(|w| (w[1] - w[0]).powi(2)).sum();
    assert!((qv - 1.0).abs() < 0.6, "{qv}");
}

/// A comparison whose variant changes the control period warns that its paths are not the
/// base's, unless both set the same path_dt.
#[test]
fn a_variant_on_another_path_is_warned_about() {
    let with = |base: Option<f64>| {
        let mut document = brownian(0.001, base);
        document["ensemble"] = json!({"runs": 2, "seed": 3});
        document["compare"] =
            json!([{"name": "slow", "overrides": {"sim": {"control_dt": 0.002}}}]);
        build(&document).expect("valid")
    };
    let unpaired = with(None);
    let warning = unpaired
        .warnings
        .iter()
        .find(|w| w.path == "compare[0].overrides.sim")
        .expect("warned");
    assert!(
        warning.message.contains("sim.path_dt"),
        "{}",
        warning.message
    );
    let paired = with(Some(0.002));
    assert!(
        paired
            .warnings
            .iter()
            .all(|w| w.path != "compare[0].overrides.sim"),
        "{:?}",
        paired.warnings
    );
}

/// Wrong values name the field and say why.
#[test]
fn a_wrong_path_dt_is_refused_with_its_reason() {
    for (value, reason) in [
        (json!(0.0015), "must be dt times a power of two"),
        (json!(0.0001), "must be dt times a power of two"),
        (json!(-1.0), "must be a finite number > 0"),
    ] {
        let mut document = brownian(0.001, None);
        document["sim"]["path_dt"] = value.clone();
        let problems = build(&document).expect_err("refused");
        assert!(
            problems
                .iter()
                .any(|p| p.path == "sim.path_dt" && p.reason.contains(reason)),
            "{value}: {problems:?}"
        );
    }
}

/// A sweep over the control period warns that its points are on other paths than the base's,
/// unless a common path_dt pairs them.
#[test]
fn a_sweep_over_the_control_period_is_warned_about_unless_paths_are_pinned() {
    let with = |path_dt: Option<f64>| {
        let mut document = brownian(0.001, path_dt);
        document["ensemble"] = json!({"runs": 2, "seed": 3});
        document["sweep"] = json!({"axes": [{"path": "sim.control_dt",
                                             "values": [0.0005, 0.001, 0.002]}]});
        build(&document).expect("valid")
    };
    let unpaired = with(None);
    let warning = unpaired
        .warnings
        .iter()
        .find(|w| w.path == "sweep")
        .expect("warned");
    assert!(
        warning.message.starts_with("2 points"),
        "{}",
        warning.message
    );
    let paired = with(Some(0.002));
    assert!(
        paired.warnings.iter().all(|w| w.path != "sweep"),
        "{:?}",
        paired.warnings
    );
}

/// Tuning the control period warns that the candidates run on paths of their own, unless a
/// common path_dt pairs them; tuning dt under a sampled controller (the path on the control
/// period) does not move the path.
#[test]
fn a_tune_over_the_control_period_is_warned_about_unless_paths_are_pinned() {
    let with = |parameter: &str, path_dt: Option<f64>| {
        let mut document = brownian(0.001, path_dt);
        document["ensemble"] = json!({"runs": 2, "seed": 3});
        let value = document["sim"][parameter.trim_start_matches("sim.")].clone();
        let value = value.as_f64().expect("a number");
        document["tune"] = json!({"parameters": [{"path": parameter, "lo": value / 2.0,
                                                  "hi": value * 2.0}],
                                  "minimize": "output_index", "budget": 4});
        build(&document).expect("valid")
    };
    let at = "tune.parameters[0].path";
    let unpaired = with("sim.control_dt", None);
    let warning = unpaired
        .warnings
        .iter()
        .find(|w| w.path == at)
        .expect("warned");
    assert!(
        warning.message.contains("sim.path_dt") && warning.message.contains("0.001 s"),
        "{}",
        warning.message
    );
    for (parameter, path_dt) in [("sim.control_dt", Some(0.002)), ("sim.dt", None)] {
        let quiet = with(parameter, path_dt);
        assert!(
            quiet.warnings.iter().all(|w| w.path != at),
            "{parameter}, path_dt {path_dt:?}: {:?}",
            quiet.warnings
        );
    }
}
