//! Plants of eq. (1): drift f_i and diffusion psi_i of the pure-feedback system.

use super::expr::Expression;

/// Slot of t in the expression environment `[t, x1, .., xn, u]`.
pub const SLOT_T: usize = 0;

/// A plant: built-in or given by expressions.
#[derive(Debug, Clone)]
pub enum Plant {
    /// Example 1, eq. (82).
    Example1,
    /// Example 2, eqs. (89)/(90): single-link arm.
    Manipulator {
        mass: f64,
        length: f64,
        gravity: f64,
        damping: f64,
    },
    /// Drift and diffusion expressions, compiled against `[t, x1, .., xn, u]`.
    Custom {
        drift: Vec<Expression>,
        diffusion: Vec<Expression>,
    },
}

impl Plant {
    /// The order n.
    pub fn order(&self) -> usize {
        match self {
            Plant::Example1 | Plant::Manipulator { .. } => 2,
            Plant::Custom { drift, .. } => drift.len(),
        }
    }

    /// Drift f(x, u) and diffusion psi(x) at time t, written into `drift` and `diffusion`.
    /// `env` is scratch of length n + 2 laid out as `[t, x1, .., xn, u]`.
    #[inline]
    pub fn evaluate(
        &self,
        t: f64,
        x: &[f64],
        u: f64,
        env: &mut [f64],
        drift: &mut [f64],
        diffusion: &mut [f64],
    ) {
        match self {
            Plant::Example1 => {
                let (x1, x2) = (x[0], x[1]);
                let (x1s, x2s) = (x1 * x1, x2 * x2);
                // Eq. (82).
                drift[0] = x1s + 5.0 * x2 + 0.5 * x1s.sin();
                drift[1] = x2s * x2s.sin() + 3.0 * u + (u * u).sin();
                diffusion[0] = x1.sin();
                diffusion[1] = (x1 * x2).cos();
            }
            Plant::Manipulator {
                mass,
                length,
                gravity,
                damping,
            } => {
                let (x1, x2) = (x[0], x[1]);
                let inertia = 4.0 / 3.0 * mass * length * length;
                // Eq. (90) with the arm of SPEC 2.1.
                drift[0] = x2;
                drift[1] = (u - damping * x2 - mass * gravity * length * x1.cos()) / inertia;
                diffusion[0] = 0.1 * (x1 * x1).sin();
                diffusion[1] = 0.1 * x2 * x1.cos();
            }
            Plant::Custom {
                drift: f,
                diffusion: psi,
            } => {
                let n = x.len();
                env[SLOT_T] = t;
                env[1..=n].copy_from_slice(x);
                env[n + 1] = u;
                for i in 0..n {
                    drift[i] = f[i].eval(env);
                    diffusion[i] = psi[i].eval(env);
                }
            }
        }
    }
}
