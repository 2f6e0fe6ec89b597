//! The cost of a job (SPEC 2.7): the one function behind the service's job cost limit
//! (`--max-job-steps`) and a workspace's `max_steps_per_job` quota.
//!
//! A job's cost is counted in member-steps, the time points that its runs integrate:
//!
//!     points x variants x levels x (members + tables) x time points
//!
//! - points: a sweep's points, or a tune's evaluations (its budget and the validation on
//!   fresh paths); 1 for other jobs; a sweep sums its points' own costs, since an axis may
//!   move the time grid;
//! - variants: the base and each `compare` entry;
//! - levels: a convergence study's step factor 2^(L+1) - 1 (level l runs 2^l times the
//!   steps); 1 without one;
//! - members: `ensemble.runs`, else 1;
//! - tables: the fault effectiveness tables a run grid needs (one of kappa(t_k), one more of
//!   kappa(t_k + dt/2) under `rk4`), each as many evaluations as time points; 0 without a
//!   fault or on a run too long to tabulate;
//! - time points: N + 1 = t_end / dt + 1 of the longest variant.

use super::checked::{Spec, KAPPA_TABLE_STEPS};
use crate::sim::spec::{Scheme, SpecInput};

/// The factors of one evaluation of a spec: what a sweep point or a tune evaluation costs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RunCost {
    pub variants: u64,
    pub levels: u64,
    pub members: u64,
    pub tables: u64,
    pub time_points: u64,
}

impl RunCost {
    /// The factors of a spec as it arrived (before it is compiled), on `steps`.
    pub fn of_input(input: &SpecInput, steps: u64) -> Option<RunCost> {
        let levels = match &input.convergence {
            None => 1,
            Some(study) => 2u64.checked_pow(study.levels.min(63) + 1)? - 1,
        };
        Some(RunCost {
            variants: 1 + input.compare.as_ref().map_or(0, |v| v.len() as u64),
            levels,
            members: input.ensemble.as_ref().map_or(1, |e| e.runs as u64),
            tables: tables(input.actuator.fault.is_some(), steps, input.sim.scheme),
            time_points: steps.checked_add(1)?,
        })
    }

    /// The factors of a checked spec (its longest variant's time points).
    pub fn of(spec: &Spec) -> RunCost {
        let steps = spec
            .variants
            .iter()
            .map(|(_, variant)| variant.steps)
            .chain([spec.steps])
            .max()
            .unwrap_or(spec.steps);
        let levels = spec.numerics.convergence_levels.map_or(1u64, |levels| {
            2u64.saturating_pow(levels.min(63) + 1).saturating_sub(1)
        });
        RunCost {
            variants: spec.variants.len() as u64 + 1,
            levels,
            members: spec.member_count() as u64,
            tables: tables(spec.actuator.fault.is_some(), steps, spec.numerics.scheme),
            time_points: steps.saturating_add(1),
        }
    }

    /// variants x levels x (members + tables) x time points; None past u64.
    pub fn total(&self) -> Option<u64> {
        self.variants
            .checked_mul(self.levels)?
            .checked_mul(self.members.checked_add(self.tables)?)?
            .checked_mul(self.time_points)
    }

    /// The product spelled out, for the limit's reason.
    pub fn spelled(&self) -> String {
        let levels = if self.levels > 1 {
            format!(" x {} (levels' step factor)", self.levels)
        } else {
            String::new()
        };
        let runs = if self.tables > 0 {
            format!("({} members + {} fault tables)", self.members, self.tables)
        } else {
            format!("{} members", self.members)
        };
        format!(
            "{} variants{levels} x {runs} x {} time points",
            self.variants, self.time_points
        )
    }
}

/// The fault effectiveness tables of one run grid (see [`crate::sim::actuator::KappaTables`]).
fn tables(fault: bool, steps: u64, scheme: Scheme) -> u64 {
    if !fault || steps > KAPPA_TABLE_STEPS || scheme == Scheme::Dopri5 {
        0
    } else if scheme == Scheme::Rk4 {
        2
    } else {
        1
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_cost_is_the_product_of_its_factors() {
        let cost = RunCost {
            variants: 3,
            levels: 7,
            members: 10,
            tables: 2,
            time_points: 1001,
        };
        assert_eq!(cost.total(), Some(3 * 7 * 12 * 1001));
        assert_eq!(
            cost.spelled(),
            "3 variants x 7 (levels' step factor) x (10 members + 2 fault tables) x 1001 time points"
        );
        let huge = RunCost {
            members: u64::MAX / 2,
            ..cost
        };
        assert_eq!(huge.total(), None);
    }
}
