//! Convergence studies in the step size (SPEC 6.3): the spec at dt, dt/2, ..., dt/2^L with
//! the same control period and the same Brownian paths (and, with an ensemble, the same
//! members), reduced to observed orders, Richardson extrapolations and the discretisation
//! error of the spec's own dt.
//!
//! What this module decides where SPEC 6.3 is silent:
//! - The metrics of a level are means over the members (every member counts, as in an
//!   ensemble); `completed` says how many ran to t_end at that level.
//! - Every three consecutive levels give an observed order,
//!   p_k = log2(|M_k - M_{k+1}| / |M_{k+1} - M_{k+2}|) (none when the two changes differ
//!   in sign or p is not positive and finite); `observed_order` is the finest of them.
//! - Richardson extrapolation only where the order is stable: the two finest orders (four
//!   levels) exist and agree within [`ORDER_AGREEMENT`] of the larger. Then the limit is
//!   R(p) = M_L + (M_L - M_{L-1}) / (2^p - 1) with the finest order p, and its error
//!   |M_L - R(p)| + |R(p) - R(q)|, q the other order (the correction plus what the order's
//!   own wandering moves it). Otherwise the finest value stands in for the limit, with the
//!   error [`FALLBACK_SAFETY`] x max(|M_L - M_{L-1}|, |M_{L-1} - M_{L-2}|): in the
//!   asymptotic range of any order >= log2(1.5) = 0.585 the finest level's error is at most
//!   twice its last change, and the larger of the last two changes guards against a last
//!   change that a wandering order made small.
//! - `error_estimate` is (|M_0 - limit| + that error) / |limit|: a bound on the relative
//!   error of the spec's own dt under those assumptions, not the bare distance to the
//!   extrapolation.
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
    /// The observed order of every three consecutive levels, coarsest first (null where it
    /// cannot be observed): how stable the order is.
    #[serde(default)]
    pub observed_orders: BTreeMap<String, Vec<Option<f64>>>,
    /// The estimated limit of each metric as dt -> 0.
    pub extrapolated: BTreeMap<String, f64>,
    /// How each limit was estimated: Richardson only where the two finest orders agree.
    pub extrapolation: BTreeMap<String, Extrapolation>,
    /// The absolute error of each limit (the module's rule: the Richardson correction plus
    /// the spread of the orders, or twice the larger of the last two changes).
    #[serde(default)]
    pub limit_error: BTreeMap<String, f64>,
    /// (|value at the spec's dt - extrapolated| + limit_error) / |extrapolated| for each
    /// metric: the relative discretisation error of the spec's own dt.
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
    let mut observed_orders = BTreeMap::new();
    let mut extrapolated = BTreeMap::new();
    let mut extrapolation = BTreeMap::new();
    let mut limit_error = BTreeMap::new();
    let mut error_estimate = BTreeMap::new();
    for (name, _) in CONVERGENCE_METRICS {
        let values: Vec<f64> = levels.iter().map(|l| l.metrics[name]).collect();
        let limit = extrapolate(&values);
        let name = name.to_string();
        error_estimate.insert(name.clone(), limit.relative_error_at(values[0]));
        observed_order.insert(name.clone(), limit.finest_order());
        observed_orders.insert(name.clone(), limit.orders);
        extrapolated.insert(name.clone(), limit.limit);
        extrapolation.insert(name.clone(), limit.how);
        limit_error.insert(name, limit.error);
    }
    Convergence {
        levels,
        members,
        observed_order,
        observed_orders,
        extrapolated,
        extrapolation,
        limit_error,
        error_estimate,
    }
}

/// Two observed orders agree when they differ by at most this fraction of the larger.
pub const ORDER_AGREEMENT: f64 = 0.25;

/// Where no stable order is observed, the finest level's error is taken as this many times
/// the larger of its last two changes.
pub const FALLBACK_SAFETY: f64 = 2.0;

/// A quantity's limit as dt -> 0 estimated from its values at dt, dt/2, ... (the module's
/// rule), with the error of that limit.
#[derive(Debug, Clone, PartialEq)]
pub struct Limit {
    /// The observed order of every three consecutive levels, coarsest first.
    pub orders: Vec<Option<f64>>,
    /// The order Richardson used (None for the finest value).
    pub order: Option<f64>,
    pub limit: f64,
    pub how: Extrapolation,
    /// The absolute error of `limit`.
    pub error: f64,
}

impl Limit {
    /// The order of the three finest levels, as observed (whether or not it was used).
    pub fn finest_order(&self) -> Option<f64> {
        self.orders.last().copied().flatten()
    }

    /// The absolute error of a value at some level: its distance to the limit plus the
    /// limit's error.
    pub fn error_at(&self, value: f64) -> f64 {
        (value - self.limit).abs() + self.error
    }

    /// The same relative to the limit.
    pub fn relative_error_at(&self, value: f64) -> f64 {
        self.error_at(value) / self.limit.abs()
    }
}

/// The observed order of three consecutive values (each level halves dt): None when the
/// changes differ in sign or vanish, or the order is not positive and finite.
pub fn observed_order(a: f64, b: f64, c: f64) -> Option<f64> {
    let (first, second) = (a - b, b - c);
    if first * second <= 0.0 {
        return None;
    }
    let order = (first / second).abs().log2();
    (order.is_finite() && order > 0.0).then_some(order)
}

/// The limit of `values` (level 0 first, each level halving dt; at least two) by the
/// module's rule: Richardson with the finest observed order where the two finest orders
/// agree, else the finest value with [`FALLBACK_SAFETY`] times the larger of the last two
/// changes as its error.
pub fn extrapolate(values: &[f64]) -> Limit {
    let orders: Vec<Option<f64>> = values
        .windows(3)
        .map(|w| observed_order(w[0], w[1], w[2]))
        .collect();
    let last = values.len() - 1;
    let finest = values[last];
    if last == 0 {
        // One level says nothing about the step's error.
        return Limit {
            orders,
            order: None,
            limit: finest,
            how: Extrapolation::Finest,
            error: f64::INFINITY,
        };
    }
    let richardson = |p: f64| finest + (finest - values[last - 1]) / (2f64.powf(p) - 1.0);
    if let [.., Some(q), Some(p)] = orders[..] {
        if (p - q).abs() <= ORDER_AGREEMENT * p.max(q) {
            let limit = richardson(p);
            let error = (finest - limit).abs() + (limit - richardson(q)).abs();
            return Limit {
                orders,
                order: Some(p),
                limit,
                how: Extrapolation::Richardson,
                error,
            };
        }
    }
    let change = |k: usize| (values[k] - values[k - 1]).abs();
    let largest = if last >= 2 {
        change(last).max(change(last - 1))
    } else {
        change(last)
    };
    Limit {
        orders,
        order: None,
        limit: finest,
        how: Extrapolation::Finest,
        error: FALLBACK_SAFETY * largest,
    }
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
        // The estimate bounds the true error at dt, and by little where the order is clean.
        let true_error = ((at_dt - exact) / exact).abs();
        let estimate = study.error_of("output_index").unwrap();
        assert!(
            estimate >= true_error && estimate < 1.15 * true_error,
            "{estimate} vs {true_error}"
        );
        assert_eq!(study.observed_orders["output_index"].len(), 3);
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
    /// rounding), for several p; non-monotone or two-level data fall back to the finest
    /// with twice the larger of the last two changes as the limit's error.
    #[test]
    fn richardson_recovers_a_power_law_limit() {
        for p in [0.5, 1.0, 2.0, 4.0] {
            let values: Vec<f64> = (0..5)
                .map(|level| 3.0 + 0.7 * (0.1 / f64::from(1 << level)).powf(p))
                .collect();
            let limit = extrapolate(&values);
            assert_eq!(limit.how, Extrapolation::Richardson);
            assert!((limit.order.unwrap() - p).abs() < 1e-6, "{limit:?} vs {p}");
            assert!((limit.limit - 3.0).abs() < 1e-12, "{limit:?}");
            // The error is the Richardson correction (the orders agree to rounding).
            let correction = (values[4] - 3.0).abs();
            assert!((limit.error / correction - 1.0).abs() < 1e-6, "{limit:?}");
        }
        let limit = extrapolate(&[1.0, 2.0, 1.5]);
        assert_eq!(
            (limit.order, limit.limit, limit.how, limit.error),
            (None, 1.5, Extrapolation::Finest, 2.0)
        );
        assert_eq!(limit.orders, vec![None]);
        let limit = extrapolate(&[1.0, 1.2]);
        assert_eq!((limit.order, limit.how), (None, Extrapolation::Finest));
        assert!((limit.error - 0.4).abs() < 1e-12);
        // Three levels give one order: never Richardson, whatever it is.
        let limit = extrapolate(&[2.48, 2.12, 2.03]);
        assert_eq!(limit.how, Extrapolation::Finest);
        assert!((limit.finest_order().unwrap() - 2.0).abs() < 1e-9);
        assert!((limit.error - 0.72).abs() < 1e-12);
    }

    /// M(h) = c + a h^p + b h^q at h = h0 / 2^k: the observed order drifts from q towards p
    /// (or changes sign with it), and the limit's error covers c, at every number of levels
    /// from 3 to 6 and three starting steps; the error of the coarsest value covers its
    /// true error. Where the order settles (four or more levels, p and q close in effect),
    /// Richardson is used and the bound at dt is within 25 % of the true error.
    #[test]
    fn the_limit_error_covers_two_term_sequences() {
        let cases = [
            (1.0, 1.0, 10.0, 2.0),
            (1.0, 1.0, -10.0, 2.0),
            (1.0, 2.0, 5.0, 3.0),
            (-1.0, 1.0, 3.0, 1.5),
            (1.0, 1.0, -5.0, 2.0),
            (1.0, 2.0, -20.0, 4.0),
            (0.1, 1.0, 1.0, 2.0),
        ];
        let c = 2.0;
        let mut richardson = 0;
        for (a, p, b, q) in cases {
            for h0 in [0.05, 0.1, 0.2] {
                for levels in 3..=6 {
                    let values: Vec<f64> = (0..levels)
                        .map(|k| {
                            let h: f64 = h0 / f64::from(1 << k);
                            c + a * h.powf(p) + b * h.powf(q)
                        })
                        .collect();
                    let limit = extrapolate(&values);
                    let what = format!("{a} h^{p} + {b} h^{q}, h0 = {h0}, {levels} levels");
                    assert!((limit.limit - c).abs() <= limit.error, "{what}: {limit:?}");
                    let true_error = (values[0] - c).abs();
                    assert!(limit.error_at(values[0]) >= true_error, "{what}: {limit:?}");
                    if limit.how == Extrapolation::Richardson {
                        richardson += 1;
                        assert!(
                            limit.error_at(values[0]) <= 1.25 * true_error,
                            "{what}: {limit:?}"
                        );
                    }
                }
            }
        }
        assert!(richardson > 20, "{richardson}");
    }

    /// A sequence whose observed order wanders, M_k = 2 + h_k (1 + A w_k) with w_k = (-1)^k
    /// or sin(2k): the orders disagree, so no Richardson, and the finest value's error covers
    /// the true limit 2. Richardson with the finest observed order alone (the rule this one
    /// replaced: that order, and |M_L - R| as the limit's error) does not cover it.
    #[test]
    fn a_wandering_order_falls_back_to_an_error_that_holds() {
        let mut old_rule_missed = 0;
        for amplitude in [0.1, 0.3, 0.5] {
            let wobbles: [fn(i32) -> f64; 2] = [
                |k| f64::from(1 - 2 * (k % 2)),
                |k| (2.0 * f64::from(k)).sin(),
            ];
            for wobble in wobbles {
                let values: Vec<f64> = (0..5)
                    .map(|k| {
                        let h = 0.1 / f64::from(1 << k);
                        2.0 + h * (1.0 + amplitude * wobble(k))
                    })
                    .collect();
                let limit = extrapolate(&values);
                assert_eq!(limit.how, Extrapolation::Finest, "{amplitude}: {limit:?}");
                assert!((limit.limit - 2.0).abs() <= limit.error, "{limit:?}");
                assert!(limit.error_at(values[0]) >= (values[0] - 2.0).abs());
                if let Some(p) = limit.finest_order() {
                    let (finest, previous) = (values[4], values[3]);
                    let old = finest + (finest - previous) / (2f64.powf(p) - 1.0);
                    if (old - 2.0).abs() > (finest - old).abs() {
                        old_rule_missed += 1;
                    }
                }
            }
        }
        assert!(old_rule_missed >= 2, "{old_rule_missed}");
    }

    /// The errors against the model itself: Example 1 over 5 s, (a) noise-free with the law
    /// in the right-hand side (rk4, dt = 2 ms and 3 halvings), (b) the sampled-data preset
    /// with its noise on 4 paths (dt = 1 ms and 2 halvings). A run four times finer than
    /// the finest level, on the same Brownian paths (SPEC 6.1), lies within the limit's
    /// error of the limit, and the error stated for dt covers the distance of dt's value
    /// from it, for both indices.
    #[test]
    fn the_stated_errors_cover_a_run_four_times_finer() {
        let cases = [
            (
                serde_json::json!({"noise": {"intensity": 0.0},
                    "sim": {"t_end": 5.0, "dt": 0.002, "control_dt": 0.0, "scheme": "rk4"}}),
                3,
            ),
            (
                serde_json::json!({"sim": {"t_end": 5.0},
                    "ensemble": {"runs": 4, "seed": 2025}}),
                2,
            ),
        ];
        for (overrides, levels) in cases {
            let body = serde_json::json!({"preset": "example1", "overrides": overrides});
            let (spec, _) = sim::prepare(&body, &sim::Limits::default()).unwrap();
            let cancel = AtomicBool::new(false);
            let study = run_convergence(&spec, levels, 2, &cancel, &|_, _| {})
                .convergence
                .unwrap();
            let finer = run_convergence(&spec.at_level(levels + 2), 0, 2, &cancel, &|_, _| {})
                .convergence
                .unwrap();
            for name in ["output_index", "control_effort_index"] {
                let truth = finer.levels[0].metrics[name];
                let limit = study.extrapolated[name];
                let error = study.limit_error[name];
                let what = format!("{overrides}: {name}: {study:?}");
                assert!((truth - limit).abs() <= error, "{truth}: {what}");
                let at_dt = study.levels[0].metrics[name];
                assert!(
                    (at_dt - truth).abs() <= study.error_estimate[name] * limit.abs(),
                    "{truth}: {what}"
                );
            }
        }
    }
}
