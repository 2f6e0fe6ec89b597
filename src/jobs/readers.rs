//! Readers of a job's samples (websockets, trajectory requests): the live buffer of a
//! running job, one shared copy of a finished one's stored trajectory, or the mirror of
//! one that runs on another replica.

use std::sync::Arc;

use uuid::Uuid;

use super::live::{LiveJob, SampleBuffer};
use super::{relay, Columns, JobRecord, Jobs, SubmitError};
use crate::sim;
use crate::study::Statistics;

pub(super) type ReaderCell = tokio::sync::OnceCell<StoredTrajectory>;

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

impl Samples {
    /// A running tuning study's evaluations so far (SPEC 6.5), also of one that runs on
    /// another replica (as its replica last published them); None for other jobs and for
    /// a stored job.
    pub fn tune_so_far(&self) -> Option<crate::study::tune::TuneResult> {
        match self {
            Samples::Live(job) => job.state().design.as_ref()?.tune().cloned(),
            Samples::Mirror(mirror) => mirror.tune_so_far(),
            Samples::Stored(_) => None,
        }
    }
}

impl Jobs {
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
}
