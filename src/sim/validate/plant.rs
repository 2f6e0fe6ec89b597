//! Checks of the plant (SPEC 2.1, eq. (1)), the reference it tracks (SPEC 2.2) and the
//! state constraints kc it should stay within.

use crate::sim::plant::Plant;
use crate::sim::reference::Reference;
use crate::sim::spec::{ConstraintsInput, PlantInput, ReferenceInput};

use super::{Checker, Limits, MAX_ORDER};

/// Names of the expression environment `[t, x1, .., xn, u]`.
pub(super) fn environment_names(n: usize) -> Vec<String> {
    let mut names = vec!["t".to_string()];
    names.extend((1..=n).map(|i| format!("x{i}")));
    names.push("u".into());
    names
}

/// Checks the plant and finds its order n. Returns `None` when n cannot be known (a custom
/// plant with no drift, or more than [`MAX_ORDER`]): nothing else can be checked then.
/// Otherwise returns n and the compiled plant, `None` if an expression failed to compile.
///
/// A custom plant is in pure-feedback form, eq. (1): drift i uses x1..x_{i+1}, the last
/// drift uses x1..xn and u, diffusion i uses x1..x_i.
pub(super) fn check_plant(
    input: &PlantInput,
    limits: &Limits,
    c: &mut Checker,
) -> Option<(usize, Option<Plant>)> {
    Some(match input {
        PlantInput::Example1 => (2, Some(Plant::Example1)),
        PlantInput::Manipulator {
            mass,
            length,
            gravity,
            damping,
        } => {
            c.positive("plant.mass", *mass);
            c.positive("plant.length", *length);
            c.finite("plant.gravity", *gravity);
            c.non_negative("plant.damping", *damping);
            (
                2,
                Some(Plant::Manipulator {
                    mass: *mass,
                    length: *length,
                    gravity: *gravity,
                    damping: *damping,
                }),
            )
        }
        PlantInput::Custom { drift, diffusion } => {
            let n = drift.len();
            if n == 0 || n > MAX_ORDER {
                c.fail(
                    "plant.drift",
                    format!("must have 1 to {MAX_ORDER} expressions (got {n})"),
                );
                return None;
            }
            if diffusion.len() != n {
                c.fail(
                    "plant.diffusion",
                    format!(
                        "must have {n} expressions, one per drift (got {})",
                        diffusion.len()
                    ),
                );
            }
            let env: Vec<String> = environment_names(n);
            let u_slot = n + 1;
            let mut compiled_drift = Vec::new();
            let mut compiled_diffusion = Vec::new();
            for (i, text) in drift.iter().enumerate() {
                // Pure-feedback form: f_i(x_1..x_{i+1}), and f_n(x_1..x_n, u).
                let highest = (i + 2).min(n);
                let mut allowed: Vec<(&str, usize)> = (0..=highest)
                    .map(|slot| (env[slot].as_str(), slot))
                    .collect();
                let rule = if i + 1 == n {
                    allowed.push(("u", u_slot));
                    format!("drift {} may use t, x1..x{n} and u", i + 1)
                } else {
                    format!(
                        "drift {} may use t and x1..x{} only (pure-feedback form); u enters the last drift only",
                        i + 1,
                        highest
                    )
                };
                let path = format!("plant.drift[{i}]");
                if let Some(e) = c.expression(&path, text, &allowed, &rule, limits) {
                    compiled_drift.push(e);
                }
            }
            for (i, text) in diffusion.iter().enumerate().take(n) {
                let allowed: Vec<(&str, usize)> =
                    (0..=i + 1).map(|slot| (env[slot].as_str(), slot)).collect();
                let rule = format!("diffusion {} may use t and x1..x{} only", i + 1, i + 1);
                let path = format!("plant.diffusion[{i}]");
                if let Some(e) = c.expression(&path, text, &allowed, &rule, limits) {
                    compiled_diffusion.push(e);
                }
            }
            let complete = compiled_drift.len() == n && compiled_diffusion.len() == n;
            (
                n,
                complete.then_some(Plant::Custom {
                    drift: compiled_drift,
                    diffusion: compiled_diffusion,
                }),
            )
        }
    })
}

/// Checks the reference y_d(t) = offset + sum_k a_k sin(w_k t + phi_k) (SPEC 2.2) and
/// returns it.
pub(super) fn check_reference(input: &ReferenceInput, c: &mut Checker) -> Reference {
    c.finite("reference.offset", input.offset);
    for (k, sine) in input.sines.iter().enumerate() {
        c.finite(&format!("reference.sines[{k}].amplitude"), sine.amplitude);
        c.finite(&format!("reference.sines[{k}].frequency"), sine.frequency);
        c.finite(&format!("reference.sines[{k}].phase"), sine.phase);
    }
    Reference {
        offset: input.offset,
        sines: input
            .sines
            .iter()
            .map(|s| (s.amplitude, s.frequency, s.phase))
            .collect(),
    }
}

/// Checks the state constraints |x_i| < kc_i (one positive kc_i per state) and returns kc.
pub(super) fn check_constraints(
    input: Option<&ConstraintsInput>,
    n: usize,
    c: &mut Checker,
) -> Option<Vec<f64>> {
    let kc = input.map(|k| k.kc.clone());
    if let Some(kc) = &kc {
        if c.length("constraints.kc", kc, n) {
            c.each_positive("constraints.kc", kc);
        }
    }
    kc
}
