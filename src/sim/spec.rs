//! The job spec as it arrives (SPEC 5.1): serde types, defaults and the field help.
//!
//! These types describe what a user may write. They are turned into a checked
//! [`crate::sim::Spec`] by [`crate::sim::validate`]; nothing past that point re-checks.
//! Every doc comment on a field is its help text (units in brackets), in the API schema too.

use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

/// The paper's finite-time exponent beta = 118/121 (Examples 1 and 2).
pub const PAPER_BETA: f64 = 118.0 / 121.0;

/// A full simulation spec: plant, reference, constraints, controller, actuator, noise, sim.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct SpecInput {
    /// The plant, eq. (1): a built-in model or drift and diffusion expressions.
    pub plant: PlantInput,
    /// The reference y_d(t) to track, a sum of sines.
    pub reference: ReferenceInput,
    /// State constraints |x_i| < kc_i. Omit for no constraint check.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub constraints: Option<ConstraintsInput>,
    /// Controller gains and networks, eqs. (30), (45), (65), (70).
    pub controller: ControllerInput,
    /// Hysteresis and actuator fault between the controller output v and the plant input u.
    #[serde(default)]
    pub actuator: ActuatorInput,
    /// The Brownian noise driving the diffusion terms.
    #[serde(default)]
    pub noise: NoiseInput,
    /// Time stepping and initial state.
    pub sim: SimInput,
    /// Monte Carlo: run the spec on N noise paths (SPEC 5.5).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ensemble: Option<EnsembleInput>,
    /// Variants run on the same noise paths as the base spec (SPEC 5.5).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub compare: Option<Vec<VariantInput>>,
    /// A convergence study: the spec at dt, dt/2, ..., dt/2^levels on one Brownian path
    /// (SPEC 6.3).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub convergence: Option<ConvergenceInput>,
    /// A sweep over numeric fields: the spec at every point of a grid or Latin hypercube
    /// (SPEC 6.5).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sweep: Option<crate::sim::design::SweepInput>,
    /// Gain tuning under chance constraints (SPEC 6.5).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tune: Option<crate::sim::design::TuneInput>,
}

/// A convergence study in the step size (SPEC 6.3).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct ConvergenceInput {
    /// Halvings L of dt, 1..8: the study runs L + 1 step sizes with the same control_dt
    /// and the same Brownian paths.
    pub levels: u32,
}

/// The plant model.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq, ToSchema)]
#[serde(tag = "model", rename_all = "snake_case", deny_unknown_fields)]
pub enum PlantInput {
    /// Example 1, eq. (82): second order, f1 = x1^2 + 5 x2 + 0.5 sin(x1^2),
    /// f2 = x2^2 sin(x2^2) + 3u + sin(u^2), psi = (sin x1, cos(x1 x2)).
    Example1,
    /// Example 2, eqs. (89)/(90): single-link arm, x1 angle [rad], x2 angular velocity [rad/s].
    Manipulator {
        /// Link mass m [kg].
        #[serde(default = "default_mass")]
        mass: f64,
        /// Link length l [m].
        #[serde(default = "default_length")]
        length: f64,
        /// Gravitational acceleration g [m/s^2].
        #[serde(default = "default_gravity")]
        gravity: f64,
        /// Viscous damping d [N m s/rad].
        #[serde(default)]
        damping: f64,
    },
    /// Any order 1..8: drift f_i and diffusion psi_i as expressions in t, x1..xn and u
    /// (u in the last drift only). Drift i may use x1..x_{i+1}, diffusion i x1..x_i.
    Custom {
        /// Drift expressions f_1..f_n.
        drift: Vec<String>,
        /// Diffusion expressions psi_1..psi_n.
        diffusion: Vec<String>,
    },
}

fn default_mass() -> f64 {
    1.0
}
fn default_length() -> f64 {
    0.25
}
fn default_gravity() -> f64 {
    9.8
}

/// y_d(t) = offset + sum_k amplitude_k sin(frequency_k t + phase_k).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct ReferenceInput {
    /// Constant offset of y_d.
    #[serde(default)]
    pub offset: f64,
    /// The sine terms.
    #[serde(default)]
    pub sines: Vec<SineInput>,
}

/// One sine term of the reference.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct SineInput {
    /// Amplitude a_k (units of x1).
    pub amplitude: f64,
    /// Angular frequency w_k [rad/s].
    pub frequency: f64,
    /// Phase phi_k [rad].
    #[serde(default)]
    pub phase: f64,
}

/// State constraints of the paper: |x_i| < kc_i.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct ConstraintsInput {
    /// Bounds kc_1..kc_n on |x_i| (units of x_i), each > 0.
    pub kc: Vec<f64>,
}

/// Gains of the virtual controls (30)/(45), the real control (65) and the adaptive laws (70).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct ControllerInput {
    /// Finite-time exponent beta in (0, 1]; 1 gives the asymptotic baseline law.
    #[serde(default = "default_beta")]
    pub beta: f64,
    /// Gains lambda_i > 0 of the finite-time terms.
    pub lambda: Vec<f64>,
    /// Leakage sigma_i >= 0 of the adaptive laws (70).
    pub sigma: Vec<f64>,
    /// Design constants gamma_i > 0 of the network terms.
    pub gamma: Vec<f64>,
    /// Barriers kb_i > 0 on the error coordinates: |z_i| < kb_i.
    pub kb: Vec<f64>,
    /// Initial adaptive parameters theta_i(0) (default 0).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub theta0: Option<Vec<f64>>,
    /// RBF network j = 1..n: its inputs Z_j, width and centres.
    pub networks: Vec<NetworkInput>,
    /// `backstepping`: the paper's law (30)/(45)/(65); `pid`: the PID baseline of
    /// `controller.pid` on e = y - y_d (SPEC 2.4).
    #[serde(default)]
    pub law: LawInput,
    /// `blf`: the barrier Lyapunov function of the paper; `none`: the same backstepping on the
    /// quartic function V_i = z_i^4 / 4, with no barrier (SPEC 2.4).
    #[serde(default)]
    pub barrier: BarrierInput,
    /// Adapt theta by (70); false freezes theta at theta0 (the networks' ablation).
    #[serde(default = "default_adapt")]
    pub adapt: bool,
    /// Gains of the PID baseline, required with `law = "pid"` (SPEC 2.4).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pid: Option<PidInput>,
}

fn default_beta() -> f64 {
    PAPER_BETA
}
fn default_adapt() -> bool {
    true
}

/// The control law.
#[derive(Debug, Clone, Copy, Default, Serialize, Deserialize, PartialEq, Eq, ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum LawInput {
    /// The adaptive neural backstepping of eqs. (30), (45), (65), (70).
    #[default]
    Backstepping,
    /// v = -(kp e + ki int e + kd dy/dt), clamped to v_max with conditional integration.
    Pid,
}

/// The Lyapunov function of the backstepping design.
#[derive(Debug, Clone, Copy, Default, Serialize, Deserialize, PartialEq, Eq, ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum BarrierInput {
    /// The paper's barrier V_i = (1/4) ln(kb_i^4 / (kb_i^4 - z_i^4)).
    #[default]
    Blf,
    /// The quartic V_i = z_i^4 / 4 (the limit kb -> infinity of kb^4 times the barrier):
    /// no barrier, |z_i| >= kb_i does not end the run.
    None,
}

/// The PID baseline on e = y - y_d with the derivative on the measurement (SPEC 2.4).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct PidInput {
    /// Proportional gain kp >= 0.
    pub kp: f64,
    /// Integral gain ki >= 0 [1/s].
    pub ki: f64,
    /// Derivative gain kd >= 0 [s], on the filtered dy/dt (needs order >= 2: theta2 holds
    /// the filter).
    pub kd: f64,
    /// Time constant tf > 0 [s] of the first-order filter of y for the derivative.
    #[serde(default = "default_pid_tf")]
    pub tf: f64,
    /// Bound v_max > 0 on |v| (units of v); the integrator holds while v is at the bound
    /// and e would drive it further (anti-windup). Omit for no bound.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub v_max: Option<f64>,
}

fn default_pid_tf() -> f64 {
    0.01
}

/// One Gaussian RBF network P_j(Z_j) with nodes exp(-||Z - c_k||^2 / width^2).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct NetworkInput {
    /// Input signals: x1..xn, yd, yd_dot, yd_ddot, theta1..thetan, z1..zj.
    pub inputs: Vec<String>,
    /// Node width eta > 0.
    pub width: f64,
    /// Centres on a uniform tensor grid (give this or `centres`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub grid: Option<GridInput>,
    /// Explicit centres, one list of input values a node (give this or `grid`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub centres: Option<Vec<Vec<f64>>>,
}

/// `per_axis` evenly spaced points from `lo` to `hi` on every input axis.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct GridInput {
    /// Lowest grid value on every axis.
    pub lo: f64,
    /// Highest grid value on every axis.
    pub hi: f64,
    /// Number of points on every axis (>= 1).
    pub per_axis: usize,
}

/// Hysteresis and fault between v and u.
#[derive(Debug, Clone, Default, Serialize, Deserialize, PartialEq, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct ActuatorInput {
    /// Backlash-like hysteresis (6)–(8), or none.
    #[serde(default)]
    pub hysteresis: HysteresisInput,
    /// Actuator fault (5)/(83); null for a healthy actuator.
    #[serde(default)]
    pub fault: Option<FaultInput>,
}

/// The hysteresis model.
#[derive(Debug, Clone, Default, Serialize, Deserialize, PartialEq, ToSchema)]
#[serde(tag = "model", rename_all = "snake_case", deny_unknown_fields)]
pub enum HysteresisInput {
    /// d rho/dt = alpha |dv/dt| (c v - rho) + b1 dv/dt, with c > b1 > 0.
    BacklashLike {
        /// Rate alpha >= 0 at which rho approaches c v.
        alpha: f64,
        /// Slope c of the branches.
        c: f64,
        /// Slope b1 inside the loop, 0 < b1 < c.
        b1: f64,
        /// rho just before t = 0.
        #[serde(default)]
        rho0: f64,
    },
    /// rho = v.
    #[default]
    None,
}

/// Actuator fault: u = effectiveness(t) rho(v) + bias(t, x) from the onset on.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct FaultInput {
    /// Onset time t_f [s]; before it u = v.
    pub onset: f64,
    /// Effectiveness kappa(t) in (0, 1], an expression in t.
    pub effectiveness: String,
    /// Additive fault omega(t, x), an expression in t and x1..xn.
    pub bias: String,
    /// Apply the hysteresis before the onset too (u = rho(v) instead of u = v).
    #[serde(default)]
    pub hysteresis_before_onset: bool,
}

/// The Brownian motion w of eq. (1).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct NoiseInput {
    /// Scale of the Brownian increments: 1 is the model as written, 0 is deterministic.
    #[serde(default = "default_intensity")]
    pub intensity: f64,
    /// Seed of the random number generator; the same seed gives the same path.
    #[serde(default = "default_seed")]
    pub seed: u64,
    /// `shared`: one scalar w for every channel (as printed); `independent`: one per channel.
    #[serde(default)]
    pub channels: NoiseChannels,
}

impl Default for NoiseInput {
    fn default() -> Self {
        NoiseInput {
            intensity: default_intensity(),
            seed: default_seed(),
            channels: NoiseChannels::Shared,
        }
    }
}

fn default_intensity() -> f64 {
    1.0
}
fn default_seed() -> u64 {
    1
}

/// How the Brownian motion enters the channels.
#[derive(Debug, Clone, Copy, Default, Serialize, Deserialize, PartialEq, Eq, ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum NoiseChannels {
    /// One scalar Brownian motion for every channel.
    #[default]
    Shared,
    /// An independent Brownian motion for each channel.
    Independent,
}

/// Time stepping (SPEC 2.5).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct SimInput {
    /// End time [s].
    #[serde(default = "default_t_end")]
    pub t_end: f64,
    /// Integration step dt [s].
    #[serde(default = "default_dt")]
    pub dt: f64,
    /// Control period [s] of the sampled-data controller (SPEC 6.1): v, rho and the
    /// adaptive rates are computed at multiples of it and held in between. It must be dt
    /// times a power of two (1, 2, 4, ...); 0 makes the controller continuous-time (part of
    /// the right-hand side at every step and stage). Default: dt.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub control_dt: Option<f64>,
    /// Interval H [s] of the Brownian path (SPEC 6.1): the path is drawn interval by
    /// interval and bisected down to dt, so runs with the same H and seed share one path
    /// whatever their dt and control period. dt times a power of two. Default: the control
    /// period (dt for a continuous-time controller). Set it to compare control periods on
    /// one path.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub path_dt: Option<f64>,
    /// Interval between recorded samples [s], a multiple of dt.
    #[serde(default = "default_sample_dt")]
    pub sample_dt: f64,
    /// Initial state x(0), one value per state.
    pub x0: Vec<f64>,
    /// Integration scheme.
    #[serde(default)]
    pub scheme: Scheme,
    /// What a state-constraint violation |x_i| >= kc_i does: `record` it or `stop` the run.
    #[serde(default)]
    pub on_state_violation: OnStateViolation,
    /// Band on |z1| for the settling time (default 0.05).
    #[serde(default = "default_settling_band")]
    pub settling_band: f64,
    /// How long [s] |z1| must stay inside the band at the end of a run for it to count as
    /// settled (SPEC 6.4). Default: 10 % of t_end.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub settling_dwell: Option<f64>,
    /// Relative tolerance of the step-size control of `dopri5` (SPEC 6.2); only with it.
    /// Default 1e-5.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rtol: Option<f64>,
    /// Absolute tolerance of the step-size control of `dopri5` (SPEC 6.2); only with it.
    /// Default 1e-5.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub atol: Option<f64>,
}

/// The default relative tolerance of `dopri5`.
pub const DEFAULT_RTOL: f64 = 1e-5;
/// The default absolute tolerance of `dopri5`.
pub const DEFAULT_ATOL: f64 = 1e-5;

fn default_t_end() -> f64 {
    50.0
}
fn default_dt() -> f64 {
    0.001
}
fn default_sample_dt() -> f64 {
    0.01
}
fn default_settling_band() -> f64 {
    0.05
}

/// The stepping scheme.
#[derive(Debug, Clone, Copy, Default, Serialize, Deserialize, PartialEq, Eq, ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum Scheme {
    /// Euler–Maruyama (SPEC 2.5): strong order 0.5 (1 for additive noise), weak order 1.
    #[default]
    EulerMaruyama,
    /// Milstein (SPEC 6.2): Euler–Maruyama plus 1/2 sum_j (d psi_i/d x_j) psi_j (dW^2 - dt);
    /// strong order 1. With independent channels the diffusion must be diagonal.
    Milstein,
    /// Classical four-stage Runge–Kutta on the drift, u re-evaluated at every stage, plus
    /// psi(x_k) dW_k (SPEC 6.2): order 4 without noise where the loop is smooth.
    Rk4,
    /// The Dormand–Prince 5(4) pair with step-size control (SPEC 6.2): noise-free specs
    /// with the continuous-time controller; `sim.dt` is the largest step.
    Dopri5,
}

impl Scheme {
    /// The name in specs.
    pub fn as_str(self) -> &'static str {
        match self {
            Scheme::EulerMaruyama => "euler_maruyama",
            Scheme::Milstein => "milstein",
            Scheme::Rk4 => "rk4",
            Scheme::Dopri5 => "dopri5",
        }
    }
}

/// What a state-constraint violation does.
#[derive(Debug, Clone, Copy, Default, Serialize, Deserialize, PartialEq, Eq, ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum OnStateViolation {
    /// Record the first violation and the time spent outside; go on.
    #[default]
    Record,
    /// End the run at the first violation (status `state_violation`).
    Stop,
}

/// A Monte Carlo ensemble.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct EnsembleInput {
    /// Number of members N >= 1.
    pub runs: usize,
    /// Ensemble seed S; member k uses a seed derived from S and k.
    #[serde(default = "default_seed")]
    pub seed: u64,
}

/// A variant of the base spec, compared on the same noise paths.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct VariantInput {
    /// Variant name (not `base`).
    pub name: String,
    /// JSON merge patch applied to the base spec.
    #[serde(default)]
    #[schema(value_type = Object)]
    pub overrides: serde_json::Value,
}
