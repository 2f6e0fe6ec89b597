//! The finite-time claim of `backstep reproduce`: the transient presets (SPEC 3: x(0) =
//! (0.2, -1.5), 10 s, settling band 0.1 with a 2 s dwell) run both laws (beta of the paper
//! and beta = 1) with lambda scaled by 1/2, 1 and 2 on the same paired paths, comparing the
//! settling time (SPEC 2.6, 6.4), the mean-square settling time (Definition 2 of the paper,
//! SPEC 6.4) and the ultimate bound, max |z1| over the last fifth of the horizon; and
//! Lemma 4's reaching-time bound beside the measured times, with the constants that can be
//! computed from the gains.
//!
//! What the report decides here:
//! - The ultimate bound of a path is the largest |z1| over its recorded samples at
//!   t >= 0.8 t_end (none for a path that ended early).
//! - Lemma 4 (the paper's [50]): LV <= -a0 V^beta + b0 gives, for 0 < eta < 1, the time to
//!   reach E[V^beta] <= b0 / ((1 - eta) a0) at most
//!   T = (V0^(1-beta) - (b0 / ((1 - eta) a0))^((1-beta)/beta)) / (eta a0 (1 - beta)); with
//!   b0 = 0 and eta -> 1 it is V0^(1-beta) / (a0 (1 - beta)), the time a solution of
//!   dV/dt = -a0 V^beta takes to reach 0.
//! - a0 = min_j {4 beta lambda_j phi_j0, sigma_j^beta} (eq. (78), which prints epsilon_j^beta
//!   where (77) has the leakage sigma_j) with phi_j0 = 1: before the fault onset, where the
//!   transient presets end, u = v. b0 of eq. (79) needs the networks' approximation errors
//!   epsilon_j and ideal weights theta_j*, the noise bounds l_j, the hysteresis bound d* and
//!   the fault bias bound omega_max, properties of the unknown plant that the gains do not
//!   give: the report uses b0 = 0, which makes the bound the time to reach V = 0 itself. V0
//!   is the barrier part of V at t = 0 (the trajectory's column V); the adaptive part
//!   theta~_j(0)^2 needs theta_j* and is left out, so the bound shown is the bound's value
//!   for theta~(0) = 0.

use std::fmt::Write as _;
use std::sync::atomic::AtomicBool;

use serde::Serialize;
use serde_json::json;

use super::{prepare, significant, with_interval, Estimate, Example, ReportError, ReproduceArgs};
use crate::sim::{self, Recorder, Status};
use crate::study::{self, Metric, MetricSummary, Statistics};

/// The lambda scales compared.
pub(super) const SCALES: [f64; 3] = [0.5, 1.0, 2.0];

/// The fraction of the horizon at its end over which the ultimate bound is taken.
const LAST_PART: f64 = 0.2;

/// The largest |z| over the samples at t >= (1 - LAST_PART) t_end; None without one.
pub(super) fn ultimate_bound(t: &[f64], z: &[f64], t_end: f64) -> Option<f64> {
    let from = (1.0 - LAST_PART) * t_end;
    t.iter()
        .zip(z)
        .filter(|(t, _)| **t >= from - 1e-9)
        .map(|(_, z)| z.abs())
        .reduce(f64::max)
}

/// Lemma 4's bound on the time to reach E[V^beta] <= b0 / ((1 - eta) a0) from V0 under
/// LV <= -a0 V^beta + b0 (0 when V0 starts inside; None for beta outside (0, 1) or
/// a0, eta out of range).
pub(super) fn reaching_time(v0: f64, a0: f64, b0: f64, beta: f64, eta: f64) -> Option<f64> {
    if !(beta > 0.0 && beta < 1.0 && a0 > 0.0 && eta > 0.0 && eta <= 1.0 && b0 >= 0.0) {
        return None;
    }
    let inside = if b0 > 0.0 {
        (b0 / ((1.0 - eta) * a0)).powf((1.0 - beta) / beta)
    } else {
        0.0
    };
    Some(((v0.powf(1.0 - beta) - inside) / (eta * a0 * (1.0 - beta))).max(0.0))
}

/// a0 of eq. (78) from the gains, with phi_j0 = 1.
pub(super) fn a0(beta: f64, lambda: &[f64], sigma: &[f64]) -> f64 {
    lambda
        .iter()
        .map(|l| 4.0 * beta * l)
        .chain(sigma.iter().map(|s| s.powf(beta)))
        .fold(f64::INFINITY, f64::min)
}

/// One (scale, law) cell.
#[derive(Debug, Clone, Serialize)]
struct Cell {
    scale: f64,
    law: String,
    settling_time: Option<MetricSummary>,
    settled: usize,
    ms_settling_time: Option<f64>,
    ultimate_bound: MetricSummary,
}

/// One scale's paired study.
#[derive(Debug, Clone, Serialize)]
struct Scale {
    scale: f64,
    statistics: Statistics,
    /// Per law (base, beta1), the ultimate bound of each path.
    ultimate: [Vec<Option<f64>>; 2],
}

/// The noise-free run of the finite-time law at the paper's gains and Lemma 4 beside it.
#[derive(Debug, Clone, Serialize)]
struct Lemma {
    v0: f64,
    a0: f64,
    beta: f64,
    bound: Option<f64>,
    settling_noise_free: [Option<f64>; 2],
}

/// What the study found for one example.
#[derive(Debug, Clone, Serialize)]
pub(super) struct Transient {
    preset: String,
    runs: usize,
    band: f64,
    dwell: f64,
    t_end: f64,
    lambda: Vec<f64>,
    scales: Vec<Scale>,
    lemma: Lemma,
}

/// The transient preset of an example.
fn transient_preset(example: &Example) -> String {
    format!("{}-transient", example.preset)
}

/// The ultimate bound of every path of `variant` of `spec`, on `threads` threads.
fn bounds_by_path(
    spec: &sim::Spec,
    variant: &str,
    runs: usize,
    threads: usize,
) -> Vec<Option<f64>> {
    super::by_member(
        spec,
        variant,
        runs,
        threads,
        Recorder::default,
        trajectory_bound,
    )
}

/// The ultimate bound of one run of `spec` from its outcome and its recorded columns
/// (None when it ended early).
fn trajectory_bound(spec: &sim::Spec, outcome: sim::Outcome, recorder: Recorder) -> Option<f64> {
    if outcome.status != Status::Completed {
        return None;
    }
    let names = sim::column_names(spec.n);
    let column = |name: &str| {
        names
            .iter()
            .position(|c| c == name)
            .map(|i| &recorder.columns[i])
    };
    ultimate_bound(column("t")?, column("z1")?, spec.t_end)
}

impl Transient {
    pub(super) fn run(
        example: &Example,
        args: &ReproduceArgs,
        threads: usize,
    ) -> Result<Transient, ReportError> {
        let preset = transient_preset(example);
        let base = prepare(&preset, &json!({}))?;
        let lambda = base.input.controller.lambda.clone();
        let mut scales = Vec::new();
        for scale in SCALES {
            let scaled: Vec<f64> = lambda.iter().map(|l| l * scale).collect();
            let spec = prepare(
                &preset,
                &json!({"controller": {"lambda": scaled},
                        "ensemble": {"runs": args.transient_runs, "seed": args.seed},
                        "compare": [{"name": super::BASELINE,
                                     "overrides": {"controller": {"beta": 1.0}}}]}),
            )?;
            let cancel = AtomicBool::new(false);
            let members = spec.member_count();
            let what = format!("{preset}: lambda x {scale}");
            let progress = |done: usize, _: &Statistics| {
                eprint!("\rbackstep: {what}: {done}/{members} runs");
            };
            let mut statistics = study::run(&spec, threads, &progress, &cancel).statistics;
            eprintln!();
            statistics.bands = None;
            let ultimate = [sim::BASE, super::BASELINE]
                .map(|variant| bounds_by_path(&spec, variant, args.transient_runs, threads));
            scales.push(Scale {
                scale,
                statistics,
                ultimate,
            });
        }
        // Lemma 4 beside the noise-free run of both laws at the paper's gains.
        let noise_free = |beta: Option<f64>| -> Result<(Option<f64>, Option<f64>), ReportError> {
            let mut overrides = json!({"noise": {"intensity": 0.0}});
            if let Some(beta) = beta {
                overrides["controller"] = json!({"beta": beta});
            }
            let spec = prepare(&preset, &overrides)?;
            let mut recorder = Recorder::default();
            let outcome = sim::simulate(&spec, &mut recorder);
            let names = sim::column_names(spec.n);
            let v0 = names
                .iter()
                .position(|c| c == "V")
                .and_then(|i| recorder.columns[i].first().copied());
            Ok((outcome.summary.settling_time, v0))
        };
        let (settling_base, v0) = noise_free(None)?;
        let (settling_beta1, _) = noise_free(Some(1.0))?;
        let beta = base.input.controller.beta;
        let a0 = a0(beta, &lambda, &base.input.controller.sigma);
        let v0 = v0.unwrap_or(f64::NAN);
        Ok(Transient {
            preset,
            runs: args.transient_runs,
            band: base.settling_band,
            dwell: base.input.sim.settling_dwell.unwrap_or(0.1 * base.t_end),
            t_end: base.t_end,
            lambda,
            scales,
            lemma: Lemma {
                v0,
                a0,
                beta,
                bound: reaching_time(v0, a0, 0.0, beta, 1.0),
                settling_noise_free: [settling_base, settling_beta1],
            },
        })
    }

    fn cell(&self, scale: &Scale, law: usize) -> Option<Cell> {
        let name = [sim::BASE, super::BASELINE][law];
        let variant = scale.statistics.variants.get(name)?;
        let settling = variant
            .metric(Metric::SettlingTime)
            .and_then(|m| m.scalar())
            .cloned();
        let bounds: Vec<f64> = scale.ultimate[law].iter().flatten().copied().collect();
        Some(Cell {
            scale: scale.scale,
            law: ["finite-time", "beta = 1"][law].to_string(),
            settled: variant.p_settled.k,
            settling_time: settling,
            ms_settling_time: variant.ms_settling_time,
            ultimate_bound: MetricSummary::of(&bounds),
        })
    }

    /// The paired difference finite-time minus beta = 1 of the settling time at a scale.
    fn settling_difference(scale: &Scale) -> Option<Estimate> {
        scale
            .statistics
            .differences
            .iter()
            .find(|d| d.b == super::BASELINE)?
            .metric(Metric::SettlingTime)?
            .scalar()
            .map(Estimate::from)
    }

    /// The paired difference of the ultimate bound at a scale, over the paths both completed.
    fn bound_difference(scale: &Scale) -> Estimate {
        let differences: Vec<f64> = scale.ultimate[0]
            .iter()
            .zip(&scale.ultimate[1])
            .filter_map(|(a, b)| Some((*a)? - (*b)?))
            .collect();
        Estimate::from(&study::DifferenceSummary::of(&differences))
    }

    /// One sentence for the findings.
    pub(super) fn sentence(&self) -> String {
        let Some(paper) = self.scales.iter().find(|s| s.scale == 1.0) else {
            return "n/a".into();
        };
        let (Some(base), Some(beta1)) = (self.cell(paper, 0), self.cell(paper, 1)) else {
            return "n/a".into();
        };
        let settle = |c: &Cell| {
            format!(
                "{} s (settled {} of {})",
                with_interval(c.settling_time.as_ref().map(Estimate::from)),
                c.settled,
                self.runs
            )
        };
        format!(
            "from x(0) = (0.2, -1.5) at the paper's gains, settling time (band {}, dwell {} s) \
             {} for the finite-time law and {} for beta = 1, paired difference {} s; ultimate \
             bound max |z1| on the last fifth {} vs {}, paired difference {}; Lemma 4's bound \
             with the constants the gains give (section 9) is {} s",
            self.band,
            self.dwell,
            settle(&base),
            settle(&beta1),
            with_interval(Self::settling_difference(paper)),
            with_interval(Some(Estimate::from(&base.ultimate_bound))),
            with_interval(Some(Estimate::from(&beta1.ultimate_bound))),
            with_interval(Some(Self::bound_difference(paper))),
            self.lemma.bound.map_or("n/a".into(), |b| significant(b, 3))
        )
    }

    /// The report's section on the finite-time claim.
    pub(super) fn section(&self) -> String {
        let mut s = String::new();
        let _ = writeln!(s, "### 9. The finite-time claim\n");
        let _ = writeln!(
            s,
            "With x(0) = (0, 0) the error starts at 0 and nothing settles. Preset `{}` starts \
             from x(0) = (0.2, -1.5) (every z_i(0) inside its barrier, checked by the \
             pre-flight) and ends at t = {} s, the fault onset. Both laws run with lambda = {:?} \
             scaled by s on the same {} paired paths (fewer than section 1: the transient is \
             what is measured, and each path takes 10 s of model time; the intervals say what \
             that count allows). Settling time: the first time after which |z1| stays below {} \
             with at least {} s in the band at the end (SPEC 2.6, 6.4), over the paths that \
             settle; mean-square settling time: the first time after which the mean of z1^2 \
             over the paths stays below {}^2 (Definition 2 of the paper; SPEC 6.4); ultimate \
             bound: max |z1| over the last fifth of the horizon, t >= {} s. Paired differences \
             are finite-time minus beta = 1 over the paths where both have the metric.\n",
            self.preset,
            self.t_end,
            self.lambda,
            self.runs,
            self.band,
            self.dwell,
            self.band,
            (1.0 - LAST_PART) * self.t_end
        );
        let _ = writeln!(
            s,
            "| s | Law | Settled | Settling time [s] | Mean-square settling time [s] | Ultimate bound | Settling: difference [s] | Ultimate bound: difference |"
        );
        let _ = writeln!(s, "|---:|---|---:|---:|---:|---:|---:|---:|");
        for scale in &self.scales {
            for law in 0..2 {
                let Some(cell) = self.cell(scale, law) else {
                    continue;
                };
                let (settling_difference, bound_difference) = if law == 0 {
                    (
                        with_interval(Self::settling_difference(scale)),
                        with_interval(Some(Self::bound_difference(scale))),
                    )
                } else {
                    ("".into(), "".into())
                };
                let _ = writeln!(
                    s,
                    "| {} | {} | {} of {} | {} | {} | {} | {} | {} |",
                    scale.scale,
                    cell.law,
                    cell.settled,
                    self.runs,
                    with_interval(cell.settling_time.as_ref().map(Estimate::from)),
                    cell.ms_settling_time
                        .map_or("n/a".into(), |t| format!("{t:.2}")),
                    with_interval(Some(Estimate::from(&cell.ultimate_bound))),
                    settling_difference,
                    bound_difference
                );
            }
        }
        let lemma = &self.lemma;
        let _ = writeln!(
            s,
            "\n**Lemma 4's reaching-time bound.** The proof gives LV <= -a0 V^beta + b0 (eq. \
             (80)), and Lemma 4 bounds the time to reach E[V^beta] <= b0 / ((1 - eta) a0) by \
             (V0^(1-beta) - (b0 / ((1 - eta) a0))^((1-beta)/beta)) / (eta a0 (1 - beta)). What \
             the gains give: a0 = min_j {{4 beta lambda_j phi_j0, sigma_j^beta}} (eq. (78), \
             read with the leakage sigma_j that (77) has where (78) prints epsilon_j) = {} with \
             phi_j0 = 1 (before the fault onset, where this preset ends, u = v); the barrier \
             part of V(0) = {} (the trajectory's V at t = 0). What they do not give: b0 of eq. \
             (79) needs the networks' approximation errors epsilon_j and ideal weights \
             theta_j*, the noise bounds l_j, the hysteresis bound d* and the fault bias bound \
             omega_max (properties of the unknown plant), and V(0)'s adaptive part needs \
             theta_j* too. With b0 = 0, eta -> 1 and the adaptive part left out, the bound is \
             V0^(1-beta) / (a0 (1 - beta)) = **{} s**, against a measured settling time of \
             {} s (finite-time law) and {} s (beta = 1) without noise at the paper's gains. \
             The bound is {}: a0 is set by sigma_j^beta, the leakage of the adaptive law, and \
             1 - beta = 3/121 is small. For beta = 1 Lemma 4 does not apply (1 - beta = 0): \
             the theory gives it no finite-time bound at all, and it settles here in {} s.\n",
            significant(lemma.a0, 3),
            significant(lemma.v0, 3),
            lemma.bound.map_or("n/a".into(), |b| significant(b, 3)),
            lemma.settling_noise_free[0].map_or("n/a".into(), |t| format!("{t:.3}")),
            lemma.settling_noise_free[1].map_or("n/a".into(), |t| format!("{t:.3}")),
            match (lemma.bound, lemma.settling_noise_free[0]) {
                (Some(b), Some(t)) if b > 10.0 * t => format!(
                    "true but {} times the measured time, so it says nothing about the \
                     speed seen here",
                    significant(b / t, 2)
                ),
                (Some(b), Some(t)) if b >= t => "true and within a factor 10".into(),
                (Some(_), Some(_)) => "violated by the measured time".into(),
                _ => "not comparable (a run did not settle)".into(),
            },
            lemma.settling_noise_free[1]
                .map_or("n/a (it does not settle)".into(), |t| format!("{t:.3}"))
        );
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::study::member_spec;

    /// dV/dt = -c V^g reaches 0 at V0^(1-g) / (c (1-g)) exactly: rk4 on the closed form's
    /// ODE stays on V(t) = (V0^(1-g) - c (1-g) t)^(1/(1-g)) and is still positive just
    /// before the bound; Lemma 4's bound with b0 = 0 and eta = 1 is that time. With b0 > 0,
    /// dV/dt = -a0 V^beta + b0 reaches V^beta <= b0 / ((1 - eta) a0) before Lemma 4's time.
    #[test]
    fn the_reaching_time_is_the_closed_form_of_the_scalar_system() {
        for (v0, c, g) in [(2.0, 1.5, 0.5), (0.7, 3.0, 0.9), (5.0, 0.2, 118.0 / 121.0)] {
            let bound = reaching_time(v0, c, 0.0, g, 1.0).unwrap();
            let closed = f64::powf(v0, 1.0 - g) / (c * (1.0 - g));
            assert!(
                (bound - closed).abs() <= 1e-12 * closed,
                "{bound} vs {closed}"
            );
            let exact = |t: f64| {
                (f64::powf(v0, 1.0 - g) - c * (1.0 - g) * t)
                    .max(0.0)
                    .powf(1.0 / (1.0 - g))
            };
            let f = |v: f64| -c * v.max(0.0).powf(g);
            let steps = 100_000;
            let dt = 0.5 * bound / steps as f64;
            let mut v = v0;
            for _ in 0..steps {
                let k1 = f(v);
                let k2 = f(v + dt / 2.0 * k1);
                let k3 = f(v + dt / 2.0 * k2);
                let k4 = f(v + dt * k3);
                v += dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
            }
            assert!((v - exact(0.5 * bound)).abs() < 1e-9 * v0, "{v}");
            assert!(exact(0.999 * bound) > 0.0 && exact(1.001 * bound) == 0.0);
        }
        let (v0, a0, b0, beta, eta) = (3.0, 2.0, 0.1, 0.75, 0.5);
        let bound = reaching_time(v0, a0, b0, beta, eta).unwrap();
        let target = b0 / ((1.0 - eta) * a0);
        let (mut v, dt, mut t) = (v0, 1e-5, 0.0);
        while v.powf(beta) > target {
            v += dt * (-a0 * v.powf(beta) + b0);
            t += dt;
        }
        assert!(t <= bound, "{t} vs {bound}");
        assert_eq!(reaching_time(1.0, 1.0, 0.0, 1.0, 1.0), None);
        // a0 is the smallest of 4 beta lambda_j and sigma_j^beta.
        assert!((a0_of_paper() - 0.01f64.powf(118.0 / 121.0)).abs() < 1e-15);
    }

    fn a0_of_paper() -> f64 {
        a0(118.0 / 121.0, &[6.0, 4.0], &[0.01, 0.01])
    }

    /// The ultimate bound of z(t) = 0.2 exp(-2t) + 0.03 sin(5t) on [0, 10] at 0.01 s is
    /// the largest |z| on [8, 10], within 0.2 exp(-16) of 0.03; a signal that is only sampled
    /// before 8 s has none.
    #[test]
    fn the_ultimate_bound_is_the_largest_error_of_the_last_fifth() {
        let t: Vec<f64> = (0..=1000).map(|k| k as f64 * 0.01).collect();
        let z: Vec<f64> = t
            .iter()
            .map(|t| 0.2 * (-2.0 * t).exp() + 0.03 * (5.0 * t).sin())
            .collect();
        let bound = ultimate_bound(&t, &z, 10.0).unwrap();
        assert!((bound - 0.03).abs() < 1e-4, "{bound}");
        // A spike before 8 s does not count; one at 8 s does.
        let mut spiked = z.clone();
        spiked[799] = 1.0;
        assert_eq!(ultimate_bound(&t, &spiked, 10.0), Some(bound));
        spiked[800] = 1.0;
        assert_eq!(ultimate_bound(&t, &spiked, 10.0), Some(1.0));
        assert_eq!(ultimate_bound(&t[..700], &z[..700], 10.0), None);
    }

    /// The settling metrics of a run whose error has a known settling time: the custom
    /// plant dx = -2 x dt from x(0) = 0.2 with y_d = 0 leaves the band 0.1 at ln(2)/2 s;
    /// its settling time (SPEC 2.6, at every step) is that to a step, and a paired
    /// ensemble's mean-square settling time (all members alike, no noise) is the first band
    /// sample after it.
    #[test]
    fn the_settling_metrics_of_a_known_decay() {
        let body = serde_json::json!({
            "plant": {"model": "custom", "drift": ["-2*x1 + 0*u"], "diffusion": ["0"]},
            "reference": {"sines": []},
            "controller": {"lambda": [1.0], "sigma": [0.0], "gamma": [1.0], "kb": [1e3],
                "networks": [{"inputs": ["x1"], "width": 1.0,
                              "grid": {"lo": 0.0, "hi": 0.0, "per_axis": 1}}]},
            "noise": {"intensity": 0.0},
            "sim": {"t_end": 2.0, "dt": 0.001, "sample_dt": 0.01, "x0": [0.2],
                    "scheme": "rk4", "settling_band": 0.1, "settling_dwell": 0.5},
            "ensemble": {"runs": 3, "seed": 1}
        });
        let input = sim::parse_document(&body).unwrap();
        let spec = sim::validate(input, &sim::Limits::default()).unwrap();
        let member = member_spec(&spec, sim::BASE, 0).unwrap();
        let known = 2f64.ln() / 2.0;
        let outcome = sim::simulate(&member, &mut ());
        let settling = outcome.summary.settling_time.unwrap();
        assert!(
            (settling - known).abs() <= 0.001 + 1e-9,
            "{settling} vs {known}"
        );
        let cancel = AtomicBool::new(false);
        let statistics = study::run(&spec, 1, &|_, _| {}, &cancel).statistics;
        let ms = statistics.variants[sim::BASE].ms_settling_time.unwrap();
        assert!(ms >= known && ms <= known + 0.01 + 1e-9, "{ms} vs {known}");
        // Each of the three noise-free members (one batch, two threads asked for) decays
        // within the closed form's bound.
        let bounds = bounds_by_path(&spec, sim::BASE, 3, 2);
        assert_eq!(bounds.len(), 3);
        for bound in bounds {
            assert!(bound.unwrap() < 0.2 * (-2.0f64 * 1.6).exp() + 1e-9);
        }
    }
}
