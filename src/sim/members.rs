//! What a checked spec says about its members: whether it is an ensemble or comparison
//! (SPEC 5.5), how many members each variant runs, and the variants by name.

use super::validate::Spec;

/// The name of the spec's own variant, beside the `compare` names.
pub const BASE: &str = "base";

impl Spec {
    /// True for a spec with `ensemble`, or with a non-empty `compare` (a comparison without
    /// `ensemble` is a one-member ensemble); false for a single run and for a convergence
    /// study, whose members run at every level instead (SPEC 6.3).
    pub fn is_ensemble(&self) -> bool {
        if self.is_design() {
            return false;
        }
        !self.is_convergence() && self.input.ensemble.is_some()
            || self
                .input
                .compare
                .as_ref()
                .is_some_and(|variants| !variants.is_empty())
    }

    /// True for a sweep or a tuning run (SPEC 6.5): its points or evaluations are
    /// ensembles of their own.
    pub fn is_design(&self) -> bool {
        self.input.sweep.is_some() || self.input.tune.is_some()
    }

    /// True for a convergence study (SPEC 6.3).
    pub fn is_convergence(&self) -> bool {
        self.numerics.convergence_levels.is_some()
    }

    /// The runs a study takes: members times variants for an ensemble, members times
    /// levels for a convergence study, points (or evaluations and the validation) times
    /// members for a sweep (a tuning run); None for a single run.
    pub fn study_runs(&self) -> Option<usize> {
        if let Some(points) = super::validate::sweep::design_size(&self.input) {
            return Some(points * self.member_count());
        }
        match self.numerics.convergence_levels {
            Some(levels) => Some(self.member_count() * (levels as usize + 1)),
            None => self.is_ensemble().then(|| self.member_count()),
        }
    }

    /// Members per variant: `ensemble.runs`, else 1.
    pub fn member_count(&self) -> usize {
        self.input.ensemble.as_ref().map_or(1, |e| e.runs)
    }

    /// Variant names in order: `base`, then the `compare` names.
    pub fn variant_names(&self) -> Vec<String> {
        std::iter::once(BASE.to_string())
            .chain(self.variants.iter().map(|(name, _)| name.clone()))
            .collect()
    }

    /// The checked spec of a variant: this spec for `base`, else the `compare` entry of that
    /// name (which has no variants of its own). None for an unknown name.
    pub fn variant(&self, name: &str) -> Option<&Spec> {
        if name == BASE {
            Some(self)
        } else {
            self.variants
                .iter()
                .find(|(variant, _)| variant == name)
                .map(|(_, spec)| spec)
        }
    }
}
