//! The controller: error coordinates (20), virtual controls (30)/(45), the real control
//! (65) and the adaptive laws (70), for any order n.

use super::rbf::Network;
use super::reference::ReferenceValue;

mod lanes;
pub use lanes::LawLanes;

/// A named signal feeding a network input (SPEC 5.1). Indexes are 0-based.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Signal {
    X(usize),
    Yd,
    YdDot,
    YdDdot,
    Theta(usize),
    Z(usize),
}

impl Signal {
    /// Parses a signal name for network `j` (0-based) of a plant of order `n`.
    pub fn parse(name: &str, n: usize, j: usize) -> Result<Signal, String> {
        let indexed = |prefix: &str| -> Option<usize> {
            name.strip_prefix(prefix)
                .and_then(|rest| rest.parse::<usize>().ok())
                .filter(|&k| k >= 1 && !name[prefix.len()..].starts_with('0'))
        };
        let signal = match name {
            "yd" => Signal::Yd,
            "yd_dot" => Signal::YdDot,
            "yd_ddot" => Signal::YdDdot,
            _ => {
                if let Some(k) = indexed("theta") {
                    Signal::Theta(k - 1)
                } else if let Some(k) = indexed("x") {
                    Signal::X(k - 1)
                } else if let Some(k) = indexed("z") {
                    Signal::Z(k - 1)
                } else {
                    return Err(format!(
                        "unknown signal `{name}`: use x1..x{n}, yd, yd_dot, yd_ddot, theta1..theta{n} or z1..z{}",
                        j + 1
                    ));
                }
            }
        };
        match signal {
            Signal::X(k) | Signal::Theta(k) if k >= n => {
                Err(format!("`{name}` does not exist for a plant of order {n}"))
            }
            Signal::Z(k) if k > j => Err(format!(
                "`{name}` is not known yet when network {} is evaluated: use z1..z{}",
                j + 1,
                j + 1
            )),
            s => Ok(s),
        }
    }
}

/// One step's gains: lambda, sigma, gamma, kb for each channel.
#[derive(Debug, Clone)]
pub struct Controller {
    pub beta: f64,
    pub lambda: Vec<f64>,
    pub sigma: Vec<f64>,
    pub gamma: Vec<f64>,
    pub kb: Vec<f64>,
    pub networks: Vec<Network>,
    pub inputs: Vec<Vec<Signal>>,
    /// Per-channel constants of the law, fixed for the run.
    channels: Vec<Channel>,
    /// The inputs of every network in order, with their reuse of earlier axis sums.
    axes: Vec<Axis>,
    /// The barrier Lyapunov function (true) or the quartic z^4/4 (false): SPEC 2.4.
    barrier: bool,
    /// theta follows (70) (true) or stays at theta0 (false).
    adapt: bool,
    /// The PID baseline in place of the backstepping law, when set.
    pid: Option<Pid>,
}

/// The PID baseline of SPEC 2.4: v = sat(-(kp e + ki theta_1 + kd (y - theta_2) / tf)), with
/// theta_1 the integral of e = y - y_d and theta_2 the first-order filter of y.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pid {
    pub kp: f64,
    pub ki: f64,
    pub kd: f64,
    /// Time constant of the filter of y [s].
    pub tf: f64,
    /// Bound on |v|; infinite for none.
    pub v_max: f64,
}

/// Constants of channel i derived once from the gains, with the same rounding as the law
/// computes them: kb^4 = (kb kb)(kb kb) and 2 gamma^2 = 2 (gamma gamma).
#[derive(Debug, Clone)]
struct Channel {
    kb: f64,
    kb4: f64,
    /// (1/4) ln kb^4, the constant part of the barrier function.
    quarter_ln_kb4: f64,
    lambda: f64,
    sigma: f64,
    two_gamma2: f64,
    /// This network's inputs are `axes[first..first + count]`.
    first: usize,
    count: usize,
}

/// One network input: its signal and, for a grid axis already summed this step for an
/// earlier network with the same signal and grid, the index of that sum in `axes`.
#[derive(Debug, Clone, Copy)]
struct Axis {
    signal: Signal,
    reuse: Option<usize>,
}

/// Everything the controller computes in one evaluation.
#[derive(Debug, Clone)]
pub struct ControlOutput {
    /// z_1..z_n, eq. (20).
    pub z: Vec<f64>,
    /// alpha_1..alpha_{n-1}.
    pub alpha: Vec<f64>,
    /// The real control v, eq. (65).
    pub v: f64,
    /// d theta_j / dt, eq. (70).
    pub theta_dot: Vec<f64>,
    /// kb_i - |z_i| for each i.
    pub margin: Vec<f64>,
    /// The barrier Lyapunov function V = sum_i (1/4) ln(kb_i^4 / (kb_i^4 - z_i^4)) (SPEC 6.4).
    pub blf: f64,
    /// Per-axis sums of the grid networks this step, one per network input in order.
    axis_sums: Vec<f64>,
    /// The input value (its bits) each axis sum was computed at, by the last evaluation into
    /// this output: an axis whose input has not changed keeps its sum (the middle stages of
    /// `rk4` share their time, so the reference's inputs repeat).
    axis_inputs: Vec<Option<u64>>,
}

/// The largest number of inputs of one network.
pub const MAX_INPUTS: usize = 16;

impl ControlOutput {
    pub fn new(n: usize) -> ControlOutput {
        ControlOutput {
            z: vec![0.0; n],
            alpha: vec![0.0; n.saturating_sub(1)],
            v: 0.0,
            theta_dot: vec![0.0; n],
            margin: vec![0.0; n],
            blf: 0.0,
            axis_sums: vec![0.0; n * MAX_INPUTS],
            axis_inputs: vec![None; n * MAX_INPUTS],
        }
    }
}

/// |z_i| reached its barrier kb_i: the law (30)/(45)/(65) is undefined there.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BarrierCrossed {
    /// 0-based channel i.
    pub channel: usize,
    pub z: f64,
    pub kb: f64,
}

impl Controller {
    /// A controller with its gains, networks and the signals feeding each network.
    pub fn new(
        beta: f64,
        gains: [Vec<f64>; 4],
        networks: Vec<Network>,
        inputs: Vec<Vec<Signal>>,
    ) -> Controller {
        let [lambda, sigma, gamma, kb] = gains;
        // Offsets of each network's inputs in the flat list of axes.
        let offsets: Vec<usize> = inputs
            .iter()
            .scan(0, |next, signals| {
                let first = *next;
                *next += signals.len();
                Some(first)
            })
            .collect();
        let mut axes = Vec::new();
        for (i, signals) in inputs.iter().enumerate() {
            for signal in signals {
                let reuse = (0..i).find_map(|j| {
                    let same = networks[i].is_grid() && networks[j].same_axes(&networks[i]);
                    let m = inputs[j].iter().position(|s| s == signal)?;
                    same.then_some(offsets[j] + m)
                });
                axes.push(Axis {
                    signal: *signal,
                    reuse,
                });
            }
        }
        let channels = (0..kb.len().min(inputs.len()))
            .map(|i| {
                let kb2 = kb[i] * kb[i];
                let gamma2 = gamma[i] * gamma[i];
                Channel {
                    kb: kb[i],
                    kb4: kb2 * kb2,
                    quarter_ln_kb4: 0.25 * (kb2 * kb2).ln(),
                    lambda: lambda[i],
                    sigma: sigma[i],
                    two_gamma2: 2.0 * gamma2,
                    first: offsets[i],
                    count: inputs[i].len(),
                }
            })
            .collect();
        Controller {
            beta,
            lambda,
            sigma,
            gamma,
            kb,
            networks,
            inputs,
            channels,
            axes,
            barrier: true,
            adapt: true,
            pid: None,
        }
    }

    /// The same backstepping with the quartic V_i = z_i^4 / 4 instead of the barrier
    /// (`barrier = false`): every D_i of (30)/(45)/(65)/(70) is 1 (SPEC 2.4).
    pub fn with_barrier(mut self, barrier: bool) -> Controller {
        self.barrier = barrier;
        self
    }

    /// With `adapt = false`, d theta / dt = 0: theta stays at theta0.
    pub fn with_adapt(mut self, adapt: bool) -> Controller {
        self.adapt = adapt;
        self
    }

    /// The PID baseline in place of the backstepping law.
    pub fn with_pid(mut self, pid: Pid) -> Controller {
        self.pid = Some(pid);
        self
    }

    /// Whether |z_i| >= kb_i ends a run: only the barrier law is undefined there.
    pub fn has_barrier(&self) -> bool {
        self.barrier && self.pid.is_none()
    }

    /// The PID law: z_1 = e, alpha_i = 0 (so z_i = x_i), V = 0.
    #[inline]
    fn evaluate_pid(
        &self,
        pid: &Pid,
        x: &[f64],
        theta: &[f64],
        reference: &ReferenceValue,
        out: &mut ControlOutput,
    ) {
        let n = x.len();
        let e = x[0] - reference.yd;
        out.z[0] = e;
        out.z[1..n].copy_from_slice(&x[1..n]);
        for alpha in out.alpha.iter_mut().take(n - 1) {
            *alpha = 0.0;
        }
        for (i, channel) in self.channels.iter().enumerate().take(n) {
            out.margin[i] = channel.kb - out.z[i].abs();
        }
        out.blf = 0.0;
        // The derivative acts on the measurement y = x1, through its filter theta_2.
        let filtered_rate = if n >= 2 {
            (x[0] - theta[1]) / pid.tf
        } else {
            0.0
        };
        let raw = -(pid.kp * e + pid.ki * theta[0] + pid.kd * filtered_rate);
        out.v = raw.clamp(-pid.v_max, pid.v_max);
        // Anti-windup by conditional integration: the integral holds while v is at its bound
        // and e would push the unbounded law further out (d raw / dt = -ki e).
        let winding = raw.abs() > pid.v_max && raw * e < 0.0;
        out.theta_dot[0] = if winding { 0.0 } else { e };
        if n >= 2 {
            out.theta_dot[1] = filtered_rate;
        }
        for rate in out.theta_dot.iter_mut().skip(2) {
            *rate = 0.0;
        }
    }

    /// Whether the law has the non-smooth term |z_i|^(4 beta - 3) (beta < 1, the
    /// backstepping law rather than the PID baseline).
    pub fn has_holder_term(&self) -> bool {
        self.pid.is_none() && self.beta < 1.0
    }

    /// Evaluates the whole law at one instant from x, theta and the reference, filling
    /// `out`. Stops at the first channel whose error has reached its barrier.
    #[inline]
    pub fn evaluate(
        &self,
        x: &[f64],
        theta: &[f64],
        reference: &ReferenceValue,
        out: &mut ControlOutput,
    ) -> Result<(), BarrierCrossed> {
        let n = x.len();
        if let Some(pid) = &self.pid {
            self.evaluate_pid(pid, x, theta, reference, out);
            return Ok(());
        }
        let finite_power = 4.0 * self.beta - 3.0;
        let barrier_power = 1.0 - self.beta;
        out.z[0] = x[0] - reference.yd;
        out.blf = 0.0;
        if out.axis_sums.len() < self.axes.len() {
            out.axis_sums.resize(self.axes.len(), 0.0);
            out.axis_inputs.resize(self.axes.len(), None);
        }
        for (i, (channel, network)) in self.channels.iter().zip(&self.networks).enumerate() {
            if i >= n {
                break;
            }
            let z = out.z[i];
            let kb = channel.kb;
            out.margin[i] = kb - z.abs();
            // NaN counts as crossed too: the law is undefined either way. Without the
            // barrier the law is defined everywhere; a NaN there diverges the run.
            if self.barrier && z.abs().partial_cmp(&kb) != Some(std::cmp::Ordering::Less) {
                return Err(BarrierCrossed { channel: i, z, kb });
            }
            let z2 = z * z;
            let z3 = z2 * z;
            // D_i = kb_i^4 - z_i^4 of the barrier; 1 for the quartic V_i = z_i^4 / 4.
            let d = if self.barrier {
                channel.kb4 - z2 * z2
            } else {
                1.0
            };
            let value_of = |signal: Signal, z: &[f64]| match signal {
                Signal::X(k) => x[k],
                Signal::Yd => reference.yd,
                Signal::YdDot => reference.yd_dot,
                Signal::YdDdot => reference.yd_ddot,
                Signal::Theta(k) => theta[k],
                Signal::Z(k) => z[k],
            };
            let axes = &self.axes[channel.first..channel.first + channel.count];
            let p = if let Some(grid) = network.grid_axis() {
                // Factorised norm; an axis already summed this step for an earlier network
                // with the same signal and grid is reused.
                let mut product = 1.0;
                for (k, axis) in axes.iter().enumerate() {
                    let at = channel.first + k;
                    let sum = match axis.reuse {
                        Some(earlier) => out.axis_sums[earlier],
                        None => {
                            // The sum is a function of the input alone: the same bits give
                            // the same sum.
                            let value = value_of(axis.signal, &out.z);
                            if out.axis_inputs[at] != Some(value.to_bits()) {
                                out.axis_inputs[at] = Some(value.to_bits());
                                out.axis_sums[at] = grid.sum(value);
                            }
                            out.axis_sums[at]
                        }
                    };
                    out.axis_sums[at] = sum;
                    product *= sum;
                }
                product
            } else {
                let mut inputs = [0.0f64; MAX_INPUTS];
                for (slot, axis) in inputs.iter_mut().zip(axes) {
                    *slot = value_of(axis.signal, &out.z);
                }
                network.norm_sq(&inputs[..axes.len()])
            };
            let two_gamma2 = channel.two_gamma2;
            // lambda_i pw(z, 4 beta - 3) D^(1 - beta), from logarithms: cheaper than two
            // powers, and ln D serves the D^(1/3) of (30)/(45) too.
            let ln_d = if barrier_power == 0.0 { 0.0 } else { d.ln() };
            // V_i = (1/4) ln(kb^4 / D), from the ln D the law needs anyway; z^4 / 4 without
            // the barrier.
            out.blf += if self.barrier {
                channel.quarter_ln_kb4 - 0.25 * if barrier_power == 0.0 { d.ln() } else { ln_d }
            } else {
                0.25 * z2 * z2
            };
            let finite_time = if barrier_power == 0.0 {
                channel.lambda * z
            } else {
                let magnitude = (finite_power * z.abs().ln() + barrier_power * ln_d).exp();
                channel.lambda * if z < 0.0 { -magnitude } else { magnitude }
            };
            // Eqs. (30)/(45): alpha_i; eq. (65): v is the same without the last term.
            let theta_i = theta[i];
            let mut law = -finite_time - z3 / (2.0 * d) - z3 * theta_i * p / (two_gamma2 * d);
            if i + 1 < n {
                let cube_root = if barrier_power == 0.0 {
                    d.cbrt()
                } else {
                    (ln_d * (1.0 / 3.0)).exp()
                };
                law -= 3.0 * z / (4.0 * cube_root);
                out.alpha[i] = law;
                out.z[i + 1] = x[i + 1] - law;
            } else {
                out.v = law;
            }
            // Eq. (70).
            let z6 = z3 * z3;
            out.theta_dot[i] = if self.adapt {
                -channel.sigma * theta_i + z6 * p / (two_gamma2 * d * d)
            } else {
                0.0
            };
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn signal_names() {
        assert_eq!(Signal::parse("x2", 2, 1), Ok(Signal::X(1)));
        assert_eq!(Signal::parse("theta1", 2, 1), Ok(Signal::Theta(0)));
        assert_eq!(Signal::parse("yd_dot", 2, 0), Ok(Signal::YdDot));
        assert!(Signal::parse("x3", 2, 1).is_err());
        assert!(Signal::parse("z2", 2, 0).is_err());
        assert!(Signal::parse("x01", 2, 0).is_err());
        assert!(Signal::parse("speed", 2, 0).is_err());
    }

    /// An output that keeps the axis sums of its last evaluation gives, bit for bit, what
    /// a fresh output gives, whether the inputs repeat (the reference of the middle stages
    /// of `rk4`) or not.
    #[test]
    fn kept_axis_sums_change_nothing() {
        let controller = Controller::new(
            118.0 / 121.0,
            [
                vec![6.0, 4.0],
                vec![0.01, 0.01],
                vec![0.3, 0.3],
                vec![1.1, 100.0],
            ],
            vec![
                Network::grid(2, -5.0, 5.0, 7, 2.0),
                Network::grid(3, -5.0, 5.0, 7, 2.0),
            ],
            vec![
                vec![Signal::X(0), Signal::Yd],
                vec![Signal::X(0), Signal::X(1), Signal::Theta(0)],
            ],
        );
        let mut kept = ControlOutput::new(2);
        let mut sums_kept = 0;
        for k in 0..200 {
            let s = k as f64 * 0.01;
            let reference = ReferenceValue {
                yd: (s / 3.0).floor().sin(),
                yd_dot: s,
                ..ReferenceValue::default()
            };
            let x = [0.5 * (1.3 * s).sin(), 0.4 * s.cos()];
            let theta = [0.01 * s, if k % 4 == 0 { 0.0 } else { 0.2 }];
            let mut fresh = ControlOutput::new(2);
            let before = kept.axis_inputs.clone();
            let a = controller.evaluate(&x, &theta, &reference, &mut kept);
            let b = controller.evaluate(&x, &theta, &reference, &mut fresh);
            assert_eq!(a, b);
            sums_kept += before
                .iter()
                .zip(&kept.axis_inputs)
                .filter(|(was, is)| was.is_some() && was == is)
                .count();
            assert_eq!(
                (
                    &kept.z,
                    &kept.alpha,
                    kept.v,
                    &kept.theta_dot,
                    &kept.margin,
                    kept.blf
                ),
                (
                    &fresh.z,
                    &fresh.alpha,
                    fresh.v,
                    &fresh.theta_dot,
                    &fresh.margin,
                    fresh.blf
                ),
                "step {k}"
            );
        }
        // yd is the same at every step (sin 0), so its sum was kept at every step but the
        // first; x and theta change, so theirs were not.
        assert_eq!(sums_kept, 199);
    }

    /// With the printed x(0) = (0.5, 0.5), alpha_1(0) = -3.62 and z_2(0) = 4.12 (SPEC 4.3),
    /// computed here by hand from (30) with theta = 0.
    #[test]
    fn printed_initial_state_gives_the_documented_z2() {
        let beta = 118.0 / 121.0;
        let d: f64 = 1.1f64.powi(4) - 0.5f64.powi(4);
        let by_hand = -6.0 * 0.5f64.powf(4.0 * beta - 3.0) * d.powf(1.0 - beta)
            - 0.125 / (2.0 * d)
            - 3.0 * 0.5 / (4.0 * d.cbrt());
        let controller = Controller::new(
            beta,
            [
                vec![6.0, 4.0],
                vec![0.01, 0.01],
                vec![0.3, 0.3],
                vec![1.1, 100.0],
            ],
            vec![
                Network::grid(2, -5.0, 5.0, 7, 2.0),
                Network::grid(3, -5.0, 5.0, 7, 2.0),
            ],
            vec![
                vec![Signal::X(0), Signal::Yd],
                vec![Signal::X(0), Signal::X(1), Signal::Theta(0)],
            ],
        );
        let mut out = ControlOutput::new(2);
        controller
            .evaluate(
                &[0.5, 0.5],
                &[0.0, 0.0],
                &ReferenceValue::default(),
                &mut out,
            )
            .unwrap();
        assert!((out.alpha[0] - by_hand).abs() < 1e-14);
        assert!((out.alpha[0] + 3.62).abs() < 0.005);
        assert!((out.z[1] - 4.12).abs() < 0.005);
    }
}
