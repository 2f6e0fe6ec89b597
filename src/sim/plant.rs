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

    /// The lower-triangular Jacobian d psi_i / d x_j (j <= i) at (t, x), row-major into
    /// `jacobian[i * n + j]`. The diffusion of a pure-feedback plant depends on x_1..x_i only.
    #[inline]
    pub fn diffusion_jacobian(
        &self,
        derivatives: &PlantDerivatives,
        t: f64,
        x: &[f64],
        env: &mut [f64],
        jacobian: &mut [f64],
    ) {
        match self {
            Plant::Example1 => {
                let (x1, x2) = (x[0], x[1]);
                // psi1 = sin(x1), psi2 = cos(x1 x2).
                let s = (x1 * x2).sin();
                jacobian[0] = x1.cos();
                jacobian[1] = 0.0;
                jacobian[2] = -x2 * s;
                jacobian[3] = -x1 * s;
            }
            Plant::Manipulator { .. } => {
                let (x1, x2) = (x[0], x[1]);
                // psi1 = 0.1 sin(x1^2), psi2 = 0.1 x2 cos(x1).
                jacobian[0] = 0.2 * x1 * (x1 * x1).cos();
                jacobian[1] = 0.0;
                jacobian[2] = -0.1 * x2 * x1.sin();
                jacobian[3] = 0.1 * x1.cos();
            }
            Plant::Custom { .. } => {
                let n = x.len();
                env[SLOT_T] = t;
                env[1..=n].copy_from_slice(x);
                let rows = match &derivatives.diffusion_jacobian {
                    Some(Ok(rows)) => rows,
                    _ => {
                        jacobian[..n * n].fill(f64::NAN);
                        return;
                    }
                };
                for (i, row) in rows.iter().enumerate() {
                    for j in 0..n {
                        jacobian[i * n + j] = if j <= i { row[j].eval(env) } else { 0.0 };
                    }
                }
            }
        }
    }

    /// The drift f(t, x, u) alone (the stages of `rk4`).
    #[inline]
    pub fn drift(&self, t: f64, x: &[f64], u: f64, env: &mut [f64], drift: &mut [f64]) {
        match self {
            Plant::Example1 => {
                let (x1, x2) = (x[0], x[1]);
                let (x1s, x2s) = (x1 * x1, x2 * x2);
                drift[0] = x1s + 5.0 * x2 + 0.5 * x1s.sin();
                drift[1] = x2s * x2s.sin() + 3.0 * u + (u * u).sin();
            }
            Plant::Manipulator {
                mass,
                length,
                gravity,
                damping,
            } => {
                let (x1, x2) = (x[0], x[1]);
                let inertia = 4.0 / 3.0 * mass * length * length;
                drift[0] = x2;
                drift[1] = (u - damping * x2 - mass * gravity * length * x1.cos()) / inertia;
            }
            Plant::Custom { drift: f, .. } => {
                let n = x.len();
                env[SLOT_T] = t;
                env[1..=n].copy_from_slice(x);
                env[n + 1] = u;
                for i in 0..n {
                    drift[i] = f[i].eval(env);
                }
            }
        }
    }

    /// The order n.
    pub fn order(&self) -> usize {
        match self {
            Plant::Example1 | Plant::Manipulator { .. } => 2,
            Plant::Custom { drift, .. } => drift.len(),
        }
    }

    /// Drift f(x, u) and diffusion psi(x) at time t, written into `drift` and `diffusion`,
    /// and the control gain d f_n / d u that Assumption 1 needs positive (SPEC 6.4).
    /// `env` is scratch of length n + 2 laid out as `[t, x1, .., xn, u]`.
    ///
    /// The gain of Example 1, eq. (82), is 3 + 2 u cos(u^2), whose cos(u^2) comes from the
    /// same sincos as the drift's sin(u^2); the arm's, eq. (90), is 1 / I. None for a
    /// custom plant whose last drift has no symbolic derivative.
    ///
    /// `least` is the smallest gain seen so far (None for none yet): a gain that cannot be
    /// below it is not computed, and None is returned instead. For Example 1 the computed
    /// gain fl(3 + fl(fl(2 u) c)) with |c| = |cos(u^2)| <= 1 is at least fl(3 - 2 |u|),
    /// because |fl(2 u c)| <= |2 u| and rounding is monotone; so when fl(3 - 2 |u|) >= least
    /// the gain could not lower the minimum, and the cosine is skipped. The running
    /// minimum and its time come out bit for bit as if every gain had been computed.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    pub fn evaluate(
        &self,
        derivatives: &PlantDerivatives,
        t: f64,
        x: &[f64],
        u: f64,
        least: Option<f64>,
        env: &mut [f64],
        drift: &mut [f64],
        diffusion: &mut [f64],
    ) -> Option<f64> {
        match self {
            Plant::Example1 => {
                let (x1, x2) = (x[0], x[1]);
                let (x1s, x2s) = (x1 * x1, x2 * x2);
                let u2 = u * u;
                // Eq. (82).
                drift[0] = x1s + 5.0 * x2 + 0.5 * x1s.sin();
                diffusion[0] = x1.sin();
                diffusion[1] = (x1 * x2).cos();
                let floor = 3.0 - 2.0 * u.abs();
                if least.is_some_and(|least| floor >= least) {
                    drift[1] = x2s * x2s.sin() + 3.0 * u + u2.sin();
                    return None;
                }
                let (sin_u2, cos_u2) = u2.sin_cos();
                drift[1] = x2s * x2s.sin() + 3.0 * u + sin_u2;
                Some(3.0 + 2.0 * u * cos_u2)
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
                Some(1.0 / inertia)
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
                let gain = derivatives.control_gain.as_ref()?.as_ref().ok()?;
                Some(gain.eval(env))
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
        let none = PlantDerivatives::default();
        let x = [0.4, -0.9];
        let mut env = [0.0; 4];
        let (mut skipped, mut computed) = (0, 0);
        for k in 0..4001 {
            let u = -4.0 + k as f64 * 0.002;
            let (mut f, mut psi) = ([0.0; 2], [0.0; 2]);
            let gain = Plant::Example1
                .evaluate(&none, 0.0, &x, u, None, &mut env, &mut f, &mut psi)
                .unwrap();
            assert_eq!(gain, 3.0 + 2.0 * u * (u * u).cos());
            for least in [-1.0, -0.5877859112842643, 0.0, 1.5, 2.9, 3.0, 5.0] {
                let (mut g, mut p) = ([0.0; 2], [0.0; 2]);
                let bounded = Plant::Example1.evaluate(
                    &none,
                    0.0,
                    &x,
                    u,
                    Some(least),
                    &mut env,
                    &mut g,
                    &mut p,
                );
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

    /// The written-out derivatives of the built-in plants against central differences of
    /// their own drift and diffusion.
    #[test]
    fn builtin_derivatives_match_finite_differences() {
        let plants = [
            Plant::Example1,
            Plant::Manipulator {
                mass: 1.3,
                length: 0.4,
                gravity: 9.8,
                damping: 0.2,
            },
        ];
        let none = PlantDerivatives::default();
        let (t, x, u) = (0.7, [0.4, -0.9], 1.3);
        let h = 1e-6;
        let mut env = [0.0; 4];
        for plant in &plants {
            let eval = |x: &[f64], u: f64| {
                let (mut f, mut psi, mut env) = ([0.0; 2], [0.0; 2], [0.0; 4]);
                let gain = plant.evaluate(&none, t, x, u, None, &mut env, &mut f, &mut psi);
                (f, psi, gain)
            };
            let gain = eval(&x, u).2.unwrap();
            let numeric = (eval(&x, u + h).0[1] - eval(&x, u - h).0[1]) / (2.0 * h);
            assert!((gain - numeric).abs() < 1e-6, "{gain} vs {numeric}");
            let mut jacobian = [0.0; 4];
            plant.diffusion_jacobian(&none, t, &x, &mut env, &mut jacobian);
            for j in 0..2 {
                let (mut up, mut down) = (x, x);
                up[j] += h;
                down[j] -= h;
                for i in 0..2 {
                    let numeric = (eval(&up, u).1[i] - eval(&down, u).1[i]) / (2.0 * h);
                    assert!((jacobian[i * 2 + j] - numeric).abs() < 1e-6, "{i} {j}");
                }
            }
            let mut f = [0.0; 2];
            plant.drift(t, &x, u, &mut env, &mut f);
            assert_eq!(f, eval(&x, u).0);
        }
    }
}
