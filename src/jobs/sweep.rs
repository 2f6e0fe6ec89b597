//! Tuning jobs (SPEC 6.5) on the pool: the search is sequential, so it runs whole on the
//! worker's threads (a sweep runs in chunks, `chunks::sweep`); its progress (member runs
//! done of all) goes to the job's readers as ensemble progress.

use crate::sim::{Limits, Spec};
use crate::study::design::Design;
use crate::study::tune::{run_tune, TuneObserver, TuneResult};

use super::{JobStatus, LiveJob};

/// Feeds a running tuning study's progress into its job: the member runs done of all (as
/// ensemble progress) and the study so far, which `GET` shows as `tune` and the stream
/// sends as `tune_progress` frames.
struct Progress<'a> {
    job: &'a LiveJob,
    /// Member runs per evaluation.
    members: usize,
}

impl TuneObserver for Progress<'_> {
    fn evaluation(&self, so_far: &TuneResult) {
        {
            let mut state = self.job.state();
            // The validation is one more ensemble after the budget.
            state.runs = Some((
                so_far.evaluations.len() * self.members,
                (so_far.budget + 1) * self.members,
            ));
            state.design = Some(Design::Tune(so_far.clone()));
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
