//! The plan of whichever kind of study a spec is, for the code that runs any of them (a
//! replica helping with a chunk): one module above the plans, so that `plan` knows none
//! of them.

use std::ops::Range;
use std::sync::atomic::AtomicBool;

use super::convergence::ConvergencePlan;
use super::plan::{run_chunk, Plan};
use super::sweep::SweepPlan;
use super::EnsemblePlan;
use crate::sim::{Limits, Spec};

/// The plan of a checked study spec: an ensemble (or comparison), a convergence study or
/// a sweep. Tuning is sequential (each evaluation depends on the ones before) and has none.
pub enum AnyPlan {
    Ensemble(Box<EnsemblePlan>),
    Convergence(ConvergencePlan),
    Sweep(SweepPlan),
}

impl AnyPlan {
    /// The plan of `spec`; None for a single run or a tuning study.
    pub fn of(spec: &Spec, limits: &Limits) -> Option<AnyPlan> {
        if spec.is_design() {
            return (spec.input.tune.is_none())
                .then(|| AnyPlan::Sweep(SweepPlan::new(spec, limits)));
        }
        if spec.is_convergence() {
            let levels = spec.numerics.convergence_levels.unwrap_or(1);
            return Some(AnyPlan::Convergence(ConvergencePlan::new(spec, levels)));
        }
        spec.is_ensemble()
            .then(|| AnyPlan::Ensemble(Box::new(EnsemblePlan::new(spec))))
    }

    pub fn items(&self) -> usize {
        match self {
            AnyPlan::Ensemble(plan) => plan.items(),
            AnyPlan::Convergence(plan) => plan.items(),
            AnyPlan::Sweep(plan) => plan.items(),
        }
    }

    /// [`run_chunk`] of whichever plan this is.
    pub fn run_chunk(
        &self,
        range: Range<usize>,
        threads: usize,
        cancel: &AtomicBool,
    ) -> Option<Vec<u8>> {
        match self {
            AnyPlan::Ensemble(plan) => run_chunk(&**plan, range, threads, cancel),
            AnyPlan::Convergence(plan) => run_chunk(plan, range, threads, cancel),
            AnyPlan::Sweep(plan) => run_chunk(plan, range, threads, cancel),
        }
    }
}
