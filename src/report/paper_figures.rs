//! The paper's Figures 2-11 from a representative path of the sampled-data model and the
//! ensemble bands of both laws.

use std::path::Path;

use plotters::prelude::SeriesLabelPosition;

use super::figures::{self, Band, Bound, Figure, Line};
use super::{Example, ReportError};
use crate::sim::Spec;
use crate::study::{self, Bands};

/// A column of a recorded run by name.
fn column<'a>(names: &[String], columns: &'a [Vec<f64>], name: &str) -> &'a [f64] {
    let k = names.iter().position(|n| n == name).expect("column");
    &columns[k]
}

#[allow(clippy::too_many_arguments)]
pub(super) fn draw_figures(
    example: &Example,
    spec: &Spec,
    (base_bands, baseline_bands): (&Bands, &Bands),
    runs: usize,
    names: &[String],
    base: &[Vec<f64>],
    baseline: &[Vec<f64>],
    representative: usize,
    figure_dir: &Path,
) -> Result<Vec<(String, String)>, ReportError> {
    let band_t = &base_bands.t;
    let t = column(names, base, "t");
    let t_baseline = column(names, baseline, "t");
    // The 5-95% band of one quantity of the finite-time law (empty if there is none).
    let band = |quantity: Option<&study::Band>, label: &str| Band {
        label: format!("{label}: 5-95% of {runs} paths"),
        t: band_t,
        lo: quantity.map_or_else(Vec::new, |q| q.q05.clone()),
        hi: quantity.map_or_else(Vec::new, |q| q.q95.clone()),
        color: figures::FINITE_TIME,
    };
    // A recorded column of the finite-time run (`base`) or of the baseline's.
    let line = |of_baseline: bool, name: &str, label: &str, color, dashed| {
        let (t, columns) = if of_baseline {
            (t_baseline, baseline)
        } else {
            (t, base)
        };
        Line {
            label: label.to_string(),
            t,
            y: column(names, columns, name).to_vec(),
            color,
            dashed,
        }
    };
    let path_note = format!("path {representative}");
    let kb = &spec.controller.kb;
    let kc = spec.kc.clone().unwrap_or_default();
    let [fig_y, fig_z, fig_x, fig_theta, fig_u] = example.figures;
    let prefix = example.preset;
    let z1_base: Vec<f64> = column(names, base, "z1").to_vec();
    let z1_baseline: Vec<f64> = column(names, baseline, "z1").to_vec();
    let list = vec![
        (
            format!("{prefix}-y.svg"),
            format!("Fig. {fig_y}: y and y_d"),
            Figure {
                title: format!("{}: y and y_d ({path_note}; cf. paper Fig. {fig_y})", prefix),
                x_label: "t [s]".into(),
                y_range: None,
                markers: false,
                y_label: "y = x1".into(),
                bands: vec![band(base_bands.x.first(), "y, finite-time")],
                lines: vec![
                    line(false, "yd", "y_d", figures::REFERENCE, true),
                    line(false, "x1", "y, finite-time law", figures::FINITE_TIME, false),
                    line(true, "x1", "y, beta = 1", figures::BASELINE, false),
                ],
                bounds: vec![],
                legend: SeriesLabelPosition::UpperRight,
            },
        ),
        (
            format!("{prefix}-z1.svg"),
            format!("Fig. {fig_z}: tracking error z1"),
            Figure {
                title: format!("{prefix}: tracking error z1 = y - y_d ({path_note}; cf. Fig. {fig_z})"),
                x_label: "t [s]".into(),
                y_range: None,
                markers: false,
                y_label: "z1".into(),
                bands: vec![band(Some(&base_bands.e), "z1, finite-time")],
                lines: vec![
                    Line {
                        label: "z1, finite-time law".into(),
                        t,
                        y: z1_base,
                        color: figures::FINITE_TIME,
                        dashed: false,
                    },
                    Line {
                        label: "z1, beta = 1".into(),
                        t: t_baseline,
                        y: z1_baseline,
                        color: figures::BASELINE,
                        dashed: false,
                    },
                ],
                bounds: vec![Bound {
                    label: format!("+/- kb1 = {}", kb[0]),
                    value: kb[0],
                    color: figures::BOUND,
                }],
                legend: SeriesLabelPosition::UpperRight,
            },
        ),
        (
            format!("{prefix}-x2.svg"),
            format!("Fig. {fig_x}: state x2"),
            Figure {
                title: format!("{prefix}: state x2 ({path_note}; cf. Fig. {fig_x})"),
                x_label: "t [s]".into(),
                y_range: None,
                markers: false,
                y_label: "x2".into(),
                bands: vec![band(base_bands.x.get(1), "x2, finite-time")],
                lines: vec![
                    line(false, "x2", "x2, finite-time law", figures::FINITE_TIME, false),
                    line(true, "x2", "x2, beta = 1", figures::BASELINE, false),
                ],
                bounds: kc
                    .get(1)
                    .map(|&value| Bound {
                        label: format!("+/- kc2 = {value}"),
                        value,
                        color: figures::BOUND,
                    })
                    .into_iter()
                    .collect(),
                legend: SeriesLabelPosition::UpperRight,
            },
        ),
        (
            format!("{prefix}-theta.svg"),
            format!("Fig. {fig_theta}: adaptive parameters"),
            Figure {
                title: format!("{prefix}: adaptive parameters theta1, theta2 ({path_note}; cf. Fig. {fig_theta})"),
                x_label: "t [s]".into(),
                y_range: None,
                markers: false,
                y_label: "theta".into(),
                bands: vec![],
                lines: vec![
                    line(false, "theta1", "theta1, finite-time law", figures::FINITE_TIME, false),
                    line(false, "theta2", "theta2, finite-time law", figures::SECOND, false),
                    line(true, "theta1", "theta1, beta = 1", figures::BASELINE, true),
                    line(true, "theta2", "theta2, beta = 1", figures::BOUND, true),
                ],
                bounds: vec![],
                legend: SeriesLabelPosition::UpperLeft,
            },
        ),
        (
            format!("{prefix}-vu.svg"),
            format!("Fig. {fig_u}: control v and plant input u"),
            Figure {
                title: format!("{prefix}: controller output v and plant input u ({path_note}; cf. Fig. {fig_u})"),
                x_label: "t [s]".into(),
                y_range: None,
                markers: false,
                y_label: "v, u".into(),
                bands: vec![band(Some(&base_bands.u), "u, finite-time")],
                lines: vec![
                    line(false, "v", "v, finite-time law", figures::SECOND, false),
                    line(false, "u", "u, finite-time law", figures::FINITE_TIME, false),
                ],
                bounds: vec![],
                legend: SeriesLabelPosition::UpperRight,
            },
        ),
        (
            format!("{prefix}-error-bands.svg"),
            "Ensemble bands of y - y_d, both laws".into(),
            Figure {
                title: format!("{prefix}: y - y_d over {runs} paired paths, median and 5-95% band"),
                x_label: "t [s]".into(),
                y_range: None,
                markers: false,
                y_label: "y - y_d".into(),
                bands: vec![
                    Band {
                        label: "finite-time law, 5-95%".into(),
                        t: band_t,
                        lo: base_bands.e.q05.clone(),
                        hi: base_bands.e.q95.clone(),
                        color: figures::FINITE_TIME,
                    },
                    Band {
                        label: "beta = 1, 5-95%".into(),
                        t: band_t,
                        lo: baseline_bands.e.q05.clone(),
                        hi: baseline_bands.e.q95.clone(),
                        color: figures::BASELINE,
                    },
                ],
                lines: vec![
                    Line {
                        label: "finite-time law, median".into(),
                        t: band_t,
                        y: base_bands.e.q50.clone(),
                        color: figures::FINITE_TIME,
                        dashed: false,
                    },
                    Line {
                        label: "beta = 1, median".into(),
                        t: band_t,
                        y: baseline_bands.e.q50.clone(),
                        color: figures::BASELINE,
                        dashed: false,
                    },
                ],
                bounds: vec![],
                legend: SeriesLabelPosition::UpperRight,
            },
        ),
    ];
    let mut written = Vec::new();
    for (file, caption, figure) in list {
        figures::draw(&figure_dir.join(&file), &figure)?;
        written.push((file, caption));
    }
    Ok(written)
}
