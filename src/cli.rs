//! The command line of SPEC 5.3: `serve`, `simulate`, `presets`, `reproduce` and `openapi`.

use std::io::Write;
use std::path::PathBuf;

use clap::{Parser, Subcommand, ValueEnum};
use serde_json::Value;

use crate::csv::write_csv;
use crate::sim::{self, presets::PRESETS, Limits, Recorder};
use crate::study;

/// backstep: adaptive neural finite-time control of stochastic pure-feedback systems.
#[derive(Debug, Parser)]
#[command(name = "backstep", version, about)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Option<Command>,
    /// The options of `serve`, taken before or after the command (`backstep --addr A serve`
    /// and `backstep serve --addr A` are the same).
    #[command(flatten, next_help_heading = "Server options")]
    pub serve: crate::http::ServeArgs,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Run the web service and dashboard (the default command).
    Serve,
    /// Run one simulation (or ensemble) without a server and print the result.
    #[command(after_help = SPEC_NOTE)]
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
    /// Delete the jobs that ended longer ago than `--older-than` from the data folder, with
    /// their trajectories, and compact the database (SPEC 6.6). A running server holds the
    /// folder: stop it first, or ask it (`POST /api/admin/gc`).
    Gc(GcArgs),
    /// Run a convergence study (SPEC 6.3): the spec at dt, dt/2, ..., dt/2^L on the same
    /// Brownian paths; prints observed orders, Richardson limits and the error at dt.
    Converge(ConvergeArgs),
    /// Ask the server at `--addr` (BACKSTEP_ADDR; 0.0.0.0 asks 127.0.0.1) for
    /// `GET /api/health` within 3 s: exit 0 when it answers 200, 1 otherwise. The
    /// container's health check, with no curl in the image.
    Health,
}

/// Output formats of `converge`.
#[derive(Debug, Clone, Copy, ValueEnum, PartialEq, Eq)]
pub enum ConvergeFormat {
    /// The convergence object of SPEC 6.3 as one JSON line.
    Summary,
    /// Status, the convergence object and the resolved spec, pretty-printed.
    Json,
}

#[derive(Debug, clap::Args)]
pub struct ConvergeArgs {
    #[command(flatten)]
    pub input: InputArgs,
    /// Halvings of dt (1..8); default: the spec's `convergence.levels`, else 3.
    #[arg(long)]
    pub levels: Option<u32>,
    /// What to print.
    #[arg(long, value_enum, default_value = "summary")]
    pub format: ConvergeFormat,
}

#[derive(Debug, clap::Args)]
pub struct GcArgs {
    /// How old an ended job must be to go: a whole number and a unit, s, m, h, d or w
    /// (`30d`, `12h`, `90m`).
    #[arg(long, value_name = "DURATION")]
    pub older_than: String,
}

/// Where a spec comes from: a preset or a file, with `--set` overrides.
#[derive(Debug, clap::Args)]
pub struct InputArgs {
    /// Start from a preset (see `backstep presets`).
    #[arg(long, conflicts_with = "spec", required_unless_present = "spec")]
    pub preset: Option<String>,
    /// Read the spec (or a {"preset", "overrides"} job) from a JSON file; `-` reads stdin.
    #[arg(long)]
    pub spec: Option<PathBuf>,
    /// Override one field: PATH=JSON, PATH dotted with array indexes (controller.lambda.1=8).
    #[arg(long = "set", value_name = "PATH=JSON")]
    pub set: Vec<String>,
}

/// Where the "SPEC x.y" of the help texts is.
const SPEC_NOTE: &str = "SPEC x.y is section x.y of docs/SPEC.md in the backstep source tree: \
    the model, the job spec and the result fields.";

/// Output formats of `simulate`.
#[derive(Debug, Clone, Copy, ValueEnum, PartialEq, Eq)]
pub enum Format {
    /// The summary (metrics of SPEC 2.6) as one JSON object.
    Summary,
    /// Status, summary and every trajectory column as JSON.
    Json,
    /// The trajectory as CSV with the columns of SPEC 5.2 (an ensemble's bands; a sweep's
    /// points, one row per point and variant; a tuning run's evaluations).
    Csv,
}

#[derive(Debug, clap::Args)]
pub struct SimulateArgs {
    #[command(flatten)]
    pub input: InputArgs,
    /// What to print.
    #[arg(long, value_enum, default_value = "summary")]
    pub format: Format,
}

/// Exit status for a spec that was rejected.
pub const EXIT_REJECTED: i32 = 2;

/// Runs the command line; returns the process exit status.
pub fn run(cli: Cli) -> i32 {
    match cli.command {
        None | Some(Command::Serve) => crate::http::serve_blocking(cli.serve),
        Some(Command::Presets { name }) => presets(name),
        Some(Command::Simulate(args)) => simulate(args),
        Some(Command::Reproduce(args)) => crate::report::run(args),
        Some(Command::Openapi) => {
            print!("{}", crate::http::openapi_yaml());
            0
        }
        Some(Command::Converge(args)) => converge(args),
        Some(Command::Gc(args)) => gc(&cli.serve.data, &args),
        Some(Command::Health) => health(&cli.serve.addr),
    }
}

/// `backstep gc`: on the data folder, which it takes as a server does (so never while a
/// server runs on it).
fn gc(data: &std::path::Path, args: &GcArgs) -> i32 {
    let older_than = match crate::jobs::housekeeping::parse_duration(&args.older_than) {
        Ok(duration) => duration,
        Err(reason) => {
            eprintln!("backstep: --older-than {reason}");
            return EXIT_REJECTED;
        }
    };
    if !data.join("jobs.sqlite").exists() {
        eprintln!(
            "backstep: {} holds no database (jobs.sqlite): nothing to delete",
            data.display()
        );
        return 1;
    }
    let _lock = match crate::datadir::DataLock::take(data) {
        Ok(lock) => lock,
        Err(error) => {
            eprintln!(
                "backstep: {error}\nbackstep: while a server runs, ask it instead: \
                 curl -X POST -H 'content-type: application/json' \
                 -d '{{\"older_than\": \"{}\"}}' http://ADDR/api/admin/gc",
                args.older_than
            );
            return 1;
        }
    };
    let runtime = match tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
    {
        Ok(runtime) => runtime,
        Err(error) => {
            eprintln!("backstep: starting the runtime: {error}");
            return 1;
        }
    };
    runtime.block_on(async {
        let store = match crate::jobs::Store::open(data).await {
            Ok(store) => store,
            Err(error) => {
                eprintln!("backstep: {error:#}");
                return 1;
            }
        };
        let now = crate::jobs::now_ms();
        let result = store.gc(older_than, now, &Default::default()).await;
        store.close().await;
        match result {
            Ok(report) => {
                println!(
                    "deleted {} jobs that ended more than {} ago; the database went from {} to {} bytes",
                    report.deleted, args.older_than, report.bytes_before, report.bytes_after
                );
                0
            }
            Err(error) => {
                eprintln!("backstep: gc: {error}");
                1
            }
        }
    })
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
fn document(args: &InputArgs) -> Result<Value, String> {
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
    let spec = match document(&args.input).and_then(|document| {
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
    if spec.is_design() {
        return crate::design_cli::simulate_design(
            &spec,
            args.format == Format::Csv,
            args.format == Format::Json,
        );
    }
    // A comparison without `ensemble` is a one-member ensemble, as the service runs it.
    if spec.is_ensemble() {
        return simulate_ensemble(&spec, args.format);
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

/// `backstep simulate` for a spec with an ensemble: `summary` prints the statistics without
/// bands, `json` with them, `csv` the bands (one row per variant and grid sample).
fn simulate_ensemble(spec: &sim::Spec, format: Format) -> i32 {
    let cancel = std::sync::atomic::AtomicBool::new(false);
    let started = std::time::Instant::now();
    let mut report = study::run(spec, study::default_threads(), &|_, _| {}, &cancel);
    let wall_ms = started.elapsed().as_secs_f64() * 1e3;
    let text = match format {
        Format::Csv => report
            .statistics
            .bands
            .as_ref()
            .map_or_else(String::new, study::bands_csv),
        Format::Summary | Format::Json => {
            if format == Format::Summary {
                report.statistics.bands = None;
            }
            // The statistics and, beside them, how the study ended and how long it took.
            let mut value = serde_json::to_value(&report.statistics).expect("json");
            value["status"] = serde_json::json!(report.status);
            value["wall_ms"] = serde_json::json!(wall_ms);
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

/// `backstep converge`: a convergence study on this machine's threads.
fn converge(args: ConvergeArgs) -> i32 {
    let checked = document(&args.input).and_then(|mut document| {
        let levels = match (args.levels, document.pointer("/convergence/levels")) {
            (Some(levels), _) => levels,
            (None, Some(levels)) => levels
                .as_u64()
                .map_or(u32::MAX, |l| l.min(u32::MAX as u64) as u32),
            (None, None) => 3,
        };
        document["convergence"] = serde_json::json!({ "levels": levels });
        let input = sim::parse_document(&document).map_err(render_problems)?;
        sim::validate(input, &Limits::default()).map_err(render_problems)
    });
    let spec = match checked {
        Ok(spec) => spec,
        Err(message) => {
            eprintln!("backstep: {message}");
            return EXIT_REJECTED;
        }
    };
    for warning in &spec.warnings {
        eprintln!("backstep: warning: {}: {}", warning.path, warning.message);
    }
    let levels = spec.numerics.convergence_levels.expect("validated levels");
    let threads = std::env::var("BACKSTEP_THREADS")
        .ok()
        .and_then(|t| t.parse().ok())
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    let cancel = std::sync::atomic::AtomicBool::new(false);
    let report =
        crate::study::convergence::run_convergence(&spec, levels, threads, &cancel, &|_, _| {});
    let Some(convergence) = report.convergence else {
        eprintln!("backstep: the study was cancelled");
        return 1;
    };
    let mut out = std::io::stdout().lock();
    let text = match args.format {
        ConvergeFormat::Summary => serde_json::to_string(&convergence).expect("json"),
        ConvergeFormat::Json => serde_json::to_string_pretty(&serde_json::json!({
            "status": report.status,
            "convergence": convergence,
            "spec": spec.input,
        }))
        .expect("json"),
    };
    let _ = writeln!(out, "{text}");
    0
}

/// `backstep health`: one HTTP/1.1 request to the server's own address.
fn health(addr: &str) -> i32 {
    use std::io::{Read, Write};
    use std::net::ToSocketAddrs;
    use std::time::Duration;
    let target = match addr.rsplit_once(':') {
        Some(("0.0.0.0", port)) => format!("127.0.0.1:{port}"),
        Some(("[::]", port)) => format!("[::1]:{port}"),
        _ => addr.to_string(),
    };
    let answer = (|| -> std::io::Result<String> {
        let socket = target
            .to_socket_addrs()?
            .next()
            .ok_or_else(|| std::io::Error::other("no address"))?;
        let mut stream = std::net::TcpStream::connect_timeout(&socket, Duration::from_secs(3))?;
        stream.set_read_timeout(Some(Duration::from_secs(3)))?;
        stream.set_write_timeout(Some(Duration::from_secs(3)))?;
        write!(
            stream,
            "GET /api/health HTTP/1.1\r\nHost: {target}\r\nConnection: close\r\n\r\n"
        )?;
        let mut head = [0u8; 64];
        let n = stream.read(&mut head)?;
        Ok(String::from_utf8_lossy(&head[..n]).into_owned())
    })();
    match answer {
        Ok(head) if head.starts_with("HTTP/1.1 200") => 0,
        Ok(head) => {
            eprintln!(
                "backstep health: {target} answered {}",
                head.lines().next().unwrap_or("")
            );
            1
        }
        Err(e) => {
            eprintln!("backstep health: {target}: {e}");
            1
        }
    }
}
