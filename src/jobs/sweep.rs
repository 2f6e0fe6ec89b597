//! Tuning jobs (SPEC 6.5) on the pool: the search is sequential, so it runs whole on the
//! worker's threads (a sweep runs in chunks, `chunks::sweep`); its progress (member runs
//! done of all) goes to the job's readers as ensemble progress.

use crate::sim::{Limits, Spec};
use crate::study::design::Design;
use crate::study::tune::{run_tune, Evaluation, TuneObserver};

use super::{JobStatus, LiveJob};

/// Feeds a running tuning study's progress into its job.
struct Progress<'a> {
    job: &'a LiveJob,
    /// Member runs per evaluation.
    members: usize,
}

impl TuneObserver for Progress<'_> {
    fn evaluation(&self, index: usize, _evaluation: &Evaluation, budget: usize) {
        {
            let mut state = self.job.state();
            // The validation is one more ensemble after the budget.
            state.runs = Some(((index + 1) * self.members, (budget + 1) * self.members));
            state.progress_version += 1;
        }
        self.job.samples.notify();
    }
}

/// Runs the tuning study of a job; answers how it ended and its result.
pub(super) fn tune_run(
    job: &LiveJob,
    spec: &Spec,
    threads: usize,
    limits: &Limits,
) -> (JobStatus, Design) {
    let progress = Progress {
        job,
        members: spec.member_count(),
    };
    let report = run_tune(spec, limits, threads, &progress, &job.halt);
    (report.status.into(), Design::Tune(report.tune))
}
