//! How the job service runs: workers, queue, limits, database, replicas.

use std::sync::Arc;
use std::time::Duration;

use super::store;
use crate::sim::Limits;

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
    /// The clock of token expiry (the wall clock; tests move it).
    pub clock: super::clock::Clock,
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
            clock: super::clock::Clock::default(),
        }
    }
}
