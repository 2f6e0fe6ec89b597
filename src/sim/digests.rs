//! Every bit of a set of runs against digests recorded by an earlier build: a change to the
//! stepper that is meant to leave results alone (a refactor, a cheaper but exact formula)
//! must leave every sample, the summary and the final state bit for bit as they were.
//!
//! The digests in `testdata/trajectory_digests.txt` were recorded by the code before the
//! plant trait and the per-scheme steps (commit fa40100) with
//!
//!     BACKSTEP_RECORD_DIGESTS=1 cargo test --lib sim::digests
//!
//! which rewrites the file from the present code; without the variable the test compares.
//! The digests are those of [`simulate_direct`], which evaluates the reference and the fault
//! effectiveness from their formulas at every instant as the recorded code did; the walks
//! and recurrences of [`simulate`] (SPEC 6.1) change the last bits, and
//! `walked_runs_are_the_direct_runs_to_1e_12` bounds what they change on the same runs.
//!
//! A digest is SHA-256 over the f64 bit patterns of every sample of the run in order, then
//! the summary as JSON (shortest round-trip numbers, so exact; `wall_ms` set to 0), the
//! final state's bit patterns and the status.

use serde_json::{json, Value};
use sha2::{Digest, Sha256};

use super::*;

const FILE: &str = "src/sim/testdata/trajectory_digests.txt";

/// The runs: each preset that validates, under every scheme and control timing, with the
/// paths of the stepper that end a run early or skip work (barrier, state violation, no
/// fault, no hysteresis, a custom plant, independent channels).
fn cases() -> Vec<(String, Value)> {
    let mut cases = Vec::new();
    let short = |mut doc: Value| {
        // Past the fault's onset at 10 s, short enough for a debug build.
        doc["sim"]["t_end"] = json!(11.0);
        doc
    };
    for preset in ["example1", "example2"] {
        let base = short(presets::preset(preset).unwrap());
        for scheme in ["euler_maruyama", "milstein", "rk4"] {
            for (timing, dt, control_dt) in [
                ("m1", 0.001, json!(0.001)),
                ("m4", 0.00025, json!(0.001)),
                ("continuous", 0.001, json!(0.0)),
            ] {
                let mut doc = base.clone();
                doc["sim"]["scheme"] = json!(scheme);
                doc["sim"]["dt"] = json!(dt);
                doc["sim"]["control_dt"] = control_dt;
                cases.push((format!("{preset}/{scheme}/{timing}"), doc));
            }
        }
    }
    let example1 = short(presets::preset("example1").unwrap());
    let with = |name: &str, edit: &dyn Fn(&mut Value)| {
        let mut doc = example1.clone();
        edit(&mut doc);
        (name.to_string(), doc)
    };
    for scheme in ["euler_maruyama", "milstein", "rk4"] {
        cases.push(with(&format!("custom/{scheme}"), &|doc| {
            doc["plant"] = json!({
                "model": "custom",
                "drift": ["x1^2 + 5*x2 + 0.5*sin(x1^2)", "x2^2*sin(x2^2) + 3*u + sin(u^2)"],
                "diffusion": ["sin(x1)", "cos(x1*x2)"]
            });
            doc["sim"]["scheme"] = json!(scheme);
        }));
        cases.push(with(&format!("independent-diagonal/{scheme}"), &|doc| {
            doc["plant"] = json!({
                "model": "custom",
                "drift": ["x1^2 + 5*x2 + 0.5*sin(x1^2)", "x2^2*sin(x2^2) + 3*u + sin(u^2)"],
                "diffusion": ["sin(x1)", "cos(x2)"]
            });
            doc["noise"]["channels"] = json!("independent");
            doc["sim"]["scheme"] = json!(scheme);
        }));
        cases.push(with(&format!("no-fault-no-hysteresis/{scheme}"), &|doc| {
            doc["actuator"] = json!({"hysteresis": {"model": "none"}});
            doc["sim"]["scheme"] = json!(scheme);
        }));
        cases.push(with(&format!("loud-stop/{scheme}"), &|doc| {
            doc["noise"]["intensity"] = json!(1.5);
            doc["sim"]["on_state_violation"] = json!("stop");
            doc["sim"]["scheme"] = json!(scheme);
        }));
        cases.push(with(&format!("loud-record/{scheme}"), &|doc| {
            doc["noise"]["intensity"] = json!(3.0);
            doc["sim"]["scheme"] = json!(scheme);
        }));
        cases.push(with(&format!("noise-free-continuous/{scheme}"), &|doc| {
            doc["noise"]["intensity"] = json!(0.0);
            doc["sim"]["control_dt"] = json!(0.0);
            doc["sim"]["dt"] = json!(0.005);
            doc["sim"]["scheme"] = json!(scheme);
        }));
    }
    cases
}

/// The digest of one run, or the first problem of a spec that does not validate.
fn digest(document: &Value) -> String {
    let spec = match parse_document(document).and_then(|input| validate(input, &Limits::default()))
    {
        Ok(spec) => spec,
        Err(problems) => return format!("rejected {}", problems[0].path),
    };
    let mut hash = Sha256::new();
    let mut samples = 0u64;
    let outcome = simulate_direct(&spec, &mut |sample: &[f64]| {
        for value in sample {
            hash.update(value.to_bits().to_le_bytes());
        }
        samples += 1;
        Flow::Continue
    });
    let mut summary = outcome.summary.clone();
    summary.wall_ms = 0.0;
    hash.update(serde_json::to_string(&summary).unwrap().as_bytes());
    for value in &outcome.final_state {
        hash.update(value.to_bits().to_le_bytes());
    }
    hash.update(outcome.status.as_str().as_bytes());
    let bytes = hash.finalize();
    let hex: String = bytes.iter().map(|b| format!("{b:02x}")).collect();
    format!("{} {samples} {hex}", outcome.status.as_str())
}

#[test]
fn every_bit_of_the_recorded_runs_is_unchanged() {
    let lines: Vec<String> = cases()
        .iter()
        .map(|(name, document)| format!("{name} {}", digest(document)))
        .collect();
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(FILE);
    if std::env::var_os("BACKSTEP_RECORD_DIGESTS").is_some() {
        std::fs::write(&path, lines.join("\n") + "\n").unwrap();
        return;
    }
    let recorded = std::fs::read_to_string(&path).unwrap();
    let recorded: Vec<&str> = recorded.lines().collect();
    assert_eq!(recorded.len(), lines.len(), "the set of runs changed");
    let changed: Vec<String> = lines
        .iter()
        .zip(&recorded)
        .filter(|(now, was)| now != *was)
        .map(|(now, was)| format!("was {was}\n now {now}"))
        .collect();
    assert!(changed.is_empty(), "changed runs:\n{}", changed.join("\n"));
    // The set exercises what it claims to: runs that complete, and runs that end early.
    for status in ["completed", "state_violation", "barrier_crossed"] {
        assert!(
            lines
                .iter()
                .any(|line| line.contains(&format!(" {status} "))),
            "no run ended {status}"
        );
    }
}

/// The largest difference between two runs of the same spec, each sample column and
/// summary number relative to the largest magnitude it takes in the direct run (a
/// column's scale; 1 for a column that stays within 1), and where it is; the runs must end
/// alike.
fn worst_difference(spec: &Spec) -> (f64, String) {
    let (mut walked, mut direct) = (Recorder::default(), Recorder::default());
    let a = simulate(spec, &mut walked);
    let b = simulate_direct(spec, &mut direct);
    assert_eq!(a.status, b.status);
    assert_eq!(walked.columns.len(), direct.columns.len());
    let mut worst = 0.0f64;
    let mut at = String::new();
    let mut compare = |x: &[f64], y: &[f64], label: &str| {
        assert_eq!(
            x.len(),
            y.len(),
            "the runs recorded different numbers of samples"
        );
        let scale = y.iter().fold(1.0f64, |m, v| m.max(v.abs()));
        for (x, y) in x.iter().zip(y) {
            if x.is_nan() && y.is_nan() {
                continue;
            }
            if (x - y).abs() / scale > worst {
                worst = (x - y).abs() / scale;
                at = format!("{label}: {x} vs {y} (scale {scale})");
            }
        }
    };
    for (column, (x, y)) in walked.columns.iter().zip(&direct.columns).enumerate() {
        compare(x, y, &format!("column {column}"));
    }
    compare(&a.final_state, &b.final_state, "final state");
    let (mut sa, mut sb) = (a.summary.clone(), b.summary.clone());
    (sa.wall_ms, sb.wall_ms) = (0.0, 0.0);
    let numbers = |summary: &result::Summary| {
        let mut out = Vec::new();
        fn walk(value: &Value, out: &mut Vec<f64>) {
            match value {
                Value::Number(n) => out.push(n.as_f64().unwrap_or(f64::NAN)),
                Value::Array(items) => items.iter().for_each(|v| walk(v, out)),
                Value::Object(map) => map.values().for_each(|v| walk(v, out)),
                _ => {}
            }
        }
        walk(&serde_json::to_value(summary).unwrap(), &mut out);
        out
    };
    for (x, y) in numbers(&sa).iter().zip(&numbers(&sb)) {
        compare(&[*x], &[*y], "summary");
    }
    (worst, at)
}

/// The walked reference and the recurrence-built effectiveness tables of [`simulate`]
/// change a run of the recorded set by at most 1e-12 of each quantity's scale against
/// [`simulate_direct`], sample by sample, with the same status and the same samples. The
/// loud runs (noise 1.5 and 3, which drive the errors against their barriers, where the
/// law's z^3 / (kb^4 - z^4) amplifies any change of rounding) are held to the same status
/// and samples only; their differences are printed.
#[test]
fn walked_runs_are_the_direct_runs_to_1e_12() {
    let mut worst = (0.0f64, String::new());
    for (name, document) in cases() {
        let Ok(spec) =
            parse_document(&document).and_then(|input| validate(input, &Limits::default()))
        else {
            continue;
        };
        let (difference, at) = worst_difference(&spec);
        println!("{name}: largest relative difference {difference:e} ({at})");
        if name.starts_with("loud-") {
            continue;
        }
        assert!(difference <= 1e-12, "{name}: {difference:e}");
        if difference > worst.0 {
            worst = (difference, name);
        }
    }
    println!("largest relative difference {:e} ({})", worst.0, worst.1);
    assert!(
        worst.0 > 0.0,
        "the walks changed nothing: the test compares nothing"
    );
}
