//! The spec at each level of a convergence study (SPEC 6.3): dt halved `level` times on
//! the same control period and Brownian path, with fault tables of its own for the finer grid
//! (built when a member runs).

use super::checked::{Spec, KAPPA_TABLE_STEPS};
use crate::sim::actuator::{KappaGrid, KappaTables};
use crate::sim::numerics::Control;
use crate::sim::spec::Scheme;

/// The grid of a run's effectiveness tables: runs of up to [`KAPPA_TABLE_STEPS`] steps.
/// `dopri5` evaluates kappa at its own times, so it has none.
pub(super) fn kappa_grid(dt: f64, steps: u64, scheme: Scheme) -> Option<KappaGrid> {
    (steps <= KAPPA_TABLE_STEPS && scheme != Scheme::Dopri5).then_some(KappaGrid {
        dt,
        steps,
        middle: scheme == Scheme::Rk4,
    })
}

impl Spec {
    /// The spec at convergence level `level` (SPEC 6.3): dt / 2^level with the same control
    /// period and the same Brownian path, refined by `level` more bisections. Level 0 is
    /// the spec itself (without its study).
    pub fn at_level(&self, level: u32) -> Spec {
        let mut spec = self.clone();
        spec.numerics.convergence_levels = None;
        spec.input.convergence = None;
        spec.variants = self
            .variants
            .iter()
            .map(|(name, variant)| (name.clone(), variant.at_level(level)))
            .collect();
        if level == 0 {
            return spec;
        }
        let factor = 1u64 << level;
        spec.dt = self.dt / factor as f64;
        spec.steps = self.steps * factor;
        spec.sample_every = self.sample_every * factor;
        spec.input.sim.dt = spec.dt;
        if let Control::Sampled { every } = self.numerics.control {
            spec.numerics.control = Control::Sampled {
                every: every * factor,
            };
            spec.input.sim.control_dt = Some(self.numerics.control_dt);
        }
        spec.numerics.path_levels = self.numerics.path_levels + level;
        if let Some(fault) = &mut spec.actuator.fault {
            fault.tables = KappaTables::new(kappa_grid(spec.dt, spec.steps, spec.numerics.scheme));
        }
        spec
    }
}
