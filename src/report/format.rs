//! How the report writes its numbers: a statistic as mean, interval and count, digits,
//! significant figures, steps in milliseconds, percentages and proportions.

use crate::study::{DifferenceSummary, MetricSummary, Proportion};

/// What a cell of the report shows of a statistic: the mean, its 95% interval and the
/// count it was taken over.
#[derive(Debug, Clone, Copy)]
pub(super) struct Estimate {
    pub(super) mean: Option<f64>,
    pub(super) ci95: Option<[f64; 2]>,
    pub(super) n: usize,
}

impl Estimate {
    pub(super) fn mean_or_nan(estimate: Option<Estimate>) -> f64 {
        estimate.and_then(|e| e.mean).unwrap_or(f64::NAN)
    }
}

impl From<&MetricSummary> for Estimate {
    fn from(summary: &MetricSummary) -> Estimate {
        Estimate {
            mean: summary.mean,
            ci95: summary.ci95,
            n: summary.n,
        }
    }
}

impl From<&DifferenceSummary> for Estimate {
    fn from(summary: &DifferenceSummary) -> Estimate {
        Estimate {
            mean: summary.mean,
            ci95: summary.ci95,
            n: summary.n,
        }
    }
}

/// "mean [lo, hi]" of a statistic with a sensible number of digits.
pub(super) fn with_interval(estimate: Option<Estimate>) -> String {
    match estimate.map(|e| (e.mean, e.ci95)) {
        Some((Some(mean), Some([lo, hi]))) => {
            format!("{} [{}, {}]", digits(mean), digits(lo), digits(hi))
        }
        Some((Some(mean), None)) => digits(mean),
        _ => "n/a".into(),
    }
}

/// "mean [lo, hi] ± error", with a note when the discretisation error is larger than the
/// interval's half-width (the interval then understates how well the value is known).
pub(super) fn with_error(estimate: Option<Estimate>, error: f64) -> String {
    let half_width = estimate
        .and_then(|e| e.ci95)
        .map_or(f64::NAN, |[lo, hi]| (hi - lo) / 2.0);
    let note = if error > half_width {
        " (error > interval)"
    } else {
        ""
    };
    format!(
        "{} ± {}{note}",
        with_interval(estimate),
        significant(error, 2)
    )
}

/// "mean [lo, hi] (n = N)"; "n/a" for a statistic the study does not have.
pub(super) fn with_n(estimate: Option<Estimate>) -> String {
    match estimate {
        Some(e) => format!("{} (n = {})", with_interval(estimate), e.n),
        None => "n/a".into(),
    }
}

pub(super) fn digits(value: f64) -> String {
    let magnitude = value.abs();
    if magnitude >= 1e7 && magnitude.is_finite() {
        format!("{value:.3e}")
    } else if magnitude >= 100.0 {
        format!("{value:.1}")
    } else if magnitude >= 1.0 {
        format!("{value:.3}")
    } else {
        format!("{value:.4}")
    }
}

/// `value` with `figures` significant digits (no exponent; at most 12 decimals).
pub(super) fn significant(value: f64, figures: i32) -> String {
    if value == 0.0 || !value.is_finite() {
        return format!("{value}");
    }
    let exponent = value.abs().log10().floor() as i32;
    let decimals = (figures - 1 - exponent).clamp(0, 12) as usize;
    format!("{value:.decimals$}")
}

/// A step in seconds as milliseconds, without trailing zeros ("1", "0.125").
pub(super) fn ms(seconds: f64) -> String {
    format!("{}", (seconds * 1e9).round() / 1e6)
}

/// "1 halving", "3 halvings".
pub(super) fn halvings(levels: u32) -> String {
    if levels == 1 {
        "1 halving".into()
    } else {
        format!("{levels} halvings")
    }
}

/// A relative error as a percentage with two significant digits.
pub(super) fn percent(relative: f64) -> String {
    format!("{} %", significant(relative * 100.0, 2))
}

pub(super) fn probability(proportion: &Proportion) -> String {
    match (proportion.p, proportion.ci95) {
        (Some(p), Some([lo, hi])) => format!(
            "{p:.3} [{lo:.3}, {hi:.3}] ({} of {})",
            proportion.k, proportion.n
        ),
        _ => "n/a".into(),
    }
}
