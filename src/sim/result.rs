//! What a run produces: its status, its summary (SPEC 2.6, 5.2) and the column names of
//! its samples.

use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

/// How a run ended (SPEC 5.2). A job's lifecycle around its run (queued, running, failed,
/// interrupted) is the job service's.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum Status {
    /// Ran to t_end.
    Completed,
    /// |z_i| reached kb_i; the law is undefined there.
    BarrierCrossed,
    /// A value became non-finite.
    Diverged,
    /// |x_i| reached kc_i with `sim.on_state_violation = "stop"`.
    StateViolation,
    /// Its observer stopped it.
    Cancelled,
}

impl Status {
    /// The snake_case name, as serialised.
    pub fn as_str(self) -> &'static str {
        match self {
            Status::Completed => "completed",
            Status::BarrierCrossed => "barrier_crossed",
            Status::Diverged => "diverged",
            Status::StateViolation => "state_violation",
            Status::Cancelled => "cancelled",
        }
    }
}

/// Where and why a run ended before t_end.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct EndedAt {
    /// Time [s] of the step at which the run ended.
    pub time: f64,
    /// `barrier_crossed`, `diverged`, `state_violation` or `cancelled`.
    pub reason: Status,
    /// 1-based channel (z_i, x_i or theta_i), when one is to blame.
    pub channel: Option<usize>,
    /// The offending value (null when it was not finite).
    pub value: Option<f64>,
    /// The bound it reached (kb_i or kc_i).
    pub bound: Option<f64>,
}

impl EndedAt {
    /// An end that no single channel is to blame for (a cancellation, a non-finite control).
    pub fn without_channel(time: f64, reason: Status) -> EndedAt {
        EndedAt {
            time,
            reason,
            channel: None,
            value: None,
            bound: None,
        }
    }
}

/// The first state-constraint violation and the time spent outside the constraints.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct StateViolation {
    /// First time [s] with |x_i| >= kc_i.
    pub time: f64,
    /// 1-based channel i of that first violation.
    pub channel: usize,
    /// x_i then.
    pub value: f64,
    /// kc_i.
    pub bound: f64,
    /// Total time [s] during which some |x_i| >= kc_i.
    pub duration: f64,
}

/// A warning from the feasibility checks of SPEC 2.7 (the run goes ahead).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct Warning {
    pub path: String,
    pub message: String,
}

/// The metrics of SPEC 2.6 and the run's bookkeeping (SPEC 5.2).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct Summary {
    /// Eq. (87): sum over samples of (y - y_d)^2.
    pub output_index: f64,
    /// Eq. (88): sum over samples of u^2.
    pub control_effort_index: f64,
    /// output_index * sample_dt.
    pub ise: f64,
    /// sum over samples of |y - y_d| * sample_dt.
    pub iae: f64,
    /// max |z_i| over every step, i = 1..n.
    pub max_abs_z: Vec<f64>,
    /// max |x_i| over every step.
    pub max_abs_x: Vec<f64>,
    /// min (kb_i - |z_i|) over every step.
    pub min_barrier_margin: Vec<f64>,
    /// Observed max |alpha_{i-1}|, i = 2..n (SPEC 2.7).
    pub max_abs_alpha: Vec<f64>,
    /// The bound A_i = kc_i - kb_i that the theory asks |alpha_{i-1}| to stay below.
    pub alpha_bound: Vec<Option<f64>>,
    /// First time [s] after which |z_1| stays below the settling band, when it stays there
    /// for at least `sim.settling_dwell` before t_end (SPEC 6.4); null otherwise.
    pub settling_time: Option<f64>,
    /// Whether the run settled: completed with |z_1| inside the band for the dwell at the end.
    pub settled: bool,
    /// max over control instants of the law's Lyapunov function V: the barrier
    /// V = sum_i (1/4) ln(kb_i^4 / (kb_i^4 - z_i^4)) with `controller.barrier = "blf"` (the
    /// default), the quartic V = sum_i z_i^4 / 4 with `"none"`, 0 with `controller.law =
    /// "pid"` (SPEC 2.4, 6.4).
    pub max_blf: f64,
    /// min over steps of the control gain d f_n / d u, which Assumption 1 needs > 0
    /// (SPEC 6.4); null when it cannot be derived (a custom drift with abs, sign, min, max).
    pub min_control_gain: Option<f64>,
    /// Time [s] of that minimum.
    pub min_control_gain_time: Option<f64>,
    /// The first state-constraint violation, or null.
    pub state_violation: Option<StateViolation>,
    /// Steps taken.
    pub steps: u64,
    /// Samples recorded.
    pub samples: u64,
    /// Wall-clock time of the run [ms].
    pub wall_ms: f64,
    /// Warnings of the feasibility checks.
    pub warnings: Vec<Warning>,
    /// Set when the run ended before t_end.
    pub ended_at: Option<EndedAt>,
}

/// The trajectory column names of SPEC 5.2 for a plant of order n:
/// t, yd, x1..xn, z1..zn, alpha1..alpha{n-1}, theta1..thetan, V (the barrier Lyapunov
/// function of SPEC 6.4), v, rho, u; u stays last.
pub fn column_names(n: usize) -> Vec<String> {
    let mut names = vec!["t".to_string(), "yd".to_string()];
    names.extend((1..=n).map(|i| format!("x{i}")));
    names.extend((1..=n).map(|i| format!("z{i}")));
    names.extend((1..n).map(|i| format!("alpha{i}")));
    names.extend((1..=n).map(|i| format!("theta{i}")));
    names.extend(["V", "v", "rho", "u"].map(String::from));
    names
}
