//! The probability that a path crosses a barrier (|z_i| >= kb_i) over a short horizon,
//! against the noise intensity, for the v1 discrete model and the sampled-data model, each
//! at a coarse and a fine integration step: what changes with dt is numerical.

use std::path::Path;
use std::sync::atomic::AtomicBool;

use plotters::prelude::SeriesLabelPosition;
use serde_json::{json, Value};

use super::figures::{self, Band, Figure, Line};
use super::verdict::StepDependence;
use super::{ms, prepare, Example, Model, ReportError, ReproduceArgs};
use crate::study::{self, Proportion, Statistics};

/// The fine step is the coarse one divided by this (a power of two, so that the
/// sampled-data model at the fine step runs on the same Brownian path, SPEC 6.1).
pub const REFINEMENT: u32 = 8;

/// The four columns of the study, in table order: (model, refined?).
pub const COLUMNS: [(Model, bool); 4] = [
    (Model::V1, false),
    (Model::V1, true),
    (Model::SampledData, false),
    (Model::SampledData, true),
];

/// The probabilities at one intensity, in the order of [`COLUMNS`].
#[derive(Debug, Clone, serde::Serialize)]
pub struct CrossingRow {
    pub intensity: f64,
    pub p_barrier_crossed: [Proportion; 4],
}

impl CrossingRow {
    /// How the crossing probability of `model` moves from the coarse to the fine step.
    pub fn dependence(&self, model: Model) -> StepDependence {
        let at = |refined: bool| {
            COLUMNS
                .iter()
                .position(|&c| c == (model, refined))
                .expect("a column")
        };
        StepDependence::of(
            &self.p_barrier_crossed[at(false)],
            &self.p_barrier_crossed[at(true)],
        )
    }
}

/// The study of one example: the finite-time law at every intensity and step.
#[derive(Debug, Clone, serde::Serialize)]
pub struct CrossingSweep {
    /// The horizon [s]: every run is the preset cut at this time.
    pub horizon: f64,
    pub coarse_dt: f64,
    pub fine_dt: f64,
    pub runs: usize,
    pub rows: Vec<CrossingRow>,
}

impl CrossingSweep {
    pub fn run(
        example: &Example,
        args: &ReproduceArgs,
        coarse_dt: f64,
        threads: usize,
    ) -> Result<CrossingSweep, ReportError> {
        let fine_dt = coarse_dt / f64::from(REFINEMENT);
        let total = example.intensities.len() * COLUMNS.len();
        let mut rows = Vec::new();
        for (i, &intensity) in example.intensities.iter().enumerate() {
            let mut cells = Vec::new();
            for (j, &(model, refined)) in COLUMNS.iter().enumerate() {
                let dt = if refined { fine_dt } else { coarse_dt };
                let overrides = json!({
                    "noise": {"intensity": intensity},
                    "sim": model.sim(dt, args.crossing_horizon),
                    "ensemble": {"runs": args.crossing_runs, "seed": args.seed},
                });
                let spec = prepare(example.preset, &overrides)?;
                let cancel = AtomicBool::new(false);
                let progress = |done: usize, _: &Statistics| {
                    eprint!(
                        "\rbackstep: {}: crossing study {}/{total}: {done}/{} paths   ",
                        example.preset,
                        i * COLUMNS.len() + j + 1,
                        args.crossing_runs
                    );
                };
                let report = study::run(&spec, threads, &progress, &cancel);
                let base = report
                    .statistics
                    .variants
                    .get(crate::sim::BASE)
                    .ok_or_else(|| ReportError::study("the crossing study has no base variant"))?;
                cells.push(base.p_barrier_crossed.clone());
            }
            rows.push(CrossingRow {
                intensity,
                p_barrier_crossed: cells.try_into().expect("four columns"),
            });
        }
        eprintln!();
        Ok(CrossingSweep {
            horizon: args.crossing_horizon,
            coarse_dt,
            fine_dt,
            runs: args.crossing_runs,
            rows,
        })
    }

    fn column_label(&self, (model, refined): (Model, bool)) -> String {
        let dt = if refined {
            self.fine_dt
        } else {
            self.coarse_dt
        };
        format!("{}, dt = {} ms", model.short(), ms(dt))
    }

    /// The probabilities with their Wilson intervals, and per model whether they move with
    /// dt.
    pub fn table(&self) -> String {
        let labels: Vec<String> = COLUMNS.iter().map(|&c| self.column_label(c)).collect();
        let mut s = format!(
            "| Noise intensity | {} | v1: dt -> dt/{REFINEMENT} | {} | {} | sampled-data: dt -> dt/{REFINEMENT} |\n\
             |---:|---:|---:|---|---:|---:|---|\n",
            labels[0..2].join(" | "),
            labels[2],
            labels[3],
        );
        for row in &self.rows {
            let p: Vec<String> = row.p_barrier_crossed.iter().map(proportion).collect();
            s.push_str(&format!(
                "| {} | {} | {} | {} | {} | {} | {} |\n",
                row.intensity,
                p[0],
                p[1],
                row.dependence(Model::V1).word(),
                p[2],
                p[3],
                row.dependence(Model::SampledData).word(),
            ));
        }
        s
    }

    /// The probabilities against the intensity, with their intervals shaded.
    pub fn draw(&self, example: &Example, path: &Path) -> Result<(), ReportError> {
        let intensities: Vec<f64> = self.rows.iter().map(|r| r.intensity).collect();
        let colours = [
            figures::BASELINE,
            figures::BOUND,
            figures::FINITE_TIME,
            figures::SECOND,
        ];
        let column = |j: usize, read: fn(&Proportion) -> Option<f64>| -> Vec<f64> {
            self.rows
                .iter()
                .map(|r| read(&r.p_barrier_crossed[j]).unwrap_or(f64::NAN))
                .collect()
        };
        let figure = Figure {
            title: format!(
                "{}: P(barrier crossed by t = {} s), finite-time law, {} paths each, 95% Wilson bands",
                example.preset, self.horizon, self.runs
            ),
            x_label: "noise intensity".into(),
            y_label: "probability".into(),
            y_range: Some((-0.02, 1.02)),
            markers: true,
            bands: (0..COLUMNS.len())
                .map(|j| Band {
                    label: String::new(),
                    t: &intensities,
                    lo: column(j, |p| p.ci95.map(|c| c[0])),
                    hi: column(j, |p| p.ci95.map(|c| c[1])),
                    color: colours[j],
                })
                .collect(),
            lines: COLUMNS
                .iter()
                .enumerate()
                .map(|(j, &c)| Line {
                    label: self.column_label(c),
                    t: &intensities,
                    y: column(j, |p| p.p),
                    color: colours[j],
                    dashed: c.1,
                })
                .collect(),
            bounds: vec![],
            legend: SeriesLabelPosition::UpperLeft,
        };
        figures::draw(path, &figure)
    }

    pub fn to_json(&self) -> Value {
        serde_json::to_value(self).expect("json")
    }
}

/// "0.340 [0.280, 0.406] (68/200)".
fn proportion(p: &Proportion) -> String {
    match (p.p, p.ci95) {
        (Some(value), Some([lo, hi])) => {
            format!("{value:.3} [{lo:.3}, {hi:.3}] ({}/{})", p.k, p.n)
        }
        _ => "n/a".into(),
    }
}
