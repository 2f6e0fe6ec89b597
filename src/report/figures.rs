//! Line figures with shaded bands and bound lines, drawn as SVG with plotters: the time
//! series of the paper's figures and the report's probability curves.

use std::path::Path;

use plotters::prelude::*;

use super::ReportError;

/// One curve of a figure.
pub struct Line<'a> {
    pub label: String,
    /// Abscissae: time for the paper's figures, noise intensity for the crossing curves.
    pub t: &'a [f64],
    pub y: Vec<f64>,
    pub color: RGBColor,
    pub dashed: bool,
}

/// A shaded band between two curves (an ensemble's 5-95% quantiles, or the 95% intervals
/// of a curve of probabilities).
pub struct Band<'a> {
    /// The legend entry; an empty label has none (a band that belongs to a labelled line).
    pub label: String,
    pub t: &'a [f64],
    pub lo: Vec<f64>,
    pub hi: Vec<f64>,
    pub color: RGBColor,
}

/// A horizontal line at a bound (kb_1, kc_2 ...), drawn at +value and -value.
pub struct Bound {
    pub label: String,
    pub value: f64,
    pub color: RGBColor,
}

/// Everything one figure shows.
pub struct Figure<'a> {
    pub title: String,
    /// The abscissa's label ("t [s]" for the time series).
    pub x_label: String,
    pub y_label: String,
    /// A fixed ordinate range (probabilities: [0, 1]); None fits the curves and leaves room
    /// for the legend.
    pub y_range: Option<(f64, f64)>,
    /// Whether every point of the curves is marked (curves over a few chosen values).
    pub markers: bool,
    pub bands: Vec<Band<'a>>,
    pub lines: Vec<Line<'a>>,
    pub bounds: Vec<Bound>,
    /// Where the legend goes (out of the way of the curves).
    pub legend: SeriesLabelPosition,
}

/// Colours of the report: finite-time law, baseline, reference, bounds.
pub const FINITE_TIME: RGBColor = RGBColor(31, 119, 180);
pub const BASELINE: RGBColor = RGBColor(214, 39, 40);
pub const REFERENCE: RGBColor = RGBColor(20, 20, 20);
pub const SECOND: RGBColor = RGBColor(44, 160, 44);
pub const BOUND: RGBColor = RGBColor(148, 103, 189);

/// The largest number of points drawn per curve; longer curves are thinned evenly.
const MAX_POINTS: usize = 2501;

fn thin(t: &[f64], y: &[f64]) -> Vec<(f64, f64)> {
    let step = t.len().div_ceil(MAX_POINTS).max(1);
    t.iter()
        .zip(y)
        .enumerate()
        .filter(|(k, _)| k % step == 0 || *k + 1 == t.len())
        .map(|(_, (&t, &y))| (t, y))
        .filter(|(t, y)| t.is_finite() && y.is_finite())
        .collect()
}

/// Draws `figure` into an SVG file at `path`.
pub fn draw(path: &Path, figure: &Figure) -> Result<(), ReportError> {
    draw_inner(path, figure).map_err(|e| ReportError::Figure {
        path: path.to_path_buf(),
        message: e.to_string(),
    })
}

fn draw_inner(path: &Path, figure: &Figure) -> Result<(), Box<dyn std::error::Error>> {
    let mut t_min: f64 = 0.0;
    let mut t_max: f64 = 0.0;
    let mut y_min = f64::INFINITY;
    let mut y_max = f64::NEG_INFINITY;
    let mut include = |values: &[f64]| {
        for &v in values.iter().filter(|v| v.is_finite()) {
            y_min = y_min.min(v);
            y_max = y_max.max(v);
        }
    };
    for band in &figure.bands {
        include(&band.lo);
        include(&band.hi);
        t_min = t_min.min(band.t.first().copied().unwrap_or(0.0));
        t_max = t_max.max(band.t.last().copied().unwrap_or(0.0));
    }
    for line in &figure.lines {
        include(&line.y);
        t_min = t_min.min(line.t.first().copied().unwrap_or(0.0));
        t_max = t_max.max(line.t.last().copied().unwrap_or(0.0));
    }
    for bound in &figure.bounds {
        include(&[bound.value, -bound.value]);
    }
    if !y_min.is_finite() {
        (y_min, y_max) = (-1.0, 1.0);
    }
    let pad = ((y_max - y_min) * 0.06).max(1e-9);
    // Leave room for the legend above or below the curves, where it is placed.
    let entries = figure.lines.len()
        + figure.bands.iter().filter(|b| !b.label.is_empty()).count()
        + figure.bounds.len();
    let room = (y_max - y_min) * 0.12 * entries as f64;
    let (y_lo, y_hi) = match (figure.y_range, &figure.legend) {
        (Some(range), _) => range,
        (None, SeriesLabelPosition::LowerLeft | SeriesLabelPosition::LowerRight) => {
            (y_min - pad - room, y_max + pad)
        }
        (None, _) => (y_min - pad, y_max + pad + room),
    };

    let root = SVGBackend::new(path, (900, 380)).into_drawing_area();
    root.fill(&WHITE)?;
    let mut chart = ChartBuilder::on(&root)
        .caption(&figure.title, ("sans-serif", 18))
        .margin(12)
        .x_label_area_size(36)
        .y_label_area_size(64)
        .build_cartesian_2d(t_min..t_max.max(t_min + 1e-9), y_lo..y_hi)?;
    chart
        .configure_mesh()
        .x_desc(figure.x_label.as_str())
        .y_desc(figure.y_label.as_str())
        .light_line_style(WHITE.mix(0.0))
        .draw()?;

    for band in &figure.bands {
        let upper = thin(band.t, &band.hi);
        let mut lower = thin(band.t, &band.lo);
        lower.reverse();
        let outline: Vec<(f64, f64)> = upper.into_iter().chain(lower).collect();
        let fill = band.color.mix(0.22);
        let drawn = chart.draw_series(std::iter::once(Polygon::new(outline, fill.filled())))?;
        if !band.label.is_empty() {
            drawn
                .label(band.label.as_str())
                .legend(move |(x, y)| Rectangle::new([(x, y - 5), (x + 18, y + 5)], fill.filled()));
        }
    }
    for bound in &figure.bounds {
        let style = ShapeStyle::from(&bound.color).stroke_width(1);
        for sign in [1.0, -1.0] {
            let level = sign * bound.value;
            let series = DashedLineSeries::new(vec![(t_min, level), (t_max, level)], 6, 4, style);
            let drawn = chart.draw_series(series)?;
            if sign > 0.0 {
                drawn
                    .label(bound.label.as_str())
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], style));
            }
        }
    }
    for line in &figure.lines {
        let points = thin(line.t, &line.y);
        let style = ShapeStyle::from(&line.color).stroke_width(if line.dashed { 1 } else { 2 });
        if figure.markers {
            let marker = ShapeStyle::from(&line.color).filled();
            chart.draw_series(points.iter().map(|&point| Circle::new(point, 3, marker)))?;
        }
        let drawn = if line.dashed {
            chart.draw_series(DashedLineSeries::new(points, 5, 3, style))?
        } else {
            chart.draw_series(LineSeries::new(points, style))?
        };
        drawn
            .label(line.label.as_str())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], style));
    }
    chart
        .configure_series_labels()
        .position(figure.legend.clone())
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK.mix(0.4))
        .label_font(("sans-serif", 13))
        .draw()?;
    root.present()?;
    Ok(())
}
