//! The jobs this replica holds (SPEC 6.7): each live job with the generation of its claim,
//! in one map under one lock, so that a job is live here exactly while this replica holds
//! it; and the checked specs of the last few jobs validated here that are not live (member
//! re-runs of a finished job, the chunks of a study held elsewhere), so that a spec is
//! validated once.
//!
//! A job enters when it is submitted (generation 1) or claimed from the database (a
//! restart, a lapsed lease), and leaves when its end is stored (or the store fenced it:
//! another replica's claim counts), or when it is deleted.

use std::collections::{HashMap, HashSet, VecDeque};
use std::sync::{Arc, Mutex};

use uuid::Uuid;

use super::live::LiveJob;
use super::JobStatus;
use crate::sim::Spec;

/// Checked specs kept by id.
const CHECKED_SPECS: usize = 8;

#[derive(Default)]
pub(super) struct Held {
    jobs: Mutex<HashMap<Uuid, (Arc<LiveJob>, i64)>>,
    checked: Mutex<VecDeque<(Uuid, Arc<Spec>)>>,
}

impl Held {
    fn jobs(&self) -> std::sync::MutexGuard<'_, HashMap<Uuid, (Arc<LiveJob>, i64)>> {
        self.jobs.lock().expect("held jobs lock")
    }

    /// Holds `job` under the claim of `generation`.
    pub fn hold(&self, job: &Arc<LiveJob>, generation: i64) {
        self.jobs().insert(job.id(), (Arc::clone(job), generation));
    }

    /// The live job `id`, if this replica holds it.
    pub fn get(&self, id: Uuid) -> Option<Arc<LiveJob>> {
        self.jobs().get(&id).map(|(job, _)| Arc::clone(job))
    }

    /// The generation of this replica's claim on `id`.
    pub fn generation(&self, id: Uuid) -> Option<i64> {
        self.jobs().get(&id).map(|&(_, generation)| generation)
    }

    /// A job that left this replica: no longer live, no longer held.
    pub fn forget(&self, id: Uuid) {
        self.jobs().remove(&id);
    }

    /// Every job held, by id (a copy: the lock is not kept).
    pub fn all(&self) -> HashMap<Uuid, Arc<LiveJob>> {
        self.jobs()
            .iter()
            .map(|(&id, (job, _))| (id, Arc::clone(job)))
            .collect()
    }

    /// The ids of the jobs held.
    pub fn ids(&self) -> HashSet<Uuid> {
        self.jobs().keys().copied().collect()
    }

    /// How many jobs are held.
    pub fn len(&self) -> usize {
        self.jobs().len()
    }

    /// The jobs held that are running.
    pub fn running(&self) -> Vec<Arc<LiveJob>> {
        self.jobs()
            .values()
            .filter(|(job, _)| job.state().status == JobStatus::Running)
            .map(|(job, _)| Arc::clone(job))
            .collect()
    }

    /// The checked spec of job `id` when it was validated here lately.
    pub fn cached_spec(&self, id: Uuid) -> Option<Arc<Spec>> {
        let cache = self.checked.lock().expect("checked specs lock");
        cache
            .iter()
            .find(|(cached, _)| *cached == id)
            .map(|(_, spec)| Arc::clone(spec))
    }

    /// Keeps the checked spec of job `id` (the oldest of [`CHECKED_SPECS`] goes).
    pub fn cache_spec(&self, id: Uuid, spec: &Arc<Spec>) {
        let mut cache = self.checked.lock().expect("checked specs lock");
        cache.retain(|(cached, _)| *cached != id);
        if cache.len() >= CHECKED_SPECS {
            cache.pop_front();
        }
        cache.push_back((id, Arc::clone(spec)));
    }
}
