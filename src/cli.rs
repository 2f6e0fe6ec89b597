//! The command line of SPEC 5.3: `serve`, `simulate` and `presets`.

use std::io::Write;
use std::path::PathBuf;

use clap::{Parser, Subcommand, ValueEnum};
use serde_json::Value;

use crate::sim::{self, presets::PRESETS, Limits, Recorder};

/// backstep: adaptive neural finite-time control of stochastic pure-feedback systems.
#[derive(Debug, Parser)]
#[command(name = "backstep", version, about)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Option<Command>,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Run the web service and dashboard (the default command).
    Serve(crate::http::ServeArgs),
    /// Run one simulation (or ensemble) without a server and print the result.
    Simulate(SimulateArgs),
    /// Reproduce the paper's Tables 1 and 2 and Figures 2-11 as paired ensembles, written
    /// to docs/REPRODUCTION.md and docs/figures/.
    Reproduce(crate::report::ReproduceArgs),
    /// List the presets, or print one preset's full spec.
    Presets {
        /// A preset name; omit to list the names.
        name: Option<String>,
    },
    /// Print the OpenAPI description of the HTTP API as YAML (`api/openapi.yaml`).
    Openapi,
}

/// Output formats of `simulate`.
#[derive(Debug, Clone, Copy, ValueEnum, PartialEq, Eq)]
pub enum Format {
    /// The summary (metrics of SPEC 2.6) as one JSON object.
    Summary,
    /// Status, summary and every trajectory column as JSON.
    Json,
    /// The trajectory as CSV with the columns of SPEC 5.2.
    Csv,
}

#[derive(Debug, clap::Args)]
pub struct SimulateArgs {
    /// Start from a preset (see `backstep presets`).
    #[arg(long, conflicts_with = "spec", required_unless_present = "spec")]
    pub preset: Option<String>,
    /// Read the spec (or a {"preset", "overrides"} job) from a JSON file; `-` reads stdin.
    #[arg(long)]
    pub spec: Option<PathBuf>,
    /// Override one field: PATH=JSON, PATH dotted with array indexes (controller.lambda.1=8).
    #[arg(long = "set", value_name = "PATH=JSON")]
    pub set: Vec<String>,
    /// What to print.
    #[arg(long, value_enum, default_value = "summary")]
    pub format: Format,
}

/// Exit status for a spec that was rejected.
pub const EXIT_REJECTED: i32 = 2;

/// Runs the command line; returns the process exit status.
pub fn run(cli: Cli) -> i32 {
    match cli.command {
        None => crate::http::serve_blocking(crate::http::ServeArgs::from_env()),
        Some(Command::Serve(args)) => crate::http::serve_blocking(args),
        Some(Command::Presets { name }) => presets(name),
        Some(Command::Simulate(args)) => simulate(args),
        Some(Command::Reproduce(args)) => crate::report::run(args),
        Some(Command::Openapi) => {
            print!("{}", crate::http::openapi_yaml());
            0
        }
    }
}

fn presets(name: Option<String>) -> i32 {
    match name {
        None => {
            for preset in PRESETS {
                println!("{}", preset.name);
            }
            0
        }
        Some(name) => match sim::presets::preset(&name) {
            Some(spec) => {
                println!("{}", serde_json::to_string_pretty(&spec).expect("json"));
                0
            }
            None => {
                eprintln!(
                    "backstep: unknown preset `{name}`: one of {}",
                    sim::presets::preset_names()
                );
                EXIT_REJECTED
            }
        },
    }
}

/// Reads the job document the arguments describe, with `--set` applied.
fn document(args: &SimulateArgs) -> Result<Value, String> {
    let body = match (&args.preset, &args.spec) {
        (Some(name), _) => serde_json::json!({ "preset": name }),
        (None, Some(path)) => {
            let text = if path.as_os_str() == "-" {
                std::io::read_to_string(std::io::stdin()).map_err(|e| format!("stdin: {e}"))?
            } else {
                std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?
            };
            serde_json::from_str(&text).map_err(|e| format!("{}: not JSON: {e}", path.display()))?
        }
        (None, None) => return Err("give --preset NAME or --spec FILE".into()),
    };
    let resolved = sim::resolve_request(&body).map_err(render_problems)?;
    let mut document = resolved.document;
    for assignment in &args.set {
        sim::apply_set(&mut document, assignment).map_err(|e| format!("--set {e}"))?;
    }
    Ok(document)
}

fn render_problems(problems: Vec<sim::Problem>) -> String {
    let lines: Vec<String> = problems.iter().map(|p| format!("  {p}")).collect();
    format!("the spec was rejected:\n{}", lines.join("\n"))
}

fn simulate(args: SimulateArgs) -> i32 {
    let spec = match document(&args).and_then(|document| {
        let input = sim::parse_document(&document).map_err(render_problems)?;
        sim::validate(input, &Limits::default()).map_err(render_problems)
    }) {
        Ok(spec) => spec,
        Err(message) => {
            eprintln!("backstep: {message}");
            return EXIT_REJECTED;
        }
    };
    for warning in &spec.warnings {
        eprintln!("backstep: warning: {}: {}", warning.path, warning.message);
    }
    if spec.input.ensemble.is_some() {
        return crate::jobs::ensemble::run_cli(&spec, args.format);
    }
    let mut recorder = Recorder::default();
    let outcome = sim::simulate(&spec, &mut recorder);
    let names = sim::column_names(spec.n);
    let stdout = std::io::stdout();
    let mut out = std::io::BufWriter::new(stdout.lock());
    let written = match args.format {
        Format::Summary => {
            let mut value = serde_json::to_value(&outcome.summary).expect("json");
            value["status"] = serde_json::to_value(outcome.status).expect("json");
            writeln!(out, "{value}")
        }
        Format::Json => {
            let columns: serde_json::Map<String, Value> = names
                .iter()
                .cloned()
                .zip(recorder.columns.iter().map(|c| serde_json::json!(c)))
                .collect();
            let value = serde_json::json!({
                "status": outcome.status,
                "summary": outcome.summary,
                "names": names,
                "columns": columns,
            });
            writeln!(out, "{value}")
        }
        Format::Csv => write_csv(&mut out, &names, &recorder.columns),
    };
    if let Err(e) = written.and_then(|_| out.flush()) {
        if e.kind() != std::io::ErrorKind::BrokenPipe {
            eprintln!("backstep: writing the output: {e}");
            return 1;
        }
    }
    0
}

/// Writes columns as CSV: a header of names and one row per sample.
pub fn write_csv(
    out: &mut impl Write,
    names: &[String],
    columns: &[Vec<f64>],
) -> std::io::Result<()> {
    writeln!(out, "{}", names.join(","))?;
    let rows = columns.first().map_or(0, Vec::len);
    let mut line = String::new();
    for row in 0..rows {
        line.clear();
        for (k, column) in columns.iter().enumerate() {
            if k > 0 {
                line.push(',');
            }
            line.push_str(&format_number(column[row]));
        }
        writeln!(out, "{line}")?;
    }
    Ok(())
}

/// Shortest round-trip representation of a number.
pub fn format_number(value: f64) -> String {
    if value == 0.0 {
        "0".into()
    } else if value.is_finite() {
        let magnitude = value.abs();
        if !(1e-5..1e16).contains(&magnitude) {
            format!("{value:e}")
        } else {
            format!("{value}")
        }
    } else {
        String::new()
    }
}
