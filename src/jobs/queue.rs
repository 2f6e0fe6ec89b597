//! The bounded job queue between the HTTP handlers and the worker threads, with the fair
//! share of SPEC 6.6: the workers take jobs round-robin across owners (the owner served
//! longest ago first), so one owner's long queue never holds another owner's next job
//! back by more than the jobs already running. Without `--auth` every job has one owner
//! and the queue is first in, first out.

use std::collections::{HashMap, VecDeque};
use std::sync::{Arc, Condvar, Mutex};

use uuid::Uuid;

use super::live::LiveJob;
use super::owners::Owner;

#[derive(Debug, Default)]
struct Slots {
    /// Queued jobs by owner key, each in the order of submission (with a sequence number).
    jobs: HashMap<String, VecDeque<(u64, Arc<LiveJob>)>>,
    /// Jobs queued in all.
    depth: usize,
    /// Places promised to submissions that are still being stored, by owner key.
    reserved: HashMap<String, usize>,
    reserved_total: usize,
    /// Jobs handed to workers and not yet done, by owner key.
    running: HashMap<String, usize>,
    /// When each owner was last served (a counter), for the round-robin.
    served: HashMap<String, u64>,
    /// Jobs of one workspace's member running at once (its quota's `max_running`).
    running_limits: HashMap<String, usize>,
    next_seq: u64,
    closed: bool,
}

impl Slots {
    fn push(&mut self, key: String, job: Arc<LiveJob>) {
        self.next_seq += 1;
        let seq = self.next_seq;
        self.jobs.entry(key).or_default().push_back((seq, job));
        self.depth += 1;
    }

    /// The job of the owner whose turn it is ([`Slots::next_owner`]), counted running.
    fn take(&mut self) -> Option<Arc<LiveJob>> {
        let key = self.next_owner()?;
        let jobs = self.jobs.get_mut(&key).expect("the owner has jobs");
        let (_, job) = jobs.pop_front().expect("a queued job");
        if jobs.is_empty() {
            self.jobs.remove(&key);
        }
        self.depth -= 1;
        self.next_seq += 1;
        let now = self.next_seq;
        self.served.insert(key.clone(), now);
        *self.running.entry(key).or_default() += 1;
        Some(job)
    }

    /// The owner whose turn it is: of those with a queued job and below their running
    /// limit, the one served longest ago; among never-served owners, the earliest job.
    fn next_owner(&self) -> Option<String> {
        self.jobs
            .iter()
            .filter_map(|(key, jobs)| jobs.front().map(|(seq, job)| (key, *seq, job)))
            .filter(|(key, _, job)| {
                let limit = job
                    .record
                    .owner
                    .as_ref()
                    .and_then(|owner| self.running_limits.get(&owner.workspace));
                limit.is_none_or(|&limit| self.running.get(*key).copied().unwrap_or(0) < limit)
            })
            .min_by_key(|(key, seq, _)| (self.served.get(*key).copied().unwrap_or(0), *seq))
            .map(|(key, _, _)| key.clone())
    }
}

/// A FIFO per owner, served round-robin. New submissions must [`Queue::reserve`] a place
/// first, so a full queue is known before anything is stored; jobs recovered at start-up
/// bypass the bound.
#[derive(Debug)]
pub struct Queue {
    slots: Mutex<Slots>,
    available: Condvar,
    capacity: usize,
}

/// A place in the queue, promised to one submission.
#[must_use]
#[derive(Debug)]
pub struct Reservation<'a> {
    queue: &'a Queue,
    key: String,
    used: bool,
}

impl Reservation<'_> {
    /// Puts the job in the place reserved for it.
    pub fn push(mut self, job: Arc<LiveJob>) {
        self.used = true;
        let mut slots = self.queue.lock();
        release(&mut slots, &self.key);
        slots.push(Owner::key(job.record.owner.as_ref()), job);
        drop(slots);
        self.queue.available.notify_all();
    }
}

fn release(slots: &mut Slots, key: &str) {
    slots.reserved_total -= 1;
    if let Some(count) = slots.reserved.get_mut(key) {
        *count -= 1;
        if *count == 0 {
            slots.reserved.remove(key);
        }
    }
}

impl Drop for Reservation<'_> {
    fn drop(&mut self) {
        if !self.used {
            release(&mut self.queue.lock(), &self.key);
        }
    }
}

/// Why no place was reserved.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Refusal {
    /// The queue is full or closed.
    Full,
    /// The owner has `queued` jobs waiting, its `max_queued`.
    OwnerFull { queued: usize },
}

impl Queue {
    pub fn new(capacity: usize) -> Queue {
        Queue {
            slots: Mutex::new(Slots::default()),
            available: Condvar::new(),
            capacity,
        }
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, Slots> {
        self.slots.lock().expect("queue lock")
    }

    /// A place for one more job, or None when the queue is full or closed.
    pub fn reserve(&self) -> Option<Reservation<'_>> {
        self.reserve_for(None, None).ok()
    }

    /// A place for one more job of `owner`, who may have at most `max_queued` waiting.
    pub fn reserve_for(
        &self,
        owner: Option<&Owner>,
        max_queued: Option<usize>,
    ) -> Result<Reservation<'_>, Refusal> {
        let key = Owner::key(owner);
        let mut slots = self.lock();
        if slots.closed || slots.depth + slots.reserved_total >= self.capacity {
            return Err(Refusal::Full);
        }
        let queued = slots.jobs.get(&key).map_or(0, VecDeque::len)
            + slots.reserved.get(&key).copied().unwrap_or(0);
        if max_queued.is_some_and(|max| queued >= max) {
            return Err(Refusal::OwnerFull { queued });
        }
        slots.reserved_total += 1;
        *slots.reserved.entry(key.clone()).or_default() += 1;
        Ok(Reservation {
            queue: self,
            key,
            used: false,
        })
    }

    /// Sets how many jobs of each member of `workspace` may run at once (None: no limit).
    pub fn set_running_limit(&self, workspace: &str, limit: Option<usize>) {
        let mut slots = self.lock();
        match limit {
            Some(limit) => slots
                .running_limits
                .insert(workspace.to_string(), limit.max(1)),
            None => slots.running_limits.remove(workspace),
        };
        drop(slots);
        self.available.notify_all();
    }

    /// Queues a job regardless of the bound (jobs recovered at start-up).
    pub fn push_unbounded(&self, job: Arc<LiveJob>) {
        self.lock().push(Owner::key(job.record.owner.as_ref()), job);
        self.available.notify_all();
    }

    /// The next job by the fair share; blocks while there is none to take. None once the
    /// queue is closed. Every job taken must be given back with [`Queue::done`].
    pub fn pop(&self) -> Option<Arc<LiveJob>> {
        let mut slots = self.lock();
        loop {
            if slots.closed {
                return None;
            }
            if let Some(job) = slots.take() {
                return Some(job);
            }
            slots = self.available.wait(slots).expect("queue lock");
        }
    }

    /// [`Queue::pop`] without waiting: None when no job may be taken now (or the queue is
    /// closed).
    pub fn try_pop(&self) -> Option<Arc<LiveJob>> {
        let mut slots = self.lock();
        if slots.closed {
            return None;
        }
        slots.take()
    }

    /// A job taken by [`Queue::pop`] has ended (or was not run): its owner may run another.
    pub fn done(&self, job: &LiveJob) {
        let key = Owner::key(job.record.owner.as_ref());
        let mut slots = self.lock();
        if let Some(count) = slots.running.get_mut(&key) {
            *count -= 1;
            if *count == 0 {
                slots.running.remove(&key);
            }
        }
        drop(slots);
        self.available.notify_all();
    }

    /// Takes a job out of the queue (it was cancelled); false when a worker has it already.
    pub fn remove(&self, id: Uuid) -> bool {
        let mut slots = self.lock();
        let mut removed = false;
        slots.jobs.retain(|_, jobs| {
            let before = jobs.len();
            jobs.retain(|(_, job)| job.id() != id);
            removed |= before != jobs.len();
            !jobs.is_empty()
        });
        if removed {
            slots.depth -= 1;
        }
        removed
    }

    /// Stops handing out jobs: the workers finish what they run and leave.
    pub fn close(&self) {
        self.lock().closed = true;
        self.available.notify_all();
    }

    /// Jobs waiting for a worker.
    pub fn depth(&self) -> usize {
        self.lock().depth
    }

    pub fn capacity(&self) -> usize {
        self.capacity
    }
}
