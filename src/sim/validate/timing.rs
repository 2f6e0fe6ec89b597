//! Checks of how a run is stepped and repeated: the noise intensity (SPEC 2.1), the time
//! grid t_k = k dt with its samples and x(0) (SPEC 2.5), and the ensemble (SPEC 5.5).

use crate::sim::spec::{EnsembleInput, NoiseInput, Scheme, SimInput, SpecInput};

use super::{short, Checker, Limits};

/// The step counts that time stepping compiled: zero steps and every step when t_end, dt
/// or sample_dt are unusable (a problem is reported then). Under `dopri5` (SPEC 6.2) the
/// steps are the sample intervals and every point is a sample: its own steps are chosen
/// as it runs.
#[derive(Debug, Clone, Copy)]
pub(super) struct Stepping {
    /// N = round(t_end / dt).
    pub(super) steps: u64,
    /// Record a sample every this many steps, round(sample_dt / dt).
    pub(super) sample_every: u64,
}

/// Checks the noise: the Brownian increments are scaled by an intensity >= 0.
pub(super) fn check_noise(input: &NoiseInput, c: &mut Checker) {
    c.non_negative("noise.intensity", input.intensity);
}

/// Checks t_end, dt, sample_dt (a whole multiple of dt), the settling band and x(0), and
/// the step and sample limits (SPEC 2.5, 2.7).
pub(super) fn check_stepping(
    input: &SimInput,
    n: usize,
    limits: &Limits,
    c: &mut Checker,
) -> Stepping {
    let s = input;
    c.positive("sim.t_end", s.t_end);
    c.positive("sim.dt", s.dt);
    c.positive("sim.settling_band", s.settling_band);
    let mut steps = 0u64;
    let mut sample_every = 1u64;
    if s.t_end.is_finite() && s.dt.is_finite() && s.t_end > 0.0 && s.dt > 0.0 {
        let ratio = s.t_end / s.dt;
        if s.dt > s.t_end {
            c.fail(
                "sim.dt",
                format!("must be <= t_end = {} (got {})", s.t_end, s.dt),
            );
        } else if ratio > limits.max_steps as f64 {
            c.over_limit(
                "sim.dt",
                format!(
                    "step limit: at most {} steps per run (t_end / dt = {ratio:.0})",
                    limits.max_steps
                ),
            );
        } else {
            steps = ratio.round() as u64;
        }
        if c.finite("sim.sample_dt", s.sample_dt) && s.scheme == Scheme::Dopri5 {
            // Step-size control (SPEC 6.2): dt is the largest step, and the samples come
            // from the dense output: sample_dt need not be a multiple of dt. The run's
            // nominal grid is the sample grid, one sample a point.
            if s.sample_dt <= 0.0 {
                c.fail(
                    "sim.sample_dt",
                    format!("must be > 0 (got {})", s.sample_dt),
                );
            } else if ratio <= limits.max_steps as f64 {
                let intervals = s.t_end / s.sample_dt;
                if intervals.round() < 1.0
                    || (intervals - intervals.round()).abs() > 1e-9 * intervals
                {
                    c.fail(
                        "sim.sample_dt",
                        format!(
                            "must divide t_end = {} (t_end / sample_dt = {}): the last sample is at t_end",
                            short(s.t_end),
                            short(intervals)
                        ),
                    );
                } else {
                    steps = intervals.round() as u64;
                    sample_every = 1;
                    check_sample_grid(s, steps, sample_every, limits, c);
                }
            }
        } else if c.finite("sim.sample_dt", s.sample_dt) {
            let every = s.sample_dt / s.dt;
            if s.sample_dt <= 0.0 {
                c.fail(
                    "sim.sample_dt",
                    format!("must be > 0 (got {})", s.sample_dt),
                );
            } else if every.round() < 1.0 || (every - every.round()).abs() > 1e-9 * every {
                c.fail(
                    "sim.sample_dt",
                    format!(
                        "must be a whole multiple of dt = {} (got {}, {} steps)",
                        short(s.dt),
                        short(s.sample_dt),
                        short(every)
                    ),
                );
            } else {
                sample_every = every.round() as u64;
                if steps > 0 {
                    check_sample_grid(s, steps, sample_every, limits, c);
                }
            }
        }
    }
    if c.length("sim.x0", &s.x0, n) {
        c.each_finite("sim.x0", &s.x0);
    }
    Stepping {
        steps,
        sample_every,
    }
}

/// The samples are at t = 0, sample_dt, ..., t_end, t_end included (SPEC 2.6): sample_dt
/// is at most t_end and divides it, and their number is within the sample limit.
fn check_sample_grid(
    s: &SimInput,
    steps: u64,
    sample_every: u64,
    limits: &Limits,
    c: &mut Checker,
) {
    if sample_every > steps {
        c.fail(
            "sim.sample_dt",
            format!(
                "must be <= t_end = {} (got {}): the samples are at 0, sample_dt, ..., t_end",
                short(s.t_end),
                short(s.sample_dt)
            ),
        );
    } else if !steps.is_multiple_of(sample_every) {
        c.fail(
            "sim.sample_dt",
            format!(
                "must divide t_end = {} (t_end / sample_dt = {}): the last sample is at t_end",
                short(s.t_end),
                short(steps as f64 / sample_every as f64)
            ),
        );
    }
    c.count_within(
        "sim.sample_dt",
        "sample limit",
        "samples per run",
        Some(steps / sample_every + 1),
        limits.max_samples,
        "t_end / sample_dt + 1",
    );
}

/// Checks the ensemble size: at least one run, at most the service limit. The variants of
/// a comparison are checked as whole specs, by [`super::variants::check_variants`].
pub(super) fn check_ensemble(input: Option<&EnsembleInput>, limits: &Limits, c: &mut Checker) {
    if let Some(e) = input {
        if e.runs == 0 {
            c.fail("ensemble.runs", "must be >= 1");
        } else if e.runs > limits.max_runs {
            c.over_limit(
                "ensemble.runs",
                format!(
                    "ensemble limit: at most {} runs (got {})",
                    limits.max_runs, e.runs
                ),
            );
        }
    }
}

/// The cost and the stored size of a job (SPEC 2.7), with checked arithmetic: the cost of
/// [`super::cost`] within `max_job_steps` (a sweep or a tune checks its own total once its
/// points are known), and a single run's trajectory, samples x columns x 8 bytes, within
/// `max_job_bytes`.
pub(super) fn check_job_size(
    input: &SpecInput,
    n: usize,
    stepping: &Stepping,
    limits: &Limits,
    c: &mut Checker,
) {
    if stepping.steps == 0 {
        return;
    }
    let cost = super::cost::RunCost::of_input(input, stepping.steps);
    let path = if input.ensemble.is_some() {
        "ensemble.runs"
    } else if input.compare.is_some() {
        "compare"
    } else {
        "sim.dt"
    };
    c.count_within(
        path,
        "job cost limit",
        "member-steps per job (raise it with `backstep serve --max-job-steps` or BACKSTEP_MAX_JOB_STEPS)",
        cost.and_then(|cost| cost.total()),
        limits.max_job_steps,
        &cost.map_or_else(
            || "the levels' step factor".to_string(),
            |cost| cost.spelled(),
        ),
    );
    let study = input.ensemble.is_some() || input.compare.is_some() || input.convergence.is_some();
    if !study && n > 0 {
        let columns = crate::sim::column_names(n).len() as u64;
        let samples = stepping.steps / stepping.sample_every.max(1) + 1;
        c.count_within(
            "sim.sample_dt",
            "stored size limit",
            "bytes per job (raise it with `backstep serve --max-job-bytes` or BACKSTEP_MAX_JOB_BYTES)",
            samples.checked_mul(columns).and_then(|v| v.checked_mul(8)),
            limits.max_job_bytes,
            &format!("samples x columns x 8 = {samples} x {columns} x 8"),
        );
    }
}
