//! The numerical set-up of a run (SPEC 6.1–6.3): the integration scheme, the control
//! timing (sampled-data or continuous-time), the layout of the Brownian path, the
//! settling dwell, and the step-size levels of a convergence study.
//!
//! What this module decides where SPEC 6 is silent:
//! - `control_dt` is a power-of-two multiple of dt when m = control_dt / dt is within
//!   1e-9 (relative) of 2^k; the rejection names the two nearest allowed dt.
//! - A continuous-time controller (`control_dt = 0`) with noise and hysteresis has no
//!   step-size limit (SPEC 6.1); the spec is run, with a warning that says so.

use std::sync::Arc;

use super::actuator::Fault;
use super::brownian::MAX_LEVELS;
use super::plant::{Plant, PlantDerivatives};
use super::result::Warning;
use super::spec::{NoiseChannels, Scheme, SpecInput};
use super::validate::{short, Limits, Problem, Spec, KAPPA_TABLE_STEPS};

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

/// Checks the numerical fields of `input` for a plant of order `n` stepped at `dt` for
/// `steps` steps, and derives what the stepper needs. Problems go to `problems`, warnings
/// to `warnings`.
pub fn check(
    input: &SpecInput,
    plant: Option<&Plant>,
    dt: f64,
    steps: u64,
    limits: &Limits,
    problems: &mut Vec<Problem>,
    warnings: &mut Vec<Warning>,
) -> Option<Numerics> {
    let s = &input.sim;
    let before = problems.len();
    let mut control = Control::Sampled { every: 1 };
    let mut control_dt = dt;
    let mut path_interval = dt;
    let mut path_levels = 0;
    let grid_ok = dt.is_finite() && dt > 0.0;
    match s.control_dt {
        None => {}
        Some(c) if !c.is_finite() || c < 0.0 => problems.push(Problem::new(
            "sim.control_dt",
            format!(
                "must be a finite number >= 0 (got {}); 0 means a continuous-time controller",
                short(c)
            ),
        )),
        Some(0.0) => {
            control = Control::Continuous;
            control_dt = 0.0;
            let hysteretic = !matches!(
                input.actuator.hysteresis,
                super::spec::HysteresisInput::None
            );
            if input.noise.intensity > 0.0 && hysteretic {
                warnings.push(Warning {
                    path: "sim.control_dt".into(),
                    message: "a continuous-time controller with noise and hysteresis has no step-size limit: its indices depend on dt (use control_dt > 0 for a sampled-data controller)".into(),
                });
            }
        }
        Some(c) if grid_ok => {
            let m = c / dt;
            let k = m.log2().round();
            let power = 2f64.powf(k);
            if m < 1.0 - 1e-9 || (m - power).abs() > 1e-9 * power || k > f64::from(MAX_LEVELS) {
                let k_lo = m.log2().floor().clamp(0.0, f64::from(MAX_LEVELS));
                let k_hi = (k_lo + 1.0).min(f64::from(MAX_LEVELS));
                let (fine, coarse) = (c / 2f64.powf(k_hi), c / 2f64.powf(k_lo));
                problems.push(Problem::new(
                    "sim.control_dt",
                    format!(
                        "must be dt times a power of two (control_dt / dt = {}); the nearest allowed dt for control_dt = {} are {} and {}",
                        short(m),
                        short(c),
                        short(coarse),
                        short(fine)
                    ),
                ));
            } else {
                control = Control::Sampled {
                    every: 1u64 << (k as u32),
                };
                control_dt = c;
                path_interval = c;
                path_levels = k as u32;
            }
        }
        Some(_) => {}
    }

    // Schemes (SPEC 6.2): Milstein needs d psi / d x, symbolic for custom plants.
    let mut derivatives = PlantDerivatives::default();
    if let Some(plant) = plant {
        let milstein = s.scheme == Scheme::Milstein;
        if milstein
            && input.noise.channels == NoiseChannels::Independent
            && !plant.diffusion_is_diagonal()
        {
            problems.push(Problem::new(
                "sim.scheme",
                "milstein with independent noise channels needs a diagonal diffusion (psi_i of x_i alone); this plant's psi_i depends on other states, which needs Levy areas: use shared channels or euler_maruyama",
            ));
        }
        derivatives = PlantDerivatives::derive(plant, milstein);
        if let Some(Err(reason)) = &derivatives.diffusion_jacobian {
            let (path, why) = reason
                .split_once(": ")
                .unwrap_or(("plant.diffusion", reason));
            problems.push(Problem::new(path, why.to_string()));
        }
    }

    let t_end = s.t_end;
    let settling_dwell = match s.settling_dwell {
        None => 0.1 * t_end,
        Some(d) => {
            if !d.is_finite() || d < 0.0 || (t_end.is_finite() && d > t_end) {
                problems.push(Problem::new(
                    "sim.settling_dwell",
                    format!(
                        "must lie in [0, t_end = {}] (got {})",
                        short(t_end),
                        short(d)
                    ),
                ));
            }
            d
        }
    };

    let mut convergence_levels = None;
    if input.convergence.is_some() && input.compare.is_some() {
        problems.push(Problem::new(
            "convergence",
            "a convergence study follows one spec: run each variant of `compare` as its own study",
        ));
    }
    if let Some(study) = &input.convergence {
        let levels = study.levels;
        if !(1..=MAX_CONVERGENCE_LEVELS).contains(&levels) {
            problems.push(Problem::new(
                "convergence.levels",
                format!("must be 1 to {MAX_CONVERGENCE_LEVELS} (got {levels})"),
            ));
        } else if path_levels + levels > MAX_LEVELS {
            problems.push(Problem::new(
                "convergence.levels",
                format!(
                    "control_dt / dt = 2^{path_levels} leaves room for at most {} halvings",
                    MAX_LEVELS - path_levels
                ),
            ));
        } else {
            let finest = steps.checked_mul(1u64 << levels);
            match finest {
                Some(finest) if finest <= limits.max_steps => convergence_levels = Some(levels),
                _ => problems.push(Problem {
                    limit: true,
                    ..Problem::new(
                    "convergence.levels",
                    format!(
                        "step limit: the finest level, dt / 2^{levels} = {}, takes {} steps; at most {} per run",
                        short(dt / f64::from(1u32 << levels)),
                        steps.saturating_mul(1u64 << levels),
                        limits.max_steps
                    ),
                )}),
            }
        }
    }

    (problems.len() == before).then(|| Numerics {
        scheme: s.scheme,
        control,
        control_dt,
        path_interval,
        path_levels,
        settling_dwell,
        convergence_levels,
        derivatives: Arc::new(derivatives),
    })
}

/// kappa(t_k) for k = 0..=steps at step dt (NaN before the onset), as the stepper reads it.
pub fn kappa_table(fault: &Fault, dt: f64, steps: u64) -> Arc<[f64]> {
    let mut env = [0.0; super::validate::MAX_ORDER + 2];
    (0..=steps)
        .map(|k| {
            let t = k as f64 * dt;
            if t < fault.onset {
                return f64::NAN;
            }
            env[0] = t;
            fault.effectiveness.eval(&env)
        })
        .collect()
}

/// kappa(t_k + dt/2) for k = 0..steps (NaN before the onset): the middle stages of `rk4`,
/// whose time is k dt + 0.5 dt, computed as the stepper computes it.
pub fn kappa_middle_table(fault: &Fault, dt: f64, steps: u64) -> Arc<[f64]> {
    let mut env = [0.0; super::validate::MAX_ORDER + 2];
    let half = 0.5 * dt;
    (0..steps)
        .map(|k| {
            let t = k as f64 * dt + half;
            if t < fault.onset {
                return f64::NAN;
            }
            env[0] = t;
            fault.effectiveness.eval(&env)
        })
        .collect()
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
            let tabulate = spec.steps <= KAPPA_TABLE_STEPS;
            fault.kappa_table = tabulate.then(|| kappa_table(fault, spec.dt, spec.steps));
            fault.kappa_middle_table = (tabulate && spec.numerics.scheme == Scheme::Rk4)
                .then(|| kappa_middle_table(fault, spec.dt, spec.steps));
        }
        spec
    }
}
