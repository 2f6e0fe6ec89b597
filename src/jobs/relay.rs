//! Streams and cancellations across replicas on PostgreSQL (SPEC 6.7).
//!
//! The replica that runs a job publishes it to the database while it runs and another
//! replica watches it (a mirror there keeps the row's `watched_until` a few seconds ahead;
//! a job nobody watches elsewhere costs one look at that column every half second): every
//! [`PUBLISH_INTERVAL`] a [`Publisher`] writes the samples computed since its last turn as
//! one row of `job_frames` (little-endian f64 columns, as a stored trajectory, from sample
//! `first_sample`) and the job's progress (ensemble members done and statistics, a sweep's
//! points) to its row's `progress`. Triggers of the schema send a `NOTIFY backstep_job`
//! (payload: the job id) for each new frame, each progress and each change of status.
//!
//! A replica asked for the samples of a job that runs elsewhere builds a [`Mirror`]: a
//! local [`SampleBuffer`] fed by a task that reads the job's new frame rows from its
//! cursor whenever a notification (or, as a fallback, a second) says something changed.
//! Every reader of the job on that replica shares the one mirror, which holds one of the
//! `--max-readers` places, as a finished trajectory does. The websocket then sends exactly
//! the frames it sends for a job in memory. When the job's row has ended, its stored
//! trajectory is authoritative: the mirror takes the samples past its cursor from it, and
//! closes. A run claimed again after its replica died computes the same samples (same
//! spec, same seed), so a mirror goes on from its cursor with the new run's frames: no
//! gap, no repeat.
//!
//! One `LISTEN` connection per replica ([`start`]) serves every mirror, and the channel
//! `backstep_cancel`: `DELETE` on a replica that does not hold the job sets the row's
//! `cancel_requested` and notifies; the replica that holds it cancels it as it would its
//! own. A check every second catches a notification that was lost (a reconnection) or a
//! job claimed after its cancellation was asked for.

use std::collections::HashMap;
use std::sync::{Arc, Mutex, Weak};
use std::time::{Duration, Instant};

use serde::{Deserialize, Serialize};
use tokio::sync::{oneshot, Notify};
use uuid::Uuid;

use super::store::{Backend, Columns, Database, JobRecord};
use super::{now_ms, Inner, JobStatus, Jobs, LiveJob, SampleBuffer, SubmitError};
use crate::study::design::Design;
use crate::study::Statistics;

/// How often a running job's new samples and progress are written to the database.
pub const PUBLISH_INTERVAL: Duration = Duration::from_millis(200);
/// The most samples in one frame row; a turn with more writes several.
const FRAME_SAMPLES: usize = 16_384;
/// How often a mirror looks at the database without a notification.
const POLL: Duration = Duration::from_secs(1);
/// The channel of changes of a job (new frames, progress, status); payload: its id.
const JOB_CHANNEL: &str = "backstep_job";
/// The channel of cancellations asked for on another replica; payload: the job id.
const CANCEL_CHANNEL: &str = "backstep_cancel";
/// How long `DELETE` on one replica waits for the replica that runs the job to end it.
const CANCEL_WAIT: Duration = Duration::from_secs(5);
/// A mirror marks its job watched (`watched_until`) this far ahead, every [`POLL`]: the
/// replica that runs a job publishes it only while someone elsewhere watches.
const WATCH_MS: i64 = 5_000;
/// How often a publisher of a job nobody watches looks whether someone does now.
const WATCH_CHECK: Duration = Duration::from_millis(500);

/// The mirrors of this replica and its listening tasks.
#[derive(Default)]
pub(super) struct Relay {
    mirrors: Mutex<HashMap<Uuid, Weak<Mirror>>>,
    tasks: Mutex<Vec<tokio::task::JoinHandle<()>>>,
}

impl Relay {
    /// Stops the listening tasks (a shutdown).
    pub(super) fn stop(&self) {
        for task in self.tasks.lock().expect("relay tasks lock").drain(..) {
            task.abort();
        }
    }

    fn wake(&self, id: Uuid) {
        let mirror = self
            .mirrors
            .lock()
            .expect("mirrors lock")
            .get(&id)
            .and_then(Weak::upgrade);
        if let Some(mirror) = mirror {
            mirror.wake.notify_one();
        }
    }

    fn wake_all(&self) {
        let mirrors: Vec<Arc<Mirror>> = self
            .mirrors
            .lock()
            .expect("mirrors lock")
            .values()
            .filter_map(Weak::upgrade)
            .collect();
        for mirror in mirrors {
            mirror.wake.notify_one();
        }
    }
}

/// A running job's progress as its row's `progress` holds it (JSON).
#[derive(Debug, Clone, Serialize, Deserialize)]
struct Progress {
    /// The claim whose run wrote it, and its count of progress reports: a mirror sends
    /// an `ensemble_progress` frame when either changes.
    generation: i64,
    version: u64,
    runs: Option<(usize, usize)>,
    statistics: Option<Statistics>,
    design: Option<Design>,
}

/// The copy, on this replica, of a job that runs on another: its samples so far, its
/// state as its row says, and its progress.
#[derive(Debug)]
pub struct Mirror {
    pub samples: SampleBuffer,
    state: Mutex<MirrorState>,
    wake: Arc<Notify>,
    _place: tokio::sync::OwnedSemaphorePermit,
}

#[derive(Debug)]
struct MirrorState {
    /// The job's record with its spec: as stored when the mirror was made, then with the
    /// status of its row; once it ended, as stored then.
    record: JobRecord,
    progress: Option<Progress>,
    /// Bumped on each new progress, as a live job's `progress_version`.
    progress_version: u64,
    ended: bool,
    /// When the mirror last marked its job watched.
    watched: Option<Instant>,
}

impl Mirror {
    /// The job as it stands now, with its spec.
    pub fn record(&self) -> JobRecord {
        let state = self.state.lock().expect("mirror lock");
        let mut record = state.record.clone();
        if !state.ended {
            record.samples = self.samples.len() as u64;
            record.last_t = self.samples.last_t();
            if let Some(progress) = &state.progress {
                record.runs = progress.runs.or(record.runs);
                if progress.statistics.is_some() {
                    record.statistics = progress.statistics.clone();
                }
                if progress.design.is_some() {
                    record.design = progress.design.clone();
                }
            }
        }
        record
    }

    /// The progress (runs done and asked for, statistics) when it changed since `seen`
    /// (a version, updated), as [`super::Samples::progress_since`].
    pub fn progress_since(&self, seen: &mut u64) -> Option<((usize, usize), Option<Statistics>)> {
        let state = self.state.lock().expect("mirror lock");
        if state.progress_version == *seen {
            return None;
        }
        *seen = state.progress_version;
        let progress = state.progress.as_ref()?;
        Some((progress.runs.unwrap_or((0, 0)), progress.statistics.clone()))
    }

    /// A tuning study's evaluations so far, as its replica last published them.
    pub fn tune_so_far(&self) -> Option<crate::study::tune::TuneResult> {
        let state = self.state.lock().expect("mirror lock");
        if state.ended {
            return None;
        }
        state.progress.as_ref()?.design.as_ref()?.tune().cloned()
    }

    /// True for ensembles and comparisons.
    pub fn is_ensemble(&self) -> bool {
        self.state
            .lock()
            .expect("mirror lock")
            .record
            .ensemble
            .is_some()
    }

    /// The plant order n of the job's spec.
    pub fn order(&self) -> usize {
        let state = self.state.lock().expect("mirror lock");
        state
            .record
            .spec
            .as_ref()
            .map_or(1, |spec| spec.sim.x0.len())
    }

    /// Reads what changed in the database: the row's status and progress, the frames past
    /// the cursor; once the row ended, the rest of the stored trajectory. True once closed.
    async fn refresh(&self, inner: &Inner) -> sqlx::Result<bool> {
        let Some(row) = inner.store.mirror_row(self.id()).await? else {
            // Deleted meanwhile (`purge`, on its replica): it ends here as cancelled.
            let mut state = self.state.lock().expect("mirror lock");
            state.record.status = JobStatus::Cancelled;
            state.record.error = Some("the job was deleted".into());
            state.ended = true;
            drop(state);
            self.samples.close();
            return Ok(true);
        };
        let status = JobStatus::parse(&row.status).unwrap_or(JobStatus::Failed);
        if status.is_final() {
            return self.finish(inner).await.map(|()| true);
        }
        self.watch(inner).await?;
        let progress = row
            .progress
            .and_then(|text| super::store::column::decode::<Progress>(&text).ok());
        {
            let mut state = self.state.lock().expect("mirror lock");
            state.record.status = status;
            state.record.started_at = row.started_at;
            state.record.attempts = row.attempts.clamp(0, u32::MAX as i64) as u32;
            state.record.runner = row.runner;
            if let Some(progress) = progress {
                let new = state.progress.as_ref().is_none_or(|p| {
                    (p.generation, p.version) != (progress.generation, progress.version)
                });
                if new {
                    state.progress = Some(progress);
                    state.progress_version += 1;
                }
            }
        }
        self.read_frames(inner).await?;
        self.samples.notify();
        Ok(false)
    }

    fn id(&self) -> Uuid {
        self.state.lock().expect("mirror lock").record.id
    }

    /// Marks the job watched for [`WATCH_MS`] more, at most once a [`POLL`].
    async fn watch(&self, inner: &Inner) -> sqlx::Result<()> {
        let due = {
            let state = self.state.lock().expect("mirror lock");
            state.watched.is_none_or(|at| at.elapsed() >= POLL)
        };
        if !due {
            return Ok(());
        }
        inner.store.watch(self.id(), now_ms() + WATCH_MS).await?;
        self.state.lock().expect("mirror lock").watched = Some(Instant::now());
        Ok(())
    }

    /// Appends the samples of the frame rows that go on from the cursor. Rows of runs of
    /// several claims may overlap (a run claimed again starts over from 0); a sample is the
    /// same in each, so the first row that holds the cursor gives it.
    async fn read_frames(&self, inner: &Inner) -> sqlx::Result<()> {
        let cursor = self.samples.len();
        let frames = inner.store.frames_after(self.id(), cursor).await?;
        let width = self.samples.width();
        let mut cursor = cursor;
        for frame in frames {
            let (first, count) = (frame.first_sample, frame.samples);
            if first > cursor {
                // A gap: the rest comes with later frames.
                break;
            }
            if first + count <= cursor {
                continue;
            }
            let Some(columns) = Columns::decode(width, count, &frame.data) else {
                return Err(sqlx::Error::Decode("a frame of the wrong size".into()));
            };
            let skip = cursor - first;
            let mut pending: Vec<Vec<f64>> =
                columns.0.into_iter().map(|c| c[skip..].to_vec()).collect();
            cursor = first + count;
            self.samples.append(&mut pending);
        }
        Ok(())
    }

    /// The job ended: its stored record, and its stored trajectory past the cursor.
    async fn finish(&self, inner: &Inner) -> sqlx::Result<()> {
        let id = self.id();
        let record = inner.store.get(id).await?;
        let trajectory = inner.store.trajectory(id).await?;
        if let Some(columns) = trajectory {
            let cursor = self.samples.len();
            if columns.samples() > cursor && columns.0.len() == self.samples.width() {
                let mut rest: Vec<Vec<f64>> = columns
                    .0
                    .into_iter()
                    .map(|c| c[cursor..].to_vec())
                    .collect();
                self.samples.append(&mut rest);
            }
        }
        {
            let mut state = self.state.lock().expect("mirror lock");
            if let Some(record) = record {
                state.record = record;
            }
            state.ended = true;
        }
        self.samples.close();
        Ok(())
    }
}

/// The mirror of job `id` when it is unfinished and runs (or waits) on another replica;
/// None on SQLite, or when the job has ended or does not exist. The first reader makes it
/// (waiting up to `--reader-wait` for one of the `--max-readers` places), the next ones
/// share it; it reads what the database has before it is answered.
pub(super) async fn mirror(jobs: &Jobs, id: Uuid) -> Result<Option<Arc<Mirror>>, SubmitError> {
    let inner = &jobs.inner;
    if inner.store.backend() != Backend::Postgres {
        return Ok(None);
    }
    let existing = inner
        .relay
        .mirrors
        .lock()
        .expect("mirrors lock")
        .get(&id)
        .and_then(Weak::upgrade);
    if let Some(mirror) = existing {
        return Ok(Some(mirror));
    }
    let status = inner.store.status_of(id).await?;
    if status
        .as_deref()
        .and_then(JobStatus::parse)
        .is_none_or(JobStatus::is_final)
    {
        return Ok(None);
    }
    let wait = inner.config.reader_wait;
    let place = tokio::time::timeout(wait, Arc::clone(&inner.reader_places).acquire_owned())
        .await
        .map_err(|_| {
            inner.metrics.refused("readers");
            tracing::warn!(
                readers = inner.config.max_readers,
                "every place for trajectories held in memory is taken (--max-readers); a reader of a job running on another replica was answered 503"
            );
            SubmitError::Busy {
                readers: inner.config.max_readers,
            }
        })?
        .expect("the semaphore is never closed");
    let Some(record) = inner.store.get(id).await? else {
        return Ok(None);
    };
    let n = record
        .spec
        .as_ref()
        .map_or(1, |spec| spec.sim.x0.len().max(1));
    let mirror = Arc::new(Mirror {
        samples: SampleBuffer::new(crate::sim::column_names(n).len()),
        state: Mutex::new(MirrorState {
            record,
            progress: None,
            progress_version: 0,
            ended: false,
            watched: None,
        }),
        wake: Arc::new(Notify::new()),
        _place: place,
    });
    {
        let mut mirrors = inner.relay.mirrors.lock().expect("mirrors lock");
        if let Some(other) = mirrors.get(&id).and_then(Weak::upgrade) {
            // Another reader made one meanwhile: this one (and its place) goes.
            return Ok(Some(other));
        }
        mirrors.retain(|_, mirror| mirror.strong_count() > 0);
        mirrors.insert(id, Arc::downgrade(&mirror));
    }
    // What the database has now, before the first reader reads; then the task follows.
    let closed = mirror.refresh(inner).await?;
    if !closed {
        tokio::spawn(follow(Arc::clone(inner), Arc::downgrade(&mirror)));
    }
    Ok(Some(mirror))
}

/// Feeds a mirror until the job ends or its last reader lets go of it.
async fn follow(inner: Arc<Inner>, mirror: Weak<Mirror>) {
    let Some(wake) = mirror.upgrade().map(|m| Arc::clone(&m.wake)) else {
        return;
    };
    let mut pause = Duration::from_millis(100);
    loop {
        let _ = tokio::time::timeout(POLL, wake.notified()).await;
        let Some(mirror) = mirror.upgrade() else {
            return;
        };
        if inner.store.is_closed() {
            return;
        }
        match mirror.refresh(&inner).await {
            Ok(true) => return,
            Ok(false) => pause = Duration::from_millis(100),
            Err(error) => {
                let id = mirror.id();
                tracing::warn!(%id, %error, "reading a job that runs on another replica; trying again");
                drop(mirror);
                tokio::time::sleep(pause).await;
                pause = (pause * 2).min(POLL * 5);
            }
        }
    }
}

/// The task that publishes a job's samples and progress while it runs here.
pub(super) struct Publisher {
    stop: oneshot::Sender<()>,
    task: tokio::task::JoinHandle<()>,
}

impl Publisher {
    /// Stops publishing and deletes the job's frames (its run ended: what it stores is
    /// authoritative); returns once no write of it is in flight.
    pub(super) async fn stop(self) {
        let _ = self.stop.send(());
        let _ = self.task.await;
    }
}

/// Starts publishing job `id`, which runs here under the claim of `generation`; None on
/// SQLite (a single process: every reader reads the job in memory).
pub(super) fn publish(inner: &Arc<Inner>, id: Uuid, generation: i64) -> Option<Publisher> {
    if inner.store.backend() != Backend::Postgres {
        return None;
    }
    let job = inner.held.get(id)?;
    let (stop, stopped) = oneshot::channel();
    let task = inner
        .runtime
        .spawn(publishing(Arc::clone(inner), job, generation, stopped));
    Some(Publisher { stop, task })
}

async fn publishing(
    inner: Arc<Inner>,
    job: Arc<LiveJob>,
    generation: i64,
    mut stopped: oneshot::Receiver<()>,
) {
    let id = job.id();
    // Frames of an earlier claim's run (a replica that died) are outdated now.
    if let Err(error) = inner.store.delete_frames(id, generation, false).await {
        tracing::debug!(%id, %error, "deleting the frames of an earlier run");
    }
    let mut cursor = 0;
    let mut seen = 0;
    // Until when someone on another replica watches the job, as last read; and when.
    let mut watched_until = 0;
    let mut checked: Option<Instant> = None;
    let mut ticker = tokio::time::interval(PUBLISH_INTERVAL);
    ticker.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    loop {
        tokio::select! {
            _ = ticker.tick() => {}
            _ = &mut stopped => break,
        }
        if job.samples.is_closed() {
            break;
        }
        // The watch is read when it lapses or is about to (a mirror renews it every
        // second), and while nobody watches, every WATCH_CHECK.
        let lapsing = now_ms() + 2 * POLL.as_millis() as i64 > watched_until;
        if lapsing && checked.is_none_or(|at| at.elapsed() >= WATCH_CHECK) {
            checked = Some(Instant::now());
            match inner.store.watched_until(id).await {
                Ok(until) => watched_until = until.unwrap_or(0),
                Err(error) => tracing::debug!(%id, %error, "reading whether a job is watched"),
            }
        }
        if now_ms() > watched_until {
            // Nobody elsewhere follows: nothing is written (the cursor waits).
            continue;
        }
        if let Err(error) = publish_turn(&inner, &job, generation, &mut cursor, &mut seen).await {
            // The next turn writes what this one could not (the cursor did not move).
            tracing::warn!(%id, %error, "publishing a run's samples to other replicas");
        }
    }
    if let Err(error) = inner.store.delete_frames(id, generation, true).await {
        tracing::debug!(%id, %error, "deleting the frames of a run that ended");
    }
}

/// One turn: the samples past `cursor` as frame rows, the progress if it changed.
async fn publish_turn(
    inner: &Inner,
    job: &LiveJob,
    generation: i64,
    cursor: &mut usize,
    seen: &mut u64,
) -> sqlx::Result<()> {
    let id = job.id();
    let len = job.samples.len();
    while *cursor < len {
        let end = len.min(*cursor + FRAME_SAMPLES);
        let data = job.samples.with_range(*cursor, end, |columns| {
            super::model::Blob::of(columns).bytes
        });
        inner
            .store
            .insert_frame(id, generation, *cursor, end - *cursor, data)
            .await?;
        *cursor = end;
    }
    let progress = {
        let state = job.state();
        (state.progress_version != *seen).then(|| Progress {
            generation,
            version: state.progress_version,
            runs: state.runs,
            statistics: state.statistics.clone(),
            design: state.design.clone(),
        })
    };
    if let Some(progress) = progress {
        let text = super::store::column::text(&progress);
        inner.store.set_progress(id, generation, &text).await?;
        *seen = progress.version;
    }
    Ok(())
}

/// Cancels job `id`, which this replica does not hold: on PostgreSQL, asks the replica
/// that holds it (its row's `cancel_requested` and a notification) and waits up to
/// [`CANCEL_WAIT`] for it to end the job; a job that nobody holds (its lease lapsed or was
/// released) is ended `cancelled` here. Answers the job as its row says then; on SQLite,
/// the stored job unchanged. None when there is no such job.
pub(super) async fn cancel_elsewhere(jobs: &Jobs, id: Uuid) -> sqlx::Result<Option<JobRecord>> {
    let store = &jobs.inner.store;
    if store.backend() != Backend::Postgres {
        return store.get(id).await;
    }
    if !store.request_cancel(id, CANCEL_CHANNEL).await? {
        return store.get(id).await;
    }
    // Nobody holds it: it ends here (unless a replica claims it at the same moment).
    store.cancel_unheld(id, now_ms()).await?;
    let deadline = Instant::now() + CANCEL_WAIT;
    loop {
        let record = store.get(id).await?;
        match &record {
            Some(job) if !job.status.is_final() && Instant::now() < deadline => {
                tokio::time::sleep(Duration::from_millis(20)).await;
            }
            _ => return Ok(record),
        }
    }
}

/// Starts the listening tasks of a replica on PostgreSQL: one `LISTEN` connection that
/// wakes the mirrors and takes cancellations, and a check every second for cancellations
/// of jobs held here (in case a notification was lost).
pub(super) fn start(jobs: &Jobs) {
    let Some(Database::Postgres(url)) = jobs.inner.config.database.clone() else {
        return;
    };
    let listening = tokio::spawn(listen(jobs.clone(), url));
    let checking = tokio::spawn(check_cancellations(jobs.clone()));
    let mut tasks = jobs.inner.relay.tasks.lock().expect("relay tasks lock");
    tasks.push(listening);
    tasks.push(checking);
}

async fn listen(jobs: Jobs, url: String) {
    let mut pause = Duration::from_millis(100);
    loop {
        let connected = async {
            let mut listener = sqlx::postgres::PgListener::connect(&url).await?;
            listener.listen_all([JOB_CHANNEL, CANCEL_CHANNEL]).await?;
            Ok::<_, sqlx::Error>(listener)
        }
        .await;
        let mut listener = match connected {
            Ok(listener) => listener,
            Err(error) => {
                tracing::warn!(%error, "listening for other replicas' notifications; trying again");
                tokio::time::sleep(pause).await;
                pause = (pause * 2).min(Duration::from_secs(5));
                continue;
            }
        };
        pause = Duration::from_millis(100);
        // Whatever changed while nobody listened is read now.
        jobs.inner.relay.wake_all();
        loop {
            match listener.try_recv().await {
                Ok(Some(notification)) => {
                    let Ok(id) = Uuid::parse_str(notification.payload()) else {
                        continue;
                    };
                    if notification.channel() == CANCEL_CHANNEL {
                        cancel_here(&jobs, id);
                    } else {
                        jobs.inner.relay.wake(id);
                    }
                }
                // The connection was lost; it reconnects on the next call.
                Ok(None) => jobs.inner.relay.wake_all(),
                Err(error) => {
                    tracing::warn!(%error, "the connection listening for other replicas' notifications failed; reconnecting");
                    break;
                }
            }
        }
    }
}

/// Cancels job `id` if this replica holds it, as a `DELETE` here would.
fn cancel_here(jobs: &Jobs, id: Uuid) {
    if jobs.live(id).is_none() {
        return;
    }
    let jobs = jobs.clone();
    tokio::spawn(async move {
        tracing::info!(%id, "cancelling a job, as asked on another replica");
        if let Err(error) = jobs.cancel(id).await {
            tracing::warn!(%id, %error, "cancelling a job asked on another replica");
        }
    });
}

async fn check_cancellations(jobs: Jobs) {
    let mut ticker = tokio::time::interval(POLL);
    ticker.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    loop {
        ticker.tick().await;
        match jobs
            .inner
            .store
            .cancel_requests(&jobs.inner.lease_owner)
            .await
        {
            Ok(ids) => {
                for id in ids {
                    cancel_here(&jobs, id);
                }
            }
            Err(error) => tracing::debug!(%error, "checking for cancellations asked elsewhere"),
        }
    }
}
