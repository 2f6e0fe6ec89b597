//! A job in memory while it is queued or running: its shared sample buffer, its state and
//! the signals that stop it.
//!
//! The worker appends samples to one buffer per job; every reader (websocket, trajectory
//! request) keeps its own cursor into it and waits on a `watch` channel for more. Readers
//! never hold the lock while they send, so a slow reader never slows the run or anyone else.

use std::sync::atomic::{AtomicBool, AtomicU8, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex, RwLock};

use tokio::sync::watch;
use uuid::Uuid;

use super::model::{Blob, Columns, JobRecord};
use super::status::JobStatus;
use crate::sim::{Spec, SpecInput, Summary};
use crate::study::convergence::Convergence;
use crate::study::Statistics;

/// The samples of one run, column by column, appended by one writer and read by many.
#[derive(Debug)]
pub struct SampleBuffer {
    columns: RwLock<Vec<Vec<f64>>>,
    /// Samples published so far; readers read up to here.
    len: AtomicUsize,
    /// Set once the job has its final state: no sample follows.
    closed: AtomicBool,
    /// Bumped on every publication, close and progress change.
    changed: watch::Sender<u64>,
}

impl SampleBuffer {
    /// An empty buffer of `columns` columns; it takes memory only as samples arrive.
    pub fn new(columns: usize) -> SampleBuffer {
        SampleBuffer {
            columns: RwLock::new(vec![Vec::new(); columns]),
            len: AtomicUsize::new(0),
            closed: AtomicBool::new(false),
            changed: watch::Sender::new(0),
        }
    }

    /// A closed buffer holding a stored trajectory.
    pub fn finished(columns: Columns) -> SampleBuffer {
        let len = columns.samples();
        SampleBuffer {
            columns: RwLock::new(columns.0),
            len: AtomicUsize::new(len),
            closed: AtomicBool::new(true),
            changed: watch::Sender::new(0),
        }
    }

    /// Makes room for `samples` samples at once (when the run starts, not while it is
    /// queued, so that a long queue holds no sample memory).
    pub fn reserve(&self, samples: usize) {
        let mut columns = self.columns.write().expect("sample buffer lock");
        for column in columns.iter_mut() {
            column.reserve_exact(samples.saturating_sub(column.len()));
        }
    }

    pub fn len(&self) -> usize {
        self.len.load(Ordering::Acquire)
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    pub fn is_closed(&self) -> bool {
        self.closed.load(Ordering::Acquire)
    }

    pub fn subscribe(&self) -> watch::Receiver<u64> {
        self.changed.subscribe()
    }

    /// Appends the samples of `pending` (column-major) and wakes the readers.
    pub fn append(&self, pending: &mut [Vec<f64>]) {
        let added = pending.first().map_or(0, Vec::len);
        if added == 0 {
            return;
        }
        {
            let mut columns = self.columns.write().expect("sample buffer lock");
            for (column, new) in columns.iter_mut().zip(pending.iter_mut()) {
                column.append(new);
            }
        }
        self.len.fetch_add(added, Ordering::AcqRel);
        self.notify();
    }

    /// Marks the end of the samples; the job's final state must be set before.
    pub fn close(&self) {
        self.closed.store(true, Ordering::Release);
        self.notify();
    }

    pub fn notify(&self) {
        self.changed.send_modify(|version| *version += 1);
    }

    /// Copies samples `from..to` of every column.
    pub fn read(&self, from: usize, to: usize) -> Vec<Vec<f64>> {
        self.with_range(from, to, |columns| {
            columns.iter().map(|c| c.to_vec()).collect()
        })
    }

    /// Calls `f` with samples `from..to` of every column, in place: under the buffer's
    /// read lock, which holds up the run's next publication, so `f` should only copy
    /// (into a frame, a blob), never wait.
    pub fn with_range<R>(&self, from: usize, to: usize, f: impl FnOnce(&[&[f64]]) -> R) -> R {
        let columns = self.columns.read().expect("sample buffer lock");
        let slices: Vec<&[f64]> = columns.iter().map(|c| &c[from..to]).collect();
        f(&slices)
    }

    /// Every published sample, encoded for the store.
    pub fn blob(&self) -> Blob {
        self.with_range(0, self.len(), |columns| Blob::of(columns))
    }

    /// Copies samples `from..to` of column `column`.
    pub fn read_column(&self, column: usize, from: usize, to: usize) -> Vec<f64> {
        let columns = self.columns.read().expect("sample buffer lock");
        columns[column][from..to].to_vec()
    }

    /// The number of columns.
    pub fn width(&self) -> usize {
        self.columns.read().expect("sample buffer lock").len()
    }

    /// The time of the last published sample (column 0 is t).
    pub fn last_t(&self) -> Option<f64> {
        let len = self.len();
        if len == 0 {
            return None;
        }
        let columns = self.columns.read().expect("sample buffer lock");
        columns.first().and_then(|t| t.get(len - 1).copied())
    }

    /// Every published sample.
    pub fn snapshot(&self) -> Columns {
        let len = self.len();
        Columns(self.read(0, len))
    }
}

/// Why a running job is asked to stop.
pub const STOP_NONE: u8 = 0;
/// The user cancelled it (`DELETE`): it ends `cancelled` and keeps its samples.
pub const STOP_CANCEL: u8 = 1;
/// The server is shutting down: it ends `interrupted` and runs again on the next start.
pub const STOP_INTERRUPT: u8 = 2;

/// The mutable part of a live job.
#[derive(Debug, Clone)]
pub struct JobState {
    pub status: JobStatus,
    pub started_at: Option<i64>,
    pub finished_at: Option<i64>,
    pub summary: Option<Summary>,
    pub statistics: Option<Statistics>,
    pub convergence: Option<Convergence>,
    /// A sweep's points or a tuning run's evaluations so far (SPEC 6.5).
    pub design: Option<crate::study::design::Design>,
    pub error: Option<String>,
    pub attempts: u32,
    /// Ensemble members done and asked for.
    pub runs: Option<(usize, usize)>,
    /// Bumped on each ensemble progress report.
    pub progress_version: u64,
    /// The replica that runs it, once it started (SPEC 6.7).
    pub runner: Option<String>,
    /// For a study that ended: how many items each replica ran.
    pub runners: Option<std::collections::BTreeMap<String, u64>>,
}

/// What the service needs to know of a job's spec while it waits: its order and the kind
/// of study it runs. A queued job holds this and its spec as it arrived, never the
/// compiled [`crate::sim::Spec`] (whose fault tables and networks can take hundreds of
/// megabytes for a comparison); the worker compiles the spec when the run starts.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shape {
    /// The plant order n (the length of x(0) of a checked spec).
    pub n: usize,
    /// True for ensembles and comparisons (SPEC 5.5), as `Spec::is_ensemble`.
    pub ensemble: bool,
    /// The runs of a study, as `Spec::study_runs`; None for a single run.
    pub study_runs: Option<usize>,
}

impl Shape {
    /// The shape of a spec that passed validation (so that its fields are consistent).
    pub fn of(input: &SpecInput) -> Shape {
        let members = input.ensemble.as_ref().map_or(1, |e| e.runs);
        let convergence = input.convergence.as_ref().map(|c| c.levels);
        // A sweep's points or a tuning run's evaluations (SPEC 6.5), each an ensemble.
        let design = crate::sim::validate::sweep::design_size(input);
        let ensemble = design.is_none()
            && (convergence.is_none() && input.ensemble.is_some()
                || input.compare.as_ref().is_some_and(|v| !v.is_empty()));
        let study_runs = match (design, convergence) {
            (Some(points), _) => Some(points * members),
            (None, Some(levels)) => Some(members * (levels as usize + 1)),
            (None, None) => ensemble.then_some(members),
        };
        Shape {
            n: input.sim.x0.len(),
            ensemble,
            study_runs,
        }
    }
}

/// A queued or running job.
#[derive(Debug)]
pub struct LiveJob {
    /// The fixed part of the record (id, preset, spec, warnings, times of creation).
    pub record: JobRecord,
    /// What the job's spec is, without its compiled tables.
    pub shape: Shape,
    pub samples: SampleBuffer,
    pub state: Mutex<JobState>,
    /// Why the run should stop: [`STOP_NONE`], [`STOP_CANCEL`] or [`STOP_INTERRUPT`].
    pub stop: AtomicU8,
    /// Set with `stop`, for code that takes a plain flag (ensembles).
    pub halt: AtomicBool,
    /// The checked spec, from the submission's validation: the worker, the job's member
    /// re-runs and its chunks run it without validating again. None for a job queued
    /// again from the database at start-up (or claimed from another replica): its worker
    /// validates the stored spec once.
    pub checked: Mutex<Option<Arc<Spec>>>,
}

impl LiveJob {
    /// A queued job of `record`, which carries the job's (checked) spec.
    pub fn new(record: JobRecord) -> LiveJob {
        let shape = Shape::of(record.spec.as_ref().expect("a live job carries its spec"));
        let columns = crate::sim::column_names(shape.n).len();
        let state = JobState {
            status: JobStatus::Queued,
            started_at: None,
            finished_at: None,
            summary: None,
            statistics: None,
            convergence: None,
            design: None,
            error: None,
            attempts: record.attempts,
            runs: shape.study_runs.map(|runs| (0, runs)),
            progress_version: 0,
            runner: record.runner.clone(),
            runners: None,
        };
        LiveJob {
            record,
            shape,
            samples: SampleBuffer::new(columns),
            state: Mutex::new(state),
            stop: AtomicU8::new(STOP_NONE),
            halt: AtomicBool::new(false),
            checked: Mutex::new(None),
        }
    }

    /// The spec as it was accepted (resolved, defaults filled in).
    /// A queued job of `record` and its spec as the submission checked it.
    pub fn with_checked(record: JobRecord, spec: Arc<Spec>) -> LiveJob {
        let job = LiveJob::new(record);
        *job.checked.lock().expect("checked spec lock") = Some(spec);
        job
    }

    /// The checked spec, when it is known (see [`LiveJob::checked`]).
    pub fn checked_spec(&self) -> Option<Arc<Spec>> {
        self.checked.lock().expect("checked spec lock").clone()
    }

    pub fn input(&self) -> &SpecInput {
        self.record
            .spec
            .as_ref()
            .expect("a live job carries its spec")
    }

    /// Asks the run to stop at its next sample. A cancel does not override an interrupt,
    /// nor the reverse: the first reason holds.
    pub fn request_stop(&self, reason: u8) {
        let _ = self
            .stop
            .compare_exchange(STOP_NONE, reason, Ordering::AcqRel, Ordering::Acquire);
        self.halt.store(true, Ordering::Release);
    }

    /// True for ensembles and comparisons, which run as a study.
    pub fn is_ensemble(&self) -> bool {
        self.shape.ensemble
    }

    /// True for every study (ensembles, comparisons, convergence studies): they keep no
    /// trajectory of their own and report progress in runs.
    pub fn is_study(&self) -> bool {
        self.shape.study_runs.is_some()
    }

    pub fn id(&self) -> Uuid {
        self.record.id
    }

    pub fn state(&self) -> std::sync::MutexGuard<'_, JobState> {
        self.state.lock().expect("job state lock")
    }

    /// The job as a record, with the current state and progress.
    pub fn snapshot(&self, with_spec: bool) -> JobRecord {
        let state = self.state().clone();
        let mut record = self.record.clone();
        if !with_spec {
            record.spec = None;
        }
        record.status = state.status;
        record.started_at = state.started_at;
        record.finished_at = state.finished_at;
        record.summary = state.summary;
        record.statistics = state.statistics;
        record.convergence = state.convergence;
        record.design = state.design;
        record.error = state.error;
        record.attempts = state.attempts;
        record.samples = self.samples.len() as u64;
        record.last_t = self.samples.last_t();
        record.runs = state.runs;
        record.runner = state.runner;
        record.runners = state.runners;
        record
    }
}
