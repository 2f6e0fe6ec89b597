//! The bounded job queue between the HTTP handlers and the worker threads.

use std::collections::VecDeque;
use std::sync::{Arc, Condvar, Mutex};

use uuid::Uuid;

use super::live::LiveJob;

#[derive(Debug, Default)]
struct Slots {
    jobs: VecDeque<Arc<LiveJob>>,
    /// Places promised to submissions that are still being stored.
    reserved: usize,
    closed: bool,
}

/// A FIFO of queued jobs. New submissions must [`Queue::reserve`] a place first, so a full
/// queue is known before anything is stored; jobs recovered at start-up bypass the bound.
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
    used: bool,
}

impl Reservation<'_> {
    /// Puts the job in the place reserved for it.
    pub fn push(mut self, job: Arc<LiveJob>) {
        self.used = true;
        let mut slots = self.queue.lock();
        slots.reserved -= 1;
        slots.jobs.push_back(job);
        drop(slots);
        self.queue.available.notify_one();
    }
}

impl Drop for Reservation<'_> {
    fn drop(&mut self) {
        if !self.used {
            self.queue.lock().reserved -= 1;
        }
    }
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
        let mut slots = self.lock();
        if slots.closed || slots.jobs.len() + slots.reserved >= self.capacity {
            return None;
        }
        slots.reserved += 1;
        Some(Reservation {
            queue: self,
            used: false,
        })
    }

    /// Queues a job regardless of the bound (jobs recovered at start-up).
    pub fn push_unbounded(&self, job: Arc<LiveJob>) {
        self.lock().jobs.push_back(job);
        self.available.notify_one();
    }

    /// The next job; blocks while the queue is empty. None once the queue is closed.
    pub fn pop(&self) -> Option<Arc<LiveJob>> {
        let mut slots = self.lock();
        loop {
            if slots.closed {
                return None;
            }
            if let Some(job) = slots.jobs.pop_front() {
                return Some(job);
            }
            slots = self.available.wait(slots).expect("queue lock");
        }
    }

    /// Takes a job out of the queue (it was cancelled); false when a worker has it already.
    pub fn remove(&self, id: Uuid) -> bool {
        let mut slots = self.lock();
        let before = slots.jobs.len();
        slots.jobs.retain(|job| job.id() != id);
        before != slots.jobs.len()
    }

    /// Stops handing out jobs: the workers finish what they run and leave.
    pub fn close(&self) {
        self.lock().closed = true;
        self.available.notify_all();
    }

    /// Jobs waiting for a worker.
    pub fn depth(&self) -> usize {
        self.lock().jobs.len()
    }

    pub fn capacity(&self) -> usize {
        self.capacity
    }
}
