//! The control period of `backstep reproduce`: the paper states none, the presets take
//! Tc = 1 ms (SPEC 4, 6.1), and the indices depend on it. For each example both laws run at
//! Tc = 2, 1, 0.5 and 0.25 ms on the same paired paths, every Tc integrated by rk4 at the
//! finest period's step dt = 0.25 ms so that the Brownian path is the same at every Tc; and
//! the barrier-crossing probability of the finite-time law is compared across Tc with
//! McNemar's test, path by path, since the paths are shared.

use std::fmt::Write as _;
use std::sync::atomic::AtomicBool;
use std::sync::Mutex;

use serde::Serialize;
use serde_json::json;

use super::{
    paired_spec, prepare, significant, with_interval, Compared, Example, Index, ReportError,
    ReproduceArgs,
};
use crate::sim::{self, Status};
use crate::study::{self, member_spec, Statistics};

/// The control periods compared [s], the preset's (1 ms) second.
pub(super) const PERIODS: [f64; 4] = [0.002, 0.001, 0.0005, 0.00025];
/// Index in [`PERIODS`] of the presets' period, which the others are tested against.
const PRESET_PERIOD: usize = 1;
/// The integration step of every period: the finest one.
const STEP: f64 = 0.00025;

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

/// One period's paired statistics and its crossings.
#[derive(Debug, Clone, Serialize)]
struct Period {
    control_dt: f64,
    statistics: Statistics,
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

impl ControlPeriod {
    pub(super) fn run(
        example: &Example,
        args: &ReproduceArgs,
        threads: usize,
    ) -> Result<ControlPeriod, ReportError> {
        let preset = example.preset;
        let mut periods = Vec::new();
        for control_dt in PERIODS {
            let spec = paired_spec(
                preset,
                json!({"dt": STEP, "control_dt": control_dt}),
                args.period_runs,
                args.seed,
            )?;
            let cancel = AtomicBool::new(false);
            let members = spec.member_count();
            let what = format!("{preset}: control period {} ms", super::ms(control_dt));
            let progress = |done: usize, _: &Statistics| {
                eprint!("\rbackstep: {what}: {done}/{members} runs");
            };
            let mut statistics = study::run(&spec, threads, &progress, &cancel).statistics;
            eprintln!();
            statistics.bands = None;
            let crossing = prepare(
                preset,
                &json!({"noise": {"intensity": example.period_intensity},
                        "sim": {"dt": STEP, "control_dt": control_dt,
                                "t_end": args.crossing_horizon},
                        "ensemble": {"runs": args.crossing_runs, "seed": args.seed}}),
            )?;
            let crossed = crossed_by_path(&crossing, args.crossing_runs, threads);
            periods.push(Period {
                control_dt,
                statistics,
                crossed,
            });
        }
        Ok(ControlPeriod {
            runs: args.period_runs,
            crossing_runs: args.crossing_runs,
            horizon: args.crossing_horizon,
            intensity: example.period_intensity,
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

    /// The finite-time law's index at each period, coarsest first.
    fn means(&self, index: Index) -> Vec<f64> {
        self.periods
            .iter()
            .map(|p| {
                Compared::of(&p.statistics)
                    .ok()
                    .and_then(|c| c.metric(index.metric(), None)[0])
                    .and_then(|e| e.mean)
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

    /// The report's section on the control period.
    pub(super) fn section(&self) -> String {
        let mut s = String::new();
        let _ = writeln!(s, "### 8. Control period\n");
        let _ = writeln!(
            s,
            "The paper states no control period; the presets sample the controller every \
             Tc = 1 ms (SPEC 6.1). Here both laws run at Tc = 2, 1, 0.5 and 0.25 ms on the \
             same {} paired paths, each integrated by rk4 at dt = {} ms, the finest period, so \
             that every period sees the same Brownian path. \"Converged\" in this report means \
             converged in dt at a given Tc (sections 1 and 2 at Tc = 1 ms): it says nothing \
             about the limit Tc -> 0. **The magnitudes of the indices hold for the chosen Tc \
             only**; {}.\n",
            self.runs,
            super::ms(STEP),
            self.sentence()
        );
        let _ = writeln!(
            s,
            "| Tc [ms] | Output, finite-time | Output, beta = 1 | Output, difference | Effort, finite-time | Effort, beta = 1 | Effort, difference |"
        );
        let _ = writeln!(s, "|---:|---:|---:|---:|---:|---:|---:|");
        for period in &self.periods {
            let Ok(compared) = Compared::of(&period.statistics) else {
                continue;
            };
            let mut cells = Vec::new();
            for index in Index::BOTH {
                for estimate in compared.metric(index.metric(), None) {
                    cells.push(with_interval(estimate));
                }
            }
            let _ = writeln!(
                s,
                "| {} | {} |",
                super::ms(period.control_dt),
                cells.join(" | ")
            );
        }
        let _ = writeln!(
            s,
            "\nBarrier crossings of the finite-time law by t = {} s at noise intensity {} \
             ({} paths per period, the same paths at every Tc): McNemar's test on the paths \
             whose outcome differs from Tc = 1 ms (b: crossed at this Tc only, c: at 1 ms only; \
             exact binomial p-value, two-sided).\n",
            self.horizon, self.intensity, self.crossing_runs
        );
        let _ = writeln!(s, "| Tc [ms] | Crossed | b | c | McNemar p |");
        let _ = writeln!(s, "|---:|---:|---:|---:|---:|");
        for (k, period) in self.periods.iter().enumerate() {
            let crossed = period.crossed.iter().filter(|c| **c).count();
            let (b, c, p) = if k == PRESET_PERIOD {
                ("-".into(), "-".into(), "(reference)".into())
            } else {
                let d = self.discordance(k);
                (
                    d.here_only.to_string(),
                    d.preset_only.to_string(),
                    significant(d.p, 2),
                )
            };
            let _ = writeln!(
                s,
                "| {} | {crossed} of {} | {b} | {c} | {p} |",
                super::ms(period.control_dt),
                period.crossed.len()
            );
        }
        let _ = writeln!(s);
        s
    }
}

/// Runs members 0..runs of `spec` (its base variant) and says which crossed a barrier.
fn crossed_by_path(spec: &sim::Spec, runs: usize, threads: usize) -> Vec<bool> {
    let next = Mutex::new(0usize);
    let out = Mutex::new(vec![false; runs]);
    std::thread::scope(|scope| {
        for _ in 0..threads.max(1) {
            scope.spawn(|| loop {
                let k = {
                    let mut next = next.lock().expect("counter");
                    let k = *next;
                    *next += 1;
                    k
                };
                if k >= runs {
                    break;
                }
                let member = member_spec(spec, sim::BASE, k).expect("member");
                let status = sim::simulate(&member, &mut ()).status;
                out.lock().expect("results")[k] = status == Status::BarrierCrossed;
            });
        }
    });
    out.into_inner().expect("results")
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
}
