//! Sweep and tuning jobs (SPEC 6.5) on the pool: the study runs on the worker's threads,
//! its progress (member runs done of all) goes to the job's readers as ensemble progress,
//! and its result grows in the job's state point by point (evaluation by evaluation), so
//! `GET /api/jobs/{id}` shows what has finished while it runs.

use crate::sim::validate::sweep::sweep_points;
use crate::sim::{Limits, Spec};
use crate::study::design::Design;
use crate::study::sweep::{run_sweep, PointResult, SweepObserver, SweepResult};
use crate::study::tune::{run_tune, Evaluation, TuneObserver};

use super::{JobStatus, LiveJob};

/// Feeds a running study's progress into its job.
struct Progress<'a> {
    job: &'a LiveJob,
    axes: Vec<String>,
    requested_points: usize,
    /// Member runs per evaluation of a tuning run.
    members: usize,
}

impl Progress<'_> {
    fn runs(&self, done: usize, total: usize) {
        {
            let mut state = self.job.state();
            state.runs = Some((done, total));
            state.progress_version += 1;
        }
        self.job.samples.notify();
    }
}

impl SweepObserver for Progress<'_> {
    fn runs(&self, done: usize, total: usize) {
        Progress::runs(self, done, total);
    }

    fn point(&self, point: &PointResult) {
        let mut state = self.job.state();
        let mut points = match state.design.take() {
            Some(Design::Sweep(sweep)) => sweep.points,
            _ => Vec::new(),
        };
        points.push(point.clone());
        state.design = Some(Design::Sweep(SweepResult::of(
            self.axes.clone(),
            self.requested_points,
            points,
        )));
    }
}

impl TuneObserver for Progress<'_> {
    fn evaluation(&self, index: usize, _evaluation: &Evaluation, budget: usize) {
        // The validation is one more ensemble after the budget.
        Progress::runs(
            self,
            (index + 1) * self.members,
            (budget + 1) * self.members,
        );
    }
}

/// Runs the sweep or tuning study of a job; answers how it ended and its result.
pub(super) fn design_run(
    job: &LiveJob,
    spec: &Spec,
    threads: usize,
    limits: &Limits,
) -> (JobStatus, Design) {
    if spec.input.tune.is_some() {
        let progress = Progress {
            job,
            axes: Vec::new(),
            requested_points: 0,
            members: spec.member_count(),
        };
        let report = run_tune(spec, limits, threads, &progress, &job.halt);
        return (report.status.into(), Design::Tune(report.tune));
    }
    let points = sweep_points(spec, limits);
    let axes = crate::sim::validate::sweep::sweep_axes(spec);
    let progress = Progress {
        job,
        axes: axes.clone(),
        requested_points: points.len(),
        members: spec.member_count(),
    };
    let report = run_sweep(axes, &points, threads, &progress, &job.halt);
    (report.status.into(), Design::Sweep(report.sweep))
}
