//! Checks of the actuator (SPEC 2.3): backlash-like hysteresis (6)–(8), the fault model
//! (5), (83), and the fault effectiveness kappa(t) over the run (Assumption 3).

use crate::sim::actuator::{Actuator, Backlash, Fault, Hysteresis};
use crate::sim::spec::{ActuatorInput, HysteresisInput};

use super::plant::environment_names;
use super::timing::Stepping;
use super::{short, Checker, Limits, MAX_ORDER};

/// Checks the hysteresis parameters (alpha >= 0, c > B1 > 0) and compiles the fault's
/// kappa(t) and omega(t, x). Returns `None` when a fault expression failed to compile.
/// The fault's tables are left without a grid; [`check_effectiveness`] records it.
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
                    tables: Default::default(),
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

/// The most instants at which validation evaluates the fault effectiveness.
pub const KAPPA_CHECK_POINTS: u64 = 4097;

/// The fault effectiveness must lie in (0, 1] over the run (Assumption 3, eq. (83)).
/// Validation checks it at the onset, at t_end and on the sample grid, thinned to at most
/// [`KAPPA_CHECK_POINTS`] instants (every sample while there are no more): its cost is
/// bounded by the size of the spec, not by the length of the run (SPEC 2.7). Nothing is
/// tabulated here: the run's tables are built by the first member that runs
/// ([`crate::sim::actuator::KappaTables`]); validation records their grid.
pub(super) fn check_effectiveness(
    f: &mut Fault,
    stepping: &Stepping,
    dt: f64,
    scheme: crate::sim::spec::Scheme,
    c: &mut Checker,
) {
    let Stepping {
        steps,
        sample_every,
    } = *stepping;
    f.tables = crate::sim::actuator::KappaTables::new(super::levels::kappa_grid(dt, steps, scheme));
    let kappa_at = |t: f64| {
        let mut env = [0.0; MAX_ORDER + 2];
        env[0] = t;
        f.effectiveness.eval(&env)
    };
    let samples = steps / sample_every.max(1);
    let stride = samples.div_ceil(KAPPA_CHECK_POINTS - 1).max(1);
    let t_end = steps as f64 * dt;
    let instants = (0..=samples / stride)
        .map(|k| (k * stride * sample_every) as f64 * dt)
        .chain([f.onset, t_end]);
    // The same expression on the same grid (a study's points that do not move them) is
    // checked once per pass.
    let key = format!(
        "{}|{}|{}|{steps}|{sample_every}",
        f.effectiveness.text(),
        f.onset.to_bits(),
        dt.to_bits()
    );
    if c.cancelled() {
        return;
    }
    let bad = c.pass().effectiveness(key, || {
        instants
            .filter(|&t| t >= f.onset && t <= t_end)
            .map(|t| (t, kappa_at(t)))
            .find(|&(_, kappa)| !(kappa > 0.0 && kappa <= 1.0))
    });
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
