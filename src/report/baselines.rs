//! The baselines of `backstep reproduce` (SPEC 2.4): the finite-time law at the paper's
//! gains beside beta = 1, the same backstepping without the barrier (quartic V), without
//! adaptation, a tuned PID law, and the paper's law with other RBF widths and grids, all on
//! the same paired paths of the sampled-data model.
//!
//! Each comparison states its paired difference with its 95% interval, its size relative to
//! the finite-time law's index, and the smallest difference its number of paths resolves:
//! (t_{0.975, n-1} + t_{0.8, n-1}) sd / sqrt(n), the true difference a two-sided 5 % paired
//! t-test detects with about 80 % power (`effect::resolution`).

use std::fmt::Write as _;
use std::sync::atomic::AtomicBool;

use serde::Serialize;
use serde_json::{json, Value};

use super::effect::resolution;
use super::{prepare, significant, with_interval, Estimate, Example, ReportError, ReproduceArgs};
use crate::study::{self, DifferenceSummary, Metric, Statistics};

/// A PID law the project's tuner found for an example (SPEC 6.5), and how.
#[derive(Debug, Clone, Copy)]
pub(super) struct TunedPid {
    pub kp: f64,
    pub ki: f64,
    pub kd: f64,
    pub v_max: f64,
    /// The tune spec under docs/tune/ that found the gains.
    pub spec: &'static str,
    /// The effort bound of the tune (the finite-time law's mean control effort on the
    /// report's 200 paths).
    pub effort_bound: f64,
}

/// One compared law: its variant name, label and merge patch onto the preset.
struct Law {
    name: &'static str,
    label: String,
    overrides: Value,
}

/// What the study found for one example.
#[derive(Debug, Clone, Serialize)]
pub(super) struct Baselines {
    runs: usize,
    /// The variants in table order: (name, label, overrides).
    laws: Vec<(String, String, Value)>,
    pid: (f64, f64, f64, f64),
    pid_spec: String,
    effort_bound: f64,
    kb1: f64,
    statistics: Statistics,
}

/// The networks of the preset with `change` applied to each.
fn networks_with(networks: &Value, change: impl Fn(&mut Value)) -> Value {
    let mut networks = networks.clone();
    for network in networks.as_array_mut().into_iter().flatten() {
        change(network);
    }
    networks
}

impl Baselines {
    /// Runs every law on `args.baseline_runs` paired paths of the preset.
    pub(super) fn run(
        example: &Example,
        args: &ReproduceArgs,
        threads: usize,
    ) -> Result<Baselines, ReportError> {
        let preset = example.preset;
        let base = prepare(preset, &json!({}))?;
        let networks = serde_json::to_value(&base.input.controller.networks).expect("networks");
        let width = base.input.controller.networks[0].width;
        let per_axis = base.input.controller.networks[0]
            .grid
            .as_ref()
            .map_or(0, |g| g.per_axis);
        let pid = example.pid;
        let laws = [
            Law {
                name: "beta1",
                label: "beta = 1".into(),
                overrides: json!({"controller": {"beta": 1.0}}),
            },
            Law {
                name: "quartic",
                label: "no barrier (quartic V)".into(),
                overrides: json!({"controller": {"barrier": "none"}}),
            },
            Law {
                name: "no_adaptation",
                label: "no adaptation".into(),
                overrides: json!({"controller": {"adapt": false}}),
            },
            Law {
                name: "pid",
                label: "PID (tuned)".into(),
                overrides: json!({"controller": {"law": "pid", "pid":
                    {"kp": pid.kp, "ki": pid.ki, "kd": pid.kd, "v_max": pid.v_max}}}),
            },
            Law {
                name: "width_half",
                label: format!("width {}", width / 2.0),
                overrides: json!({"controller": {"networks":
                    networks_with(&networks, |n| n["width"] = json!(width / 2.0))}}),
            },
            Law {
                name: "width_double",
                label: format!("width {}", width * 2.0),
                overrides: json!({"controller": {"networks":
                    networks_with(&networks, |n| n["width"] = json!(width * 2.0))}}),
            },
            Law {
                name: "per_axis_5",
                label: "per_axis 5".into(),
                overrides: json!({"controller": {"networks":
                    networks_with(&networks, |n| n["grid"]["per_axis"] = json!(5))}}),
            },
            Law {
                name: "per_axis_9",
                label: "per_axis 9".into(),
                overrides: json!({"controller": {"networks":
                    networks_with(&networks, |n| n["grid"]["per_axis"] = json!(9))}}),
            },
        ];
        debug_assert_eq!(
            per_axis, 7,
            "the sensitivity rows assume the paper's 7 per axis"
        );
        let compare: Vec<Value> = laws
            .iter()
            .map(|law| json!({"name": law.name, "overrides": law.overrides}))
            .collect();
        let spec = prepare(
            preset,
            &json!({"ensemble": {"runs": args.baseline_runs, "seed": args.seed},
                    "compare": compare}),
        )?;
        let cancel = AtomicBool::new(false);
        let members = spec.member_count();
        let progress = |done: usize, _: &Statistics| {
            eprint!("\rbackstep: {preset}: baselines: {done}/{members} runs");
        };
        let mut statistics = study::run(&spec, threads, &progress, &cancel).statistics;
        eprintln!();
        statistics.bands = None;
        Ok(Baselines {
            runs: args.baseline_runs,
            laws: laws
                .into_iter()
                .map(|l| (l.name.to_string(), l.label, l.overrides))
                .collect(),
            pid: (pid.kp, pid.ki, pid.kd, pid.v_max),
            pid_spec: pid.spec.to_string(),
            effort_bound: pid.effort_bound,
            kb1: base.input.controller.kb[0],
            statistics,
        })
    }

    fn scalar(&self, variant: &str, metric: Metric) -> Option<Estimate> {
        self.statistics
            .variants
            .get(variant)?
            .metric(metric)?
            .scalar()
            .map(Estimate::from)
    }

    /// The paired difference `variant` minus the finite-time law.
    fn difference(&self, variant: &str, metric: Metric) -> Option<&DifferenceSummary> {
        // The study's differences are base minus each variant: negate them.
        self.statistics
            .differences
            .iter()
            .find(|d| d.a == crate::sim::BASE && d.b == variant)?
            .metric(metric)?
            .scalar()
    }

    /// variant - finite-time law: mean, interval, sd and n.
    fn against_base(&self, variant: &str, metric: Metric) -> Option<Contrast> {
        let d = self.difference(variant, metric)?;
        let base = self.scalar(crate::sim::BASE, metric)?.mean?;
        Some(Contrast {
            mean: -d.mean?,
            ci95: d.ci95.map(|[lo, hi]| [-hi, -lo]),
            resolves: resolution(d.sd?, d.n),
            base,
        })
    }

    /// One sentence per law for the findings: the verdict on both indices with their size.
    pub(super) fn sentences(&self) -> Vec<String> {
        self.laws
            .iter()
            .map(|(name, label, _)| {
                let parts: Vec<String> = [
                    (Metric::OutputIndex, "output index"),
                    (Metric::ControlEffortIndex, "control effort"),
                ]
                .into_iter()
                .map(|(metric, what)| match self.against_base(name, metric) {
                    Some(c) => c.sentence(what),
                    None => format!("{what} n/a"),
                })
                .collect();
                format!("{label}: {}", parts.join("; "))
            })
            .collect()
    }

    /// The report's section on the baselines.
    pub(super) fn section(&self, example: &Example) -> String {
        let mut s = String::new();
        let (kp, ki, kd, v_max) = self.pid;
        let _ = writeln!(s, "### 7. Baselines and sensitivity\n");
        let _ = writeln!(
            s,
            "The finite-time law at the paper's gains (the preset) beside the baselines of \
             SPEC 2.4, on the same {} paired paths of the sampled-data model (ensemble seed as \
             above; fewer paths than sections 1-3 to keep `backstep reproduce` within minutes): \
             beta = 1; the same backstepping on the quartic V = z^4/4 without a barrier \
             (`controller.barrier = \"none\"`); the networks off, theta frozen at theta(0) = 0 \
             (`controller.adapt = false`); a PID law on e = y - y_d with the derivative on the \
             filtered measurement (tf = 0.01 s) and anti-windup at |v| <= {v_max} \
             (`controller.law = \"pid\"`); and the paper's law with the RBF width halved and \
             doubled and with 5 or 9 grid points per axis instead of 7 (every network).\n",
            self.runs
        );
        let _ = writeln!(
            s,
            "The PID gains kp = {kp}, ki = {ki}, kd = {kd} are the project's tuner's (SPEC 6.5): \
             Nelder-Mead over log kp in [0.1, 1000], log ki in [0.01, 1000], log kd in \
             [0.001, 100], minimising the mean output index over 8 paths (seed 11) subject to a \
             mean control effort of at most {} (the finite-time law's mean on the report's 200 \
             paths), budget 80, then validated on 8 fresh paths (seed 12); the constraint held \
             there. Rerun with `backstep simulate --spec {}` (the gains above are the best \
             evaluation's, to 4 digits).\n",
            self.effort_bound, self.pid_spec
        );
        let _ = writeln!(
            s,
            "Differences are the law minus the finite-time law, path by path, with their 95% \
             interval and their size relative to the finite-time law's mean; \"resolves\" is the \
             smallest true difference these {} paths detect with 80 % power ((t_0.975 + t_0.8) sd / sqrt(n), t with n - 1 degrees of freedom). \
             A baseline without a barrier is not stopped at kb1 = {}: the column max |z1| gives \
             the worst path's largest error against it.\n",
            self.runs, self.kb1
        );
        let _ = writeln!(
            s,
            "| Law | Output index | Control effort | Output: law - finite-time | Effort: law - finite-time | max abs z1, worst path | State violation |"
        );
        let _ = writeln!(s, "|---|---:|---:|---:|---:|---:|---:|");
        let mut rows = vec![(
            crate::sim::BASE.to_string(),
            "finite-time (paper)".to_string(),
        )];
        rows.extend(self.laws.iter().map(|(n, l, _)| (n.clone(), l.clone())));
        for (name, label) in rows {
            let Some(variant) = self.statistics.variants.get(&name) else {
                continue;
            };
            let cell = |metric| with_interval(self.scalar(&name, metric));
            let contrast = |metric| match self.against_base(&name, metric) {
                Some(c) => c.cell(),
                None => "-".into(),
            };
            let worst_z1 = variant
                .metric(Metric::MaxAbsZ)
                .and_then(|m| m.channel(0))
                .and_then(|m| m.max)
                .map_or("n/a".into(), |v| format!("{v:.4}"));
            let violation = &variant.p_state_violation;
            let _ = writeln!(
                s,
                "| {label} | {} | {} | {} | {} | {worst_z1} | {} of {} |",
                cell(Metric::OutputIndex),
                cell(Metric::ControlEffortIndex),
                contrast(Metric::OutputIndex),
                contrast(Metric::ControlEffortIndex),
                violation.k,
                violation.n
            );
        }
        let _ = writeln!(s, "\nIn words ({}):\n", example.short);
        for sentence in self.sentences() {
            let _ = writeln!(s, "- {sentence}.");
        }
        let _ = writeln!(s);
        s
    }
}

/// A paired difference against the finite-time law.
struct Contrast {
    mean: f64,
    ci95: Option<[f64; 2]>,
    /// The smallest difference the paths resolve.
    resolves: f64,
    /// The finite-time law's mean.
    base: f64,
}

impl Contrast {
    fn relative(&self, value: f64) -> String {
        format!("{} %", significant(100.0 * value / self.base, 2))
    }

    fn cell(&self) -> String {
        let shown = with_interval(Some(Estimate {
            mean: Some(self.mean),
            ci95: self.ci95,
            n: 0,
        }));
        format!(
            "{shown} ({}; resolves {})",
            self.relative(self.mean),
            significant(self.resolves, 2)
        )
    }

    fn sentence(&self, what: &str) -> String {
        match self.ci95 {
            Some([lo, _]) if lo > 0.0 => format!(
                "{what} larger by {} [{}, {}] ({} of the finite-time law's)",
                significant(self.mean, 3),
                significant(lo, 3),
                significant(self.ci95.map_or(f64::NAN, |c| c[1]), 3),
                self.relative(self.mean)
            ),
            Some([_, hi]) if hi < 0.0 => format!(
                "{what} smaller by {} [{}, {}] ({} of the finite-time law's)",
                significant(-self.mean, 3),
                significant(-hi, 3),
                significant(-self.ci95.map_or(f64::NAN, |c| c[0]), 3),
                self.relative(-self.mean)
            ),
            _ => format!(
                "{what} not told apart from the finite-time law's (difference {}; these paths \
                 resolve {}, {})",
                significant(self.mean, 2),
                significant(self.resolves, 2),
                self.relative(self.resolves)
            ),
        }
    }
}
