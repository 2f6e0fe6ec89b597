//! The baselines' Pareto fronts over a gain scale (SPEC 2.4, 6.5): the finite-time law,
//! beta = 1, the quartic V without a barrier, the law without adaptation and the tuned PID,
//! each with its gains scaled by s (lambda for the backstepping laws, kp, ki and kd together
//! for the PID), every law and scale on the same paired paths of the sampled-data model.
//! Each law's front is the set of its scales that no other scale of the same law beats on
//! mean output index and mean control effort at once (`study::pareto::front`).

use std::fmt::Write as _;
use std::path::Path;
use std::sync::atomic::AtomicBool;

use plotters::prelude::SeriesLabelPosition;
use serde::Serialize;
use serde_json::{json, Value};

use super::figures::{self, Figure, Line};
use super::{prepare, with_interval, Estimate, Example, ReportError, ReproduceArgs};
use crate::study::{self, pareto, Metric, Statistics};

/// The gain scales.
pub(super) const SCALES: [f64; 5] = [0.5, 0.707, 1.0, 1.414, 2.0];

/// One law: its variant name, label and the overrides at scale s.
struct Law {
    name: &'static str,
    label: &'static str,
    overrides: Box<dyn Fn(f64) -> Value>,
}

/// What the study found for one example.
#[derive(Debug, Clone, Serialize)]
pub(super) struct GainFronts {
    runs: usize,
    /// (variant name, label) in table order.
    laws: Vec<(String, String)>,
    /// One study per scale, every law a variant of it.
    scales: Vec<(f64, Statistics)>,
}

impl GainFronts {
    pub(super) fn run(
        example: &Example,
        args: &ReproduceArgs,
        threads: usize,
    ) -> Result<GainFronts, ReportError> {
        let preset = example.preset;
        let base = prepare(preset, &json!({}))?;
        let lambda = base.input.controller.lambda.clone();
        let pid = example.pid;
        let scaled = move |s: f64| -> Vec<f64> { lambda.iter().map(|l| l * s).collect() };
        let laws: Vec<Law> = vec![
            Law {
                name: "beta1",
                label: "beta = 1",
                overrides: Box::new({
                    let scaled = scaled.clone();
                    move |s| json!({"controller": {"beta": 1.0, "lambda": scaled(s)}})
                }),
            },
            Law {
                name: "quartic",
                label: "no barrier (quartic V)",
                overrides: Box::new({
                    let scaled = scaled.clone();
                    move |s| json!({"controller": {"barrier": "none", "lambda": scaled(s)}})
                }),
            },
            Law {
                name: "no_adaptation",
                label: "no adaptation",
                overrides: Box::new({
                    let scaled = scaled.clone();
                    move |s| json!({"controller": {"adapt": false, "lambda": scaled(s)}})
                }),
            },
            Law {
                name: "pid",
                label: "PID (tuned)",
                overrides: Box::new(move |s| {
                    json!({"controller": {"law": "pid", "pid": {"kp": pid.kp * s,
                        "ki": pid.ki * s, "kd": pid.kd * s, "v_max": pid.v_max}}})
                }),
            },
        ];
        let mut scales = Vec::new();
        for s in SCALES {
            let compare: Vec<Value> = laws
                .iter()
                .map(|law| json!({"name": law.name, "overrides": (law.overrides)(s)}))
                .collect();
            let spec = prepare(
                preset,
                &json!({"controller": {"lambda": scaled(s)},
                        "ensemble": {"runs": args.front_runs, "seed": args.seed},
                        "compare": compare}),
            )?;
            let cancel = AtomicBool::new(false);
            let members = spec.member_count();
            let progress = |done: usize, _: &Statistics| {
                eprint!("\rbackstep: {preset}: gain fronts, s = {s}: {done}/{members} runs");
            };
            let mut statistics = study::run(&spec, threads, &progress, &cancel).statistics;
            eprintln!();
            statistics.bands = None;
            scales.push((s, statistics));
        }
        let mut names = vec![(
            crate::sim::BASE.to_string(),
            "finite-time (paper)".to_string(),
        )];
        names.extend(
            laws.iter()
                .map(|l| (l.name.to_string(), l.label.to_string())),
        );
        Ok(GainFronts {
            runs: args.front_runs,
            laws: names,
            scales,
        })
    }

    fn estimate(statistics: &Statistics, variant: &str, metric: Metric) -> Option<Estimate> {
        statistics
            .variants
            .get(variant)?
            .metric(metric)?
            .scalar()
            .map(Estimate::from)
    }

    /// The paths of a law at a scale on which some |x_i| reached kc_i, and the paths.
    fn violations(statistics: &Statistics, variant: &str) -> (usize, usize) {
        statistics
            .variants
            .get(variant)
            .map_or((0, 0), |v| (v.p_state_violation.k, v.p_state_violation.n))
    }

    /// The (mean output, mean effort) of a law at every scale; NaN (left off the front and
    /// the figure) where some path violated the state constraints: such a point has left
    /// the problem's constraints, and its means can be astronomically large.
    fn points(&self, variant: &str) -> Vec<(f64, f64)> {
        self.scales
            .iter()
            .map(|(_, statistics)| {
                if Self::violations(statistics, variant).0 > 0 {
                    return (f64::NAN, f64::NAN);
                }
                let mean =
                    |metric| Estimate::mean_or_nan(Self::estimate(statistics, variant, metric));
                (mean(Metric::OutputIndex), mean(Metric::ControlEffortIndex))
            })
            .collect()
    }

    /// The scales on a law's front.
    fn front(&self, variant: &str) -> Vec<usize> {
        pareto::front(&self.points(variant))
    }

    /// Draws the fronts: mean output index against mean control effort, one curve per law
    /// through its scales.
    pub(super) fn draw(&self, example: &Example, path: &Path) -> Result<(), ReportError> {
        let colours = [
            figures::FINITE_TIME,
            figures::BASELINE,
            figures::SECOND,
            figures::BOUND,
            figures::REFERENCE,
        ];
        let points: Vec<Vec<(f64, f64)>> = self.laws.iter().map(|(n, _)| self.points(n)).collect();
        let efforts: Vec<Vec<f64>> = points
            .iter()
            .map(|p| p.iter().map(|q| q.1).collect())
            .collect();
        let lines = self
            .laws
            .iter()
            .enumerate()
            .map(|(k, (_, label))| Line {
                label: label.clone(),
                t: &efforts[k],
                y: points[k].iter().map(|q| q.0).collect(),
                color: colours[k % colours.len()],
                dashed: k > 0,
            })
            .collect();
        figures::draw(
            path,
            &Figure {
                title: format!(
                    "{}: mean output index against mean control effort, gains scaled by {:?}, {} paths",
                    example.preset, SCALES, self.runs
                ),
                x_label: "mean control effort index".into(),
                y_label: "mean output index".into(),
                y_range: None,
                markers: true,
                bands: Vec::new(),
                lines,
                bounds: Vec::new(),
                legend: SeriesLabelPosition::UpperRight,
            },
        )
    }

    /// The report's section on the fronts.
    pub(super) fn section(&self, figure: &str) -> String {
        let mut s = String::new();
        let _ = writeln!(
            s,
            "### 10. The baselines' Pareto fronts over a gain scale\n"
        );
        let _ = writeln!(
            s,
            "Each law with its gains scaled by s = {:?} (lambda for the backstepping laws; kp, \
             ki and kd together for the PID, its anti-windup bound kept), every law and scale \
             on the same {} paired paths of the sampled-data model (fewer than section 7, to \
             keep `backstep reproduce` within minutes; the intervals say what that allows). A \
             scale is on its law's front when no other scale of the same law has both a \
             smaller mean output index and a smaller mean control effort. s = 1 is section 7's \
             gains on fewer paths. A scale on which some path violated the state constraints \
             (|x_i| >= kc_i) is left off the front and the figure (its row says how many).\n",
            SCALES, self.runs
        );
        let _ = writeln!(
            s,
            "| Law | s | Output index | Control effort | State violation | On the law's front |"
        );
        let _ = writeln!(s, "|---|---:|---:|---:|---:|---|");
        for (name, label) in &self.laws {
            let front = self.front(name);
            for (k, (scale, statistics)) in self.scales.iter().enumerate() {
                let cell = |metric| with_interval(Self::estimate(statistics, name, metric));
                let (violated, paths) = Self::violations(statistics, name);
                let on_front = if violated > 0 {
                    "left off (constraints violated)"
                } else if front.contains(&k) {
                    "yes"
                } else {
                    "no"
                };
                let _ = writeln!(
                    s,
                    "| {label} | {scale} | {} | {} | {violated} of {paths} | {on_front} |",
                    cell(Metric::OutputIndex),
                    cell(Metric::ControlEffortIndex),
                );
            }
        }
        let _ = writeln!(
            s,
            "\n**Mean output index against mean control effort, each law through its scales.**\n\n\
             ![The baselines' fronts over a gain scale](figures/{figure})\n"
        );
        s
    }
}
