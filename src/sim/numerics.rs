//! The numerical set-up of a run (SPEC 6.1–6.3): the integration scheme, the control
//! timing (sampled-data or continuous-time), the layout of the Brownian path, the
//! settling dwell, and the step-size levels of a convergence study.
//!
//! Validation (`validate::numerics`) checks the fields and builds [`Numerics`];
//! `validate::levels` derives the spec of each level of a convergence study.

use std::sync::Arc;

use super::actuator::Fault;
use super::plant::PlantDerivatives;
use super::spec::Scheme;

/// The most step-size halvings of a convergence study.
pub const MAX_CONVERGENCE_LEVELS: u32 = 8;

/// When the controller computes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Control {
    /// At every `every`-th integration step (m = control_dt / dt = 2^k), held in between.
    Sampled { every: u64 },
    /// Part of the right-hand side: at every step, and at every stage of `rk4`.
    Continuous,
}

/// The numerical set-up of a checked spec.
#[derive(Debug, Clone)]
pub struct Numerics {
    pub scheme: Scheme,
    pub control: Control,
    /// The control period [s]; 0 for a continuous-time controller.
    pub control_dt: f64,
    /// Length [s] of the intervals whose increments come from the member's stream.
    pub path_interval: f64,
    /// Bisections of each path interval: 2^path_levels integration steps per interval.
    pub path_levels: u32,
    /// |z1| must stay in the band this long [s] at the end for a run to count as settled.
    pub settling_dwell: f64,
    /// The halvings of a convergence study, if the spec asks for one.
    pub convergence_levels: Option<u32>,
    /// Symbolic derivatives of a custom plant (control gain, Milstein's Jacobian).
    pub derivatives: Arc<PlantDerivatives>,
}

/// Points of an effectiveness table between two evaluations of the expression itself when
/// the table follows by recurrence (see [`kappa_table`]).
pub const KAPPA_RESYNC: u64 = 64;

/// kappa(t_k) for k = 0..=steps at step dt (NaN before the onset), as the stepper reads it.
///
/// An effectiveness of the form a + b exp(c t) (the presets', [`crate::sim::expr::Expression::exp_affine`])
/// follows on the grid by one multiplication a point: kappa(t_{k+1}) - a = (kappa(t_k) - a) q
/// with q = exp(c dt), from the expression's own value every [`KAPPA_RESYNC`] points. The
/// relative error of a value is then below about 70 ulp of b exp(c t) plus one of a (SPEC
/// 6.1); any other expression is evaluated at every point.
pub fn kappa_table(fault: &Fault, dt: f64, steps: u64) -> Arc<[f64]> {
    grid_table(fault, dt, steps + 1, |k| k as f64 * dt)
}

/// kappa(t_k + dt/2) for k = 0..steps (NaN before the onset): the middle stages of `rk4`,
/// whose time is k dt + 0.5 dt, computed as the stepper computes it; by recurrence as in
/// [`kappa_table`].
pub fn kappa_middle_table(fault: &Fault, dt: f64, steps: u64) -> Arc<[f64]> {
    let half = 0.5 * dt;
    grid_table(fault, dt, steps, |k| k as f64 * dt + half)
}

/// kappa at `time(k)` for k = 0..count, consecutive points dt apart.
fn grid_table(fault: &Fault, dt: f64, count: u64, time: impl Fn(u64) -> f64) -> Arc<[f64]> {
    // kappa depends on t alone (slot 0 of the environment).
    let mut env = [0.0f64; 1];
    let shape = fault.effectiveness.exp_affine(0);
    let factor = shape.map(|s| (s.rate * dt).exp()).filter(|q| q.is_finite());
    let mut values = Vec::with_capacity(count as usize);
    // kappa - a at the previous point, and the points since the last exact value.
    let (mut term, mut since) = (f64::NAN, KAPPA_RESYNC);
    for k in 0..count {
        let t = time(k);
        if t < fault.onset {
            values.push(f64::NAN);
            continue;
        }
        let value = match (shape, factor) {
            (Some(shape), Some(q)) if since < KAPPA_RESYNC => {
                since += 1;
                term *= q;
                shape.offset + term
            }
            _ => {
                env[0] = t;
                let value = fault.effectiveness.eval(&env);
                if let Some(shape) = shape {
                    since = 1;
                    term = value - shape.offset;
                }
                value
            }
        };
        values.push(value);
    }
    values.into()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::actuator::{Fault, KappaTables};
    use crate::sim::expr::Expression;

    fn fault(effectiveness: &str) -> Fault {
        Fault {
            onset: 10.0,
            effectiveness: Expression::compile(effectiveness, &[("t", 0)]).unwrap(),
            bias: Expression::compile("0", &[]).unwrap(),
            hysteresis_before_onset: false,
            tables: KappaTables::new(None),
        }
    }

    /// The recurrence-built tables are the expression's values to within 1e-14 relative
    /// over a long run (2 million steps past the onset), NaN before the onset, exact at every
    /// resync; an expression of another shape is tabulated bit for bit.
    #[test]
    fn recurrence_tables_are_the_expression_to_rounding() {
        let dt = 1e-4;
        let steps = 2_100_000;
        for text in [
            "0.2 + 0.8*exp(-0.2*t)",
            "1 - 0.5*exp(0.002*t - 1)",
            "0.5 + 0.4*sin(t)",
        ] {
            let f = fault(text);
            let recurrence = f.effectiveness.exp_affine(0).is_some();
            for (table, half) in [
                (kappa_table(&f, dt, steps), 0.0),
                (kappa_middle_table(&f, dt, steps), 0.5 * dt),
            ] {
                let mut worst = 0.0f64;
                for (k, &value) in table.iter().enumerate() {
                    let t = k as f64 * dt + half;
                    let exact = f.effectiveness.eval(&[t]);
                    if t < f.onset {
                        assert!(value.is_nan(), "{text}: k = {k}");
                        continue;
                    }
                    worst = worst.max((value - exact).abs() / exact.abs());
                    if !recurrence {
                        assert_eq!(value, exact, "{text}: k = {k}");
                    }
                }
                assert!(worst <= 1e-14, "{text}: {worst:e}");
                assert_eq!(recurrence, worst > 0.0, "{text}: {worst:e}");
            }
        }
    }
}
