//! Checks of a comparison (SPEC 5.5): each variant is the base spec with a merge patch,
//! checked as a whole spec, on the base's ensemble and noise paths.

use crate::sim::numerics::Numerics;
use crate::sim::result::Warning;
use crate::sim::spec::SpecInput;

use super::{parse_document, Checker, Limits, Problem, Spec};

/// Checks the variants of `input.compare` and returns them, named; none when the spec
/// has no `compare`. A variant's problems are reported under `compare[k].overrides`.
/// Returns `None` when any variant has a problem or there are too many.
pub(super) fn check_variants(
    input: &SpecInput,
    limits: &Limits,
    c: &mut Checker,
) -> Option<Vec<(String, Spec)>> {
    let mut checked = Vec::new();
    let Some(variants) = &input.compare else {
        return Some(checked);
    };
    if variants.len() > limits.max_variants {
        c.over_limit(
            "compare",
            format!(
                "variant limit: at most {} variants (got {})",
                limits.max_variants,
                variants.len()
            ),
        );
        return None;
    }
    let mut base = serde_json::to_value(input).expect("a spec serialises");
    if let Some(map) = base.as_object_mut() {
        map.remove("compare");
        // A sweep or tune moves the base and its variants together (SPEC 6.5).
        map.remove("sweep");
        map.remove("tune");
    }
    let mut seen = std::collections::HashSet::new();
    for (k, variant) in variants.iter().enumerate() {
        let path = format!("compare[{k}]");
        if variant.name.trim().is_empty() || variant.name == "base" {
            c.fail(
                format!("{path}.name"),
                "must be a non-empty name other than `base`",
            );
        } else if !seen.insert(variant.name.clone()) {
            c.fail(
                format!("{path}.name"),
                format!("`{}` names two variants", variant.name),
            );
        }
        if !(variant.overrides.is_object() || variant.overrides.is_null()) {
            c.fail(
                format!("{path}.overrides"),
                "must be an object (a JSON merge patch)",
            );
            continue;
        }
        let mut document = base.clone();
        if variant.overrides.is_object() {
            json_patch::merge(&mut document, &variant.overrides);
        }
        let prefix = format!("{path}.overrides");
        let result = parse_document(&document).and_then(|v| {
            if v.ensemble != input.ensemble {
                return Err(vec![Problem::new(
                    "ensemble",
                    "a variant runs on the base's ensemble; it may not change it",
                )]);
            }
            if v.noise.seed != input.noise.seed {
                return Err(vec![Problem::new(
                    "noise.seed",
                    "a variant runs on the base's noise paths; it may not change the seed",
                )]);
            }
            super::validate_in(v, limits, c.inner())
        });
        match result {
            Ok(variant_spec) => checked.push((variant.name.clone(), variant_spec)),
            Err(inner) => {
                for p in inner {
                    c.push(Problem {
                        path: if p.path.is_empty() {
                            prefix.clone()
                        } else {
                            format!("{prefix}.{}", p.path)
                        },
                        ..p
                    });
                }
            }
        }
    }
    c.is_clean().then_some(checked)
}

/// A warning for each variant whose Brownian path is not the base's (SPEC 5.5, 6.1): with
/// noise, a variant that changes the control period (or dt past the path's interval) without
/// `sim.path_dt` draws its path on other intervals, so its members are not paired with the
/// base's path by path.
pub(super) fn path_warnings(
    variants: &[(String, Spec)],
    base: &Numerics,
    input: &SpecInput,
) -> Vec<Warning> {
    variants
        .iter()
        .enumerate()
        .filter(|(_, (_, v))| {
            (input.noise.intensity > 0.0 || v.intensity > 0.0)
                && v.numerics.path_interval != base.path_interval
        })
        .map(|(k, (name, v))| Warning {
            path: format!("compare[{k}].overrides.sim"),
            message: format!(
                "variant `{name}` draws its Brownian path on intervals of {} s against the base's {} s, so its paths are not the base's: set the same sim.path_dt in the base and the variant to pair them",
                v.numerics.path_interval, base.path_interval
            ),
        })
        .collect()
}
