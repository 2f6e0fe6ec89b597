//! Checks of the actuator (SPEC 2.3): backlash-like hysteresis (6)–(8), the fault model
//! (5), (83), and the fault effectiveness kappa(t) over the run (Assumption 3).

use crate::sim::actuator::{Actuator, Backlash, Fault, Hysteresis};
use crate::sim::spec::{ActuatorInput, HysteresisInput};

use super::plant::environment_names;
use super::timing::Stepping;
use super::{short, Checker, Limits, KAPPA_TABLE_STEPS, MAX_ORDER};

/// Checks the hysteresis parameters (alpha >= 0, c > B1 > 0) and compiles the fault's
/// kappa(t) and omega(t, x). Returns `None` when a fault expression failed to compile.
/// The fault's kappa table is left empty; [`check_effectiveness`] fills it.
pub(super) fn check_actuator(
    input: &ActuatorInput,
    n: usize,
    limits: &Limits,
    c: &mut Checker,
) -> Option<Actuator> {
    let names = environment_names(n);
    let env_names: Vec<(&str, usize)> = (0..=n).map(|slot| (names[slot].as_str(), slot)).collect();
    let hysteresis = match &input.hysteresis {
        HysteresisInput::None => Hysteresis::None,
        HysteresisInput::BacklashLike {
            alpha,
            c: slope,
            b1,
            rho0,
        } => {
            let p = "actuator.hysteresis";
            c.non_negative(&format!("{p}.alpha"), *alpha);
            c.finite(&format!("{p}.rho0"), *rho0);
            if c.finite(&format!("{p}.b1"), *b1) && *b1 <= 0.0 {
                c.fail(format!("{p}.b1"), format!("must be > 0 (got {b1})"));
            }
            if c.finite(&format!("{p}.c"), *slope) && *slope <= *b1 {
                c.fail(
                    format!("{p}.c"),
                    format!("must be > b1 = {b1} (got {slope}): the model needs c > B1 > 0"),
                );
            }
            Hysteresis::Backlash(Backlash {
                alpha: *alpha,
                c: *slope,
                b1: *b1,
            })
        }
    };
    let rho0 = match &input.hysteresis {
        HysteresisInput::BacklashLike { rho0, .. } => *rho0,
        HysteresisInput::None => 0.0,
    };
    let mut fault = None;
    let mut fault_ok = true;
    if let Some(f) = &input.fault {
        let p = "actuator.fault";
        c.finite(&format!("{p}.onset"), f.onset);
        let effectiveness = c.expression(
            &format!("{p}.effectiveness"),
            &f.effectiveness,
            &env_names[..1],
            "the effectiveness kappa(t) may use t only",
            limits,
        );
        let bias = c.expression(
            &format!("{p}.bias"),
            &f.bias,
            &env_names,
            &format!("the bias omega(t, x) may use t and x1..x{n}"),
            limits,
        );
        match (effectiveness, bias) {
            (Some(effectiveness), Some(bias)) => {
                fault = Some(Fault {
                    onset: f.onset,
                    effectiveness,
                    bias,
                    hysteresis_before_onset: f.hysteresis_before_onset,
                    kappa_table: None,
                    kappa_middle_table: None,
                })
            }
            _ => fault_ok = false,
        }
    }
    fault_ok.then_some(Actuator {
        hysteresis,
        fault,
        rho0,
    })
}

/// The fault effectiveness must lie in (0, 1] over the run (Assumption 3, eq. (83)). It
/// depends on t alone, so for runs of up to [`KAPPA_TABLE_STEPS`] steps it is tabulated at
/// every step t_k = k dt (checked there, and looked up by the stepper); longer runs check it
/// on the sample grid and evaluate it as they go.
pub(super) fn check_effectiveness(f: &mut Fault, stepping: &Stepping, dt: f64, c: &mut Checker) {
    let Stepping {
        steps,
        sample_every,
    } = *stepping;
    let kappa_at = |t: f64| {
        let mut env = [0.0; MAX_ORDER + 2];
        env[0] = t;
        f.effectiveness.eval(&env)
    };
    let mut bad = None;
    if steps <= KAPPA_TABLE_STEPS {
        let table: Vec<f64> = (0..=steps)
            .map(|k| {
                let t = k as f64 * dt;
                if t < f.onset {
                    return f64::NAN;
                }
                let kappa = kappa_at(t);
                if bad.is_none() && !(kappa > 0.0 && kappa <= 1.0) {
                    bad = Some((t, kappa));
                }
                kappa
            })
            .collect();
        f.kappa_table = Some(table.into());
    } else {
        let count = steps / sample_every;
        for k in 0..=count {
            let t = (k * sample_every) as f64 * dt;
            let kappa = kappa_at(t);
            if t >= f.onset && !(kappa > 0.0 && kappa <= 1.0) {
                bad = Some((t, kappa));
                break;
            }
        }
    }
    if let Some((t, kappa)) = bad {
        c.fail(
            "actuator.fault.effectiveness",
            format!(
                "must lie in (0, 1] from the onset to t_end; kappa({}) = {}",
                short(t),
                short(kappa)
            ),
        );
    }
}
