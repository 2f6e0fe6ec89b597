//! What can be said of the closed loop before it runs (SPEC 2.7): feasibility at t = 0,
//! an error, and the conditions of the theorem's guarantee, warnings.

use crate::sim::controller::{ControlOutput, Controller};
use crate::sim::plant::Plant;
use crate::sim::reference::Reference;
use crate::sim::result::Warning;
use crate::sim::spec::ControllerInput;

use super::{short, Checker};

/// Feasibility at t = 0 (SPEC 2.7): the barrier functions need |z_i(0)| < kb_i, with
/// z_1 = x_1 - y_d and z_i = x_i - alpha_{i-1} (SPEC 2.4). Returns false, with the problem
/// reported at `sim.x0`, when the law is undefined or not finite at x(0).
pub(super) fn check_feasibility(
    controller: &Controller,
    x0: &[f64],
    theta0: &[f64],
    reference: &Reference,
    n: usize,
    c: &mut Checker,
) -> bool {
    let mut out = ControlOutput::new(n);
    let Err(crossed) = controller.evaluate(x0, theta0, &reference.at(0.0), &mut out) else {
        // A law without a barrier does not stop at a NaN: it must be finite at x(0). (The
        // barrier law stops there itself; a non-finite v later ends its run as diverged.)
        if !controller.has_barrier() && !out.v.is_finite() {
            c.fail(
                "sim.x0",
                format!(
                    "the law is not finite at t = 0: v(0) = {} (check the gains, network widths and grids)",
                    out.v
                ),
            );
            return false;
        }
        return true;
    };
    let i = crossed.channel + 1;
    if !crossed.z.is_finite() {
        c.fail(
            "sim.x0",
            format!(
                "the law is not finite at t = 0: z{i}(0) = {} (check the gains, network widths and grids of the earlier steps)",
                crossed.z
            ),
        );
        return false;
    }
    let mut reason = format!(
        "infeasible initial state: z{i}(0) = {:.4} lies outside its barrier, |z{i}(0)| must be < kb{i} = {}",
        crossed.z, crossed.kb
    );
    if i > 1 {
        reason.push_str(&format!(
            " (z{i}(0) = x{i}(0) - alpha{}(0) with alpha{}(0) = {:.4}); start closer to the reference or widen kb{i}",
            i - 1,
            i - 1,
            out.alpha[i - 2]
        ));
    }
    c.fail("sim.x0", reason);
    false
}

/// Warnings, not errors (SPEC 2.7): the run goes ahead. The guarantee |x_i| < kc_i needs
/// kb_1 <= kc_1 - max|y_d|, and kb_i = kc_i - A_i with |alpha_{i-1}| < A_i; a custom plant
/// whose last drift does not use u cannot be controlled.
pub(super) fn warnings(
    controller: &ControllerInput,
    kc: Option<&[f64]>,
    reference: &Reference,
    plant: &Plant,
    n: usize,
) -> Vec<Warning> {
    let ctl = controller;
    let mut warnings = Vec::new();
    if let Some(kc) = kc {
        let bound = reference.bound();
        if ctl.kb[0] > kc[0] - bound {
            warnings.push(Warning {
                path: "controller.kb[0]".into(),
                message: format!(
                    "kb1 = {} > kc1 - max|yd| = {} - {} = {}: the guarantee |x1| < kc1 needs kb1 <= kc1 - max|yd|",
                    ctl.kb[0],
                    kc[0],
                    short(bound),
                    short(kc[0] - bound)
                ),
            });
        }
        for (i, (&kb, &kci)) in ctl.kb.iter().zip(kc).enumerate().skip(1) {
            if kb > kci {
                warnings.push(Warning {
                    path: format!("controller.kb[{i}]"),
                    message: format!(
                        "kb{} = {} > kc{} = {}: the guarantee |x{}| < kc{} needs kb{} = kc{} - A{} with |alpha{}| < A{}",
                        i + 1, kb, i + 1, kci, i + 1, i + 1, i + 1, i + 1, i + 1, i, i + 1
                    ),
                });
            }
        }
    }
    if let Plant::Custom { drift, .. } = plant {
        if !drift[n - 1].variables().iter().any(|v| v == "u") {
            warnings.push(Warning {
                path: format!("plant.drift[{}]", n - 1),
                message: "the last drift does not use u: the control has no effect".into(),
            });
        }
    }
    warnings
}
