//! Jobs: the worker pool, job lifecycle and storage. An ensemble or comparison job runs as
//! a study ([`crate::study`]) on the pool's cores.
//!
//! A job is stored when it is accepted, queued in a bounded [`queue::Queue`], run by one of
//! a fixed number of worker threads (never on the async runtime), and stored again with
//! its summary and trajectory when it ends. While it is queued or running it lives in
//! memory as a [`LiveJob`]; afterwards only the store has it.
//!
//! Crash safety: a job found `running` at start-up is run again (same spec and seed, so the
//! same result); one found `running` after two attempts is marked `failed`. A graceful
//! shutdown leaves queued jobs `queued` and stops the running ones as `interrupted`; both
//! are queued again on the next start.

pub mod chunk_store;
mod chunks;
pub mod housekeeping;
pub mod live;
pub mod metrics;
pub mod owners;
pub mod queue;
pub mod relay;
pub mod status;
pub mod store;
pub mod sweep;

use std::collections::HashMap;
use std::panic::AssertUnwindSafe;
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use serde_json::Value;
use tokio::sync::watch;
use uuid::Uuid;

pub use live::{LiveJob, SampleBuffer, Shape};
pub use status::JobStatus;
pub use store::{Columns, EnsembleInfo, JobRecord, Store};

use crate::sim::{self, Flow, Limits, Observer, Problem, Spec, SpecInput, Summary};
use crate::study::convergence::Convergence;
use crate::study::{self, Statistics};
use live::{STOP_CANCEL, STOP_INTERRUPT, STOP_NONE};
use metrics::{Gauges, Metrics};
use queue::Queue;

/// How the job service runs.
#[derive(Debug, Clone)]
pub struct JobsConfig {
    /// Worker threads, each running one job at a time.
    pub workers: usize,
    /// Jobs that may wait for a worker before submissions are answered 503.
    pub queue_capacity: usize,
    /// How long a shutdown lets running jobs finish before interrupting them.
    pub grace: Duration,
    /// Limits on what one job may ask for.
    pub limits: Limits,
    /// Validations (and member re-runs' validations) at once, each on a blocking thread:
    /// the budget that keeps CPU work of requests off the async runtime and bounded.
    pub validators: usize,
    /// Finished trajectories held in memory at once for readers (websockets, trajectory
    /// requests); every reader of one job shares one copy. A reader of another job waits
    /// up to `reader_wait` for a place, then is answered 503.
    pub max_readers: usize,
    /// How long a reader of a finished trajectory waits for a place.
    pub reader_wait: Duration,
    /// Bytes the data folder's disk keeps free: a submission that would leave less, with
    /// its largest stored size, is refused (507).
    pub min_free_disk: u64,
    /// Where jobs are stored; None: `jobs.sqlite` in the data folder.
    pub database: Option<store::Database>,
    /// How long a start waits for a database server that does not answer.
    pub database_wait: Duration,
    /// How long a replica's claim on a job lasts unless renewed (renewed every third of
    /// it): how soon another replica runs the jobs of one that died (SPEC 6.7).
    pub lease: Duration,
    /// The largest size of the database file (`--max-db-bytes`); past it writes fail as on
    /// a full disk. None: the disk's size.
    pub max_db_bytes: Option<u64>,
    /// The largest stored data (trajectories and specs) one export may hold; a larger
    /// export is refused (422) before anything is built.
    pub max_export_bytes: u64,
    /// Lab exercises (`--presets DIR`), beside the built-in presets.
    pub presets: Arc<crate::presets::LabPresets>,
}

impl Default for JobsConfig {
    fn default() -> Self {
        JobsConfig {
            workers: std::thread::available_parallelism().map_or(1, |n| n.get()),
            queue_capacity: 256,
            grace: Duration::from_secs(8),
            limits: Limits::default(),
            validators: std::thread::available_parallelism().map_or(1, |n| n.get()),
            max_readers: 4,
            reader_wait: Duration::from_secs(10),
            min_free_disk: 256 * 1024 * 1024,
            database: None,
            database_wait: store::CONNECT_WAIT,
            lease: Duration::from_secs(10),
            max_db_bytes: None,
            max_export_bytes: 1 << 30,
            presets: Arc::default(),
        }
    }
}

/// Why a submission was not accepted.
#[derive(Debug, thiserror::Error)]
pub enum SubmitError {
    #[error("the spec was rejected")]
    Invalid(Vec<Problem>),
    #[error("the queue is full ({capacity} jobs waiting)")]
    QueueFull { capacity: usize },
    #[error("the server is shutting down")]
    ShuttingDown,
    /// Past a quota of the submitter's workspace (SPEC 6.6).
    #[error("{0}")]
    Quota(owners::QuotaExceeded),
    #[error("storing the job: {0}")]
    Storage(#[from] sqlx::Error),
    #[error("internal error: {0}")]
    Internal(String),
    #[error("no such job")]
    NotFound,
    #[error("the disk is nearly full: {free} bytes free, {needed} needed")]
    InsufficientStorage { free: u64, needed: u64 },
    #[error("{readers} finished trajectories are being read; try again shortly")]
    Busy { readers: usize },
    /// The database cannot grow: its disk is full, or it reached `--max-db-bytes`.
    #[error("the database is full: {0}")]
    DatabaseFull(String),
}

/// Whether a database error says the disk (or `--max-db-bytes`) is full: SQLite's
/// SQLITE_FULL (13), or the operating system's "no space left".
pub fn is_full(error: &sqlx::Error) -> bool {
    match error {
        sqlx::Error::Database(db) => db.code().is_some_and(|code| code == "13"),
        sqlx::Error::Io(io) => io.kind() == std::io::ErrorKind::StorageFull,
        _ => false,
    }
}

/// The milliseconds since the Unix epoch, now.
pub fn now_ms() -> i64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_millis() as i64)
}

/// The job service: shared by every handler; cheap to clone.
#[derive(Clone)]
pub struct Jobs {
    inner: Arc<Inner>,
}

impl std::fmt::Debug for Jobs {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Jobs")
            .field("config", &self.inner.config)
            .finish_non_exhaustive()
    }
}

struct Inner {
    config: JobsConfig,
    store: Store,
    live: Mutex<HashMap<Uuid, Arc<LiveJob>>>,
    queue: Queue,
    metrics: Arc<Metrics>,
    accepting: AtomicBool,
    runtime: tokio::runtime::Handle,
    workers: Mutex<Vec<std::thread::JoinHandle<()>>>,
    shutting_down: watch::Sender<bool>,
    /// Member re-runs (trajectories on request) at once: one per worker.
    member_runs: tokio::sync::Semaphore,
    /// Validations at once ([`JobsConfig::validators`]).
    validations: Arc<tokio::sync::Semaphore>,
    /// The data folder, whose disk admission watches.
    data: std::path::PathBuf,
    /// Places for finished trajectories in memory ([`JobsConfig::max_readers`]).
    reader_places: Arc<tokio::sync::Semaphore>,
    /// The finished trajectories being read, by job: one shared copy each.
    readers: Mutex<HashMap<Uuid, std::sync::Weak<ReaderCell>>>,
    /// One export (a zip of a workspace) is built at a time.
    exports: Arc<tokio::sync::Semaphore>,
    /// This replica as a job's `runner` says: `host:pid`.
    runner: String,
    /// This replica's lease owner id: the runner and a random suffix.
    lease_owner: String,
    /// The generation of this replica's claim on each job it holds (SPEC 6.7).
    leases: Mutex<HashMap<Uuid, i64>>,
    /// The lease renewal and claim loop (PostgreSQL only).
    lease_task: Mutex<Option<tokio::task::JoinHandle<()>>>,
    /// The chunk of a study held elsewhere that this replica runs, if any (SPEC 6.7).
    helping: Mutex<Option<chunks::Helping>>,
    /// The checked spec of the last study this replica helped with.
    help_spec: Mutex<Option<(Uuid, Arc<Spec>)>>,
    /// Mirrors of jobs that run on other replicas, and the listener (PostgreSQL only).
    relay: relay::Relay,
}

impl Inner {
    /// A lease of this replica from now.
    fn lease(&self) -> store::Lease {
        store::Lease {
            owner: self.lease_owner.clone(),
            expires: now_ms() + self.config.lease.as_millis() as i64,
        }
    }

    /// The generation of this replica's claim on `id`.
    fn generation(&self, id: Uuid) -> Option<i64> {
        self.leases.lock().expect("leases lock").get(&id).copied()
    }

    /// A job that left this replica: no longer live, no longer held.
    fn forget(&self, id: Uuid) {
        self.live.lock().expect("live lock").remove(&id);
        self.leases.lock().expect("leases lock").remove(&id);
    }
}

/// The host name, for a job's `runner`.
fn host_name() -> String {
    let mut buffer = [0u8; 256];
    // SAFETY: gethostname writes at most `len` bytes into the buffer it is given.
    let done = unsafe { libc::gethostname(buffer.as_mut_ptr().cast(), buffer.len()) } == 0;
    let end = buffer.iter().position(|&b| b == 0).unwrap_or(buffer.len());
    match std::str::from_utf8(&buffer[..end]) {
        Ok(name) if done && !name.is_empty() => name.to_string(),
        _ => "localhost".to_string(),
    }
}

type ReaderCell = tokio::sync::OnceCell<StoredTrajectory>;

/// A finished job's record and trajectory, loaded once and shared by every reader; it
/// holds one of the [`JobsConfig::max_readers`] places until the last reader lets go.
#[derive(Debug)]
pub struct StoredTrajectory {
    pub record: JobRecord,
    pub samples: SampleBuffer,
    _place: tokio::sync::OwnedSemaphorePermit,
}

/// Where a reader takes a job's samples from: the live buffer of a queued or running job,
/// the shared copy of a finished one, or (on PostgreSQL) the shared mirror of one that
/// runs on another replica.
#[derive(Debug, Clone)]
pub enum Samples {
    Live(Arc<LiveJob>),
    Stored(Arc<ReaderCell>),
    Mirror(Arc<relay::Mirror>),
}

impl Samples {
    pub fn buffer(&self) -> &SampleBuffer {
        match self {
            Samples::Live(job) => &job.samples,
            Samples::Stored(cell) => &cell.get().expect("loaded").samples,
            Samples::Mirror(mirror) => &mirror.samples,
        }
    }

    /// The job as it is now, with its spec.
    pub fn record(&self) -> JobRecord {
        match self {
            Samples::Live(job) => job.snapshot(true),
            Samples::Stored(cell) => cell.get().expect("loaded").record.clone(),
            Samples::Mirror(mirror) => mirror.record(),
        }
    }

    /// The record of a job that had ended when it was read, in place.
    pub fn stored_record(&self) -> Option<&JobRecord> {
        match self {
            Samples::Live(_) | Samples::Mirror(_) => None,
            Samples::Stored(cell) => cell.get().map(|stored| &stored.record),
        }
    }

    /// The progress of a running study (runs done and asked for, statistics so far) when
    /// it changed since version `seen`, which it updates; None for a stored job.
    pub fn progress_since(&self, seen: &mut u64) -> Option<((usize, usize), Option<Statistics>)> {
        match self {
            Samples::Live(job) => {
                let state = job.state();
                (state.progress_version != *seen).then(|| {
                    *seen = state.progress_version;
                    (state.runs.unwrap_or((0, 0)), state.statistics.clone())
                })
            }
            Samples::Mirror(mirror) => mirror.progress_since(seen),
            Samples::Stored(_) => None,
        }
    }
}

impl Jobs {
    /// Opens the store in `data`, queues the jobs a previous process left unfinished and
    /// starts the workers. Must be called inside a tokio runtime.
    pub async fn start(config: JobsConfig, data: &Path) -> anyhow::Result<Jobs> {
        let store = match &config.database {
            None => Store::open_limited(data, config.max_db_bytes).await?,
            Some(database) => {
                Store::connect(database, config.database_wait, config.max_db_bytes).await?
            }
        };
        let member_runs = tokio::sync::Semaphore::new(config.workers.max(1));
        let validations = Arc::new(tokio::sync::Semaphore::new(config.validators.max(1)));
        let reader_places = Arc::new(tokio::sync::Semaphore::new(config.max_readers.max(1)));
        let runner = format!("{}:{}", host_name(), std::process::id());
        let jobs = Jobs {
            inner: Arc::new(Inner {
                queue: Queue::new(config.queue_capacity),
                config,
                store,
                live: Mutex::new(HashMap::new()),
                metrics: Arc::new(Metrics::default()),
                accepting: AtomicBool::new(true),
                runtime: tokio::runtime::Handle::current(),
                workers: Mutex::new(Vec::new()),
                shutting_down: watch::Sender::new(false),
                member_runs,
                validations,
                data: data.to_path_buf(),
                reader_places,
                readers: Mutex::new(HashMap::new()),
                runner: runner.clone(),
                lease_owner: format!("{runner}:{}", &Uuid::new_v4().simple().to_string()[..8]),
                leases: Mutex::new(HashMap::new()),
                lease_task: Mutex::new(None),
                helping: Mutex::new(None),
                help_spec: Mutex::new(None),
                relay: relay::Relay::default(),
                exports: Arc::new(tokio::sync::Semaphore::new(1)),
            }),
        };
        for (workspace, limit) in jobs.inner.store.running_limits().await? {
            jobs.inner.queue.set_running_limit(&workspace, Some(limit));
        }
        jobs.recover().await?;
        let mut workers = jobs.inner.workers.lock().expect("workers lock");
        for index in 0..jobs.inner.config.workers.max(1) {
            let inner = Arc::clone(&jobs.inner);
            let handle = std::thread::Builder::new()
                .name(format!("backstep-worker-{index}"))
                .spawn(move || worker(inner))?;
            workers.push(handle);
        }
        drop(workers);
        if jobs.inner.store.backend() == store::Backend::Postgres {
            let task = tokio::spawn(lease_loop(jobs.clone()));
            *jobs.inner.lease_task.lock().expect("lease task lock") = Some(task);
            relay::start(&jobs);
        }
        Ok(jobs)
    }

    pub fn config(&self) -> &JobsConfig {
        &self.inner.config
    }

    /// The database (workspaces and tokens live beside the jobs).
    pub fn store(&self) -> &Store {
        &self.inner.store
    }

    /// The owner of a job: None when there is no such job, Some(None) for a job without
    /// an owner (submitted without `--auth`).
    pub async fn owner_of(&self, id: Uuid) -> sqlx::Result<Option<Option<owners::Owner>>> {
        if let Some(job) = self.live(id) {
            return Ok(Some(job.record.owner.clone()));
        }
        sqlx::query_as::<_, (Option<String>, Option<String>)>(
            "SELECT workspace, owner FROM jobs WHERE id = $1",
        )
        .bind(id.to_string())
        .fetch_optional(&self.inner.store.pool)
        .await
        .map(|row| {
            row.map(|(workspace, member)| match (workspace, member) {
                (Some(workspace), Some(member)) => Some(owners::Owner { workspace, member }),
                _ => None,
            })
        })
    }

    /// Queues again what a previous process left unfinished: on SQLite every unfinished
    /// job (the data folder's lock says no other process runs one); on PostgreSQL those
    /// whose lease lapsed or was released. Nothing is validated here (a queued job holds
    /// only its spec as it arrived; the worker compiles it when the run starts), so that
    /// start-up takes no longer with many heavy jobs waiting.
    async fn recover(&self) -> anyhow::Result<()> {
        let every = self.inner.store.backend() == store::Backend::Sqlite;
        if every {
            // Chunks a previous process was running are this one's to run again.
            self.inner.store.release_every_chunk().await?;
        }
        let claimed = self
            .inner
            .store
            .claim(&self.inner.lease(), usize::MAX, every)
            .await?;
        let (requeued, failed) = self.adopt(claimed).await?;
        if requeued + failed > 0 {
            tracing::info!(requeued, failed, "recovered unfinished jobs");
        }
        Ok(())
    }

    /// Takes over claimed jobs: a damaged row or one that was running at two attempts
    /// already is failed; the others are queued here. Answers (queued, failed).
    async fn adopt(&self, claimed: Vec<(JobRecord, i64)>) -> anyhow::Result<(usize, usize)> {
        let (mut requeued, mut failed) = (0, 0);
        for (mut record, generation) in claimed {
            let id = record.id;
            if record.spec.is_none() {
                // A damaged row: it is failed with what is wrong; the others run on.
                let finish = store::Finish {
                    status: JobStatus::Failed,
                    finished_at: Some(now_ms()),
                    summary: None,
                    statistics: None,
                    convergence: None,
                    design: None,
                    error: record.error.as_deref(),
                    attempts: record.attempts,
                    samples: 0,
                    last_t: None,
                    trajectory: None,
                };
                if let Err(error) = self
                    .inner
                    .store
                    .finish_claimed(id, &finish, Some(generation))
                    .await
                {
                    tracing::error!(%id, %error, "marking a damaged job failed");
                }
                failed += 1;
                continue;
            }
            if record.status == JobStatus::Running && record.attempts >= 2 {
                let reason = format!(
                    "the server stopped while this job was running, {} times; not trying again",
                    record.attempts
                );
                tracing::error!(%id, %reason, "marking a recovered job failed");
                let finish = store::Finish {
                    status: JobStatus::Failed,
                    finished_at: Some(now_ms()),
                    summary: None,
                    statistics: None,
                    convergence: None,
                    design: None,
                    error: Some(&reason),
                    attempts: record.attempts,
                    samples: 0,
                    last_t: None,
                    trajectory: None,
                };
                self.inner
                    .store
                    .finish_claimed(id, &finish, Some(generation))
                    .await?;
                failed += 1;
                continue;
            }
            if record.status == JobStatus::Running {
                tracing::warn!(%id, attempts = record.attempts, runner = record.runner.as_deref(),
                    "re-running a job whose run stopped with its server");
            }
            self.inner.store.mark_queued(id).await?;
            record.status = JobStatus::Queued;
            record.started_at = None;
            let job = Arc::new(LiveJob::new(record));
            self.inner
                .leases
                .lock()
                .expect("leases lock")
                .insert(id, generation);
            self.inner
                .live
                .lock()
                .expect("live lock")
                .insert(id, Arc::clone(&job));
            self.inner.queue.push_unbounded(job);
            requeued += 1;
        }
        Ok((requeued, failed))
    }

    /// Runs `work` on a blocking thread, at most [`JobsConfig::validators`] at once: how
    /// requests validate specs without holding the async runtime's threads. A validation
    /// whose request is dropped is cancelled (`work` gets the flag) and keeps its place
    /// among the validators until it has stopped.
    async fn off_runtime<T: Send + 'static>(
        &self,
        work: impl FnOnce(&sim::Cancel) -> T + Send + 'static,
    ) -> Result<T, SubmitError> {
        /// Cancels the validation when the request that waits for it is dropped (its
        /// client hung up): the validation stops at its next check.
        struct CancelOnDrop(sim::Cancel);
        impl Drop for CancelOnDrop {
            fn drop(&mut self) {
                self.0.cancel();
            }
        }
        let permit = Arc::clone(&self.inner.validations)
            .acquire_owned()
            .await
            .expect("the semaphore is never closed");
        let cancel = sim::Cancel::default();
        let _guard = CancelOnDrop(cancel.clone());
        // The permit moves into the blocking task: a validation whose client left counts
        // against `--validators` until it has stopped, not until its request was dropped.
        tokio::task::spawn_blocking(move || {
            let _permit = permit;
            work(&cancel)
        })
        .await
        .map_err(|e| SubmitError::Internal(format!("validation: {e}")))
    }

    /// Checks a job body without running it, off the async runtime (see `off_runtime`).
    pub async fn validate(&self, body: Value) -> Result<(Spec, Option<String>), SubmitError> {
        let limits = self.inner.config.limits;
        let presets = Arc::clone(&self.inner.config.presets);
        self.off_runtime(move |cancel| match presets.resolve(&body) {
            // A lab exercise (`--presets`): its locked fields checked, then as a full spec.
            Some(resolved) => {
                let (document, name) = resolved?;
                let (spec, _) = sim::prepare_with(&document, &limits, cancel)?;
                Ok((spec, Some(name)))
            }
            None => sim::prepare_with(&body, &limits, cancel),
        })
        .await?
        .map_err(SubmitError::Invalid)
    }

    /// Compiles a spec that was accepted before, off the async runtime.
    async fn compile(&self, input: SpecInput) -> Result<Result<Spec, Vec<Problem>>, SubmitError> {
        let limits = self.inner.config.limits;
        self.off_runtime(move |cancel| sim::validate_with(input, &limits, cancel))
            .await
    }

    /// Accepts a job of `member` (None without `--auth`): validates it, checks the quota
    /// of the member's workspace, stores and queues it.
    pub async fn submit(
        &self,
        body: Value,
        member: Option<&owners::Member>,
    ) -> Result<JobRecord, SubmitError> {
        if !self.inner.accepting.load(Ordering::Acquire) {
            return Err(SubmitError::ShuttingDown);
        }
        let (spec, preset) = self.validate(body).await?;
        // Size-aware admission: the job's largest stored size must leave min_free_disk.
        let columns = sim::column_names(spec.n).len() as u64;
        let stored = if spec.study_runs().is_some() {
            1 << 20
        } else {
            spec.sample_count()
                .saturating_mul(columns)
                .saturating_mul(8)
        };
        let needed = stored.saturating_add(self.inner.config.min_free_disk);
        if let Some(free) = free_bytes(&self.inner.data) {
            if free < needed {
                self.inner.metrics.refused("disk");
                tracing::warn!(
                    free,
                    needed,
                    "refusing a job: the data folder's disk is nearly full"
                );
                return Err(SubmitError::InsufficientStorage { free, needed });
            }
        }
        if let Some(member) = member {
            member.quota.check_job(&spec).map_err(SubmitError::Quota)?;
            self.inner.queue.set_running_limit(
                &member.owner.workspace,
                member.quota.max_running.map(|n| n as usize),
            );
        }
        let owner = member.map(|m| &m.owner);
        let max_queued = member.and_then(|m| m.quota.max_queued.map(|n| n as usize));
        let place = match self.inner.queue.reserve_for(owner, max_queued) {
            Ok(place) => place,
            Err(queue::Refusal::OwnerFull { queued }) => {
                return Err(SubmitError::Quota(owners::QuotaExceeded {
                    limit: "max_queued",
                    allowed: max_queued.unwrap_or(0) as u64,
                    asked: queued as u64,
                }));
            }
            Err(queue::Refusal::Full) => {
                self.inner.metrics.rejected_queue_full();
                return Err(if self.inner.accepting.load(Ordering::Acquire) {
                    SubmitError::QueueFull {
                        capacity: self.inner.queue.capacity(),
                    }
                } else {
                    SubmitError::ShuttingDown
                });
            }
        };
        let record = JobRecord {
            id: Uuid::new_v4(),
            status: JobStatus::Queued,
            preset,
            created_at: now_ms(),
            started_at: None,
            finished_at: None,
            spec: Some(Arc::new(spec.input.clone())),
            warnings: spec.warnings.clone(),
            t_end: spec.t_end,
            summary: None,
            statistics: None,
            convergence: None,
            design: None,
            error: None,
            attempts: 0,
            samples: 0,
            last_t: None,
            runs: None,
            ensemble: EnsembleInfo::of(&spec),
            owner: owner.cloned(),
            runner: None,
            runners: None,
        };
        // The compiled spec is dropped here: the queued job holds its input alone.
        drop(spec);
        if let Err(error) = self.inner.store.insert(&record, &self.inner.lease()).await {
            if is_full(&error) {
                self.inner.metrics.refused("disk");
                tracing::warn!(%error, "refusing a job: the database is full");
                return Err(SubmitError::DatabaseFull(error.to_string()));
            }
            return Err(error.into());
        }
        self.inner
            .leases
            .lock()
            .expect("leases lock")
            .insert(record.id, 1);
        let job = Arc::new(LiveJob::new(record));
        let snapshot = job.snapshot(true);
        self.inner
            .live
            .lock()
            .expect("live lock")
            .insert(job.id(), Arc::clone(&job));
        place.push(job);
        self.inner.metrics.submitted();
        tracing::debug!(id = %snapshot.id, "job queued");
        Ok(snapshot)
    }

    /// A job that is queued or running.
    pub fn live(&self, id: Uuid) -> Option<Arc<LiveJob>> {
        self.inner.live.lock().expect("live lock").get(&id).cloned()
    }

    /// One job with its spec.
    pub async fn get(&self, id: Uuid) -> sqlx::Result<Option<JobRecord>> {
        match self.live(id) {
            Some(job) => Ok(Some(job.snapshot(true))),
            None => self.inner.store.get(id).await,
        }
    }

    /// A page of jobs, newest first, and the total; live jobs show their current state.
    /// Listings leave out the specs and the bands of the statistics (`GET` one job for them).
    pub async fn list(
        &self,
        scope: &owners::Scope,
        limit: u32,
        offset: u32,
    ) -> sqlx::Result<(Vec<JobRecord>, u64)> {
        // The live jobs are taken before the store is read: a job that ends in between
        // has its final row stored before it leaves the live set, so either its live
        // state or its stored row is current, never a stale `running` row.
        let live: HashMap<Uuid, Arc<LiveJob>> = self.inner.live.lock().expect("live lock").clone();
        let (mut jobs, total) = self.inner.store.list(scope, limit, offset).await?;
        for record in &mut jobs {
            if let Some(job) = live.get(&record.id) {
                *record = job.snapshot(false);
            }
            if let Some(statistics) = &mut record.statistics {
                statistics.bands = None;
            }
        }
        Ok((jobs, total))
    }

    /// The checked spec of a job (for re-running one of its members), compiled off the
    /// async runtime. None when there is no such job; the problems when a stored spec no
    /// longer passes validation.
    pub async fn spec(&self, id: Uuid) -> Result<Option<Result<Spec, Vec<Problem>>>, SubmitError> {
        let input = match self.live(id) {
            Some(job) => job.input().clone(),
            None => match self.inner.store.get(id).await? {
                Some(record) => (*record.spec.expect("a stored job has its spec")).clone(),
                None => return Ok(None),
            },
        };
        self.compile(input).await.map(Some)
    }

    /// Runs one member of an ensemble alone (see [`study::member_spec`]) off the async
    /// threads, at most one per worker at a time, and answers its samples in the columns
    /// of `sim::column_names`; a panic of the run is answered as an error. When the caller
    /// stops waiting (its client went away and the request was dropped), the run stops at
    /// its next check.
    pub async fn run_member(&self, member: Spec) -> Result<Columns, tokio::task::JoinError> {
        /// Stops the run when the request that waits for it is dropped.
        struct StopOnDrop(Arc<AtomicBool>);
        impl Drop for StopOnDrop {
            fn drop(&mut self) {
                self.0.store(true, Ordering::Release);
            }
        }
        let stop = Arc::new(AtomicBool::new(false));
        let _guard = StopOnDrop(Arc::clone(&stop));
        let _permit = self
            .inner
            .member_runs
            .acquire()
            .await
            .expect("the semaphore is never closed");
        let columns = sim::column_names(member.n).len();
        let metrics = self.inner.metrics.clone();
        tokio::task::spawn_blocking(move || {
            let mut recorder = StoppableRecorder {
                recorder: sim::Recorder::default(),
                stop: &stop,
            };
            metrics.member_run_started();
            sim::simulate(&member, &mut recorder);
            let stopped = stop.load(Ordering::Acquire);
            metrics.member_run_ended(stopped);
            let mut recorder = recorder.recorder;
            if recorder.columns.is_empty() {
                recorder.columns = vec![Vec::new(); columns];
            }
            Columns(recorder.columns)
        })
        .await
    }

    /// Cancels a queued or running job and answers it as it ended; a job that has ended
    /// already is answered unchanged. None when there is no such job.
    pub async fn cancel(&self, id: Uuid) -> sqlx::Result<Option<JobRecord>> {
        let Some(job) = self.live(id) else {
            // Held by another replica, on PostgreSQL: that one cancels it (SPEC 6.7).
            return relay::cancel_elsewhere(self, id).await;
        };
        let was_queued = {
            let mut state = job.state();
            match state.status {
                JobStatus::Queued => {
                    state.status = JobStatus::Cancelled;
                    state.finished_at = Some(now_ms());
                    true
                }
                JobStatus::Running => {
                    job.request_stop(STOP_CANCEL);
                    false
                }
                _ => false,
            }
        };
        if was_queued {
            self.inner.queue.remove(id);
            job.samples.close();
            self.inner
                .metrics
                .finished(JobStatus::Cancelled, None, 0, 0);
            let finished_at = job.state().finished_at;
            let attempts = job.state().attempts;
            let finish = store::Finish {
                status: JobStatus::Cancelled,
                finished_at,
                summary: None,
                statistics: None,
                convergence: None,
                design: None,
                error: None,
                attempts,
                samples: 0,
                last_t: None,
                trajectory: None,
            };
            let generation = self.inner.generation(id);
            self.inner
                .store
                .finish_claimed(id, &finish, generation)
                .await?;
            self.inner.forget(id);
        } else {
            // The worker stops at its next sample; wait for the final state it sets.
            let mut changes = job.samples.subscribe();
            let _ = tokio::time::timeout(Duration::from_secs(5), async {
                while !job.samples.is_closed() {
                    if changes.changed().await.is_err() {
                        break;
                    }
                }
            })
            .await;
        }
        Ok(Some(job.snapshot(true)))
    }

    /// The place of the one export built at a time, when it is free.
    pub fn export_permit(&self) -> Option<tokio::sync::OwnedSemaphorePermit> {
        Arc::clone(&self.inner.exports).try_acquire_owned().ok()
    }

    /// The data folder.
    pub fn data(&self) -> &Path {
        &self.inner.data
    }

    /// Deletes a job with its trajectory (SPEC 6.6); a queued or running one is cancelled
    /// first, and its end stored, before its row goes. False when there is no such job.
    pub async fn delete(&self, id: Uuid) -> Result<bool, SubmitError> {
        if let Some(job) = self.live(id) {
            self.cancel(id).await?;
            // The worker stores the end of the run, then lets the job go: wait for it, so
            // that nothing it writes can land after the row is gone.
            let deadline = Instant::now() + Duration::from_secs(10);
            while self.live(id).is_some() && Instant::now() < deadline {
                tokio::time::sleep(Duration::from_millis(10)).await;
            }
            if self.live(id).is_some() {
                if !job.samples.is_closed() {
                    return Err(SubmitError::Internal(format!(
                        "job `{id}` did not stop within 10 s of its cancellation; try again"
                    )));
                }
                // Ended, but its end could not be stored (a full disk): it goes now.
                self.inner.live.lock().expect("live lock").remove(&id);
            }
        } else {
            // Running on another replica: it ends there before its row goes.
            relay::cancel_elsewhere(self, id).await?;
        }
        self.inner.readers.lock().expect("readers lock").remove(&id);
        let deleted = self.inner.store.delete_job(id).await?;
        if deleted {
            self.inner.metrics.deleted(1);
            if let Err(error) = self.inner.store.compact().await {
                tracing::warn!(%error, "compacting the database after a deletion");
            }
            tracing::info!(%id, "job deleted");
        }
        Ok(deleted)
    }

    /// Deletes every job that ended more than `older_than` ago (never one that is queued,
    /// running or in memory), then compacts the database.
    pub async fn gc(&self, older_than: Duration) -> Result<housekeeping::GcReport, SubmitError> {
        let keep: std::collections::HashSet<Uuid> = self
            .inner
            .live
            .lock()
            .expect("live lock")
            .keys()
            .copied()
            .collect();
        let report = self.inner.store.gc(older_than, now_ms(), &keep).await?;
        if report.deleted > 0 {
            // A deleted job's shared copy must not be handed to a new reader: the copies
            // being read stay theirs; the next reader of a job loads it anew.
            self.inner.readers.lock().expect("readers lock").clear();
        }
        self.inner.metrics.deleted(report.deleted);
        tracing::info!(
            deleted = report.deleted,
            bytes_before = report.bytes_before,
            bytes_after = report.bytes_after,
            older_than_s = older_than.as_secs(),
            "gc"
        );
        Ok(report)
    }

    /// The samples of a job to read from: its live buffer, or the one shared copy of its
    /// stored trajectory, loaded by the first reader (who waits up to
    /// [`JobsConfig::reader_wait`] for a place). None when there is no such job.
    pub async fn samples(&self, id: Uuid) -> Result<Option<Samples>, SubmitError> {
        if let Some(job) = self.live(id) {
            return Ok(Some(Samples::Live(job)));
        }
        if let Some(mirror) = relay::mirror(self, id).await? {
            return Ok(Some(Samples::Mirror(mirror)));
        }
        let cell = {
            let mut readers = self.inner.readers.lock().expect("readers lock");
            match readers.get(&id).and_then(std::sync::Weak::upgrade) {
                Some(cell) => cell,
                None => {
                    if readers.len() >= 64 {
                        readers.retain(|_, cell| cell.strong_count() > 0);
                    }
                    let cell = Arc::new(ReaderCell::new());
                    readers.insert(id, Arc::downgrade(&cell));
                    cell
                }
            }
        };
        let loaded = cell
            .get_or_try_init(|| async {
                let places = Arc::clone(&self.inner.reader_places);
                let wait = self.inner.config.reader_wait;
                let place = tokio::time::timeout(wait, places.acquire_owned())
                    .await
                    .map_err(|_| {
                        self.inner.metrics.refused("readers");
                        tracing::warn!(
                            readers = self.inner.config.max_readers,
                            "every place for finished trajectories is taken (--max-readers); a reader was answered 503"
                        );
                        SubmitError::Busy {
                            readers: self.inner.config.max_readers,
                        }
                    })?
                    .expect("the semaphore is never closed");
                // A job that ended while the reader waited is in the store by now.
                let Some(record) = self.inner.store.get(id).await? else {
                    return Err(SubmitError::NotFound);
                };
                let columns = match self.inner.store.trajectory(id).await? {
                    Some(columns) => columns,
                    None => {
                        let n = record
                            .spec
                            .as_ref()
                            .map_or(1, |spec| spec.sim.x0.len().max(1));
                        Columns(vec![Vec::new(); sim::column_names(n).len()])
                    }
                };
                Ok(StoredTrajectory {
                    record,
                    samples: SampleBuffer::finished(columns),
                    _place: place,
                })
            })
            .await;
        match loaded {
            Ok(_) => Ok(Some(Samples::Stored(cell))),
            Err(SubmitError::NotFound) => Ok(None),
            Err(error) => Err(error),
        }
    }

    /// The Prometheus text of `/metrics`.
    pub async fn metrics_text(&self) -> sqlx::Result<String> {
        let gauges = Gauges {
            jobs_by_status: self.inner.store.count_by_status().await?,
            queue_depth: self.inner.queue.depth(),
            queue_capacity: self.inner.queue.capacity(),
            workers: self.inner.config.workers,
            trajectories_held: self.inner.config.max_readers.max(1)
                - self.inner.reader_places.available_permits(),
        };
        Ok(self.inner.metrics.render(&gauges))
    }

    pub fn queue_depth(&self) -> usize {
        self.inner.queue.depth()
    }

    pub fn running(&self) -> usize {
        self.inner.metrics.running()
    }

    pub fn is_accepting(&self) -> bool {
        self.inner.accepting.load(Ordering::Acquire)
    }

    /// Becomes true when the service shuts down; streams close then.
    pub fn shutdown_signal(&self) -> watch::Receiver<bool> {
        self.inner.shutting_down.subscribe()
    }

    /// Stops taking jobs, lets the running ones finish for the grace period, interrupts
    /// the rest (they run again on the next start), stops the workers and closes the store.
    pub async fn shutdown(&self) {
        let inner = &self.inner;
        if !inner.accepting.swap(false, Ordering::AcqRel) {
            return;
        }
        inner.queue.close();
        let deadline = Instant::now() + inner.config.grace;
        let running = || -> Vec<Arc<LiveJob>> {
            let live = inner.live.lock().expect("live lock");
            live.values()
                .filter(|job| job.state().status == JobStatus::Running)
                .cloned()
                .collect()
        };
        while !running().is_empty() && Instant::now() < deadline {
            tokio::time::sleep(Duration::from_millis(10)).await;
        }
        let interrupted = running();
        for job in &interrupted {
            job.request_stop(STOP_INTERRUPT);
        }
        chunks::stop_helping(inner);
        if !interrupted.is_empty() {
            tracing::warn!(
                count = interrupted.len(),
                "interrupting running jobs; they run again on the next start"
            );
        }
        let workers: Vec<_> = inner
            .workers
            .lock()
            .expect("workers lock")
            .drain(..)
            .collect();
        let joined = tokio::task::spawn_blocking(move || {
            for worker in workers {
                let _ = worker.join();
            }
        });
        if tokio::time::timeout(Duration::from_secs(30), joined)
            .await
            .is_err()
        {
            tracing::error!("workers did not stop within 30 s");
        }
        let queued = inner.live.lock().expect("live lock").len();
        if queued > 0 {
            tracing::info!(queued, "jobs left queued for the next start");
        }
        inner.shutting_down.send_replace(true);
        if let Some(task) = inner.lease_task.lock().expect("lease task lock").take() {
            task.abort();
        }
        inner.relay.stop();
        // The jobs left queued or interrupted are another replica's to take at once, and
        // so is a chunk it helped with.
        for _ in 0..100 {
            if inner.helping.lock().expect("helping lock").is_none() {
                break;
            }
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
        if let Err(error) = inner.store.release_leases(&inner.lease_owner).await {
            tracing::warn!(%error, "releasing this replica's leases; they lapse instead");
        }
        if let Err(error) = inner.store.release_chunk_leases(&inner.lease_owner).await {
            tracing::warn!(%error, "releasing this replica's chunk leases; they lapse instead");
        }
        inner.store.close().await;
    }
}

/// On PostgreSQL, while the service runs: renews this replica's leases every third of a
/// lease, and claims jobs whose lease lapsed (their replica died) or was released (it shut
/// down) while a worker here is free. A database that goes away is retried at each turn;
/// the jobs held here keep running and are stored when it answers again.
async fn lease_loop(jobs: Jobs) {
    let inner = &jobs.inner;
    let period = (inner.config.lease / 3).max(Duration::from_millis(100));
    let mut ticker = tokio::time::interval(period);
    ticker.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    loop {
        ticker.tick().await;
        if !inner.accepting.load(Ordering::Acquire) {
            return;
        }
        let lease = inner.lease();
        if let Err(error) = inner.store.renew_leases(&lease.owner, lease.expires).await {
            tracing::warn!(%error, "renewing this replica's leases; trying again");
            continue;
        }
        if let Err(error) = inner
            .store
            .renew_chunk_leases(&lease.owner, lease.expires)
            .await
        {
            tracing::warn!(%error, "renewing this replica's chunk leases; trying again");
        }
        chunks::watch(inner).await;
        let busy = inner.queue.depth() + inner.metrics.running();
        let free = inner.config.workers.max(1).saturating_sub(busy);
        if free == 0 {
            continue;
        }
        match inner.store.claim(&lease, free, false).await {
            Ok(claimed) if claimed.is_empty() => {
                // Nothing of its own to run: help with a study held elsewhere.
                if busy == 0 {
                    if let Err(error) = chunks::help(inner).await {
                        tracing::warn!(%error, "claiming a chunk of a study; trying again");
                    }
                }
            }
            Ok(claimed) => match jobs.adopt(claimed).await {
                Ok((queued, failed)) => {
                    tracing::info!(queued, failed, "claimed jobs whose lease lapsed")
                }
                Err(error) => tracing::warn!(%error, "taking over claimed jobs"),
            },
            Err(error) => tracing::warn!(%error, "claiming jobs; trying again"),
        }
    }
}

/// Samples are published to readers in batches of at most this many...
const FLUSH_SAMPLES: usize = 256;
/// ...or at least this often, whichever comes first. The first sample goes at once.
const FLUSH_INTERVAL: Duration = Duration::from_millis(4);

/// Feeds the samples of a run into its job's shared buffer and stops the run on request.
struct BufferObserver<'a> {
    job: &'a LiveJob,
    pending: Vec<Vec<f64>>,
    last_flush: Instant,
    published: bool,
}

impl BufferObserver<'_> {
    fn flush(&mut self) {
        self.job.samples.append(&mut self.pending);
        self.last_flush = Instant::now();
        self.published = true;
    }
}

impl Observer for BufferObserver<'_> {
    fn sample(&mut self, sample: &[f64]) -> Flow {
        if self.pending.is_empty() {
            self.pending = vec![Vec::with_capacity(FLUSH_SAMPLES); sample.len()];
        }
        for (column, &value) in self.pending.iter_mut().zip(sample) {
            column.push(value);
        }
        if !self.published
            || self.pending[0].len() >= FLUSH_SAMPLES
            || self.last_flush.elapsed() >= FLUSH_INTERVAL
        {
            self.flush();
        }
        self.check()
    }

    fn check(&mut self) -> Flow {
        if self.job.stop.load(Ordering::Relaxed) == STOP_NONE {
            Flow::Continue
        } else {
            Flow::Stop
        }
    }
}

/// A recorder that stops when its flag is set (a member re-run whose client went away).
struct StoppableRecorder<'a> {
    recorder: sim::Recorder,
    stop: &'a AtomicBool,
}

impl Observer for StoppableRecorder<'_> {
    fn sample(&mut self, sample: &[f64]) -> Flow {
        self.recorder.sample(sample);
        self.check()
    }

    fn check(&mut self) -> Flow {
        if self.stop.load(Ordering::Relaxed) {
            Flow::Stop
        } else {
            Flow::Continue
        }
    }
}

/// What one run produced.
struct RunResult {
    status: JobStatus,
    summary: Option<Summary>,
    statistics: Option<Statistics>,
    convergence: Option<Convergence>,
    design: Option<study::design::Design>,
    error: Option<String>,
    /// For a study run in chunks: how many items each replica ran.
    runners: Option<std::collections::BTreeMap<String, u64>>,
}

impl RunResult {
    /// A result with nothing in it, `failed`.
    fn empty() -> RunResult {
        RunResult {
            status: JobStatus::Failed,
            summary: None,
            statistics: None,
            convergence: None,
            design: None,
            error: None,
            runners: None,
        }
    }
}

fn execute(inner: &Inner, job: &LiveJob, spec: &Spec, threads: usize) -> RunResult {
    let holder = chunks::Holder { inner, job };
    if spec.is_design() {
        if spec.input.tune.is_none() {
            return chunks::sweep(&holder, spec, threads);
        }
        // Tuning is sequential: it runs whole here.
        let (status, design) = sweep::design_run(job, spec, threads, &inner.config.limits);
        return RunResult {
            status,
            design: Some(design),
            ..RunResult::empty()
        };
    }
    if spec.is_convergence() {
        return chunks::convergence(&holder, spec, threads);
    }
    if spec.is_ensemble() {
        return chunks::ensemble(&holder, spec, threads);
    }
    let mut observer = BufferObserver {
        job,
        pending: Vec::new(),
        last_flush: Instant::now(),
        published: false,
    };
    let outcome = sim::simulate(spec, &mut observer);
    observer.flush();
    RunResult {
        status: outcome.status.into(),
        summary: Some(outcome.summary),
        ..RunResult::empty()
    }
}

fn panic_message(panic: &(dyn std::any::Any + Send)) -> String {
    if let Some(text) = panic.downcast_ref::<&str>() {
        (*text).to_string()
    } else if let Some(text) = panic.downcast_ref::<String>() {
        text.clone()
    } else {
        "unknown panic".into()
    }
}

/// One worker thread: takes jobs from the queue until it closes.
fn worker(inner: Arc<Inner>) {
    while let Some(job) = inner.queue.pop() {
        run_job(&inner, &job);
        inner.queue.done(&job);
    }
}

fn run_job(inner: &Arc<Inner>, job: &LiveJob) {
    let id = job.id();
    // The spec is compiled here, on the worker, and dropped when the run ends: a queued
    // job holds only its input. A spec accepted under other limits fails here.
    let compiled = sim::validate(job.input().clone(), &inner.config.limits).map_err(|problems| {
        let reasons: Vec<String> = problems.iter().map(ToString::to_string).collect();
        format!(
            "the stored spec does not pass validation any more: {}",
            reasons.join("; ")
        )
    });
    let started_at = now_ms();
    let attempts = {
        let mut state = job.state();
        // Cancelled while queued; or taken just as a shutdown began: it stays queued.
        if state.status != JobStatus::Queued || !inner.accepting.load(Ordering::Acquire) {
            return;
        }
        state.status = JobStatus::Running;
        state.started_at = Some(started_at);
        state.attempts += 1;
        state.runner = Some(inner.runner.clone());
        state.attempts
    };
    let generation = inner.generation(id).unwrap_or(0);
    if let (false, Ok(spec)) = (job.is_study(), &compiled) {
        job.samples.reserve(spec.sample_count() as usize);
    }
    job.samples.notify();
    inner.metrics.run_started();
    match inner.runtime.block_on(inner.store.mark_running(
        id,
        started_at,
        attempts,
        &inner.runner,
        generation,
    )) {
        Ok(true) => {}
        Ok(false) => {
            // Another replica claimed the job after this one's lease lapsed: it is theirs.
            tracing::warn!(%id, "a job's lease was lost before its run started; leaving it to the replica that holds it");
            inner.metrics.run_ended();
            job.samples.close();
            inner.forget(id);
            return;
        }
        Err(error) => tracing::error!(%id, %error, "storing the start of a run"),
    }
    // On PostgreSQL, other replicas stream the run from the database (SPEC 6.7).
    let publisher = relay::publish(inner, id, generation);
    tracing::debug!(%id, attempts, "run started");
    let began = Instant::now();
    let result = match &compiled {
        Ok(spec) => std::panic::catch_unwind(AssertUnwindSafe(|| {
            execute(inner, job, spec, inner.config.workers.max(1))
        })),
        Err(reason) => {
            tracing::error!(%id, %reason, "a queued job no longer validates");
            Ok(RunResult {
                error: Some(reason.clone()),
                ..RunResult::empty()
            })
        }
    };
    drop(compiled);
    let seconds = began.elapsed().as_secs_f64();
    inner.metrics.run_ended();

    let interrupted = job.stop.load(Ordering::Acquire) == STOP_INTERRUPT;
    let (status, summary, statistics, convergence, error, runners) = match result {
        Ok(run) if interrupted && run.status == JobStatus::Cancelled => {
            (JobStatus::Interrupted, None, None, None, None, None)
        }
        Ok(run) => {
            // A sweep or tuning run keeps what it finished, cancelled or not (SPEC 6.5).
            job.state().design = run.design;
            (
                run.status,
                run.summary,
                run.statistics,
                run.convergence,
                run.error,
                run.runners,
            )
        }
        Err(panic) => {
            // A panic is deterministic for a spec and seed: running again would repeat it.
            let message = format!("internal error: {}", panic_message(&*panic));
            tracing::error!(%id, %message, "run panicked");
            (JobStatus::Failed, None, None, None, Some(message), None)
        }
    };
    if let Some(runners) = &runners {
        // Written before the end, so that the finished job has them (fenced alike).
        if let Err(error) =
            inner
                .runtime
                .block_on(inner.store.record_runners(id, runners, Some(generation)))
        {
            tracing::warn!(%id, %error, "storing which replicas ran a study");
        }
    }
    let finished_at = now_ms();
    let attempts = if status == JobStatus::Interrupted {
        // An interruption by a shutdown is not a failed attempt.
        attempts - 1
    } else {
        attempts
    };
    // The job's readers learn of its end once it is stored (or storing it failed): a job
    // answered as ended is one the database has, for every replica and command.
    let publish_end = |error: Option<String>| {
        {
            let mut state = job.state();
            state.status = status;
            state.finished_at = (status != JobStatus::Interrupted).then_some(finished_at);
            state.summary = summary.clone();
            state.statistics = statistics.clone();
            state.convergence = convergence.clone();
            state.error = error;
            state.attempts = attempts;
            state.runners = runners.clone();
        }
        job.samples.close();
    };
    // An interrupted study runs again from its start; a failed one has no result.
    let design = {
        let mut state = job.state();
        if matches!(status, JobStatus::Interrupted | JobStatus::Failed) {
            state.design = None;
        }
        state.design.clone()
    };
    if let Some(publisher) = publisher {
        inner.runtime.block_on(publisher.stop());
    }
    let steps = summary.as_ref().map_or(0, |s| s.steps);
    inner
        .metrics
        .finished(status, Some(seconds), steps, job.samples.len() as u64);

    let keep_samples = status != JobStatus::Interrupted && !job.is_study();
    let trajectory = keep_samples.then(|| job.samples.snapshot());
    let finish = store::Finish {
        status,
        finished_at: (status != JobStatus::Interrupted).then_some(finished_at),
        summary: summary.as_ref(),
        statistics: statistics.as_ref(),
        convergence: convergence.as_ref(),
        design: design.as_ref(),
        error: error.as_deref(),
        attempts,
        samples: if keep_samples {
            job.samples.len() as u64
        } else {
            0
        },
        last_t: if keep_samples {
            job.samples.last_t()
        } else {
            None
        },
        trajectory: trajectory.as_ref(),
    };
    let stored = inner
        .runtime
        .block_on(inner.store.finish_claimed(id, &finish, Some(generation)));
    if let Ok(false) = stored {
        // Fencing (SPEC 6.7): this replica's lease lapsed and another claimed the job; its
        // result (the same, for the same spec and seed) is the one that counts.
        tracing::warn!(%id, "a job's lease was lost during its run; its result is left to the replica that holds it");
        publish_end(error.clone());
        inner.forget(id);
        return;
    }
    if let Err(ref error) = stored {
        // A full disk, most likely: store how the job ended without its trajectory.
        tracing::error!(%id, %error, "storing the end of a run; storing it without its trajectory");
        let note = format!(
            "{}the trajectory could not be stored ({error})",
            error_note(finish.error)
        );
        let without = store::Finish {
            trajectory: None,
            samples: 0,
            last_t: None,
            error: Some(&note),
            ..finish.clone()
        };
        let stored_again =
            inner
                .runtime
                .block_on(inner.store.finish_claimed(id, &without, Some(generation)));
        publish_end(Some(note.clone()));
        if let Err(error) = stored_again {
            // The job stays in memory with its final state (it is not shown `running`),
            // and its end is stored as soon as there is room again; its row says
            // `running` until then, so a restart runs it again: nothing is lost.
            tracing::error!(%id, %error, "storing the end of a run failed again; trying again in the background (a restart runs it again)");
            let end = StoredEnd {
                status,
                finished_at: without.finished_at,
                summary: summary.clone(),
                statistics: statistics.clone(),
                convergence: convergence.clone(),
                design: design.clone(),
                error: note,
                attempts,
            };
            inner
                .runtime
                .spawn(store_end_later(Arc::clone(inner), id, end));
            return;
        }
    }
    if stored.is_ok() {
        publish_end(error.clone());
    }
    inner.forget(id);
    tracing::info!(%id, status = status.as_str(), wall_ms = seconds * 1e3, steps, "run ended");
}

/// The end of a run, without its trajectory, that waits for room in the database.
struct StoredEnd {
    status: JobStatus,
    finished_at: Option<i64>,
    summary: Option<Summary>,
    statistics: Option<Statistics>,
    convergence: Option<Convergence>,
    design: Option<study::design::Design>,
    error: String,
    attempts: u32,
}

/// Stores `end` once the database takes it (after a gc, a deletion or a freed disk),
/// trying again with a growing pause up to 30 s; the job leaves memory then. Stops when
/// the store closes (a shutdown): the row still says `running`, so the next start runs
/// the job again.
async fn store_end_later(inner: Arc<Inner>, id: Uuid, end: StoredEnd) {
    let mut pause = Duration::from_millis(500);
    loop {
        tokio::time::sleep(pause).await;
        if inner.store.pool.is_closed() {
            return;
        }
        let finish = store::Finish {
            status: end.status,
            finished_at: end.finished_at,
            summary: end.summary.as_ref(),
            statistics: end.statistics.as_ref(),
            convergence: end.convergence.as_ref(),
            design: end.design.as_ref(),
            error: Some(&end.error),
            attempts: end.attempts,
            samples: 0,
            last_t: None,
            trajectory: None,
        };
        let generation = inner.generation(id);
        match inner.store.finish_claimed(id, &finish, generation).await {
            Ok(false) => {
                // Another replica claimed the job meanwhile (SPEC 6.7): its end counts.
                inner.forget(id);
                return;
            }
            Ok(true) => {
                inner.forget(id);
                tracing::info!(%id, "the end of a run is stored at last");
                return;
            }
            Err(error) => {
                tracing::debug!(%id, %error, "the database still takes no end of run");
                pause = (pause * 2).min(Duration::from_secs(30));
            }
        }
    }
}

/// An existing error message followed by "; ", or nothing.
fn error_note(error: Option<&str>) -> String {
    error.map_or_else(String::new, |e| format!("{e}; "))
}

/// Bytes free for the service on the disk that holds `path`; None when unknown.
#[cfg(unix)]
fn free_bytes(path: &Path) -> Option<u64> {
    use std::os::unix::ffi::OsStrExt;
    let path = std::ffi::CString::new(path.as_os_str().as_bytes()).ok()?;
    // SAFETY: statvfs reads a NUL-terminated path and writes one struct it is given.
    let mut stats: libc::statvfs = unsafe { std::mem::zeroed() };
    if unsafe { libc::statvfs(path.as_ptr(), &mut stats) } != 0 {
        return None;
    }
    #[allow(clippy::unnecessary_cast)]
    Some((stats.f_bavail as u64).saturating_mul(stats.f_frsize as u64))
}

#[cfg(not(unix))]
fn free_bytes(_path: &Path) -> Option<u64> {
    None
}
