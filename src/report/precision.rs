//! The discretisation error of the report's numbers: convergence studies (SPEC 6.3) of the
//! finite-time law and of beta = 1 on the same members and Brownian paths, reduced for each
//! index and for their paired difference to an observed order, a limit and the error of the
//! spec's own dt.
//!
//! What the report decides here:
//! - The difference of the two laws is followed level by level (finite-time minus beta = 1
//!   of the level means, which are over the same members), and extrapolated like an index,
//!   so its error is that of the difference itself, not a sum of the two laws' errors.
//! - The limit and its error follow [`extrapolate`] (SPEC 6.3): Richardson only where the
//!   two finest observed orders agree, its error the correction plus the orders' spread;
//!   otherwise the finest value, its error twice the larger of the last two changes. The
//!   error at dt is |M(dt) - limit| plus the limit's error.

use std::sync::atomic::AtomicBool;

use serde_json::Value;

use super::{ms, percent, prepare, significant, Index, ReportError};
use crate::study::convergence::{extrapolate, run_convergence, Convergence, Extrapolation, Limit};

/// One quantity followed over the levels of a study: its values, its observed orders and
/// limit, and the errors that follow from them.
#[derive(Debug, Clone)]
pub struct Discretisation {
    /// The value at dt, dt/2, ... (level 0 first).
    pub values: Vec<f64>,
    pub estimate: Limit,
    pub limit: f64,
}

impl Discretisation {
    pub fn of(values: Vec<f64>) -> Discretisation {
        let estimate = extrapolate(&values);
        Discretisation {
            limit: estimate.limit,
            values,
            estimate,
        }
    }

    /// The absolute discretisation error of the value at the spec's dt (level 0).
    pub fn error_at_dt(&self) -> f64 {
        self.estimate.error_at(self.values[0])
    }

    /// The same relative to the value at dt.
    pub fn relative_error_at_dt(&self) -> f64 {
        self.error_at_dt() / self.values[0].abs()
    }

    /// The uncertainty the report gives the limit itself.
    pub fn error_of_limit(&self) -> f64 {
        self.estimate.error
    }

    /// "limit ± uncertainty", the limit to the decimals of the uncertainty's two
    /// significant digits.
    pub fn limit_with_uncertainty(&self) -> String {
        let error = self.error_of_limit();
        if !(error > 0.0 && error.is_finite()) {
            return format!("{} ± {}", significant(self.limit, 7), significant(error, 2));
        }
        let decimals = (1 - error.log10().floor() as i32).clamp(0, 10) as usize;
        format!("{:.decimals$} ± {}", self.limit, significant(error, 2))
    }

    /// The observed orders, coarsest first ("1.90, 2.82"; "none" where one is not observed).
    pub fn orders(&self) -> String {
        let orders: Vec<String> = self
            .estimate
            .orders
            .iter()
            .map(|p| p.map_or("none".into(), |p| format!("{p:.2}")))
            .collect();
        if orders.is_empty() {
            "none".into()
        } else {
            orders.join(", ")
        }
    }

    /// "observed order 1.64, Richardson" or why the finest level stands in.
    pub fn method(&self) -> String {
        match (self.estimate.how, self.estimate.order) {
            (Extrapolation::Richardson, Some(order)) => {
                format!("observed order {order:.2}, stable over four levels: Richardson")
            }
            _ => "no stable order: finest level, twice its larger last change".into(),
        }
    }
}

/// Convergence studies of both laws on the same members (SPEC 6.3).
#[derive(Debug, Clone)]
pub struct PairedConvergence {
    pub base: Convergence,
    pub baseline: Convergence,
}

impl PairedConvergence {
    /// Runs the study of `preset` with `overrides` (which may hold an ensemble, never a
    /// comparison) for the finite-time law and for beta = 1, over `levels` halvings of dt.
    pub fn run(
        preset: &str,
        overrides: &Value,
        levels: u32,
        threads: usize,
        what: &str,
    ) -> Result<PairedConvergence, ReportError> {
        let mut baseline_overrides = overrides.clone();
        baseline_overrides["controller"] = serde_json::json!({"beta": 1.0});
        let study = |overrides: &Value, law: &str| -> Result<Convergence, ReportError> {
            let spec = prepare(preset, overrides)?;
            let cancel = AtomicBool::new(false);
            let progress = |done: usize, total: usize| {
                eprint!("\rbackstep: {preset}: {what}, {law}: {done}/{total} runs");
            };
            let report = run_convergence(&spec, levels, threads, &cancel, &progress);
            eprintln!();
            report.convergence.ok_or_else(|| {
                ReportError::Study(format!("{preset}: {what}: the study did not complete"))
            })
        };
        Ok(PairedConvergence {
            base: study(overrides, "finite-time law")?,
            baseline: study(&baseline_overrides, "beta = 1")?,
        })
    }

    /// The step sizes, level 0 first.
    pub fn dts(&self) -> Vec<f64> {
        self.base.levels.iter().map(|l| l.dt).collect()
    }

    /// The members every level ran.
    pub fn members(&self) -> usize {
        self.base.members
    }

    fn values(study: &Convergence, index: Index) -> Vec<f64> {
        study
            .levels
            .iter()
            .map(|l| l.metrics[index.key()])
            .collect()
    }

    /// An index of the finite-time law over the levels.
    pub fn of_base(&self, index: Index) -> Discretisation {
        Discretisation::of(Self::values(&self.base, index))
    }

    /// An index of beta = 1 over the levels.
    pub fn of_baseline(&self, index: Index) -> Discretisation {
        Discretisation::of(Self::values(&self.baseline, index))
    }

    /// The paired difference (finite-time minus beta = 1) of an index over the levels.
    pub fn of_difference(&self, index: Index) -> Discretisation {
        let base = Self::values(&self.base, index);
        let baseline = Self::values(&self.baseline, index);
        Discretisation::of(base.iter().zip(&baseline).map(|(a, b)| a - b).collect())
    }

    /// The levels of both indices and their differences as a Markdown table; with
    /// `with_limits`, also the limits with their uncertainty, the observed orders and the
    /// errors at dt.
    pub fn table(&self, with_limits: bool) -> String {
        let mut s = String::from(
            "| dt [ms] | Output, finite-time | Output, beta = 1 | Output, difference \
             | Effort, finite-time | Effort, beta = 1 | Effort, difference | Completed |\n\
             |---:|---:|---:|---:|---:|---:|---:|---:|\n",
        );
        let followed: Vec<Discretisation> = Index::BOTH
            .iter()
            .flat_map(|&i| [self.of_base(i), self.of_baseline(i), self.of_difference(i)])
            .collect();
        let completed = |level: usize| {
            self.base.levels[level]
                .completed
                .min(self.baseline.levels[level].completed)
        };
        for (level, dt) in self.dts().iter().enumerate() {
            let cells: Vec<String> = followed
                .iter()
                .map(|d| significant(d.values[level], 7))
                .collect();
            s.push_str(&format!(
                "| {} | {} | {} of {} |\n",
                ms(*dt),
                cells.join(" | "),
                completed(level),
                self.members()
            ));
        }
        if !with_limits {
            return s;
        }
        let row = |label: &str, cell: &dyn Fn(&Discretisation) -> String| {
            let cells: Vec<String> = followed.iter().map(cell).collect();
            format!("| {label} | {} | |\n", cells.join(" | "))
        };
        s.push_str(&row("limit dt -> 0", &|d| d.limit_with_uncertainty()));
        s.push_str(&row("observed orders", &|d| d.orders()));
        s.push_str(&row("estimate", &|d| match d.estimate.how {
            Extrapolation::Richardson => "Richardson".into(),
            Extrapolation::Finest => "finest".into(),
        }));
        let dt = self.dts()[0];
        s.push_str(&row(&format!("error at dt = {} ms", ms(dt)), &|d| {
            format!(
                "{} ({})",
                significant(d.error_at_dt(), 2),
                percent(d.relative_error_at_dt())
            )
        }));
        s
    }

    /// The JSON the report keeps beside itself.
    pub fn to_json(&self) -> Value {
        serde_json::json!({"finite_time": self.base, "beta1": self.baseline})
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// On M(h) = 2 + 3 h^2 at h = 0.4, 0.2, 0.1, 0.05 the orders agree (2, 2): the limit is
    /// 2, its error the correction 0.0075, the error at the first step 0.48 plus that; three
    /// values give one order, which is not enough: the finest stands in with twice its
    /// larger last change (0.36); two values likewise.
    #[test]
    fn the_errors_follow_the_extrapolation() {
        let d = Discretisation::of(vec![2.48, 2.12, 2.03, 2.0075]);
        assert_eq!(d.estimate.how, Extrapolation::Richardson);
        assert!((d.estimate.order.unwrap() - 2.0).abs() < 1e-9);
        assert!((d.limit - 2.0).abs() < 1e-12);
        assert!((d.error_of_limit() - 0.0075).abs() < 1e-9);
        assert!((d.error_at_dt() - 0.4875).abs() < 1e-9);
        assert!((d.relative_error_at_dt() - 0.4875 / 2.48).abs() < 1e-9);
        assert_eq!(d.orders(), "2.00, 2.00");
        let three = Discretisation::of(vec![2.48, 2.12, 2.03]);
        assert_eq!(three.estimate.how, Extrapolation::Finest);
        assert!((three.limit - 2.03).abs() < 1e-12);
        assert!((three.error_of_limit() - 0.72).abs() < 1e-12);
        assert!((three.error_at_dt() - (0.45 + 0.72)).abs() < 1e-12);
        let two = Discretisation::of(vec![2.48, 2.12]);
        assert_eq!(two.estimate.how, Extrapolation::Finest);
        assert!((two.error_at_dt() - (0.36 + 0.72)).abs() < 1e-12);
        assert!((two.error_of_limit() - 0.72).abs() < 1e-12);
    }
}
