//! The numerical fields of a spec (SPEC 6.1–6.3): the control period and its power-of-two
//! rule, the scheme against the plant's diffusion, the settling dwell, and the levels of a
//! convergence study against the step limit.
//!
//! What this check decides where SPEC 6 is silent:
//! - `control_dt` is a power-of-two multiple of dt when m = control_dt / dt is within
//!   1e-9 (relative) of 2^k; the rejection names the two nearest allowed dt.
//! - A continuous-time controller (`control_dt = 0`) with noise and hysteresis has no
//!   step-size limit (SPEC 6.1); the spec is run, with a warning that says so.

use std::sync::Arc;

use super::checked::Limits;
use super::problems::{short, Problem};
use crate::sim::brownian::MAX_LEVELS;
use crate::sim::numerics::{Control, Numerics, MAX_CONVERGENCE_LEVELS};
use crate::sim::plant::{Plant, PlantDerivatives};
use crate::sim::result::Warning;
use crate::sim::spec::{NoiseChannels, Scheme, SpecInput, DEFAULT_ATOL, DEFAULT_RTOL};

/// Checks the numerical fields of `input` for a plant of order `n` stepped at `dt` for
/// `steps` steps, and derives what the stepper needs. Problems go to `problems`, warnings
/// to `warnings`.
pub(super) fn check_numerics(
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
    let adaptive = s.scheme == Scheme::Dopri5;
    let (rtol, atol) = check_tolerances(input, problems);
    if adaptive {
        check_adaptive(input, problems);
        control = Control::Continuous;
        control_dt = 0.0;
    }
    match s.control_dt {
        _ if adaptive => {}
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
                crate::sim::spec::HysteresisInput::None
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
    if let Some((interval, levels)) = check_path_dt(s.path_dt, dt, grid_ok, adaptive, problems) {
        path_interval = interval;
        path_levels = levels;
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
                    "the Brownian path's interval / dt (control_dt or path_dt over dt) = 2^{path_levels} leaves room for at most {} halvings",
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
        rtol,
        atol,
    })
}

/// `sim.path_dt` (SPEC 6.1): the Brownian path's interval H and its bisections
/// log2(H / dt), or None when it is absent (H is then the control period) or wrong (with a
/// problem).
fn check_path_dt(
    path_dt: Option<f64>,
    dt: f64,
    grid_ok: bool,
    adaptive: bool,
    problems: &mut Vec<Problem>,
) -> Option<(f64, u32)> {
    let h = path_dt?;
    if adaptive {
        problems.push(Problem::new(
            "sim.path_dt",
            "dopri5 runs without noise and has no Brownian path: leave sim.path_dt out",
        ));
        return None;
    }
    if !h.is_finite() || h <= 0.0 {
        problems.push(Problem::new(
            "sim.path_dt",
            format!("must be a finite number > 0 (got {})", short(h)),
        ));
        return None;
    }
    if !grid_ok {
        return None;
    }
    let m = h / dt;
    let k = m.log2().round();
    if m < 1.0 - 1e-9 || (m - 2f64.powf(k)).abs() > 1e-9 * m || k > f64::from(MAX_LEVELS) {
        problems.push(Problem::new(
            "sim.path_dt",
            format!(
                "must be dt times a power of two, at most 2^{MAX_LEVELS} (path_dt / dt = {})",
                short(m)
            ),
        ));
        return None;
    }
    Some((h, k as u32))
}

/// What `dopri5` (SPEC 6.2) needs of the rest of the spec: no noise, the continuous-time
/// controller (`control_dt` absent or 0), and no convergence study (its steps are its own).
fn check_adaptive(input: &SpecInput, problems: &mut Vec<Problem>) {
    let intensity = input.noise.intensity;
    if intensity != 0.0 {
        problems.push(Problem::new(
            "noise.intensity",
            format!(
                "must be 0 with sim.scheme = \"dopri5\" (got {}): step-size control needs a noise-free right-hand side; with noise use euler_maruyama, milstein or rk4",
                short(intensity)
            ),
        ));
    }
    if let Some(c) = input.sim.control_dt {
        if c != 0.0 {
            problems.push(Problem::new(
                "sim.control_dt",
                format!(
                    "must be 0 or absent with sim.scheme = \"dopri5\" (got {}): dopri5 evaluates the law continuously; a sampled-data controller needs a fixed-step scheme (euler_maruyama, milstein or rk4)",
                    short(c)
                ),
            ));
        }
    }
    if input.convergence.is_some() {
        problems.push(Problem::new(
            "convergence",
            "a convergence study halves a fixed step: use euler_maruyama, milstein or rk4 (dopri5 chooses its steps by sim.rtol and sim.atol)",
        ));
    }
}

/// `sim.rtol` and `sim.atol`: only under `dopri5`; rtol in [1e-12, 0.1], atol finite and
/// positive (the error norm divides by atol + rtol |y|, SPEC 6.2). The values to step by,
/// or the defaults.
fn check_tolerances(input: &SpecInput, problems: &mut Vec<Problem>) -> (f64, f64) {
    let s = &input.sim;
    let adaptive = s.scheme == Scheme::Dopri5;
    for (path, value) in [("sim.rtol", s.rtol), ("sim.atol", s.atol)] {
        if value.is_some() && !adaptive {
            problems.push(Problem::new(
                path,
                format!(
                    "is the tolerance of the step-size control of sim.scheme = \"dopri5\"; {} steps at the fixed sim.dt (leave {path} out)",
                    s.scheme.as_str()
                ),
            ));
        }
    }
    let rtol = s.rtol.unwrap_or(DEFAULT_RTOL);
    if !(rtol.is_finite() && (1e-12..=0.1).contains(&rtol)) {
        problems.push(Problem::new(
            "sim.rtol",
            format!("must lie in [1e-12, 0.1] (got {})", short(rtol)),
        ));
    }
    let atol = s.atol.unwrap_or(DEFAULT_ATOL);
    if !(atol.is_finite() && atol > 0.0) {
        problems.push(Problem::new(
            "sim.atol",
            format!(
                "must be a finite number > 0 (got {}): the error norm divides by atol + rtol |y|",
                short(atol)
            ),
        ));
    }
    (rtol, atol)
}
