//! `backstep simulate` for a spec with a `sweep` or a `tune` (SPEC 6.5): the study on this
//! machine's threads, printed as one JSON line (`summary`), pretty JSON with the resolved
//! spec (`json`), or CSV (`csv`: one row per point and variant, or per evaluation).

use std::io::Write;
use std::sync::atomic::AtomicBool;
use std::time::Instant;

use serde_json::json;

use crate::csv::format_number;
use crate::sim::validate::sweep::sweep_points;
use crate::sim::{Limits, Spec};
use crate::study::{self, sweep, tune};

/// Runs the sweep or tuning study of `spec` and prints it; returns the exit status.
pub fn simulate_design(spec: &Spec, csv: bool, pretty: bool) -> i32 {
    let limits = Limits::default();
    let threads = study::default_threads();
    let cancel = AtomicBool::new(false);
    let started = Instant::now();
    let (status, key, result, table) = if spec.input.sweep.is_some() {
        let points = sweep_points(spec, &limits);
        let axes = crate::sim::validate::sweep::sweep_axes(spec);
        let report = sweep::run_sweep(axes, &points, threads, &cancel);
        let table = sweep::sweep_csv(&report.sweep);
        (
            report.status,
            "sweep",
            serde_json::to_value(&report.sweep),
            table,
        )
    } else {
        let report = tune::run_tune(spec, &limits, threads, &(), &cancel);
        let table = evaluations_csv(&report.tune);
        (
            report.status,
            "tune",
            serde_json::to_value(&report.tune),
            table,
        )
    };
    let wall_ms = started.elapsed().as_secs_f64() * 1e3;
    let text = if csv {
        table
    } else {
        let mut value = json!({"status": status, "wall_ms": wall_ms});
        value[key] = result.expect("json");
        if pretty {
            value["spec"] = serde_json::to_value(&spec.input).expect("json");
            format!("{}\n", serde_json::to_string_pretty(&value).expect("json"))
        } else {
            format!("{value}\n")
        }
    };
    let stdout = std::io::stdout();
    let mut out = stdout.lock();
    if let Err(e) = out.write_all(text.as_bytes()).and_then(|_| out.flush()) {
        if e.kind() != std::io::ErrorKind::BrokenPipe {
            eprintln!("backstep: writing the output: {e}");
            return 1;
        }
    }
    0
}

/// One row per evaluation: its index, the tuned values, the objective, the violation and
/// whether it is feasible; the validation is not a row.
fn evaluations_csv(tune: &tune::TuneResult) -> String {
    let paths: Vec<String> = tune
        .evaluations
        .first()
        .map(|e| e.values.keys().cloned().collect())
        .unwrap_or_default();
    let mut out = format!(
        "evaluation,{},objective,violation,feasible\n",
        paths.join(",")
    );
    for (k, evaluation) in tune.evaluations.iter().enumerate() {
        let values: Vec<String> = paths
            .iter()
            .map(|p| format_number(evaluation.values[p]))
            .collect();
        let objective = evaluation.objective.map_or_else(String::new, format_number);
        out.push_str(&format!(
            "{k},{},{objective},{},{}\n",
            values.join(","),
            format_number(evaluation.violation),
            evaluation.feasible
        ));
    }
    out
}
