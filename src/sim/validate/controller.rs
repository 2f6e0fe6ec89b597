//! Checks of the controller (SPEC 2.4, eqs. (20), (30), (45), (65), (70)): the gains
//! beta, lambda, sigma, gamma, kb, the initial estimates theta(0) and the RBF networks.

use crate::sim::controller::{Controller, Pid, Signal};
use crate::sim::rbf::Network;
use crate::sim::spec::{BarrierInput, ControllerInput, LawInput};

use super::{short, Checker, Limits, MAX_NETWORK_INPUTS};

/// What the controller check compiled. The law itself is built by [`Self::build`] only once
/// the whole spec has passed, since [`Controller::new`] trusts its gains and networks.
pub(super) struct CheckedController {
    /// theta(0), zeros when the spec leaves it out.
    pub(super) theta0: Vec<f64>,
    networks: Vec<Network>,
    network_inputs: Vec<Vec<Signal>>,
}

impl CheckedController {
    /// The law of eqs. (30), (45), (65) with the adaptive laws (20), (70), or a baseline of
    /// SPEC 2.4. The PID law's filter starts at the measurement: theta_2(0) = x_1(0).
    pub(super) fn build(self, input: &ControllerInput, x0: &[f64]) -> (Controller, Vec<f64>) {
        let mut theta0 = self.theta0;
        let controller = Controller::new(
            input.beta,
            [
                input.lambda.clone(),
                input.sigma.clone(),
                input.gamma.clone(),
                input.kb.clone(),
            ],
            self.networks,
            self.network_inputs,
        )
        .with_barrier(input.barrier == BarrierInput::Blf)
        .with_adapt(input.adapt);
        let controller = match (input.law, &input.pid) {
            (LawInput::Pid, Some(pid)) => {
                if let (Some(filter), Some(&y0)) = (theta0.get_mut(1), x0.first()) {
                    *filter = y0;
                }
                controller.with_pid(Pid {
                    kp: pid.kp,
                    ki: pid.ki,
                    kd: pid.kd,
                    tf: pid.tf,
                    v_max: pid.v_max.unwrap_or(f64::INFINITY),
                })
            }
            _ => controller,
        };
        (controller, theta0)
    }
}

/// Checks the gains (3/4 < beta <= 1, lambda, gamma, kb > 0, sigma >= 0, one of each per
/// state), theta(0), and one RBF network per step of the design (SPEC 2.4, 5.1).
pub(super) fn check_controller(
    input: &ControllerInput,
    n: usize,
    limits: &Limits,
    c: &mut Checker,
) -> CheckedController {
    let ctl = input;
    // The law has |z|^(4 beta - 3): the theorem needs 3/4 < beta <= 1 (SPEC 6.4).
    if c.finite("controller.beta", ctl.beta) && !(ctl.beta > 0.75 && ctl.beta <= 1.0) {
        c.fail(
            "controller.beta",
            format!(
                "must be in (3/4, 1] (got {}): the law has |z|^(4 beta - 3); 1 gives the baseline law",
                ctl.beta
            ),
        );
    }
    for (path, values, may_be_zero) in [
        ("controller.lambda", &ctl.lambda, false),
        ("controller.sigma", &ctl.sigma, true),
        ("controller.gamma", &ctl.gamma, false),
        ("controller.kb", &ctl.kb, false),
    ] {
        if c.length(path, values, n) {
            for (i, &v) in values.iter().enumerate() {
                let p = format!("{path}[{i}]");
                if may_be_zero {
                    c.non_negative(&p, v);
                } else {
                    c.positive(&p, v);
                }
            }
        }
    }
    check_pid(ctl, n, c);
    let theta0 = ctl.theta0.clone().unwrap_or_else(|| vec![0.0; n]);
    if c.length("controller.theta0", &theta0, n) {
        c.each_finite("controller.theta0", &theta0);
    }
    let mut networks = Vec::new();
    let mut network_inputs = Vec::new();
    if ctl.networks.len() != n {
        c.fail(
            "controller.networks",
            format!(
                "must have {n} networks, one per step of the design (got {})",
                ctl.networks.len()
            ),
        );
    }
    for (j, net) in ctl.networks.iter().enumerate().take(n) {
        let path = format!("controller.networks[{j}]");
        let dims = net.inputs.len();
        let mut signals = Vec::new();
        if dims == 0 || dims > MAX_NETWORK_INPUTS {
            c.fail(
                format!("{path}.inputs"),
                format!("must name 1 to {MAX_NETWORK_INPUTS} signals (got {dims})"),
            );
        }
        for (k, name) in net.inputs.iter().enumerate() {
            match Signal::parse(name, n, j) {
                Ok(s) => signals.push(s),
                Err(reason) => c.fail(format!("{path}.inputs[{k}]"), reason),
            }
        }
        c.positive(&format!("{path}.width"), net.width);
        if net.width > 0.0 && !(2.0 / (net.width * net.width)).is_finite() {
            c.fail(
                format!("{path}.width"),
                format!(
                    "is too small to compute with (got {}); use at least 1e-150",
                    short(net.width)
                ),
            );
        }
        let network = match (&net.grid, &net.centres) {
            (Some(grid), None) => {
                let ok_lo = c.finite(&format!("{path}.grid.lo"), grid.lo);
                let ok_hi = c.finite(&format!("{path}.grid.hi"), grid.hi);
                if grid.per_axis == 0 {
                    c.fail(format!("{path}.grid.per_axis"), "must be >= 1");
                } else if ok_lo && ok_hi && grid.per_axis > 1 && grid.lo >= grid.hi {
                    c.fail(
                        format!("{path}.grid.hi"),
                        format!("must be > lo = {} (got {})", grid.lo, grid.hi),
                    );
                }
                // Nodes per_axis^dims, checked before the grid's axis tables are built.
                let nodes = u32::try_from(dims)
                    .ok()
                    .and_then(|dims| (grid.per_axis as u64).checked_pow(dims));
                let within = c.count_within(
                    &format!("{path}.grid.per_axis"),
                    "network node limit",
                    "nodes",
                    nodes,
                    limits.max_nodes,
                    &format!("per_axis^{dims} = {}^{dims}", grid.per_axis),
                );
                let sound = within.is_some()
                    && grid.per_axis >= 1
                    && (1..=MAX_NETWORK_INPUTS).contains(&dims);
                sound.then(|| Network::grid(dims, grid.lo, grid.hi, grid.per_axis, net.width))
            }
            (None, Some(centres)) => {
                if centres.is_empty() {
                    c.fail(format!("{path}.centres"), "must list at least one centre");
                }
                let within = c.count_within(
                    &format!("{path}.centres"),
                    "network node limit",
                    "nodes",
                    Some(centres.len() as u64),
                    limits.max_nodes,
                    "centres listed",
                );
                for (k, centre) in centres.iter().enumerate() {
                    let p = format!("{path}.centres[{k}]");
                    if centre.len() != dims {
                        c.fail(
                            p,
                            format!(
                                "must have {dims} values, one per input (got {})",
                                centre.len()
                            ),
                        );
                    } else if centre.iter().any(|v| !v.is_finite()) {
                        c.fail(p, "must be finite numbers");
                    }
                }
                within.map(|_| Network::list(dims, centres, net.width))
            }
            _ => {
                c.fail(path.clone(), "give exactly one of `grid` and `centres`");
                None
            }
        };
        if let Some(network) = network {
            networks.push(network);
        }
        network_inputs.push(signals);
    }
    CheckedController {
        theta0,
        networks,
        network_inputs,
    }
}

/// `controller.pid` is given exactly with `law = "pid"`: kp, ki, kd >= 0, tf > 0, v_max > 0,
/// and kd = 0 for a plant of order 1 (the derivative's filter is theta_2).
fn check_pid(ctl: &ControllerInput, n: usize, c: &mut Checker) {
    match (ctl.law, &ctl.pid) {
        (LawInput::Pid, None) => c.fail(
            "controller.pid",
            "is required with law = \"pid\": give {\"kp\", \"ki\", \"kd\"}",
        ),
        (LawInput::Backstepping, Some(_)) => c.fail(
            "controller.pid",
            "is used only with law = \"pid\": set controller.law or remove pid",
        ),
        (LawInput::Pid, Some(pid)) => {
            c.non_negative("controller.pid.kp", pid.kp);
            c.non_negative("controller.pid.ki", pid.ki);
            c.non_negative("controller.pid.kd", pid.kd);
            c.positive("controller.pid.tf", pid.tf);
            if let Some(v_max) = pid.v_max {
                c.positive("controller.pid.v_max", v_max);
            }
            if n < 2 && pid.kd != 0.0 {
                c.fail(
                    "controller.pid.kd",
                    format!(
                        "must be 0 for a plant of order 1 (got {}): the derivative's filter is theta2",
                        pid.kd
                    ),
                );
            }
        }
        (LawInput::Backstepping, None) => {}
    }
}
