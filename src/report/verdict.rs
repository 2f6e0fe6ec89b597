//! The report's decisions, typed: whether the paper's ordering of two methods holds for a
//! paired difference, given its 95% interval and its discretisation error, and whether a
//! probability moves with the step size.

use crate::study::Proportion;

/// Why a difference does not decide the paper's ordering.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Unresolved {
    /// The 95% interval contains 0.
    IntervalContainsZero,
    /// The interval excludes 0, but by no more than the difference's discretisation error:
    /// the step size could account for the sign.
    WithinDiscretisationError,
}

/// Whether the paper's ordering of the two methods (the sign of proposed - existing) holds
/// for a paired difference.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    /// The interval excludes 0 on the paper's side, farther from 0 than the discretisation
    /// error.
    Holds,
    NotResolved(Unresolved),
    /// The interval excludes 0 on the other side, farther from 0 than the discretisation
    /// error.
    Reversed,
    /// There is no interval (fewer than two paths) or no finite error.
    NotAvailable,
}

impl Verdict {
    /// The verdict on the paper's ordering (`paper_difference` = proposed - existing) for a
    /// difference with 95% interval `interval` (a point [d, d] for a deterministic one) and
    /// absolute discretisation error `discretisation_error` (None for a model that is
    /// judged at its own step size only).
    pub fn of(
        paper_difference: f64,
        interval: Option<[f64; 2]>,
        discretisation_error: Option<f64>,
    ) -> Verdict {
        let Some([lo, hi]) = interval else {
            return Verdict::NotAvailable;
        };
        if !(lo.is_finite() && hi.is_finite()) {
            return Verdict::NotAvailable;
        }
        if lo <= 0.0 && hi >= 0.0 {
            return Verdict::NotResolved(Unresolved::IntervalContainsZero);
        }
        let distance_from_zero = lo.abs().min(hi.abs());
        match discretisation_error {
            Some(error) if !error.is_finite() => return Verdict::NotAvailable,
            Some(error) if distance_from_zero <= error => {
                return Verdict::NotResolved(Unresolved::WithinDiscretisationError)
            }
            _ => {}
        }
        if (paper_difference < 0.0) == (hi < 0.0) {
            Verdict::Holds
        } else {
            Verdict::Reversed
        }
    }

    /// The verdict in a word or two, as the findings state it.
    pub fn word(self) -> &'static str {
        match self {
            Verdict::Holds => "holds",
            Verdict::NotResolved(_) => "not resolved",
            Verdict::Reversed => "reversed",
            Verdict::NotAvailable => "n/a",
        }
    }

    /// Why, in a clause, for a verdict reached on `basis`.
    pub fn reason(self, basis: Basis) -> &'static str {
        use Unresolved::*;
        match (basis, self) {
            (_, Verdict::NotAvailable) => "no interval or no error estimate",
            (Basis::Converged, Verdict::Holds | Verdict::Reversed) => {
                "the interval excludes 0 by more than the discretisation error"
            }
            (Basis::Converged, Verdict::NotResolved(WithinDiscretisationError)) => {
                "the interval excludes 0 by less than the discretisation error"
            }
            (Basis::Converged | Basis::AtOwnStep, Verdict::NotResolved(IntervalContainsZero)) => {
                "the interval contains 0"
            }
            (Basis::AtOwnStep, Verdict::Holds | Verdict::Reversed) => {
                "the interval excludes 0 at this dt; the model has no limit to compare with"
            }
            (Basis::AtOwnStep, Verdict::NotResolved(WithinDiscretisationError)) => {
                "the interval excludes 0 by less than the discretisation error"
            }
            (Basis::Deterministic, Verdict::Holds | Verdict::Reversed) => {
                "the difference exceeds its discretisation error"
            }
            (Basis::Deterministic, Verdict::NotResolved(_)) => {
                "the difference is within its discretisation error"
            }
        }
    }

    /// The verdict with its reason, as a table cell.
    pub fn cell(self, paper_difference: f64, basis: Basis) -> String {
        let paper = if paper_difference < 0.0 { "<" } else { ">" };
        format!(
            "**{}** (paper: proposed {paper} existing; {})",
            self.word(),
            self.reason(basis)
        )
    }
}

/// What a verdict was reached on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Basis {
    /// A 95% interval and the discretisation error of a model that converges in dt.
    Converged,
    /// A 95% interval at the model's own dt, without an error (the v1 model has no limit).
    AtOwnStep,
    /// A deterministic value (a point interval) and its discretisation error.
    Deterministic,
}

/// How a probability at a fine step size stands against the same at a coarse one.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StepDependence {
    /// The 95% intervals are disjoint, the fine one lower.
    Falls,
    /// The 95% intervals are disjoint, the fine one higher.
    Rises,
    /// The intervals overlap: no dependence on the step size is resolved.
    NotResolved,
    /// A probability without an interval (no paths).
    NotAvailable,
}

impl StepDependence {
    /// Compares the probability at the coarse step with the one at the fine step by their
    /// Wilson intervals. Disjoint 95% intervals are a conservative test of a difference.
    pub fn of(coarse: &Proportion, fine: &Proportion) -> StepDependence {
        match (coarse.ci95, fine.ci95) {
            (Some([coarse_lo, coarse_hi]), Some([fine_lo, fine_hi])) => {
                if fine_hi < coarse_lo {
                    StepDependence::Falls
                } else if fine_lo > coarse_hi {
                    StepDependence::Rises
                } else {
                    StepDependence::NotResolved
                }
            }
            _ => StepDependence::NotAvailable,
        }
    }

    pub fn word(self) -> &'static str {
        match self {
            StepDependence::Falls => "falls with dt",
            StepDependence::Rises => "rises with dt",
            StepDependence::NotResolved => "no change resolved",
            StepDependence::NotAvailable => "n/a",
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The four outcomes on a paper that has proposed < existing, and the discretisation
    /// error that turns an excluded 0 into "not resolved".
    #[test]
    fn a_verdict_needs_the_interval_clear_of_zero_by_more_than_the_error() {
        assert_eq!(Verdict::of(-1.0, Some([-3.0, -2.0]), None), Verdict::Holds);
        assert_eq!(
            Verdict::of(-1.0, Some([-3.0, -2.0]), Some(1.9)),
            Verdict::Holds
        );
        assert_eq!(
            Verdict::of(-1.0, Some([-3.0, -2.0]), Some(2.0)),
            Verdict::NotResolved(Unresolved::WithinDiscretisationError)
        );
        assert_eq!(
            Verdict::of(-1.0, Some([-3.0, 0.5]), Some(0.0)),
            Verdict::NotResolved(Unresolved::IntervalContainsZero)
        );
        assert_eq!(
            Verdict::of(-1.0, Some([2.0, 3.0]), Some(1.0)),
            Verdict::Reversed
        );
        assert_eq!(
            Verdict::of(1.0, Some([2.0, 3.0]), Some(1.0)),
            Verdict::Holds
        );
        assert_eq!(
            Verdict::of(1.0, Some([2.0, 3.0]), Some(f64::NAN)),
            Verdict::NotAvailable
        );
        assert_eq!(Verdict::of(1.0, None, Some(0.0)), Verdict::NotAvailable);
        // A deterministic difference is a point: it holds if it is farther from 0 than
        // its error.
        assert_eq!(
            Verdict::of(-1.0, Some([-0.5, -0.5]), Some(0.1)),
            Verdict::Holds
        );
        assert_eq!(
            Verdict::of(-1.0, Some([-0.05, -0.05]), Some(0.1)),
            Verdict::NotResolved(Unresolved::WithinDiscretisationError)
        );
    }

    /// 60 of 200 against 20 of 200 is resolved (disjoint Wilson intervals), 60 against 50
    /// is not.
    #[test]
    fn a_step_dependence_needs_disjoint_wilson_intervals() {
        let p = |k| Proportion::of(k, 200);
        assert_eq!(StepDependence::of(&p(60), &p(20)), StepDependence::Falls);
        assert_eq!(StepDependence::of(&p(20), &p(60)), StepDependence::Rises);
        assert_eq!(
            StepDependence::of(&p(60), &p(50)),
            StepDependence::NotResolved
        );
        assert_eq!(
            StepDependence::of(&Proportion::of(0, 0), &p(1)),
            StepDependence::NotAvailable
        );
    }
}
