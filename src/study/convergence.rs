//! Convergence studies in the step size (SPEC 6.3): the spec at dt, dt/2, ..., dt/2^L with
//! the same control period and the same Brownian paths (and, with an ensemble, the same
//! members), reduced to observed orders, Richardson extrapolations and the discretisation
//! error of the spec's own dt.
//!
//! What this module decides where SPEC 6.3 is silent:
//! - The metrics of a level are means over the members (every member counts, as in an
//!   ensemble); `completed` says how many ran to t_end at that level.
//! - The observed order of a metric comes from its three finest levels,
//!   p = log2(|M_{L-2} - M_{L-1}| / |M_{L-1} - M_L|). When it cannot be observed (two
//!   levels only, a difference of zero, or p not positive and finite) the finest value
//!   stands in for the limit, and `extrapolation` says `finest` instead of `richardson`.
//! - The strong error of a level is the RMS over the members that completed at both that
//!   level and the finest of the Euclidean distance between their final states.

use std::collections::BTreeMap;
use std::sync::atomic::{AtomicBool, Ordering};

use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

use crate::sim::{self, Spec, Status, Summary};

/// Reads one metric from a run's summary.
type Reader = fn(&Summary) -> f64;

/// The metrics a convergence study follows, by their summary names.
pub const CONVERGENCE_METRICS: [(&str, Reader); 5] = [
    ("output_index", |s| s.output_index),
    ("control_effort_index", |s| s.control_effort_index),
    ("ise", |s| s.ise),
    ("iae", |s| s.iae),
    ("max_blf", |s| s.max_blf),
];

/// One step size of a study.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct ConvergenceLevel {
    /// Integration step [s] of this level: the spec's dt / 2^level.
    pub dt: f64,
    /// Integration steps of a full run at this level.
    pub steps: u64,
    /// Mean of each metric over the members at this level.
    pub metrics: BTreeMap<String, f64>,
    /// RMS over members of |x(t_end) - x_finest(t_end)|; null at the finest level (or when
    /// no member completed at both levels).
    pub strong_error: Option<f64>,
    /// Members that ran to t_end at this level.
    pub completed: usize,
}

/// How a metric's limit as dt -> 0 was estimated.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum Extrapolation {
    /// Richardson extrapolation with the observed order.
    Richardson,
    /// The finest level's value (the order could not be observed).
    Finest,
}

/// The result of a convergence study (SPEC 6.3).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct Convergence {
    /// The levels from the spec's dt (level 0) to the finest.
    pub levels: Vec<ConvergenceLevel>,
    /// Members run at every level (1 without an ensemble).
    pub members: usize,
    /// Observed order of each metric from the three finest levels (null when it cannot be
    /// observed).
    pub observed_order: BTreeMap<String, Option<f64>>,
    /// The estimated limit of each metric as dt -> 0.
    pub extrapolated: BTreeMap<String, f64>,
    /// How each limit was estimated.
    pub extrapolation: BTreeMap<String, Extrapolation>,
    /// |value at the spec's dt - extrapolated| / |extrapolated| for each metric: the
    /// relative discretisation error of the spec's own dt.
    pub error_estimate: BTreeMap<String, f64>,
}

impl Convergence {
    /// The relative discretisation error of `metric` at the spec's dt, if it was followed.
    pub fn error_of(&self, metric: &str) -> Option<f64> {
        self.error_estimate.get(metric).copied()
    }
}

/// What one member produced at one level: its status, the values of
/// [`CONVERGENCE_METRICS`] and its final state.
#[derive(Debug, Clone)]
pub struct Run {
    status: Status,
    metrics: [f64; CONVERGENCE_METRICS.len()],
    final_state: Vec<f64>,
}

/// The end of a study: `completed`, or `cancelled` with no result.
#[derive(Debug, Clone)]
pub struct ConvergenceReport {
    pub status: Status,
    pub convergence: Option<Convergence>,
}

/// The plan of a convergence study (SPEC 6.7): one item per (member, level) run, the
/// finest levels first so that long runs start early.
pub struct ConvergencePlan {
    specs: Vec<Spec>,
    seeds: Vec<u64>,
    /// (member, level) of each item.
    order: Vec<(usize, usize)>,
}

impl ConvergencePlan {
    /// The plan of `spec` at its `levels` halvings of dt.
    pub fn new(spec: &Spec, levels: u32) -> ConvergencePlan {
        let members = spec.input.ensemble.as_ref().map_or(1, |e| e.runs);
        let specs: Vec<Spec> = (0..=levels).map(|level| spec.at_level(level)).collect();
        let seeds = (0..members)
            .map(|k| match &spec.input.ensemble {
                Some(e) => sim::member_seed(e.seed, k as u64),
                None => spec.seed,
            })
            .collect();
        let order = (0..specs.len())
            .rev()
            .flat_map(|level| (0..members).map(move |member| (member, level)))
            .collect();
        ConvergencePlan {
            specs,
            seeds,
            order,
        }
    }

    /// The study's result from the runs of every item (None for an item that did not run:
    /// a partial study has no finest level to compare with, and gives none).
    pub fn reduce(&self, results: &[Option<Run>]) -> Option<Convergence> {
        let members = self.seeds.len();
        let mut runs: Vec<Vec<Option<Run>>> = vec![vec![None; members]; self.specs.len()];
        for (&(member, level), run) in self.order.iter().zip(results) {
            runs[level][member] = Some(run.clone()?);
        }
        let runs: Vec<Vec<Run>> = runs
            .into_iter()
            .map(|level| level.into_iter().collect::<Option<Vec<Run>>>())
            .collect::<Option<_>>()?;
        Some(reduce(&self.specs, &runs))
    }
}

impl super::plan::Plan for ConvergencePlan {
    type Item = Run;

    fn items(&self) -> usize {
        self.order.len()
    }

    fn run_item(&self, index: usize, cancel: &AtomicBool) -> Option<Run> {
        let (member, level) = self.order[index];
        let alone = self.specs[level].with_seed(self.seeds[member]);
        let mut stop = |_: &[f64]| {
            if cancel.load(Ordering::Relaxed) {
                sim::Flow::Stop
            } else {
                sim::Flow::Continue
            }
        };
        let outcome = sim::simulate(&alone, &mut stop);
        if outcome.status == Status::Cancelled {
            return None;
        }
        Some(Run {
            status: outcome.status,
            metrics: CONVERGENCE_METRICS.map(|(_, read)| read(&outcome.summary)),
            final_state: outcome.final_state,
        })
    }

    fn encode(&self, run: &Run, out: &mut super::plan::Writer) {
        out.status(run.status);
        out.f64s(&run.metrics);
        out.f64s(&run.final_state);
    }

    fn decode(&self, input: &mut super::plan::Reader<'_>) -> Option<Run> {
        Some(Run {
            status: input.status()?,
            metrics: input.f64s()?.try_into().ok()?,
            final_state: input.f64s()?,
        })
    }
}

/// Runs the convergence study of `spec` (its `convergence.levels`, or `levels` when given)
/// on `threads` threads. `progress(done, total)` is told of the member-level runs done, as
/// a study's progress is ([`super::plan::Progress`]); setting `cancel` stops the study (its
/// result is then `cancelled`, without statistics: a partial study has no finest level to
/// compare with).
pub fn run_convergence(
    spec: &Spec,
    levels: u32,
    threads: usize,
    cancel: &AtomicBool,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> ConvergenceReport {
    convergence_on(
        &super::plan::InProcess { threads, cancel },
        &ConvergencePlan::new(spec, levels),
        progress,
    )
}

/// [`run_convergence`] on any executor (the service runs studies in chunks).
pub fn convergence_on<E: super::plan::Executor>(
    executor: &E,
    plan: &ConvergencePlan,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> ConvergenceReport {
    use super::plan::Plan;
    let total = plan.items();
    let ran = executor.execute(plan, &|_, done| progress(done, total));
    let convergence = ran.complete.then(|| plan.reduce(&ran.results)).flatten();
    ConvergenceReport {
        status: if convergence.is_some() {
            Status::Completed
        } else {
            Status::Cancelled
        },
        convergence,
    }
}

/// Reduces the runs of every level (`runs[level][member]`) to the study's result.
fn reduce(specs: &[Spec], runs: &[Vec<Run>]) -> Convergence {
    let finest = runs.len() - 1;
    let members = runs[0].len();
    let levels: Vec<ConvergenceLevel> = runs
        .iter()
        .zip(specs)
        .enumerate()
        .map(|(level, (level_runs, spec))| {
            let metrics = CONVERGENCE_METRICS
                .iter()
                .enumerate()
                .map(|(m, (name, _))| {
                    let mean =
                        level_runs.iter().map(|r| r.metrics[m]).sum::<f64>() / members as f64;
                    (name.to_string(), mean)
                })
                .collect();
            let strong_error = (level != finest)
                .then(|| {
                    let squares: Vec<f64> = level_runs
                        .iter()
                        .zip(&runs[finest])
                        .filter(|(a, b)| {
                            a.status == Status::Completed && b.status == Status::Completed
                        })
                        .map(|(a, b)| {
                            a.final_state
                                .iter()
                                .zip(&b.final_state)
                                .map(|(p, q)| (p - q) * (p - q))
                                .sum::<f64>()
                        })
                        .collect();
                    (!squares.is_empty())
                        .then(|| (squares.iter().sum::<f64>() / squares.len() as f64).sqrt())
                })
                .flatten();
            ConvergenceLevel {
                dt: spec.dt,
                steps: spec.steps,
                metrics,
                strong_error,
                completed: level_runs
                    .iter()
                    .filter(|r| r.status == Status::Completed)
                    .count(),
            }
        })
        .collect();
    let mut observed_order = BTreeMap::new();
    let mut extrapolated = BTreeMap::new();
    let mut extrapolation = BTreeMap::new();
    let mut error_estimate = BTreeMap::new();
    for (name, _) in CONVERGENCE_METRICS {
        let values: Vec<f64> = levels.iter().map(|l| l.metrics[name]).collect();
        let (order, limit, how) = extrapolate(&values);
        let error = ((values[0] - limit) / limit).abs();
        observed_order.insert(name.to_string(), order);
        extrapolated.insert(name.to_string(), limit);
        extrapolation.insert(name.to_string(), how);
        error_estimate.insert(name.to_string(), error);
    }
    Convergence {
        levels,
        members,
        observed_order,
        extrapolated,
        extrapolation,
        error_estimate,
    }
}

/// The observed order from the three finest values (each level halves dt) and the
/// Richardson extrapolation M_L + (M_L - M_{L-1}) / (2^p - 1); the finest value when the
/// order cannot be observed.
pub fn extrapolate(values: &[f64]) -> (Option<f64>, f64, Extrapolation) {
    let last = values.len() - 1;
    let finest = values[last];
    if values.len() < 3 {
        return (None, finest, Extrapolation::Finest);
    }
    let (a, b, c) = (values[last - 2], values[last - 1], values[last]);
    let order = ((a - b) / (b - c)).abs().log2();
    if !(order.is_finite() && order > 0.0) || (a - b) * (b - c) < 0.0 {
        return (None, finest, Extrapolation::Finest);
    }
    let limit = c + (c - b) / (2f64.powf(order) - 1.0);
    (Some(order), limit, Extrapolation::Richardson)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Euler–Maruyama on dx = -x dt from x(0) = 1 without noise: the output index is
    /// sum_k x(t_k)^2 over samples at 0, 0.1, ..., 1, exactly sum_k exp(-0.2 k). The study
    /// observes order 1, its Richardson limit is far closer to the exact sum than the
    /// spec's dt is, and its error estimate is the true error at dt to within 5 %.
    #[test]
    fn a_study_of_exponential_decay_finds_order_one_and_the_exact_limit() {
        let document = serde_json::json!({
            "plant": {"model": "custom", "drift": ["-x1 + 0*u"], "diffusion": ["0"]},
            "reference": {"sines": []},
            "controller": {"lambda": [1.0], "sigma": [0.0], "gamma": [1.0], "kb": [1e3],
                "networks": [{"inputs": ["x1"], "width": 1.0,
                              "grid": {"lo": 0.0, "hi": 0.0, "per_axis": 1}}]},
            "noise": {"intensity": 0.0},
            "sim": {"t_end": 1.0, "dt": 0.01, "sample_dt": 0.1, "x0": [1.0],
                    "scheme": "euler_maruyama"},
            "convergence": {"levels": 4}
        });
        let input = sim::parse_document(&document).unwrap();
        let spec = sim::validate(input, &sim::Limits::default()).unwrap();
        let cancel = AtomicBool::new(false);
        // Progress only grows, and its last report counts every run.
        let seen = std::sync::Mutex::new(Vec::new());
        let report = run_convergence(&spec, 4, 2, &cancel, &|done, total| {
            assert_eq!(total, 5);
            seen.lock().unwrap().push(done);
        });
        let seen = seen.into_inner().unwrap();
        assert!(seen.windows(2).all(|w| w[0] <= w[1]), "{seen:?}");
        assert_eq!(seen.last(), Some(&5), "{seen:?}");
        let study = report.convergence.unwrap();
        let exact: f64 = (0..=10).map(|k| (-0.2 * k as f64).exp()).sum();
        let order = study.observed_order["output_index"].unwrap();
        assert!((order - 1.0).abs() < 0.05, "{order}");
        let limit = study.extrapolated["output_index"];
        let at_dt = study.levels[0].metrics["output_index"];
        assert!(
            (limit - exact).abs() < 0.02 * (at_dt - exact).abs(),
            "{limit} vs {exact}"
        );
        let true_error = ((at_dt - exact) / exact).abs();
        let estimate = study.error_of("output_index").unwrap();
        assert!(
            (estimate / true_error - 1.0).abs() < 0.05,
            "{estimate} vs {true_error}"
        );
        assert_eq!(study.levels[4].dt, 0.01 / 16.0);
        assert_eq!(study.levels[4].steps, 1600);
        // Without noise every level ends at the same state to O(dt): strong errors shrink.
        let strong: Vec<f64> = study.levels[..4]
            .iter()
            .map(|l| l.strong_error.unwrap())
            .collect();
        assert!(strong.windows(2).all(|w| w[1] < w[0]), "{strong:?}");
    }

    /// On M(h) = M* + C h^p the observed order is p and Richardson recovers M* exactly (to
    /// rounding), for several p; non-monotone or two-level data fall back to the finest.
    #[test]
    fn richardson_recovers_a_power_law_limit() {
        for p in [0.5, 1.0, 2.0, 4.0] {
            let values: Vec<f64> = (0..5)
                .map(|level| 3.0 + 0.7 * (0.1 / f64::from(1 << level)).powf(p))
                .collect();
            let (order, limit, how) = extrapolate(&values);
            assert_eq!(how, Extrapolation::Richardson);
            assert!((order.unwrap() - p).abs() < 1e-6, "{order:?} vs {p}");
            assert!((limit - 3.0).abs() < 1e-12, "{limit}");
        }
        let (order, limit, how) = extrapolate(&[1.0, 2.0, 1.5]);
        assert_eq!((order, limit, how), (None, 1.5, Extrapolation::Finest));
        let (order, _, how) = extrapolate(&[1.0, 1.2]);
        assert_eq!((order, how), (None, Extrapolation::Finest));
    }
}
