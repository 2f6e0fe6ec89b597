//! The HTTP service (SPEC 5.4): routes, websocket, error type and wire types over the job
//! service of [`crate::jobs`]. [`app`] builds the router; [`start`] binds it and starts the
//! workers; [`serve_blocking`] is `backstep serve`.

pub mod assets;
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
use tower_http::trace::TraceLayer;
use utoipa::OpenApi;
use utoipa_swagger_ui::SwaggerUi;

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
        config.jobs.grace = Duration::from_secs_f64(self.grace.max(0.0));
        config.jobs.limits.max_steps = self.max_steps;
        config.jobs.limits.max_samples = self.max_samples;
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
}

impl ServerConfig {
    /// The defaults, listening on `addr` with the database in `data`.
    pub fn new(addr: &str, data: &Path) -> ServerConfig {
        ServerConfig {
            addr: addr.to_string(),
            data: data.to_path_buf(),
            jobs: JobsConfig::default(),
            assets: assets::Assets::embedded(),
        }
    }
}

/// What every handler shares.
#[derive(Debug, Clone)]
pub struct AppState {
    pub jobs: Jobs,
    pub assets: assets::Assets,
    /// The document of `GET /api/constants`, built from the OpenAPI description once.
    pub constants: std::sync::Arc<constants::Constants>,
}

/// The router of SPEC 5.4 over a running job service.
pub fn app(state: AppState) -> Router {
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
        .fallback(assets::serve)
        .layer(DefaultBodyLimit::max(BODY_LIMIT))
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

/// Opens the database, recovers unfinished jobs, starts the workers and listens.
pub async fn start(config: ServerConfig) -> anyhow::Result<Server> {
    config.assets.log_start();
    let jobs = Jobs::start(config.jobs.clone(), &config.data).await?;
    let listener = tokio::net::TcpListener::bind(&config.addr)
        .await
        .map_err(|e| anyhow::anyhow!("listening on {}: {e}", config.addr))?;
    let addr = listener.local_addr()?;
    let router = app(AppState {
        jobs: jobs.clone(),
        assets: config.assets.clone(),
        constants: std::sync::Arc::new(constants::build(&openapi::ApiDoc::openapi())),
    });
    let (stop_http, mut stopped) = watch::channel(false);
    let http = tokio::spawn(async move {
        axum::serve(listener, router)
            .with_graceful_shutdown(async move {
                let _ = stopped.wait_for(|stop| *stop).await;
            })
            .await
    });
    tracing::info!(%addr, data = %config.data.display(), workers = config.jobs.workers,
        queue = config.jobs.queue_capacity, "backstep listening");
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
