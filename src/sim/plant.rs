//! Plants of eq. (1): drift f_i and diffusion psi_i of the pure-feedback system.

use super::expr::Expression;

mod lanes;
pub use lanes::{Evaluated, LanePlant};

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

/// Symbolic derivatives of a custom plant, derived once (exmex) for the diagnostics of
/// SPEC 6.4 and the Milstein scheme of SPEC 6.2.
#[derive(Debug, Clone, Default)]
pub struct PlantDerivatives {
    /// d f_n / d u, or the reason it could not be derived.
    pub control_gain: Option<Result<Expression, String>>,
    /// d psi_i / d x_j for j <= i (row i holds i + 1 entries), when every one derives.
    pub diffusion_jacobian: Option<Result<Vec<Vec<Expression>>, String>>,
}

impl PlantDerivatives {
    /// The derivatives of a custom plant's expressions (nothing for a built-in plant, whose
    /// derivatives are written out in [`Plant::control_gain`] and
    /// [`Plant::diffusion_jacobian`]). `with_jacobian` derives the diffusion's Jacobian too.
    pub fn derive(plant: &Plant, with_jacobian: bool) -> PlantDerivatives {
        let Plant::Custom { drift, diffusion } = plant else {
            return PlantDerivatives::default();
        };
        let n = drift.len();
        let control_gain = Some(drift[n - 1].partial("u"));
        let diffusion_jacobian = with_jacobian.then(|| {
            let mut rows = Vec::with_capacity(n);
            for (i, psi) in diffusion.iter().enumerate() {
                let mut row = Vec::with_capacity(i + 1);
                for j in 0..=i {
                    let name = format!("x{}", j + 1);
                    row.push(psi.partial(&name).map_err(|e| {
                        format!(
                            "plant.diffusion[{i}]: {e} (Milstein needs d psi{}/d x{})",
                            i + 1,
                            j + 1
                        )
                    })?);
                }
                rows.push(row);
            }
            Ok(rows)
        });
        PlantDerivatives {
            control_gain,
            diffusion_jacobian,
        }
    }
}

impl Plant {
    /// Whether some psi_i depends on x_j, j != i: then the Milstein scheme with independent
    /// channels needs Lévy areas (SPEC 6.2). Both built-in plants have psi_2 depending on x1.
    pub fn diffusion_is_diagonal(&self) -> bool {
        match self {
            Plant::Example1 | Plant::Manipulator { .. } => false,
            Plant::Custom { diffusion, .. } => diffusion.iter().enumerate().all(|(i, psi)| {
                psi.variables()
                    .iter()
                    .all(|v| !v.starts_with('x') || *v == format!("x{}", i + 1))
            }),
        }
    }

    /// The order n.
    pub fn order(&self) -> usize {
        match self {
            Plant::Example1 | Plant::Manipulator { .. } => 2,
            Plant::Custom { drift, .. } => drift.len(),
        }
    }
}

/// What the stepper asks of a plant of eq. (1). `env` is scratch of length n + 2 laid out
/// as `[t, x1, .., xn, u]` (read by a plant given by expressions).
pub trait Dynamics {
    /// The drift f(t, x, u) into `drift`.
    fn drift(&self, t: f64, x: &[f64], u: f64, env: &mut [f64], drift: &mut [f64]);

    /// The diffusion psi(t, x) into `diffusion`.
    fn diffusion(&self, t: f64, x: &[f64], env: &mut [f64], diffusion: &mut [f64]);

    /// The control gain d f_n / d u that Assumption 1 needs positive (SPEC 6.4); None when
    /// it has no symbolic derivative.
    fn control_gain(&self, t: f64, x: &[f64], u: f64, env: &mut [f64]) -> Option<f64>;

    /// A number that the computed control gain at `u` cannot be below, when one comes
    /// without a transcendental call (see [`evaluate`]).
    #[inline(always)]
    fn gain_floor(&self, _u: f64) -> Option<f64> {
        None
    }

    /// The lower-triangular Jacobian d psi_i / d x_j (j <= i) at (t, x), row-major into
    /// `jacobian[i * n + j]`. The diffusion of a pure-feedback plant depends on x_1..x_i
    /// only.
    fn diffusion_jacobian(&self, t: f64, x: &[f64], env: &mut [f64], jacobian: &mut [f64]);
}

/// Drift and diffusion at (t, x, u), written into `drift` and `diffusion`, and the control
/// gain, which the stepper watches at every step.
///
/// `least` is the smallest gain seen so far (None for none yet): a gain that cannot be
/// below it is not computed, and None is returned instead. For Example 1 the computed gain
/// fl(3 + fl(fl(2 u) c)) with |c| = |cos(u^2)| <= 1 is at least fl(3 - 2 |u|), because
/// |fl(2 u c)| <= |2 u| and rounding is monotone; so when fl(3 - 2 |u|) >= least the gain
/// could not lower the minimum, and the cosine is skipped. The running minimum and its
/// time come out bit for bit as if every gain had been computed.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub fn evaluate<P: Dynamics>(
    plant: &P,
    t: f64,
    x: &[f64],
    u: f64,
    least: Option<f64>,
    env: &mut [f64],
    drift: &mut [f64],
    diffusion: &mut [f64],
) -> Option<f64> {
    plant.drift(t, x, u, env, drift);
    plant.diffusion(t, x, env, diffusion);
    if let (Some(least), Some(floor)) = (least, plant.gain_floor(u)) {
        if floor >= least {
            return None;
        }
    }
    plant.control_gain(t, x, u, env)
}

/// Example 1, eq. (82): f1 = x1^2 + 5 x2 + 0.5 sin(x1^2), f2 = x2^2 sin(x2^2) + 3 u + sin(u^2),
/// psi1 = sin(x1), psi2 = cos(x1 x2).
#[derive(Debug, Clone, Copy)]
pub struct Example1;

impl Dynamics for Example1 {
    #[inline(always)]
    fn drift(&self, _t: f64, x: &[f64], u: f64, _env: &mut [f64], drift: &mut [f64]) {
        let (x1, x2) = (x[0], x[1]);
        let (x1s, x2s) = (x1 * x1, x2 * x2);
        drift[0] = x1s + 5.0 * x2 + 0.5 * x1s.sin();
        drift[1] = x2s * x2s.sin() + 3.0 * u + (u * u).sin();
    }

    #[inline(always)]
    fn diffusion(&self, _t: f64, x: &[f64], _env: &mut [f64], diffusion: &mut [f64]) {
        let (x1, x2) = (x[0], x[1]);
        diffusion[0] = x1.sin();
        diffusion[1] = (x1 * x2).cos();
    }

    /// 3 + 2 u cos(u^2), whose cos(u^2) shares its argument with the drift's sin(u^2).
    #[inline(always)]
    fn control_gain(&self, _t: f64, _x: &[f64], u: f64, _env: &mut [f64]) -> Option<f64> {
        Some(3.0 + 2.0 * u * (u * u).cos())
    }

    #[inline(always)]
    fn gain_floor(&self, u: f64) -> Option<f64> {
        Some(3.0 - 2.0 * u.abs())
    }

    #[inline(always)]
    fn diffusion_jacobian(&self, _t: f64, x: &[f64], _env: &mut [f64], jacobian: &mut [f64]) {
        let (x1, x2) = (x[0], x[1]);
        let s = (x1 * x2).sin();
        jacobian[0] = x1.cos();
        jacobian[1] = 0.0;
        jacobian[2] = -x2 * s;
        jacobian[3] = -x1 * s;
    }
}

/// Example 2, eqs. (89)/(90) with the arm of SPEC 2.1: f1 = x2,
/// f2 = (u - D x2 - M g L cos(x1)) / I with I = 4/3 M L^2; psi1 = 0.1 sin(x1^2),
/// psi2 = 0.1 x2 cos(x1).
#[derive(Debug, Clone, Copy)]
pub struct Arm {
    damping: f64,
    /// M g L, in that order of multiplication.
    weight_arm: f64,
    /// I = 4/3 M L^2, in the order (((4/3) M) L) L.
    inertia: f64,
}

impl Arm {
    pub fn new(mass: f64, length: f64, gravity: f64, damping: f64) -> Arm {
        Arm {
            damping,
            weight_arm: mass * gravity * length,
            inertia: 4.0 / 3.0 * mass * length * length,
        }
    }
}

impl Dynamics for Arm {
    #[inline(always)]
    fn drift(&self, _t: f64, x: &[f64], u: f64, _env: &mut [f64], drift: &mut [f64]) {
        let (x1, x2) = (x[0], x[1]);
        drift[0] = x2;
        drift[1] = (u - self.damping * x2 - self.weight_arm * x1.cos()) / self.inertia;
    }

    #[inline(always)]
    fn diffusion(&self, _t: f64, x: &[f64], _env: &mut [f64], diffusion: &mut [f64]) {
        let (x1, x2) = (x[0], x[1]);
        diffusion[0] = 0.1 * (x1 * x1).sin();
        diffusion[1] = 0.1 * x2 * x1.cos();
    }

    /// 1 / I.
    #[inline(always)]
    fn control_gain(&self, _t: f64, _x: &[f64], _u: f64, _env: &mut [f64]) -> Option<f64> {
        Some(1.0 / self.inertia)
    }

    #[inline(always)]
    fn diffusion_jacobian(&self, _t: f64, x: &[f64], _env: &mut [f64], jacobian: &mut [f64]) {
        let (x1, x2) = (x[0], x[1]);
        jacobian[0] = 0.2 * x1 * (x1 * x1).cos();
        jacobian[1] = 0.0;
        jacobian[2] = -0.1 * x2 * x1.sin();
        jacobian[3] = 0.1 * x1.cos();
    }
}

/// A plant given by drift and diffusion expressions compiled against `[t, x1, .., xn, u]`,
/// with the derivatives derived from them.
#[derive(Debug, Clone, Copy)]
pub struct Expressions<'a> {
    pub drift: &'a [Expression],
    pub diffusion: &'a [Expression],
    pub derivatives: &'a PlantDerivatives,
}

/// t and x into `env` (a loop, not copy_from_slice: for two or three states the call to
/// memcpy costs more than the copy).
#[inline(always)]
fn fill(env: &mut [f64], t: f64, x: &[f64]) {
    env[SLOT_T] = t;
    for (slot, &xi) in env[1..=x.len()].iter_mut().zip(x) {
        *slot = xi;
    }
}

impl Dynamics for Expressions<'_> {
    #[inline]
    fn drift(&self, t: f64, x: &[f64], u: f64, env: &mut [f64], drift: &mut [f64]) {
        let n = x.len();
        fill(env, t, x);
        env[n + 1] = u;
        for (value, f) in drift.iter_mut().zip(self.drift) {
            *value = f.eval(env);
        }
    }

    #[inline]
    fn diffusion(&self, t: f64, x: &[f64], env: &mut [f64], diffusion: &mut [f64]) {
        fill(env, t, x);
        for (value, psi) in diffusion.iter_mut().zip(self.diffusion) {
            *value = psi.eval(env);
        }
    }

    #[inline]
    fn control_gain(&self, t: f64, x: &[f64], u: f64, env: &mut [f64]) -> Option<f64> {
        let gain = self.derivatives.control_gain.as_ref()?.as_ref().ok()?;
        fill(env, t, x);
        env[x.len() + 1] = u;
        Some(gain.eval(env))
    }

    fn diffusion_jacobian(&self, t: f64, x: &[f64], env: &mut [f64], jacobian: &mut [f64]) {
        let n = x.len();
        let Some(Ok(rows)) = &self.derivatives.diffusion_jacobian else {
            jacobian[..n * n].fill(f64::NAN);
            return;
        };
        fill(env, t, x);
        for (i, row) in rows.iter().enumerate() {
            for j in 0..n {
                jacobian[i * n + j] = if j <= i { row[j].eval(env) } else { 0.0 };
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A gain skipped against the running minimum is one that could not have lowered it,
    /// and the drift and diffusion are the same either way.
    #[test]
    fn skipped_control_gain_cannot_lower_the_minimum() {
        let x = [0.4, -0.9];
        let mut env = [0.0; 4];
        let (mut skipped, mut computed) = (0, 0);
        for k in 0..4001 {
            let u = -4.0 + k as f64 * 0.002;
            let (mut f, mut psi) = ([0.0; 2], [0.0; 2]);
            let gain = evaluate(&Example1, 0.0, &x, u, None, &mut env, &mut f, &mut psi).unwrap();
            assert_eq!(gain, 3.0 + 2.0 * u * (u * u).cos());
            for least in [-1.0, -0.5877859112842643, 0.0, 1.5, 2.9, 3.0, 5.0] {
                let (mut g, mut p) = ([0.0; 2], [0.0; 2]);
                let bounded =
                    evaluate(&Example1, 0.0, &x, u, Some(least), &mut env, &mut g, &mut p);
                assert_eq!((g, p), (f, psi), "u = {u}");
                match bounded {
                    None => {
                        skipped += 1;
                        assert!(gain >= least, "u = {u}: {gain} < {least} was skipped");
                    }
                    Some(value) => {
                        computed += 1;
                        assert_eq!(value, gain);
                    }
                }
            }
        }
        assert!(skipped > 1000 && computed > 1000, "{skipped} {computed}");
    }

    /// The written-out derivatives of a plant against central differences of its own drift
    /// and diffusion.
    fn derivatives_match_finite_differences(plant: &impl Dynamics) {
        let (t, x, u) = (0.7, [0.4, -0.9], 1.3);
        let h = 1e-6;
        let mut env = [0.0; 4];
        let eval = |x: &[f64], u: f64| {
            let (mut f, mut psi, mut env) = ([0.0; 2], [0.0; 2], [0.0; 4]);
            let gain = evaluate(plant, t, x, u, None, &mut env, &mut f, &mut psi);
            (f, psi, gain)
        };
        let gain = eval(&x, u).2.unwrap();
        let numeric = (eval(&x, u + h).0[1] - eval(&x, u - h).0[1]) / (2.0 * h);
        assert!((gain - numeric).abs() < 1e-6, "{gain} vs {numeric}");
        let mut jacobian = [0.0; 4];
        plant.diffusion_jacobian(t, &x, &mut env, &mut jacobian);
        for j in 0..2 {
            let (mut up, mut down) = (x, x);
            up[j] += h;
            down[j] -= h;
            for i in 0..2 {
                let numeric = (eval(&up, u).1[i] - eval(&down, u).1[i]) / (2.0 * h);
                assert!((jacobian[i * 2 + j] - numeric).abs() < 1e-6, "{i} {j}");
            }
        }
    }

    #[test]
    fn builtin_derivatives_match_finite_differences() {
        derivatives_match_finite_differences(&Example1);
        derivatives_match_finite_differences(&Arm::new(1.3, 0.4, 9.8, 0.2));
    }

    /// Example 1 written as expressions, with exmex's symbolic derivatives, is the built-in
    /// plant to rounding.
    #[test]
    fn expressions_of_example1_are_the_builtin_plant() {
        let slots = [("t", 0), ("x1", 1), ("x2", 2), ("u", 3)];
        let compile = |text: &str| Expression::compile(text, &slots).unwrap();
        let plant = Plant::Custom {
            drift: vec![
                compile("x1^2 + 5*x2 + 0.5*sin(x1^2)"),
                compile("x2^2*sin(x2^2) + 3*u + sin(u^2)"),
            ],
            diffusion: vec![compile("sin(x1)"), compile("cos(x1*x2)")],
        };
        let derivatives = PlantDerivatives::derive(&plant, true);
        let Plant::Custom { drift, diffusion } = &plant else {
            unreachable!()
        };
        let custom = Expressions {
            drift,
            diffusion,
            derivatives: &derivatives,
        };
        derivatives_match_finite_differences(&custom);
        let mut env = [0.0; 4];
        for (x, u) in [([0.4, -0.9], 1.3), ([-1.2, 0.3], -0.7)] {
            let (mut f, mut psi, mut g, mut p) = ([0.0; 2], [0.0; 2], [0.0; 2], [0.0; 2]);
            let a = evaluate(&Example1, 0.5, &x, u, None, &mut env, &mut f, &mut psi).unwrap();
            let b = evaluate(&custom, 0.5, &x, u, None, &mut env, &mut g, &mut p).unwrap();
            assert_eq!((f, psi), (g, p));
            assert!((a - b).abs() <= 1e-14 * a.abs(), "{a} vs {b}");
            let (mut ja, mut jb) = ([0.0; 4], [0.0; 4]);
            Example1.diffusion_jacobian(0.5, &x, &mut env, &mut ja);
            custom.diffusion_jacobian(0.5, &x, &mut env, &mut jb);
            for (a, b) in ja.iter().zip(&jb) {
                assert!((a - b).abs() <= 1e-14, "{ja:?} vs {jb:?}");
            }
        }
    }
}
