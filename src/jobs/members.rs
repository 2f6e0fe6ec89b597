//! Member re-runs: one member of an ensemble run again alone, for its trajectory, off the
//! async threads and stopped when its client goes away.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use super::{Columns, Jobs};
use crate::sim::{self, Flow, Observer, Spec};

impl Jobs {
    /// Runs one member of an ensemble alone (see [`crate::study::member_spec`]) off the async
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
}

/// A recorder that stops when its flag is set (a member re-run whose client went away).
pub(super) struct StoppableRecorder<'a> {
    pub recorder: sim::Recorder,
    pub stop: &'a AtomicBool,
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
