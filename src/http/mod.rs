//! The HTTP service (SPEC 5.4): routes, websocket, error type and wire types over the job
//! service of [`crate::jobs`]. [`app`] builds the router; [`start`] binds it and starts the
//! workers; [`serve_blocking`] is `backstep serve`.

pub mod assets;
pub mod auth;
pub mod connections;
pub mod constants;
pub mod error;
pub mod housekeeping;
pub mod lab;
pub mod openapi;
pub mod routes;
pub mod stream;
pub mod wire;

use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::time::Duration;

use axum::extract::DefaultBodyLimit;
use axum::routing::{any, get, post};
use axum::Router;
use tokio::sync::watch;
use tower_http::trace::TraceLayer;
use utoipa::OpenApi;
use utoipa_swagger_ui::SwaggerUi;

pub use connections::ConnectionLimits;

use crate::jobs::{Jobs, JobsConfig};
use crate::sim::Limits;

pub use openapi::openapi_yaml;

/// The largest request body.
pub const BODY_LIMIT: usize = 256 * 1024;

/// How logs are written.
#[derive(Debug, Clone, Copy, Default, clap::ValueEnum, PartialEq, Eq)]
pub enum LogFormat {
    /// Human-readable lines.
    #[default]
    Text,
    /// One JSON object a line.
    Json,
}

/// Options of `backstep serve`; each also reads an environment variable. They are global:
/// given before or after `serve` (or with no command at all).
#[derive(Debug, Clone, clap::Args)]
pub struct ServeArgs {
    /// Address to listen on.
    #[arg(
        global = true,
        long,
        env = "BACKSTEP_ADDR",
        default_value = "127.0.0.1:8080"
    )]
    pub addr: String,
    /// Folder of the embedded database (created on first start).
    #[arg(global = true, long, env = "BACKSTEP_DATA", default_value = "./data")]
    pub data: PathBuf,
    /// Where jobs are stored: sqlite://PATH, or postgres://USER:PASSWORD@HOST:PORT/DB shared
    /// by any number of replicas (SPEC 6.7) [default: jobs.sqlite in --data].
    #[arg(global = true, long, env = "BACKSTEP_DATABASE", value_parser = crate::jobs::store::Database::parse)]
    pub database: Option<crate::jobs::store::Database>,
    /// Seconds a start waits for a database server that does not answer, trying again
    /// with a growing pause.
    #[arg(
        global = true,
        long,
        env = "BACKSTEP_DATABASE_WAIT",
        default_value_t = 30.0
    )]
    pub database_wait: f64,
    /// Seconds a replica's claim on a job lasts unless renewed (PostgreSQL): how soon
    /// another replica runs the jobs of one that died.
    #[arg(global = true, long, env = "BACKSTEP_LEASE", default_value_t = 10.0)]
    pub lease: f64,
    /// Worker threads running simulations [default: the number of cores].
    #[arg(global = true, long, env = "BACKSTEP_WORKERS")]
    pub workers: Option<usize>,
    /// Jobs that may wait for a worker; beyond that submissions get 503.
    #[arg(global = true, long, env = "BACKSTEP_QUEUE", default_value_t = 256)]
    pub queue: usize,
    /// Seconds a shutdown lets running jobs finish before interrupting them.
    #[arg(global = true, long, env = "BACKSTEP_GRACE", default_value_t = 8.0)]
    pub grace: f64,
    /// Serve the dashboard from this folder (a working tree's `static`, for development)
    /// [default: the files embedded in the binary].
    #[arg(global = true, long = "static", env = "BACKSTEP_STATIC")]
    pub static_dir: Option<PathBuf>,
    /// Serve uPlot's files at /vendor/uplot/ from this folder (e.g. `node_modules/uplot/dist`)
    /// [default: `vendor/uplot` of the dashboard].
    #[arg(global = true, long, env = "BACKSTEP_VENDOR")]
    pub vendor: Option<PathBuf>,
    /// Largest number of steps (t_end / dt) of one run.
    #[arg(global = true, long, env = "BACKSTEP_MAX_STEPS", default_value_t = Limits::default().max_steps)]
    pub max_steps: u64,
    /// Largest number of recorded samples of one run.
    #[arg(global = true, long, env = "BACKSTEP_MAX_SAMPLES", default_value_t = Limits::default().max_samples)]
    pub max_samples: u64,
    /// Workspaces for a teaching lab (SPEC 6.6): every /api route but /api/health needs a
    /// token; the admin's comes from BACKSTEP_ADMIN_TOKEN.
    #[arg(global = true, long, env = "BACKSTEP_AUTH", value_parser = clap::builder::BoolishValueParser::new(), num_args = 0..=1, default_missing_value = "true", default_value = "false")]
    pub auth: bool,
    /// Largest cost of one job: members x variants x time points.
    #[arg(global = true, long, env = "BACKSTEP_MAX_JOB_STEPS", default_value_t = Limits::default().max_job_steps)]
    pub max_job_steps: u64,
    /// Largest stored trajectory of one job, in bytes (samples x columns x 8).
    #[arg(global = true, long, env = "BACKSTEP_MAX_JOB_BYTES", default_value_t = Limits::default().max_job_bytes)]
    pub max_job_bytes: u64,
    /// Free bytes the data folder's disk keeps: a submission that would leave less (with
    /// its largest stored size) is answered 507.
    #[arg(global = true, long, env = "BACKSTEP_MIN_FREE_DISK", default_value_t = JobsConfig::default().min_free_disk)]
    pub min_free_disk: u64,
    /// The largest size of the database file in bytes; past it a submission is answered
    /// 507 and a run's end is stored without its trajectory [default: the disk's size].
    #[arg(global = true, long, env = "BACKSTEP_MAX_DB_BYTES")]
    pub max_db_bytes: Option<u64>,
    /// The largest stored data (trajectories and specs) one zip export may hold, in bytes.
    #[arg(global = true, long, env = "BACKSTEP_MAX_EXPORT_BYTES", default_value_t = JobsConfig::default().max_export_bytes)]
    pub max_export_bytes: u64,
    /// Delete jobs that ended longer ago than this (`30d`, `12h`, `90m`), checked at start
    /// and then every hour (or every tenth of the duration, if shorter) [default: keep all].
    #[arg(global = true, long, env = "BACKSTEP_RETAIN", value_parser = parse_retain)]
    pub retain: Option<Duration>,
    /// Lab exercises: a folder of JSON presets, each with a title, a task and optionally
    /// locked fields (SPEC 6.6); checked at start, and a bad file stops the start.
    #[arg(global = true, long, env = "BACKSTEP_PRESETS")]
    pub presets: Option<PathBuf>,
    /// Connections open at once, websockets included; more wait for one to close.
    #[arg(global = true, long, env = "BACKSTEP_MAX_CONNECTIONS", default_value_t = ConnectionLimits::default().max_connections)]
    pub max_connections: usize,
    /// Seconds a connection may take to send a request head (idle keep-alive included).
    #[arg(global = true, long, env = "BACKSTEP_HEADER_TIMEOUT", default_value_t = ConnectionLimits::default().header_timeout.as_secs_f64())]
    pub header_timeout: f64,
    /// Seconds a request may take to send its body.
    #[arg(global = true, long, env = "BACKSTEP_BODY_TIMEOUT", default_value_t = ConnectionLimits::default().body_timeout.as_secs_f64())]
    pub body_timeout: f64,
    /// Seconds a write may wait for a client to read before the connection is closed.
    #[arg(global = true, long, env = "BACKSTEP_SEND_TIMEOUT", default_value_t = ConnectionLimits::default().send_timeout.as_secs_f64())]
    pub send_timeout: f64,
    /// Finished trajectories held in memory at once for readers (one copy per job).
    #[arg(global = true, long, env = "BACKSTEP_MAX_READERS", default_value_t = JobsConfig::default().max_readers)]
    pub max_readers: usize,
    /// Validations computed at once on blocking threads [default: the number of cores].
    #[arg(global = true, long, env = "BACKSTEP_VALIDATORS")]
    pub validators: Option<usize>,
    /// Log format; the level comes from RUST_LOG (default `info`).
    #[arg(
        global = true,
        long,
        env = "BACKSTEP_LOG_FORMAT",
        value_enum,
        default_value = "text"
    )]
    pub log_format: LogFormat,
}

impl ServeArgs {
    pub fn config(&self) -> ServerConfig {
        let mut config = ServerConfig::new(&self.addr, &self.data);
        if let Some(workers) = self.workers {
            config.jobs.workers = workers.max(1);
        }
        config.jobs.queue_capacity = self.queue;
        config.jobs.database = self.database.clone();
        config.jobs.database_wait = Duration::from_secs_f64(self.database_wait.max(0.0));
        config.jobs.lease = Duration::from_secs_f64(self.lease.max(0.3));
        config.jobs.grace = Duration::from_secs_f64(self.grace.max(0.0));
        config.jobs.limits.max_steps = self.max_steps;
        config.jobs.limits.max_samples = self.max_samples;
        config.jobs.max_readers = self.max_readers.max(1);
        config.jobs.limits.max_job_steps = self.max_job_steps;
        config.jobs.limits.max_job_bytes = self.max_job_bytes;
        config.jobs.min_free_disk = self.min_free_disk;
        config.jobs.max_db_bytes = self.max_db_bytes;
        config.jobs.max_export_bytes = self.max_export_bytes;
        config.retain = self.retain;
        config.presets_dir = self.presets.clone();
        if let Some(validators) = self.validators {
            config.jobs.validators = validators.max(1);
        }
        let seconds = |value: f64| Duration::from_secs_f64(value.max(0.001));
        config.connections = ConnectionLimits {
            max_connections: self.max_connections.max(1),
            header_timeout: seconds(self.header_timeout),
            body_timeout: seconds(self.body_timeout),
            send_timeout: seconds(self.send_timeout),
        };
        if self.auth {
            // Only from the environment: a token on the command line would show in `ps`.
            config.admin_token = Some(std::env::var("BACKSTEP_ADMIN_TOKEN").unwrap_or_default());
        }
        config.assets = assets::Assets {
            root: self.static_dir.clone(),
            vendor: self.vendor.clone(),
        };
        config
    }
}

/// Everything the server needs to start.
#[derive(Debug, Clone)]
pub struct ServerConfig {
    pub addr: String,
    pub data: PathBuf,
    pub jobs: JobsConfig,
    /// Where the dashboard's files come from (embedded unless `--static`/`--vendor`).
    pub assets: assets::Assets,
    /// With `--auth`, the admin token (SPEC 6.6); None: the service is open.
    pub admin_token: Option<String>,
    pub connections: ConnectionLimits,
    /// With `--retain`, how long ended jobs are kept (SPEC 6.6).
    pub retain: Option<Duration>,
    /// With `--presets`, the folder of lab exercises, read at start.
    pub presets_dir: Option<PathBuf>,
}

fn parse_retain(text: &str) -> Result<Duration, String> {
    crate::jobs::housekeeping::parse_duration(text)
}

impl ServerConfig {
    /// The defaults, listening on `addr` with the database in `data`.
    pub fn new(addr: &str, data: &Path) -> ServerConfig {
        ServerConfig {
            addr: addr.to_string(),
            data: data.to_path_buf(),
            jobs: JobsConfig::default(),
            assets: assets::Assets::embedded(),
            admin_token: None,
            connections: ConnectionLimits::default(),
            retain: None,
            presets_dir: None,
        }
    }
}

/// What every handler shares.
#[derive(Debug, Clone)]
pub struct AppState {
    pub jobs: Jobs,
    pub assets: assets::Assets,
    /// With `--auth`, the admin token; None: the service is open (SPEC 6.6).
    pub admin_token: Option<std::sync::Arc<str>>,
    /// The document of `GET /api/constants`, built from the OpenAPI description once.
    pub constants: std::sync::Arc<constants::Constants>,
    /// How long a request may take to send its body.
    pub body_timeout: Duration,
    /// Wrong tokens per client address (SPEC 6.6).
    pub throttle: std::sync::Arc<auth::Throttle>,
}

/// The router of SPEC 5.4 over a running job service.
pub fn app(state: AppState) -> Router {
    let body_timeout = state.body_timeout;
    Router::new()
        .route("/api/jobs", post(routes::submit).get(routes::list))
        .route("/api/jobs/{id}", get(routes::get).delete(routes::cancel))
        .route("/api/jobs/{id}/trajectory", get(routes::trajectory))
        .route("/api/jobs/{id}/stream", get(stream::stream))
        .route("/api/validate", post(routes::validate))
        .route("/api/admin/gc", post(housekeeping::gc))
        .route("/api/export/summaries.csv", get(housekeeping::summaries))
        .route("/api/export/jobs.zip", get(housekeeping::archive))
        .route("/api/presets", get(routes::presets))
        .route("/api/presets/{name}", get(routes::preset))
        .route("/api/health", get(routes::health))
        .route("/api/whoami", get(auth::whoami))
        .route("/api/workspaces", post(auth::create).get(auth::list))
        .route("/api/workspaces/{id}", get(auth::get).delete(auth::delete))
        .route("/api/workspaces/{id}/class", get(lab::class))
        .route(
            "/api/workspaces/{id}/members/{member}/token",
            post(lab::replace_token),
        )
        .route("/api/constants", get(constants::constants))
        .route("/metrics", get(routes::metrics))
        .route("/api", any(routes::not_found))
        .route("/api/{*rest}", any(routes::not_found))
        .method_not_allowed_fallback(routes::method_not_allowed)
        .merge(SwaggerUi::new("/docs").url("/api/openapi.json", openapi::ApiDoc::openapi()))
        .fallback(assets::serve)
        .layer(axum::middleware::from_fn_with_state(
            state.clone(),
            auth::authenticate,
        ))
        .layer(DefaultBodyLimit::max(BODY_LIMIT))
        .layer(axum::middleware::from_fn(error::refuse_oversized))
        .layer(tower_http::timeout::RequestBodyTimeoutLayer::new(
            body_timeout,
        ))
        .layer(TraceLayer::new_for_http().make_span_with(request_span))
        .with_state(state)
}

/// The span of one request in the logs: its method and path, and its query with the
/// value of `token=` replaced by `REDACTED`, so that no token reaches a log line at any
/// level.
fn request_span(request: &axum::http::Request<axum::body::Body>) -> tracing::Span {
    tracing::debug_span!(
        "request",
        method = %request.method(),
        uri = %redacted_uri(request.uri()),
        version = ?request.version(),
    )
}

/// The path and query of `uri` with every `token=` value replaced by `REDACTED`.
pub fn redacted_uri(uri: &axum::http::Uri) -> String {
    let Some(query) = uri.query() else {
        return uri.path().to_string();
    };
    let pairs: Vec<String> = query
        .split('&')
        .map(|pair| match pair.split_once('=') {
            Some((name, _)) if name.eq_ignore_ascii_case("token") => format!("{name}=REDACTED"),
            _ => pair.to_string(),
        })
        .collect();
    format!("{}?{}", uri.path(), pairs.join("&"))
}

/// A running server: the listener and the job service.
pub struct Server {
    /// The address it listens on (useful with port 0).
    pub addr: SocketAddr,
    pub jobs: Jobs,
    stop_http: watch::Sender<bool>,
    http: tokio::task::JoinHandle<std::io::Result<()>>,
    /// Held until the server has stopped: one server per data folder.
    _lock: crate::datadir::DataLock,
}

/// Takes the data folder, binds the address, then opens the database, recovers
/// unfinished jobs, starts the workers and listens. A folder held by another process or a
/// busy address fails before anything is opened, started or changed.
pub async fn start(mut config: ServerConfig) -> anyhow::Result<Server> {
    if config
        .admin_token
        .as_deref()
        .is_some_and(|token| token.trim().len() < 16)
    {
        anyhow::bail!(
            "--auth needs an admin token of at least 16 characters in BACKSTEP_ADMIN_TOKEN \
             (e.g. `export BACKSTEP_ADMIN_TOKEN=$(openssl rand -hex 24)`)"
        );
    }
    if let Some(dir) = &config.presets_dir {
        let limits = config.jobs.limits;
        let dir = dir.clone();
        let presets =
            tokio::task::spawn_blocking(move || crate::presets::LabPresets::load(&dir, &limits))
                .await?
                .map_err(|e| anyhow::anyhow!("the lab presets: {e}"))?;
        tracing::info!(count = presets.iter().count(), "lab presets read");
        config.jobs.presets = std::sync::Arc::new(presets);
    }
    let lock = crate::datadir::DataLock::take(&config.data)?;
    tracing::info!(data = %lock.folder().display(), pid = std::process::id(), "data folder taken");
    config.assets.log_start();
    let listener = tokio::net::TcpListener::bind(&config.addr)
        .await
        .map_err(|e| anyhow::anyhow!("listening on {}: {e}", config.addr))?;
    let addr = listener.local_addr()?;
    let jobs = Jobs::start(config.jobs.clone(), &config.data).await?;
    let router = app(AppState {
        jobs: jobs.clone(),
        assets: config.assets.clone(),
        admin_token: config.admin_token.as_deref().map(std::sync::Arc::from),
        constants: std::sync::Arc::new(constants::build(&openapi::ApiDoc::openapi())),
        body_timeout: config.connections.body_timeout,
        throttle: Default::default(),
    });
    if let Some(retain) = config.retain {
        tokio::spawn(retention(jobs.clone(), retain));
    }
    let (stop_http, stopped) = watch::channel(false);
    let http = tokio::spawn(connections::serve(
        listener,
        router,
        config.connections,
        stopped,
    ));
    tracing::info!(%addr, data = %config.data.display(), workers = config.jobs.workers,
        queue = config.jobs.queue_capacity,
        max_connections = config.connections.max_connections, "backstep listening");
    Ok(Server {
        addr,
        jobs,
        stop_http,
        http,
        _lock: lock,
    })
}

/// `--retain`: a gc at start, then every hour (or every tenth of `retain`), until the
/// service shuts down.
async fn retention(jobs: Jobs, retain: Duration) {
    let period = (retain / 10).clamp(Duration::from_secs(1), Duration::from_secs(3600));
    let mut stopping = jobs.shutdown_signal();
    loop {
        if !jobs.is_accepting() {
            return;
        }
        if let Err(error) = jobs.gc(retain).await {
            tracing::error!(%error, "the periodic gc (--retain) failed; it runs again later");
        }
        tokio::select! {
            _ = tokio::time::sleep(period) => {}
            _ = stopping.changed() => return,
        }
    }
}

impl Server {
    /// Graceful shutdown: stops listening and taking jobs, gives running jobs the grace
    /// period, interrupts the rest (stored to run again on the next start), closes streams
    /// and the database.
    pub async fn shutdown(self) {
        self.stop_http.send_replace(true);
        self.jobs.shutdown().await;
        match tokio::time::timeout(Duration::from_secs(5), self.http).await {
            Ok(Ok(Ok(()))) => {}
            Ok(Ok(Err(error))) => tracing::error!(%error, "the HTTP server failed"),
            Ok(Err(error)) => tracing::error!(%error, "the HTTP server task failed"),
            Err(_) => tracing::warn!("open connections did not close within 5 s"),
        }
        tracing::info!("backstep stopped");
    }
}

/// Listens for SIGTERM and ctrl-c from now on (a signal that arrives while the server is
/// still starting is kept, and stops it as soon as it has started); the future completes
/// on the first.
fn termination() -> std::io::Result<impl std::future::Future<Output = ()>> {
    #[cfg(unix)]
    {
        use tokio::signal::unix::{signal, SignalKind};
        let mut term = signal(SignalKind::terminate())?;
        let mut interrupt = signal(SignalKind::interrupt())?;
        Ok(async move {
            tokio::select! {
                _ = term.recv() => {}
                _ = interrupt.recv() => {}
            }
        })
    }
    #[cfg(not(unix))]
    {
        Ok(async {
            let _ = tokio::signal::ctrl_c().await;
        })
    }
}

fn init_logging(format: LogFormat) {
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info,sqlx=warn,tower_http=info"));
    let terminal = std::io::IsTerminal::is_terminal(&std::io::stdout());
    let builder = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_ansi(terminal);
    let _ = match format {
        LogFormat::Text => builder.try_init(),
        LogFormat::Json => builder.json().try_init(),
    };
}

/// Keeps the memory that a job's buffers free (its samples, their encodings for the store
/// and the websockets, the database driver's copies: hundreds of kilobytes each) for the
/// next job, where glibc would hand it back to the kernel after each and take it again as
/// fresh, zeroed pages: in a burst of preset jobs, about a third of what the service spent
/// beside the runs (docs/PERFORMANCE.md, "The service and its store"). Blocks of 4 MiB and more are still mapped for themselves and returned
/// when freed; an arena keeps at most 16 MiB free at its top. Left alone when the malloc
/// tunables are set in `GLIBC_TUNABLES`.
fn tune_allocator() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    if !std::env::var("GLIBC_TUNABLES").is_ok_and(|tunables| tunables.contains("glibc.malloc.")) {
        // SAFETY: mallopt only sets parameters of the allocator, before any thread starts.
        unsafe {
            libc::mallopt(libc::M_MMAP_THRESHOLD, 4 << 20);
            libc::mallopt(libc::M_TRIM_THRESHOLD, 16 << 20);
        }
    }
}

/// `backstep serve`: runs until SIGTERM or ctrl-c, then shuts down gracefully.
pub fn serve_blocking(args: ServeArgs) -> i32 {
    tune_allocator();
    init_logging(args.log_format);
    let runtime = match tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .thread_name("backstep-http")
        // The main thread's 8 MiB, not tokio's 2 MiB: validating a custom plant (compiling
        // its expressions and their derivatives) recursed past 2 MiB and aborted the process.
        .thread_stack_size(8 << 20)
        .build()
    {
        Ok(runtime) => runtime,
        Err(error) => {
            eprintln!("backstep: starting the runtime: {error}");
            return 1;
        }
    };
    let config = args.config();
    runtime.block_on(async move {
        let stop = match termination() {
            Ok(stop) => stop,
            Err(error) => {
                eprintln!("backstep: installing the signal handlers: {error}");
                return 1;
            }
        };
        let server = match start(config).await {
            Ok(server) => server,
            Err(error) => {
                tracing::error!("{error:#}");
                eprintln!("backstep: {error:#}");
                return 1;
            }
        };
        stop.await;
        tracing::info!("shutting down");
        server.shutdown().await;
        0
    })
}
