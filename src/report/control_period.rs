//! The control period of `backstep reproduce`: the paper states none, the presets take
//! Tc = 1 ms (SPEC 4.7, 6.1), and the indices depend on it. For each example both laws run at
//! Tc = 2, 1, 0.5 and 0.25 ms as the variants of one study on the same paired paths: every Tc
//! is integrated by rk4 at the finest period's step dt = 0.25 ms on a Brownian path drawn on
//! 2 ms intervals (`sim.path_dt`), so every variant sees the same increments. The two laws are
//! compared at each Tc and each law against itself at Tc = 1 ms, each difference with its
//! interval, its size and the smallest difference its paths resolve; the barrier-crossing
//! probability of the finite-time law is compared across Tc with McNemar's test, path by
//! path, since the paths are shared.

use std::fmt::Write as _;

use serde::Serialize;
use serde_json::{json, Value};

use super::effect::Size;
use super::{
    prepare, run_study, significant, with_interval, Example, Index, ReportError, ReproduceArgs,
    BASELINE,
};
use crate::sim::{self, Status};
use crate::study::{DifferenceSummary, MetricSummary, Statistics};

/// The control periods compared [s], the preset's (1 ms) second.
pub(super) const PERIODS: [f64; 4] = [0.002, 0.001, 0.0005, 0.00025];
/// Index in [`PERIODS`] of the presets' period, which the others are tested against.
const PRESET_PERIOD: usize = 1;
/// The integration step of every period: the finest one.
const STEP: f64 = 0.00025;
/// The Brownian path's interval at every period: the coarsest period, which every period's
/// control instants and steps divide (SPEC 6.1).
const PATH: f64 = 0.002;

/// z_0.975 + z_0.8, for the resolution of McNemar's test (a normal approximation).
const RESOLVING_Z: f64 = 1.959_963_985 + 0.841_621_234;

/// The exact two-sided McNemar test on a paired 2 x 2 table: of the `b + c` discordant
/// pairs, `b` had the event only in the first condition and `c` only in the second. Under
/// the null each discordant pair falls either way with probability 1/2, so the p-value is
/// min(1, 2 P(Bin(b + c, 1/2) <= min(b, c))); 1 without discordant pairs. Exact for every
/// count (the terms are summed in logarithms, so large counts do not underflow).
pub(super) fn mcnemar_exact(b: usize, c: usize) -> f64 {
    let n = b + c;
    if n == 0 {
        return 1.0;
    }
    let ln_half_n = n as f64 * 0.5f64.ln();
    // ln C(n, i) by the recurrence C(n, i + 1) = C(n, i) (n - i) / (i + 1).
    let mut ln_choose = 0.0f64;
    let mut tail = 0.0;
    for i in 0..=b.min(c) {
        tail += (ln_choose + ln_half_n).exp();
        ln_choose += ((n - i) as f64).ln() - ((i + 1) as f64).ln();
    }
    (2.0 * tail).min(1.0)
}

/// The smallest difference of two paired proportions that McNemar's test on `n` pairs with
/// `discordant` discordant pairs resolves (5 % two-sided, 80 % power): (z_0.975 + z_0.8)
/// sqrt(psi / n) with psi = discordant / n, the discordant share (Connor's approximation with
/// the difference small beside psi). NaN without pairs.
pub(super) fn mcnemar_resolution(discordant: usize, n: usize) -> f64 {
    if n == 0 {
        return f64::NAN;
    }
    RESOLVING_Z * (discordant as f64).sqrt() / n as f64
}

/// The variant names of period `k`: the finite-time law's and beta = 1's.
fn names(k: usize) -> (String, String) {
    if k == PRESET_PERIOD {
        (sim::BASE.to_string(), BASELINE.to_string())
    } else {
        let ms = super::ms(PERIODS[k]);
        (format!("tc-{ms}"), format!("{BASELINE}-tc-{ms}"))
    }
}

/// The variants of the study: every period but the preset's (the base and `beta1`) as a
/// finite-time and a beta = 1 variant.
fn variants() -> Vec<Value> {
    let mut compare = Vec::new();
    for (k, &control_dt) in PERIODS.iter().enumerate() {
        let (finite, baseline) = names(k);
        if k != PRESET_PERIOD {
            compare.push(json!({"name": finite, "overrides": {"sim": {"control_dt": control_dt}}}));
        }
        let mut overrides = json!({"controller": {"beta": 1.0}});
        if k != PRESET_PERIOD {
            overrides["sim"] = json!({"control_dt": control_dt});
        }
        compare.push(json!({"name": baseline, "overrides": overrides}));
    }
    compare
}

/// One period: its Tc and which paths the finite-time law crossed a barrier on.
#[derive(Debug, Clone, Serialize)]
struct Period {
    control_dt: f64,
    /// Whether the finite-time law crossed a barrier by the horizon, path by path.
    crossed: Vec<bool>,
}

/// What the study found for one example.
#[derive(Debug, Clone, Serialize)]
pub(super) struct ControlPeriod {
    runs: usize,
    crossing_runs: usize,
    horizon: f64,
    intensity: f64,
    /// Both laws at every period, paired (variants named by [`names`]).
    statistics: Statistics,
    periods: Vec<Period>,
}

/// McNemar's table of period `k` against the preset's period.
#[derive(Debug, Clone, Copy)]
struct Discordance {
    /// Crossed at this period only.
    here_only: usize,
    /// Crossed at the preset's period only.
    preset_only: usize,
    p: f64,
}

/// A paired difference a minus b with its summary (negated when the study holds b minus a).
fn negated(d: &DifferenceSummary) -> DifferenceSummary {
    DifferenceSummary {
        ci95: d.ci95.map(|[lo, hi]| [-hi, -lo]),
        mean: d.mean.map(|m| -m),
        n: d.n,
        sd: d.sd,
    }
}

impl ControlPeriod {
    pub(super) fn run(
        example: &Example,
        args: &ReproduceArgs,
        threads: usize,
    ) -> Result<ControlPeriod, ReportError> {
        let preset = example.preset;
        let spec = prepare(
            preset,
            &json!({
                "sim": {"dt": STEP, "control_dt": PERIODS[PRESET_PERIOD], "path_dt": PATH},
                "ensemble": {"runs": args.period_runs, "seed": args.seed},
                "compare": variants()
            }),
        )?;
        let mut statistics = run_study(&spec, threads, &format!("{preset}: control periods"));
        statistics.bands = None;
        let mut periods = Vec::new();
        for control_dt in PERIODS {
            let crossing = prepare(
                preset,
                &json!({"noise": {"intensity": example.period_intensity},
                        "sim": {"dt": STEP, "control_dt": control_dt, "path_dt": PATH,
                                "t_end": args.crossing_horizon},
                        "ensemble": {"runs": args.crossing_runs, "seed": args.seed}}),
            )?;
            let crossed = crossed_by_path(&crossing, args.crossing_runs, threads);
            periods.push(Period {
                control_dt,
                crossed,
            });
        }
        Ok(ControlPeriod {
            runs: args.period_runs,
            crossing_runs: args.crossing_runs,
            horizon: args.crossing_horizon,
            intensity: example.period_intensity,
            statistics,
            periods,
        })
    }

    fn discordance(&self, k: usize) -> Discordance {
        let (here, preset) = (
            &self.periods[k].crossed,
            &self.periods[PRESET_PERIOD].crossed,
        );
        let here_only = here.iter().zip(preset).filter(|(h, p)| **h && !**p).count();
        let preset_only = here.iter().zip(preset).filter(|(h, p)| !**h && **p).count();
        Discordance {
            here_only,
            preset_only,
            p: mcnemar_exact(here_only, preset_only),
        }
    }

    /// A variant's summary of an index.
    fn summary(&self, variant: &str, index: Index) -> Option<&MetricSummary> {
        self.statistics
            .variants
            .get(variant)?
            .metric(index.metric())?
            .scalar()
    }

    /// The paired difference `a` minus `b` of an index.
    fn difference(&self, a: &str, b: &str, index: Index) -> Option<DifferenceSummary> {
        self.statistics.differences.iter().find_map(|d| {
            let summary = d.metric(index.metric())?.scalar()?;
            if d.a == a && d.b == b {
                Some(summary.clone())
            } else if d.a == b && d.b == a {
                Some(negated(summary))
            } else {
                None
            }
        })
    }

    /// The finite-time law's index at each period, coarsest first.
    fn means(&self, index: Index) -> Vec<f64> {
        (0..PERIODS.len())
            .map(|k| {
                self.summary(&names(k).0, index)
                    .and_then(|s| s.mean)
                    .unwrap_or(f64::NAN)
            })
            .collect()
    }

    /// One sentence for the findings: how much the indices move per halving of Tc.
    pub(super) fn sentence(&self) -> String {
        let moves: Vec<String> = Index::BOTH
            .into_iter()
            .map(|index| {
                let means = self.means(index);
                let steps: Vec<String> = means
                    .windows(2)
                    .map(|w| format!("{} %", significant(100.0 * (w[1] - w[0]) / w[0], 2)))
                    .collect();
                format!(
                    "the finite-time {} moves by {} per halving of Tc from 2 to 0.25 ms",
                    index.name(),
                    steps.join(", ")
                )
            })
            .collect();
        let tested: Vec<String> = [0, 2, 3]
            .into_iter()
            .map(|k| {
                let d = self.discordance(k);
                format!(
                    "{} ms: p = {}",
                    super::ms(self.periods[k].control_dt),
                    significant(d.p, 2)
                )
            })
            .collect();
        format!(
            "{}; the crossing probability against Tc = 1 ms (McNemar, exact): {}",
            moves.join("; "),
            tested.join(", ")
        )
    }

    /// "-1.65 [-1.70, -1.60] (-15 %; resolves 0.051)": a paired difference against a mean.
    fn contrast(difference: Option<DifferenceSummary>, baseline: Option<&MetricSummary>) -> String {
        let (Some(d), Some(b)) = (difference, baseline) else {
            return "n/a".into();
        };
        let shown = with_interval(Some((&d).into()));
        match Size::of(&d, b) {
            Some(size) => format!(
                "{shown} ({} %; resolves {})",
                significant(100.0 * size.relative, 2),
                significant(size.resolves, 2)
            ),
            None => shown,
        }
    }

    /// The report's section on the control period.
    pub(super) fn section(&self) -> String {
        let mut s = String::new();
        let _ = writeln!(s, "### 8. Control period\n");
        let _ = writeln!(
            s,
            "The paper states no control period; the presets sample the controller every \
             Tc = 1 ms (SPEC 6.1). Here both laws run at Tc = 2, 1, 0.5 and 0.25 ms on the \
             same {} paired paths, each integrated by rk4 at dt = {} ms, the finest period, on \
             a Brownian path drawn on {} ms intervals (`sim.path_dt`), so that every period \
             sees the same increments. \"Converged\" in this report means converged in dt at a \
             given Tc (sections 1 and 2 at Tc = 1 ms): it says nothing about the limit Tc -> 0. \
             **The magnitudes of the indices hold for the chosen Tc only**; {}.\n",
            self.runs,
            super::ms(STEP),
            super::ms(PATH),
            self.sentence()
        );
        let _ = writeln!(
            s,
            "Both laws at each Tc, with the paired difference finite-time minus beta = 1, its \
             size over beta = 1's mean and the smallest difference these {} paths resolve \
             ((t_0.975 + t_0.8) sd / sqrt(n), 5 % two-sided, 80 % power):\n",
            self.runs
        );
        let _ = writeln!(
            s,
            "| Tc [ms] | Output, finite-time | Output, beta = 1 | Output, difference (size; resolves) | Effort, finite-time | Effort, beta = 1 | Effort, difference (size; resolves) |"
        );
        let _ = writeln!(s, "|---:|---:|---:|---:|---:|---:|---:|");
        for (k, &control_dt) in PERIODS.iter().enumerate() {
            let (finite, baseline) = names(k);
            let mut cells = Vec::new();
            for index in Index::BOTH {
                cells.push(with_interval(self.summary(&finite, index).map(Into::into)));
                let base = self.summary(&baseline, index);
                cells.push(with_interval(base.map(Into::into)));
                cells.push(Self::contrast(
                    self.difference(&finite, &baseline, index),
                    base,
                ));
            }
            let _ = writeln!(s, "| {} | {} |", super::ms(control_dt), cells.join(" | "));
        }
        let _ = writeln!(
            s,
            "\nEach law against itself at Tc = 1 ms, path by path: the index at Tc minus the \
             index at 1 ms, its size over the index at 1 ms, and what the paths resolve:\n"
        );
        let _ = writeln!(
            s,
            "| Tc [ms] | Output, finite-time | Output, beta = 1 | Effort, finite-time | Effort, beta = 1 |"
        );
        let _ = writeln!(s, "|---:|---:|---:|---:|---:|");
        let (finite_1ms, baseline_1ms) = names(PRESET_PERIOD);
        for (k, &control_dt) in PERIODS.iter().enumerate() {
            let (finite, baseline) = names(k);
            let cells: Vec<String> = if k == PRESET_PERIOD {
                vec!["(reference)".into(); 4]
            } else {
                Index::BOTH
                    .into_iter()
                    .flat_map(|index| {
                        [(&finite, &finite_1ms), (&baseline, &baseline_1ms)].map(|(a, b)| {
                            Self::contrast(self.difference(a, b, index), self.summary(b, index))
                        })
                    })
                    .collect()
            };
            let _ = writeln!(s, "| {} | {} |", super::ms(control_dt), cells.join(" | "));
        }
        let _ = writeln!(
            s,
            "\nBarrier crossings of the finite-time law by t = {} s at noise intensity {} \
             ({} paths per period, the same paths at every Tc): McNemar's test on the paths \
             whose outcome differs from Tc = 1 ms (b: crossed at this Tc only, c: at 1 ms only; \
             exact binomial p-value, two-sided), the difference in crossing probability (b - c) / n \
             and the smallest difference these paths resolve, 2.80 sqrt(b + c) / n (5 % \
             two-sided, 80 % power, normal approximation).\n",
            self.horizon, self.intensity, self.crossing_runs
        );
        let _ = writeln!(
            s,
            "| Tc [ms] | Crossed | b | c | McNemar p | Difference; resolves |"
        );
        let _ = writeln!(s, "|---:|---:|---:|---:|---:|---:|");
        for (k, period) in self.periods.iter().enumerate() {
            let crossed = period.crossed.iter().filter(|c| **c).count();
            let n = period.crossed.len();
            let (b, c, p, difference) = if k == PRESET_PERIOD {
                ("-".into(), "-".into(), "(reference)".into(), "-".into())
            } else {
                let d = self.discordance(k);
                let change = (d.here_only as f64 - d.preset_only as f64) / n as f64;
                (
                    d.here_only.to_string(),
                    d.preset_only.to_string(),
                    significant(d.p, 2),
                    format!(
                        "{}; resolves {}",
                        significant(change, 2),
                        significant(mcnemar_resolution(d.here_only + d.preset_only, n), 2)
                    ),
                )
            };
            let _ = writeln!(
                s,
                "| {} | {crossed} of {n} | {b} | {c} | {p} | {difference} |",
                super::ms(period.control_dt),
            );
        }
        let _ = writeln!(s);
        s
    }
}

/// Runs members 0..runs of `spec` (its base variant) and says which crossed a barrier.
fn crossed_by_path(spec: &sim::Spec, runs: usize, threads: usize) -> Vec<bool> {
    super::by_member(
        spec,
        sim::BASE,
        runs,
        threads,
        || (),
        |_, outcome, ()| outcome.status == Status::BarrierCrossed,
    )
}

#[cfg(test)]
mod tests {
    use super::mcnemar_exact;

    /// The exact McNemar p-values of hand-computed tables:
    /// 2 sum_{i <= min(b, c)} C(b + c, i) / 2^(b + c), capped at 1.
    #[test]
    fn mcnemar_matches_the_binomial_tail_by_hand() {
        for (b, c, p) in [
            (1, 7, 2.0 * 9.0 / 256.0),
            (7, 1, 2.0 * 9.0 / 256.0),
            (0, 5, 2.0 / 32.0),
            (3, 3, 1.0),
            (0, 0, 1.0),
            (2, 10, 2.0 * 79.0 / 4096.0),
            // 2 (C(40,0) + ... + C(40,10)) / 2^40 = 2 * 1,221,246,132 / 2^40.
            (30, 10, 2.0 * 1_221_246_132.0 / 2f64.powi(40)),
            (12, 25, 0.04703102743951604),
        ] {
            let got = mcnemar_exact(b, c);
            assert!(
                (got - p).abs() <= 1e-13 * p.max(1e-300),
                "({b}, {c}): {got} vs {p}"
            );
        }
        // Large counts do not underflow: 600 against 500 is significant, 550 against 550 not.
        assert!(mcnemar_exact(600, 500) < 0.01);
        assert_eq!(mcnemar_exact(550, 550), 1.0);
    }

    /// Connor's resolution of McNemar's test: 2.80 sqrt(psi / n); 29 discordant pairs of 200
    /// resolve 2.80 sqrt(29) / 200 = 0.0754; none resolve 0; no pairs give NaN.
    #[test]
    fn mcnemar_resolution_follows_the_discordant_share() {
        use super::mcnemar_resolution;
        assert!((mcnemar_resolution(29, 200) - 2.801_585_219 * 29f64.sqrt() / 200.0).abs() < 1e-12);
        assert!((mcnemar_resolution(29, 200) - 0.075_44).abs() < 1e-4);
        assert_eq!(mcnemar_resolution(0, 200), 0.0);
        assert!(mcnemar_resolution(0, 0).is_nan());
    }
}
