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

mod chunks;
pub mod clock;
mod config;
mod held;
pub mod housekeeping;
mod leases;
pub mod live;
mod members;
pub mod metrics;
pub mod model;
pub mod owners;
pub mod queue;
mod readers;
pub mod relay;
mod shared;
pub mod status;
pub mod store;
pub mod sweep;
mod worker;

use std::collections::HashMap;
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use serde_json::Value;
use tokio::sync::watch;
use uuid::Uuid;

pub use config::JobsConfig;
pub use live::{LiveJob, SampleBuffer, Shape};
pub use model::{Columns, EnsembleInfo, JobRecord};
pub use readers::{Samples, StoredTrajectory};
pub use status::JobStatus;
pub use store::Store;

use crate::sim::{self, Problem, Spec, SpecInput};
use live::{STOP_CANCEL, STOP_INTERRUPT};
use metrics::{Gauges, Metrics};
use queue::Queue;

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
    /// The jobs this replica holds, live, with their claims; the checked specs lately seen.
    held: held::Held,
    /// One compiled spec for the held jobs of one input.
    shared: shared::SharedSpecs,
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
    readers: Mutex<HashMap<Uuid, std::sync::Weak<readers::ReaderCell>>>,
    /// One export (a zip of a workspace) is built at a time.
    exports: Arc<tokio::sync::Semaphore>,
    /// This replica as a job's `runner` says: `host:pid`.
    runner: String,
    /// This replica's lease owner id: the runner and a random suffix.
    lease_owner: String,
    /// The lease renewal and claim loop (PostgreSQL only).
    lease_task: Mutex<Option<tokio::task::JoinHandle<()>>>,
    /// The chunk of a study held elsewhere that this replica runs, if any (SPEC 6.7).
    helping: Mutex<Option<chunks::Helping>>,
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
        self.held.generation(id)
    }

    /// A job that left this replica: no longer live, no longer held.
    fn forget(&self, id: Uuid) {
        self.held.forget(id);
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
                held: held::Held::default(),
                shared: shared::SharedSpecs::default(),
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
                lease_task: Mutex::new(None),
                helping: Mutex::new(None),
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
                .spawn(move || worker::worker(inner))?;
            workers.push(handle);
        }
        drop(workers);
        if jobs.inner.store.backend() == store::Backend::Postgres {
            let task = tokio::spawn(leases::lease_loop(jobs.clone()));
            *jobs.inner.lease_task.lock().expect("lease task lock") = Some(task);
            relay::start(&jobs);
        }
        Ok(jobs)
    }

    pub fn config(&self) -> &JobsConfig {
        &self.inner.config
    }

    /// Milliseconds since the Unix epoch on the service's clock ([`JobsConfig::clock`]).
    pub fn now_ms(&self) -> i64 {
        self.inner.config.clock.now_ms()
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
        self.inner.store.owner_of(id).await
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
        let record = JobRecord::submitted(&spec, preset, owner.cloned());
        if let Err(error) = self.inner.store.insert(&record, &self.inner.lease()).await {
            if is_full(&error) {
                self.inner.metrics.refused("disk");
                tracing::warn!(%error, "refusing a job: the database is full");
                return Err(SubmitError::DatabaseFull(error.to_string()));
            }
            return Err(error.into());
        }
        // The checked spec travels with the job: its worker runs it as it is. Held jobs of
        // the same input share one (and the tables its first run builds).
        let job = Arc::new(LiveJob::with_checked(record, self.inner.shared.share(spec)));
        let snapshot = job.snapshot(true);
        self.inner.held.hold(&job, 1);
        place.push(job);
        self.inner.metrics.submitted();
        tracing::debug!(id = %snapshot.id, "job queued");
        Ok(snapshot)
    }

    /// A job that is queued or running.
    pub fn live(&self, id: Uuid) -> Option<Arc<LiveJob>> {
        self.inner.held.get(id)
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
        let live: HashMap<Uuid, Arc<LiveJob>> = self.inner.held.all();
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

    /// A page of jobs for an export (see [`Store::page`]): newest first from the cursor
    /// `before`, live jobs as they are now, and the cursor of the next page.
    pub async fn page(
        &self,
        scope: &owners::Scope,
        limit: u32,
        before: Option<i64>,
    ) -> sqlx::Result<(Vec<JobRecord>, Option<i64>)> {
        let live: HashMap<Uuid, Arc<LiveJob>> = self.inner.held.all();
        let (mut jobs, next) = self.inner.store.page(scope, limit, before).await?;
        for record in &mut jobs {
            if let Some(job) = live.get(&record.id) {
                *record = job.snapshot(false);
            }
            if let Some(statistics) = &mut record.statistics {
                statistics.bands = None;
            }
        }
        Ok((jobs, next))
    }

    /// The checked spec of a job (for re-running one of its members): a live job's from
    /// its submission, or one validated lately; otherwise the stored spec is compiled off
    /// the async runtime (once: it is kept by id). None when there is no such job; the
    /// problems when a stored spec no longer passes validation.
    pub async fn spec(
        &self,
        id: Uuid,
    ) -> Result<Option<Result<Arc<Spec>, Vec<Problem>>>, SubmitError> {
        let input = match self.live(id) {
            Some(job) => match job.checked_spec() {
                Some(spec) => return Ok(Some(Ok(spec))),
                None => job.input().clone(),
            },
            None => {
                if let Some(spec) = self.inner.held.cached_spec(id) {
                    return Ok(Some(Ok(spec)));
                }
                match self.inner.store.get(id).await? {
                    Some(record) => match record.spec {
                        Some(spec) => (*spec).clone(),
                        None => return Ok(None),
                    },
                    None => return Ok(None),
                }
            }
        };
        let compiled = self.compile(input).await?.map(Arc::new);
        if let Ok(spec) = &compiled {
            self.inner.held.cache_spec(id, spec);
        }
        Ok(Some(compiled))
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
            // No worker takes it now (its status is no longer `queued`); its end is stored
            // before its stream closes, as a run's is.
            self.inner.queue.remove(id);
            let (finished_at, attempts) = {
                let state = job.state();
                (state.finished_at, state.attempts)
            };
            let finish =
                store::Finish::without_result(JobStatus::Cancelled, finished_at, None, attempts);
            let generation = self.inner.generation(id);
            let stored = self
                .inner
                .store
                .finish_claimed(id, &finish, generation)
                .await;
            job.samples.close();
            self.inner
                .metrics
                .finished(JobStatus::Cancelled, None, 0, 0);
            // Unstored (the database failed), it stays in memory as cancelled.
            if stored.is_ok() {
                self.inner.forget(id);
            }
            stored?;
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
                self.inner.forget(id);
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
        let keep: std::collections::HashSet<Uuid> = self.inner.held.ids();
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

    /// The Prometheus text of `/metrics`.
    pub async fn metrics_text(&self) -> sqlx::Result<String> {
        let gauges = Gauges {
            jobs_by_status: self.inner.store.count_by_status().await?,
            queue_depth: self.inner.queue.depth(),
            queue_capacity: self.inner.queue.capacity(),
            workers: self.inner.config.workers,
            trajectories_held: self.inner.config.max_readers.max(1)
                - self.inner.reader_places.available_permits(),
            validations_running: self.inner.config.validators.max(1)
                - self.inner.validations.available_permits(),
            validators: self.inner.config.validators.max(1),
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
        let running = || inner.held.running();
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
        let queued = inner.held.len();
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
