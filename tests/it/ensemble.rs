//! Ensembles and paired comparisons (SPEC 5.5): seed derivation, statistics on cases with
//! a known answer, independence from the thread count, and common random numbers.

use std::sync::atomic::AtomicBool;

use backstep::sim::{self, Limits, Recorder, Spec, Status};
use backstep::study::{member_spec, run_ensemble, student_t_975, wilson};
use serde_json::{json, Value};

/// A preset with a merge patch applied, validated.
fn preset_spec(name: &str, patch: Value) -> Spec {
    let body = json!({"preset": name, "overrides": patch});
    sim::prepare(&body, &Limits::default())
        .unwrap_or_else(|p| panic!("{p:?}"))
        .0
}

fn full_spec(document: Value) -> Spec {
    let input = sim::parse_document(&document).unwrap_or_else(|p| panic!("{p:?}"));
    sim::validate(input, &Limits::default()).unwrap_or_else(|p| panic!("{p:?}"))
}

fn run(spec: &Spec, threads: usize) -> (Status, Value) {
    let cancel = AtomicBool::new(false);
    let report = run_ensemble(spec, threads, &|_, _| {}, &cancel);
    (report.status, report.statistics)
}

/// Example 1 over 5 s, with the beta = 1 baseline as a variant.
fn short_example1(runs: usize) -> Spec {
    preset_spec(
        "example1",
        json!({"sim": {"t_end": 5.0}, "ensemble": {"runs": runs, "seed": 7},
               "compare": [{"name": "beta1", "overrides": {"controller": {"beta": 1.0}}}]}),
    )
}

fn number(value: &Value) -> f64 {
    value
        .as_f64()
        .unwrap_or_else(|| panic!("not a number: {value}"))
}

#[test]
fn a_member_rerun_alone_equals_its_run_inside_the_ensemble() {
    let spec = short_example1(3);
    let (status, statistics) = run(&spec, 2);
    assert_eq!(status, Status::Completed);
    for variant in ["base", "beta1"] {
        let alone: Vec<f64> = (0..3)
            .map(|k| {
                let member = member_spec(&spec, variant, k).unwrap();
                assert_eq!(member.seed, sim::member_seed(7, k as u64));
                assert!(member.input.ensemble.is_none() && member.variants.is_empty());
                sim::simulate(&member, &mut ()).summary.output_index
            })
            .collect();
        assert!(alone[0] != alone[1], "members run on different paths");
        let stats = &statistics["variants"][variant]["output_index"];
        let mean = alone.iter().sum::<f64>() / 3.0;
        assert_eq!(number(&stats["mean"]), mean, "{variant}");
        assert_eq!(
            number(&stats["min"]),
            alone.iter().copied().fold(f64::MAX, f64::min)
        );
        assert_eq!(
            number(&stats["max"]),
            alone.iter().copied().fold(f64::MIN, f64::max)
        );
    }
    assert!(member_spec(&spec, "base", 3).is_none());
    assert!(member_spec(&spec, "nope", 0).is_none());

    // A one-member ensemble's band is that member's trajectory on the band grid.
    let spec = preset_spec(
        "example1",
        json!({"sim": {"t_end": 2.0}, "ensemble": {"runs": 1, "seed": 11}}),
    );
    let (_, statistics) = run(&spec, 1);
    let mut recorder = Recorder::default();
    sim::simulate(&member_spec(&spec, "base", 0).unwrap(), &mut recorder);
    let band = &statistics["bands"]["base"];
    let t = band["t"].as_array().unwrap();
    assert_eq!(t.len(), 201, "every sample of a 2 s run is on the grid");
    for (p, time) in t.iter().enumerate() {
        assert_eq!(number(time), recorder.columns[0][p]);
        let e = (recorder.columns[2][p] - recorder.columns[1][p]) as f32 as f64;
        assert_eq!(number(&band["e"]["mean"][p]), e);
        assert_eq!(number(&band["e"]["q95"][p]), e);
        let u = *recorder.columns.last().unwrap().get(p).unwrap() as f32 as f64;
        assert_eq!(number(&band["u"]["q05"][p]), u);
    }
}

#[test]
fn an_ensemble_of_a_deterministic_run_has_no_spread() {
    let spec = preset_spec(
        "example1",
        json!({"sim": {"t_end": 3.0}, "noise": {"intensity": 0.0},
               "ensemble": {"runs": 4, "seed": 3}}),
    );
    let (_, statistics) = run(&spec, 2);
    // Any member run alone (every member is the same deterministic run).
    let member = member_spec(&spec, sim::BASE, 0).unwrap();
    let alone = sim::simulate(&member, &mut ()).summary;
    let stats = &statistics["variants"]["base"];
    for (metric, value) in [
        ("output_index", alone.output_index),
        ("control_effort_index", alone.control_effort_index),
        ("iae", alone.iae),
    ] {
        let s = &stats[metric];
        assert_eq!(number(&s["mean"]), value, "{metric}");
        assert_eq!(number(&s["sd"]), 0.0, "{metric}");
        assert_eq!(s["ci95"], json!([value, value]), "{metric}");
        assert_eq!(number(&s["min"]), value);
        assert_eq!(number(&s["max"]), value);
    }
    assert_eq!(stats["p_barrier_crossed"]["p"], json!(0.0));
    assert_eq!(stats["status_counts"]["completed"], json!(4));
    let band = &statistics["bands"]["base"]["x2"];
    assert_eq!(band["q05"], band["q95"]);
}

/// dx = -x dt + s dW with u ignored, x(0) = 1, y_d = 0: Euler–Maruyama gives exactly
/// E[x_k] = a^k and Var[x_k] = s^2 dt (1 - a^(2k)) / (1 - a^2) with a = 1 - dt (the
/// continuous process: e^(-t) and s^2 (1 - e^(-2t)) / 2). Sampling only t = 0 and t = T
/// makes the output index 1 + x(T)^2, with mean 1 + a^(2N) + Var[x_N].
#[test]
fn the_mean_of_an_ornstein_uhlenbeck_state_matches_its_closed_form() {
    let (dt, t_end, s, runs): (f64, f64, f64, usize) = (0.001, 1.0, 0.5, 400);
    let spec = full_spec(json!({
        "plant": {"model": "custom", "drift": ["-x1 + 0*u"], "diffusion": ["0.5"]},
        "reference": {"offset": 0.0, "sines": []},
        "controller": {"beta": 1.0, "lambda": [1.0], "sigma": [0.01], "gamma": [0.3],
                       "kb": [100.0], "theta0": [0.0],
                       "networks": [{"inputs": ["x1"], "width": 2.0,
                                     "grid": {"lo": -1.0, "hi": 1.0, "per_axis": 3}}]},
        "actuator": {"hysteresis": {"model": "none"}, "fault": null},
        "noise": {"intensity": 1.0, "seed": 1},
        "sim": {"t_end": t_end, "dt": dt, "sample_dt": t_end, "x0": [1.0]},
        "ensemble": {"runs": runs, "seed": 2024}
    }));
    let (_, statistics) = run(&spec, 2);
    let steps = (t_end / dt).round() as i32;
    let a: f64 = 1.0 - dt;
    let mean = a.powi(steps);
    let variance = s * s * dt * (1.0 - a.powi(2 * steps)) / (1.0 - a * a);
    let expected = 1.0 + mean * mean + variance;
    let ci = &statistics["variants"]["base"]["output_index"]["ci95"];
    let (lo, hi) = (number(&ci[0]), number(&ci[1]));
    assert!(
        lo < expected && expected < hi,
        "{expected} outside [{lo}, {hi}]"
    );
    assert!(hi - lo < 0.1, "the interval is informative: [{lo}, {hi}]");

    // The band mean of x1 at T against E[x_N], within 3 standard errors.
    let band = &statistics["bands"]["base"];
    assert_eq!(band["t"], json!([0.0, 1.0]));
    let band_mean = number(&band["x1"]["mean"][1]);
    let standard_error = (variance / runs as f64).sqrt();
    assert!(
        (band_mean - mean).abs() < 3.0 * standard_error,
        "{band_mean} vs {mean} (se {standard_error})"
    );
    // The median of a Gaussian is its mean too.
    let median = number(&band["x1"]["q50"][1]);
    assert!(
        (median - mean).abs() < 4.0 * standard_error,
        "{median} vs {mean}"
    );
}

#[test]
fn the_thread_count_does_not_change_the_statistics() {
    let spec = short_example1(5);
    let (_, one) = run(&spec, 1);
    let (_, two) = run(&spec, 2);
    let (_, three) = run(&spec, 3);
    assert_eq!(one, two);
    assert_eq!(one, three);
}

#[test]
fn a_variant_identical_to_the_base_has_a_zero_paired_difference() {
    let spec = preset_spec(
        "example1",
        json!({"sim": {"t_end": 5.0}, "ensemble": {"runs": 4, "seed": 5},
               "compare": [{"name": "same", "overrides": {}},
                           {"name": "beta1", "overrides": {"controller": {"beta": 1.0}}},
                           {"name": "nudged", "overrides": {"controller": {"lambda": [6.01, 4.0]}}}]}),
    );
    let (_, statistics) = run(&spec, 2);
    let differences = statistics["differences"].as_array().unwrap();
    assert_eq!(differences.len(), 6, "every pair of the four variants");
    let same = &differences[0];
    assert_eq!(
        (same["a"].as_str(), same["b"].as_str()),
        (Some("base"), Some("same"))
    );
    for metric in ["output_index", "control_effort_index", "iae"] {
        assert_eq!(same[metric]["mean"], json!(0.0), "{metric}");
        assert_eq!(same[metric]["ci95"], json!([0.0, 0.0]), "{metric}");
    }
    let beta1 = &differences[1];
    assert_eq!(beta1["b"], "beta1");
    assert!(number(&beta1["output_index"]["mean"]) != 0.0);
    // A slightly nudged gain on the same paths differs from the base far less than the
    // members differ from each other; on independent paths the difference would spread
    // sqrt(2) times as much as one variant.
    let nudged = &differences[2];
    assert_eq!(nudged["b"], "nudged");
    let sd_difference = number(&nudged["output_index"]["sd"]);
    let sd_base = number(&statistics["variants"]["base"]["output_index"]["sd"]);
    assert!(
        sd_difference > 0.0 && sd_difference < 0.1 * sd_base,
        "{sd_difference} vs {sd_base}"
    );
}

#[test]
fn early_ending_members_are_counted_and_cancellation_stops_the_job() {
    // At the printed intensity most Example 1 paths cross the barrier within seconds (SPEC 4.4).
    let spec = preset_spec(
        "example1",
        json!({"sim": {"t_end": 5.0}, "noise": {"intensity": 1.0},
               "ensemble": {"runs": 8, "seed": 1}}),
    );
    let (status, statistics) = run(&spec, 2);
    assert_eq!(status, Status::Completed);
    assert_eq!(statistics["runs"], json!(8));
    let base = &statistics["variants"]["base"];
    let crossed = base["p_barrier_crossed"]["k"].as_u64().unwrap();
    assert!(crossed > 0, "{base}");
    assert_eq!(
        base["output_index"]["n"],
        json!(8),
        "ended members keep their metrics"
    );
    let members = statistics["bands"]["base"]["members"].as_array().unwrap();
    assert_eq!(members[0], json!(8));
    assert_eq!(members.last().unwrap(), &json!(8 - crossed));

    let cancel = AtomicBool::new(true);
    let report = run_ensemble(&short_example1(4), 2, &|_, _| {}, &cancel);
    assert_eq!(report.status, Status::Cancelled);
    assert_eq!(report.statistics["runs"], json!(0));
}

#[test]
fn intervals_match_their_tables() {
    // Student t 97.5% quantiles (table and expansion) and a Wilson interval by hand.
    assert!((student_t_975(10) - 2.228139).abs() < 1e-6);
    assert!((student_t_975(31) - 2.039513).abs() < 1e-5);
    assert!((student_t_975(99) - 1.984217).abs() < 1e-5);
    assert!((student_t_975(1000) - 1.962339).abs() < 1e-5);
    let (p, lo, hi) = wilson(0, 10).unwrap();
    assert_eq!((p, lo), (0.0, 0.0));
    assert!((hi - 0.277_532).abs() < 1e-5, "{hi}");
    let (_, lo, hi) = wilson(5, 10).unwrap();
    assert!((lo - 0.236_593).abs() < 1e-5 && (hi - 0.763_407).abs() < 1e-5);
}

#[test]
fn progress_is_reported_and_ends_with_every_member() {
    let spec = short_example1(3);
    let calls = std::sync::Mutex::new(Vec::new());
    let cancel = AtomicBool::new(false);
    let report = run_ensemble(
        &spec,
        2,
        &|done, running| {
            assert!(
                running.get("bands").is_none(),
                "running statistics carry no bands"
            );
            calls.lock().unwrap().push((done, running["runs"].clone()));
        },
        &cancel,
    );
    assert_eq!(report.status, Status::Completed);
    let calls = calls.into_inner().unwrap();
    assert_eq!(calls.last(), Some(&(3, json!(3))));
    assert!(calls.windows(2).all(|w| w[0].0 <= w[1].0));
}

#[test]
fn simulate_prints_ensemble_statistics_and_bands() {
    let output = std::process::Command::new(env!("CARGO_BIN_EXE_backstep"))
        .args(["simulate", "--preset", "example1", "--set", "sim.t_end=1"])
        .args([
            "--set",
            r#"ensemble={"runs":3,"seed":7}"#,
            "--format",
            "summary",
        ])
        .output()
        .unwrap();
    assert!(output.status.success(), "{output:?}");
    let statistics: Value = serde_json::from_slice(&output.stdout).unwrap();
    assert_eq!(statistics["runs"], json!(3));
    assert_eq!(statistics["status"], "completed");
    assert!(statistics["variants"]["base"]["output_index"]["ci95"].is_array());
    assert!(statistics.get("bands").is_none());

    let output = std::process::Command::new(env!("CARGO_BIN_EXE_backstep"))
        .args(["simulate", "--preset", "example1", "--set", "sim.t_end=1"])
        .args([
            "--set",
            r#"ensemble={"runs":3,"seed":7}"#,
            "--format",
            "csv",
        ])
        .output()
        .unwrap();
    let text = String::from_utf8(output.stdout).unwrap();
    let mut lines = text.lines();
    let header = lines.next().unwrap();
    assert!(
        header.starts_with("variant,t,members,e_mean,e_q05,e_q50,e_q95,x1_mean"),
        "{header}"
    );
    assert!(header.ends_with("u_q95"), "{header}");
    assert_eq!(lines.count(), 101, "one row per sample of a 1 s run");
}

/// A small `reproduce` writes every section of the report: the converged sampled-data
/// model with the discretisation error beside its indices, the v1 model, the continuous
/// limit, the crossing-probability table and the equal-effort comparison, with typed
/// verdicts, and every figure.
#[test]
fn reproduce_writes_the_report_and_its_figures() {
    let out = tempfile::tempdir().unwrap();
    let output = std::process::Command::new(env!("CARGO_BIN_EXE_backstep"))
        .args(["reproduce", "--runs", "3", "--threads", "2", "--out"])
        .arg(out.path())
        .args(["--convergence-runs", "2", "--levels", "2"])
        .args(["--limit-dt", "0.002", "--limit-levels", "2"])
        .args(["--crossing-runs", "3", "--crossing-horizon", "1"])
        .args(["--baseline-runs", "2", "--period-runs", "2"])
        .args(["--transient-runs", "2", "--front-runs", "2"])
        .output()
        .unwrap();
    assert!(output.status.success(), "{output:?}");
    let report = std::fs::read_to_string(out.path().join("REPRODUCTION.md")).unwrap();
    for text in [
        "| Output Index, eq. (87) | 7.7010 | 8.1984 |",
        "| Control Effort Index, eq. (88) | 3045.0747 | 2630.9075 |",
        "## Findings",
        "What the numbers support:",
        "## The interpretations these numbers depend on",
        "figures/example2-z1.svg",
        "figures/example1-crossing.svg",
        "--convergence-runs 2 --levels 2",
    ] {
        assert!(report.contains(text), "{text} missing");
    }
    // The equal-effort comparison (SPEC 6.5): both fronts, the root search and its verdict.
    assert_eq!(report.matches("  - Equal effort: ").count(), 2);
    assert!(report.contains("| s | Law | Output index | Control effort | On the front |"));
    assert!(report.contains("then Brent's method in log s on the same paths"));
    assert!(report.contains("stepping out through the sweep's scales"));
    // The sweep's middle point is s = 1 (the preset's lambda exactly) and, for both laws,
    // the sampled-data ensemble of section 1 itself: the same means to the last bit.
    let read = |name: &str| -> serde_json::Value {
        serde_json::from_str(&std::fs::read_to_string(out.path().join(name)).unwrap()).unwrap()
    };
    for example in ["example1", "example2"] {
        let equal = read(&format!("figures/{example}-equal-effort.json"));
        let sampled = read(&format!("figures/{example}-statistics.json"));
        let middle = &equal["sweep"]["points"][3];
        assert_eq!(middle["values"]["controller.lambda"], equal["lambda"]);
        for variant in ["base", "beta1"] {
            for metric in ["output_index", "control_effort_index"] {
                let mean = &middle["statistics"]["variants"][variant][metric]["mean"];
                assert!(mean.is_f64(), "{example} {variant} {metric}: {mean}");
                assert_eq!(
                    mean, &sampled["variants"][variant][metric]["mean"],
                    "{example} {variant} {metric}"
                );
            }
        }
    }
    // The baselines (SPEC 2.4): every law's row, its verdict sentence and the PID's gains.
    assert_eq!(report.matches("  - Baselines (section 7").count(), 2);
    for law in [
        "| finite-time (paper) |",
        "| beta = 1 |",
        "| no barrier (quartic V) |",
        "| no adaptation |",
        "| PID (tuned) |",
        "| width 1 |",
        "| width 4 |",
        "| per_axis 5 |",
        "| per_axis 9 |",
    ] {
        let rows = report
            .split("### 7. Baselines and sensitivity")
            .skip(1)
            .map(|section| section.split("### 8.").next().unwrap())
            .filter(|section| section.lines().any(|l| l.starts_with(law)))
            .count();
        assert_eq!(rows, 2, "{law}: a row in both examples' section 7");
    }
    assert!(report.contains("kp = 46.32, ki = 356.6, kd = 3.197"));
    assert!(out.path().join("figures/example2-baselines.json").exists());
    // The control period: a table per example whose first column is Tc, one row per period.
    for row in ["| 2 | ", "| 1 | ", "| 0.5 | ", "| 0.25 | "] {
        assert!(
            report.lines().filter(|l| l.starts_with(row)).count() >= 4,
            "{row}"
        );
    }
    assert!(report.contains("The magnitudes of the indices hold for the chosen Tc"));
    assert!(report.contains("| Tc [ms] | Crossed | b | c | McNemar p | Difference; resolves |"));
    // Section 8 gives each law's difference against Tc = 1 ms, and every difference there
    // carries its size and what the paths resolve.
    assert!(report.contains(
        "| Tc [ms] | Output, finite-time | Output, beta = 1 | Effort, finite-time | Effort, beta = 1 |"
    ));
    for section in report.split("### 8. Control period").skip(1) {
        let section = section.split("### 9.").next().unwrap();
        let rows = section
            .lines()
            .filter(|l| l.starts_with("| 0.5 | ") && l.contains("; resolves "))
            .count();
        assert_eq!(rows, 3, "{section}");
    }
    // Effect sizes (each verdict's difference over beta = 1's mean, what the paths resolve)
    // and the finite-time claim on the transient presets with Lemma 4's bound.
    assert!(report.contains("| Size of the difference |"));
    assert!(report.contains("of beta = 1's mean; 3 paths resolve"));
    assert!(report.contains("of beta = 1's limit"));
    assert_eq!(
        report
            .matches("  - The finite-time claim (section 9")
            .count(),
        2
    );
    assert!(report.contains("| s | Law | Settled | Settling time [s] |"));
    assert!(report.contains("**Lemma 4's reaching-time bound.**"));
    assert!(out.path().join("figures/example1-transient.json").exists());
    assert!(report.contains(
        "| Law | s | Output index | Control effort | State violation | On the law's front |"
    ));
    for law in [
        "| finite-time (paper) | 0.5 |",
        "| PID (tuned) | 2 |",
        "| no barrier (quartic V) | 1.414 |",
    ] {
        assert_eq!(report.matches(law).count(), 2, "{law}");
    }
    assert!(out.path().join("figures/example2-gain-fronts.svg").exists());
    // Each example has its five sections, in order.
    for example in ["## Example 1:", "## Example 2:"] {
        let at = report.find(example).unwrap_or_else(|| panic!("{example}"));
        let rest = &report[at..];
        let mut from = 0;
        for heading in [
            "### 1. The converged sampled-data model",
            "### 2. Discretisation error of the sampled-data model",
            "### 3. The v1 discrete model",
            "### 4. The continuous-time deterministic limit",
            "### 5. Barrier crossings against noise intensity",
            "### 6. Equal effort",
            "### 7. Baselines and sensitivity",
            "### 8. Control period",
            "### 9. The finite-time claim",
            "### 10. The baselines' Pareto fronts over a gain scale",
        ] {
            let found = rest[from..]
                .find(heading)
                .unwrap_or_else(|| panic!("{example}: {heading} missing or out of order"));
            from += found + heading.len();
        }
    }
    // The converged model's cells carry an interval and a discretisation error; the
    // convergence tables the levels, the limits, the orders and the errors at dt.
    let row = report
        .lines()
        .find(|l| l.starts_with("| Output Index, eq. (87) | 7.7010"))
        .unwrap();
    assert!(row.contains(" [") && row.contains(" ± "), "{row}");
    for text in [
        "| dt [ms] | Output, finite-time | Output, beta = 1 | Output, difference",
        "| limit dt -> 0 |",
        "| observed orders |",
        "| estimate |",
        "| error at dt = 1 ms |",
        "| error at dt = 2 ms |",
        "`sim.control_dt = sim.dt = 0.001`",
        "Paper's ordering, at this dt only",
    ] {
        assert!(report.contains(text), "{text} missing");
    }
    // The crossing tables: one row per intensity, four Wilson cells and two step verdicts.
    let lines: Vec<&str> = report.lines().collect();
    let headers: Vec<usize> = (0..lines.len())
        .filter(|&k| lines[k].starts_with("| Noise intensity |"))
        .collect();
    assert_eq!(headers.len(), 2, "one crossing table per example");
    for &k in &headers {
        for column in [
            "v1, dt = 1 ms",
            "v1, dt = 0.125 ms",
            "sampled-data, dt = 1 ms",
            "sampled-data, dt = 0.125 ms",
        ] {
            assert!(lines[k].contains(column), "{}", lines[k]);
        }
        let rows: Vec<&str> = lines[k + 2..]
            .iter()
            .take_while(|l| l.starts_with('|'))
            .copied()
            .collect();
        assert_eq!(rows.len(), 5, "{rows:?}");
        for row in rows {
            assert_eq!(row.matches("/3)").count(), 4, "{row}");
        }
    }
    // Every verdict is one of the typed words, and each ordering row has one.
    let verdicts = report.matches("**holds**").count()
        + report.matches("**not resolved**").count()
        + report.matches("**reversed**").count();
    assert!(verdicts >= 2 * 2 * 3, "{verdicts} verdicts");
    for example in ["example1", "example2"] {
        for figure in ["y", "z1", "x2", "theta", "vu", "error-bands", "crossing"] {
            let path = out.path().join(format!("figures/{example}-{figure}.svg"));
            let svg = std::fs::read_to_string(&path).unwrap();
            assert!(
                svg.starts_with("<svg") && svg.contains("<polyline"),
                "{path:?}"
            );
        }
        let read = |name: &str| -> Value {
            let path = out.path().join(format!("figures/{example}-{name}.json"));
            serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
        };
        let statistics = read("statistics");
        assert_eq!(statistics["runs"], json!(3));
        assert_eq!(statistics["differences"][0]["b"], "beta1");
        assert_eq!(read("v1-statistics")["runs"], json!(3));
        let studies = read("studies");
        for study in [
            "sampled_data_convergence",
            "v1_refinement",
            "continuous_limit",
        ] {
            for law in ["finite_time", "beta1"] {
                assert_eq!(
                    studies[study][law]["levels"].as_array().unwrap().len(),
                    3,
                    "{study} {law}"
                );
            }
        }
        assert_eq!(studies["crossing"]["rows"].as_array().unwrap().len(), 5);
    }
}
