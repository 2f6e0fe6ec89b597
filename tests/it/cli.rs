//! `backstep simulate` and `backstep presets` as a script would call them (SPEC 5.3).

use std::process::{Command, Output};

fn backstep(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_backstep"))
        .args(args)
        .output()
        .expect("the binary runs")
}

fn stdout(output: &Output) -> String {
    String::from_utf8(output.stdout.clone()).unwrap()
}

#[test]
fn summary_of_example1_has_every_metric() {
    let output = backstep(&["simulate", "--preset", "example1", "--format", "summary"]);
    assert!(output.status.success(), "{output:?}");
    let text = stdout(&output);
    assert_eq!(text.lines().count(), 1, "one JSON object on one line");
    let summary: serde_json::Value = serde_json::from_str(&text).unwrap();
    assert_eq!(summary["status"], "completed");
    for metric in [
        "output_index",
        "control_effort_index",
        "ise",
        "iae",
        "max_abs_z",
        "max_abs_x",
        "min_barrier_margin",
        "settling_time",
        "state_violation",
        "steps",
        "wall_ms",
        "warnings",
        "ended_at",
    ] {
        assert!(summary.get(metric).is_some(), "{metric} missing");
    }
    assert_eq!(summary["samples"], 5001);
    assert!(summary["output_index"].as_f64().unwrap() > 0.0);
    // The paper's Example 1 sets kb1 above kc1 - max|yd|: a warning, not an error.
    assert!(String::from_utf8_lossy(&output.stderr).contains("controller.kb[0]"));
}

#[test]
fn printed_preset_is_rejected_with_exit_status_2() {
    let output = backstep(&["simulate", "--preset", "example1-printed"]);
    assert_eq!(output.status.code(), Some(2));
    let message = String::from_utf8_lossy(&output.stderr);
    assert!(message.contains("z2(0) = 4.12"), "{message}");
    assert!(message.contains("kb2 = 1.74"), "{message}");
    assert!(output.stdout.is_empty());
}

#[test]
fn csv_has_every_column_and_sample() {
    let output = backstep(&[
        "simulate",
        "--preset",
        "example1",
        "--set",
        "sim.t_end=5",
        "--format",
        "csv",
    ]);
    assert!(output.status.success());
    let text = stdout(&output);
    let mut lines = text.lines();
    assert_eq!(
        lines.next().unwrap(),
        "t,yd,x1,x2,z1,z2,alpha1,theta1,theta2,V,v,rho,u"
    );
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    assert_eq!(rows.len(), 501);
    for (k, row) in rows.iter().enumerate() {
        assert_eq!(row.len(), 13);
        assert!((row[0] - k as f64 * 0.01).abs() < 1e-9);
        // z1 = x1 - yd and z2 = x2 - alpha1 in every row (SPEC 2.4).
        assert!((row[4] - (row[2] - row[1])).abs() < 1e-12);
        assert!((row[5] - (row[3] - row[6])).abs() < 1e-12);
    }
}

#[test]
fn set_overrides_and_spec_files() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("job.json");
    std::fs::write(
        &path,
        r#"{"preset": "example2", "overrides": {"sim": {"t_end": 2.0}}}"#,
    )
    .unwrap();
    let output = backstep(&[
        "simulate",
        "--spec",
        path.to_str().unwrap(),
        "--set",
        "noise.intensity=0",
        "--set",
        "controller.lambda.1=8",
        "--format",
        "json",
    ]);
    assert!(output.status.success(), "{output:?}");
    let result: serde_json::Value = serde_json::from_slice(&output.stdout).unwrap();
    assert_eq!(result["columns"]["t"].as_array().unwrap().len(), 201);
    assert_eq!(result["summary"]["steps"], 2001);

    let output = backstep(&[
        "simulate",
        "--preset",
        "example1",
        "--set",
        "controller.kb.1=-1",
    ]);
    assert_eq!(output.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&output.stderr).contains("controller.kb[1] (kb2): must be > 0"));

    std::fs::write(&path, "{not json").unwrap();
    let output = backstep(&["simulate", "--spec", path.to_str().unwrap()]);
    assert_eq!(output.status.code(), Some(2));
}

#[test]
fn presets_are_listed_and_printed() {
    let output = backstep(&["presets"]);
    assert!(output.status.success());
    let names: Vec<String> = stdout(&output).lines().map(String::from).collect();
    assert_eq!(
        names,
        [
            "example1",
            "example1-printed",
            "example2",
            "example2-printed",
            "example1-transient",
            "example2-transient"
        ]
    );
    let output = backstep(&["presets", "example2"]);
    let spec: serde_json::Value = serde_json::from_slice(&output.stdout).unwrap();
    assert_eq!(spec["plant"]["model"], "manipulator");
    assert_eq!(backstep(&["presets", "nope"]).status.code(), Some(2));
}

/// The help cites "SPEC x.y"; it says where that lives, and that file has those sections.
#[test]
fn simulate_help_says_where_the_spec_it_cites_lives() {
    let output = backstep(&["simulate", "--help"]);
    assert!(output.status.success(), "{output:?}");
    let text = stdout(&output);
    assert!(text.contains("docs/SPEC.md"), "{text}");
    let spec = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/docs/SPEC.md"))
        .expect("docs/SPEC.md exists");
    let cited: std::collections::BTreeSet<&str> = text
        .split("SPEC ")
        .skip(1)
        .filter_map(|rest| {
            rest.split(|c: char| !(c.is_ascii_digit() || c == '.'))
                .next()
        })
        .map(|number| number.trim_end_matches('.'))
        .filter(|number| !number.is_empty())
        .collect();
    assert!(!cited.is_empty(), "{text}");
    for number in cited {
        let heading = format!("\n### {number} ");
        assert!(
            spec.contains(&heading),
            "SPEC {number} has no heading in docs/SPEC.md"
        );
    }
}

/// `compare` without `ensemble` is a one-member comparison, as the service runs it
/// (SPEC 5.5): `simulate` prints the statistics of both variants, not one run of the base.
#[test]
fn simulate_runs_compare_without_an_ensemble() {
    let output = backstep(&[
        "simulate",
        "--preset",
        "example1",
        "--set",
        "sim.t_end=1",
        "--set",
        r#"compare=[{"name":"baseline","overrides":{"controller":{"beta":1.0}}}]"#,
    ]);
    assert!(output.status.success(), "{output:?}");
    let statistics: serde_json::Value = serde_json::from_str(&stdout(&output)).unwrap();
    assert_eq!(statistics["runs"], 1);
    assert_eq!(statistics["variants"]["base"]["output_index"]["n"], 1);
    assert_eq!(statistics["variants"]["baseline"]["output_index"]["n"], 1);
    assert_eq!(statistics["differences"][0]["b"], "baseline");
}
