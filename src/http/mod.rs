//! The HTTP service (SPEC 5.4): routes, websocket, error type and wire types over the job
//! service of [`crate::jobs`]. [`app`] builds the router; [`start`] binds it and starts the
//! workers; [`serve_blocking`] is `backstep serve`.

pub mod connections;
pub mod constants;
pub mod error;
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
use tower_http::services::ServeDir;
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

/// Options of `backstep serve`; each also reads an environment variable.
#[derive(Debug, Clone, clap::Args)]
pub struct ServeArgs {
    /// Address to listen on.
    #[arg(long, env = "BACKSTEP_ADDR", default_value = "127.0.0.1:8080")]
    pub addr: String,
    /// Folder of the embedded database (created on first start).
    #[arg(long, env = "BACKSTEP_DATA", default_value = "./data")]
    pub data: PathBuf,
    /// Worker threads running simulations [default: the number of cores].
    #[arg(long, env = "BACKSTEP_WORKERS")]
    pub workers: Option<usize>,
    /// Jobs that may wait for a worker; beyond that submissions get 503.
    #[arg(long, env = "BACKSTEP_QUEUE", default_value_t = 256)]
    pub queue: usize,
    /// Seconds a shutdown lets running jobs finish before interrupting them.
    #[arg(long, env = "BACKSTEP_GRACE", default_value_t = 8.0)]
    pub grace: f64,
    /// The dashboard folder [default: `static` in the working folder if it exists, else the
    /// source tree's].
    #[arg(long = "static", env = "BACKSTEP_STATIC")]
    pub static_dir: Option<PathBuf>,
    /// The uPlot `dist` folder served at /vendor/uplot/ [default: `node_modules/uplot/dist`,
    /// found like `--static`].
    #[arg(long, env = "BACKSTEP_VENDOR")]
    pub vendor: Option<PathBuf>,
    /// Largest number of steps (t_end / dt) of one run.
    #[arg(long, env = "BACKSTEP_MAX_STEPS", default_value_t = Limits::default().max_steps)]
    pub max_steps: u64,
    /// Largest number of recorded samples of one run.
    #[arg(long, env = "BACKSTEP_MAX_SAMPLES", default_value_t = Limits::default().max_samples)]
    pub max_samples: u64,
    /// Largest cost of one job: members x variants x time points.
    #[arg(long, env = "BACKSTEP_MAX_JOB_STEPS", default_value_t = Limits::default().max_job_steps)]
    pub max_job_steps: u64,
    /// Largest stored trajectory of one job, in bytes (samples x columns x 8).
    #[arg(long, env = "BACKSTEP_MAX_JOB_BYTES", default_value_t = Limits::default().max_job_bytes)]
    pub max_job_bytes: u64,
    /// Free bytes the data folder's disk keeps: a submission that would leave less (with
    /// its largest stored size) is answered 507.
    #[arg(long, env = "BACKSTEP_MIN_FREE_DISK", default_value_t = JobsConfig::default().min_free_disk)]
    pub min_free_disk: u64,
    /// Connections open at once, websockets included; more wait for one to close.
    #[arg(long, env = "BACKSTEP_MAX_CONNECTIONS", default_value_t = ConnectionLimits::default().max_connections)]
    pub max_connections: usize,
    /// Seconds a connection may take to send a request head (idle keep-alive included).
    #[arg(long, env = "BACKSTEP_HEADER_TIMEOUT", default_value_t = ConnectionLimits::default().header_timeout.as_secs_f64())]
    pub header_timeout: f64,
    /// Seconds a request may take to send its body.
    #[arg(long, env = "BACKSTEP_BODY_TIMEOUT", default_value_t = ConnectionLimits::default().body_timeout.as_secs_f64())]
    pub body_timeout: f64,
    /// Seconds a write may wait for a client to read before the connection is closed.
    #[arg(long, env = "BACKSTEP_SEND_TIMEOUT", default_value_t = ConnectionLimits::default().send_timeout.as_secs_f64())]
    pub send_timeout: f64,
    /// Finished trajectories held in memory at once for readers (one copy per job).
    #[arg(long, env = "BACKSTEP_MAX_READERS", default_value_t = JobsConfig::default().max_readers)]
    pub max_readers: usize,
    /// Validations computed at once on blocking threads [default: the number of cores].
    #[arg(long, env = "BACKSTEP_VALIDATORS")]
    pub validators: Option<usize>,
    /// Log format; the level comes from RUST_LOG (default `info`).
    #[arg(long, env = "BACKSTEP_LOG_FORMAT", value_enum, default_value = "text")]
    pub log_format: LogFormat,
}

impl ServeArgs {
    /// The options from the environment alone (`backstep` without a command).
    pub fn from_env() -> ServeArgs {
        use clap::Parser;
        #[derive(Parser)]
        struct Wrapper {
            #[command(flatten)]
            args: ServeArgs,
        }
        Wrapper::parse_from(["backstep"]).args
    }

    pub fn config(&self) -> ServerConfig {
        let mut config = ServerConfig::new(&self.addr, &self.data);
        if let Some(workers) = self.workers {
            config.jobs.workers = workers.max(1);
        }
        config.jobs.queue_capacity = self.queue;
        config.jobs.grace = Duration::from_secs_f64(self.grace.max(0.0));
        config.jobs.limits.max_steps = self.max_steps;
        config.jobs.limits.max_samples = self.max_samples;
        config.jobs.max_readers = self.max_readers.max(1);
        config.jobs.limits.max_job_steps = self.max_job_steps;
        config.jobs.limits.max_job_bytes = self.max_job_bytes;
        config.jobs.min_free_disk = self.min_free_disk;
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
        if let Some(dir) = &self.static_dir {
            config.static_dir = dir.clone();
        }
        if let Some(dir) = &self.vendor {
            config.vendor_dir = dir.clone();
        }
        config
    }
}

/// Everything the server needs to start.
#[derive(Debug, Clone)]
pub struct ServerConfig {
    pub addr: String,
    pub data: PathBuf,
    pub jobs: JobsConfig,
    pub connections: ConnectionLimits,
    pub static_dir: PathBuf,
    pub vendor_dir: PathBuf,
}

/// `relative` in the working folder if it exists there, else in the source tree.
fn beside_cwd_or_source(relative: &str) -> PathBuf {
    let local = PathBuf::from(relative);
    if local.is_dir() {
        local
    } else {
        Path::new(env!("CARGO_MANIFEST_DIR")).join(relative)
    }
}

impl ServerConfig {
    /// The defaults, listening on `addr` with the database in `data`.
    pub fn new(addr: &str, data: &Path) -> ServerConfig {
        ServerConfig {
            addr: addr.to_string(),
            data: data.to_path_buf(),
            jobs: JobsConfig::default(),
            connections: ConnectionLimits::default(),
            static_dir: beside_cwd_or_source("static"),
            vendor_dir: beside_cwd_or_source("node_modules/uplot/dist"),
        }
    }
}

/// What every handler shares.
#[derive(Debug, Clone)]
pub struct AppState {
    pub jobs: Jobs,
    pub static_dir: PathBuf,
    pub vendor_dir: PathBuf,
    /// The document of `GET /api/constants`, built from the OpenAPI description once.
    pub constants: std::sync::Arc<constants::Constants>,
    /// How long a request may take to send its body.
    pub body_timeout: Duration,
}

/// The router of SPEC 5.4 over a running job service.
pub fn app(state: AppState) -> Router {
    let static_files = ServeDir::new(&state.static_dir);
    let vendor_files = ServeDir::new(&state.vendor_dir);
    let body_timeout = state.body_timeout;
    Router::new()
        .route("/api/jobs", post(routes::submit).get(routes::list))
        .route("/api/jobs/{id}", get(routes::get).delete(routes::cancel))
        .route("/api/jobs/{id}/trajectory", get(routes::trajectory))
        .route("/api/jobs/{id}/stream", get(stream::stream))
        .route("/api/validate", post(routes::validate))
        .route("/api/presets", get(routes::presets))
        .route("/api/presets/{name}", get(routes::preset))
        .route("/api/health", get(routes::health))
        .route("/api/constants", get(constants::constants))
        .route("/metrics", get(routes::metrics))
        .route("/api", any(routes::not_found))
        .route("/api/{*rest}", any(routes::not_found))
        .method_not_allowed_fallback(routes::method_not_allowed)
        .merge(SwaggerUi::new("/docs").url("/api/openapi.json", openapi::ApiDoc::openapi()))
        .nest_service("/vendor/uplot", vendor_files)
        .fallback_service(static_files)
        .layer(DefaultBodyLimit::max(BODY_LIMIT))
        .layer(tower_http::timeout::RequestBodyTimeoutLayer::new(
            body_timeout,
        ))
        .layer(TraceLayer::new_for_http())
        .with_state(state)
}

/// A running server: the listener and the job service.
pub struct Server {
    /// The address it listens on (useful with port 0).
    pub addr: SocketAddr,
    pub jobs: Jobs,
    stop_http: watch::Sender<bool>,
    http: tokio::task::JoinHandle<std::io::Result<()>>,
}

/// Binds the address, opens the database, queues the unfinished jobs (without validating
/// them: the workers do when they run them), starts the workers and serves.
pub async fn start(config: ServerConfig) -> anyhow::Result<Server> {
    let listener = tokio::net::TcpListener::bind(&config.addr)
        .await
        .map_err(|e| anyhow::anyhow!("listening on {}: {e}", config.addr))?;
    let addr = listener.local_addr()?;
    let jobs = Jobs::start(config.jobs.clone(), &config.data).await?;
    let router = app(AppState {
        jobs: jobs.clone(),
        static_dir: config.static_dir.clone(),
        vendor_dir: config.vendor_dir.clone(),
        constants: std::sync::Arc::new(constants::build(&openapi::ApiDoc::openapi())),
        body_timeout: config.connections.body_timeout,
    });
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
    })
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

async fn termination() {
    let ctrl_c = tokio::signal::ctrl_c();
    #[cfg(unix)]
    {
        let mut term = tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate())
            .expect("installing the SIGTERM handler");
        tokio::select! {
            _ = ctrl_c => {}
            _ = term.recv() => {}
        }
    }
    #[cfg(not(unix))]
    {
        let _ = ctrl_c.await;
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

/// `backstep serve`: runs until SIGTERM or ctrl-c, then shuts down gracefully.
pub fn serve_blocking(args: ServeArgs) -> i32 {
    init_logging(args.log_format);
    let runtime = match tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .thread_name("backstep-http")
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
        let server = match start(config).await {
            Ok(server) => server,
            Err(error) => {
                tracing::error!("{error:#}");
                eprintln!("backstep: {error:#}");
                return 1;
            }
        };
        termination().await;
        tracing::info!("shutting down");
        server.shutdown().await;
        0
    })
}
