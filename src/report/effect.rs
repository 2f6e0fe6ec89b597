//! Effect sizes and power of the report's comparisons: each paired difference relative to
//! the baseline's mean (with an interval), the smallest difference its number of paths
//! resolves, and, for the control effort, what perfect tracking alone would cost.
//!
//! What the report decides here:
//! - The relative size is the mean paired difference over the baseline's mean. Its interval
//!   divides the difference's 95% interval by the baseline mean's 95% interval (interval
//!   arithmetic: the extreme quotients), which is conservative: both intervals are taken in
//!   full at once.
//! - The minimum detectable effect is (t_{0.975, n-1} + t_{0.8, n-1}) sd / sqrt(n), sd the
//!   standard deviation of the per-path differences: the true difference a two-sided 5 %
//!   paired t-test on n paths detects with about 80 % power (the central t's quantiles in
//!   place of the noncentral t's power, the usual approximation; 2.80 sd / sqrt(n) for large
//!   n, 2.95 at n = 20), in step with the report's Student-t intervals.
//! - A difference is small when it is under [`SMALL`] of the baseline's mean; the report
//!   then says what dominates the index.

use crate::sim::spec::{PlantInput, ReferenceInput};
use crate::sim::Spec;
use crate::study::{DifferenceSummary, MetricSummary};

use super::significant;

/// t_{0.975, n-1} + t_{0.8, n-1}: a two-sided 5 % paired t-test on n paths detects a true
/// difference of this many standard errors with probability about 0.8 (NaN for n < 2).
pub(super) fn resolving_factor(n: usize) -> f64 {
    use statrs::distribution::{ContinuousCDF, StudentsT};
    if n < 2 {
        return f64::NAN;
    }
    let t = StudentsT::new(0.0, 1.0, (n - 1) as f64).expect("df > 0");
    t.inverse_cdf(0.975) + t.inverse_cdf(0.8)
}

/// The smallest true difference `n` paired paths with per-path standard deviation `sd`
/// resolve (5 % two-sided, 80 % power).
pub(super) fn resolution(sd: f64, n: usize) -> f64 {
    resolving_factor(n) * sd / (n as f64).sqrt()
}

/// A relative difference under this is "small".
pub(super) const SMALL: f64 = 0.05;

/// The size of a paired difference against its baseline.
#[derive(Debug, Clone, Copy)]
pub(super) struct Size {
    /// Mean difference over the baseline's mean.
    pub relative: f64,
    /// Its conservative 95% interval.
    pub relative_ci: Option<[f64; 2]>,
    /// The smallest true difference the paths resolve (5 % two-sided, 80 % power).
    pub resolves: f64,
    /// The baseline's mean.
    pub baseline: f64,
    pub n: usize,
}

/// The extreme quotients of the interval `numerator` over the interval `denominator`
/// (None when the denominator's interval contains 0).
pub(super) fn quotient_interval(numerator: [f64; 2], denominator: [f64; 2]) -> Option<[f64; 2]> {
    if denominator[0] <= 0.0 && denominator[1] >= 0.0 {
        return None;
    }
    let q = [
        numerator[0] / denominator[0],
        numerator[0] / denominator[1],
        numerator[1] / denominator[0],
        numerator[1] / denominator[1],
    ];
    let lo = q.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = q.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    Some([lo, hi])
}

impl Size {
    /// The size of `difference` (a minus b, paired) against the mean of `baseline` (b).
    pub(super) fn of(difference: &DifferenceSummary, baseline: &MetricSummary) -> Option<Size> {
        let (mean, base) = (difference.mean?, baseline.mean?);
        let relative_ci = match (difference.ci95, baseline.ci95) {
            (Some(d), Some(b)) => quotient_interval(d, b),
            _ => None,
        };
        Some(Size {
            relative: mean / base,
            relative_ci,
            resolves: resolution(difference.sd?, difference.n),
            baseline: base,
            n: difference.n,
        })
    }

    pub(super) fn is_small(&self) -> bool {
        self.relative.abs() < SMALL
    }

    /// "-41 % [-42, -40] of beta = 1's mean; 200 paths resolve 0.17 (0.92 %)".
    pub(super) fn text(&self, of_what: &str) -> String {
        let pct = |v: f64| significant(100.0 * v, 2);
        let interval = self.relative_ci.map_or(String::new(), |[lo, hi]| {
            format!(" [{}, {}]", pct(lo), pct(hi))
        });
        format!(
            "{} %{interval} of {of_what}; {} paths resolve {} ({} %)",
            pct(self.relative),
            self.n,
            significant(self.resolves, 2),
            pct(self.resolves / self.baseline.abs())
        )
    }
}

/// The reference y_d and its first two derivatives at t.
fn reference(reference: &ReferenceInput, t: f64) -> [f64; 3] {
    let mut y = [reference.offset, 0.0, 0.0];
    for s in &reference.sines {
        let (sin, cos) = (s.frequency * t + s.phase).sin_cos();
        y[0] += s.amplitude * sin;
        y[1] += s.amplitude * s.frequency * cos;
        y[2] -= s.amplitude * s.frequency * s.frequency * sin;
    }
    y
}

/// The plant input u*(t) that makes the noise-free plant follow y_d exactly (x1 = y_d from
/// the matching initial state), for the built-in plants: the arm's u* = I y_d'' + d y_d' +
/// m g l cos(y_d); Example 1's from x2* = (y_d' - y_d^2 - 0.5 sin(y_d^2)) / 5 and
/// 3u + sin(u^2) = x2*' - x2*^2 sin(x2*^2), the root nearest 0 by Newton's method from a
/// third of the right-hand side (None where it does not converge). None for a custom plant.
pub(super) fn tracking_input(spec: &Spec, t: f64) -> Option<f64> {
    let [yd, yd1, yd2] = reference(&spec.input.reference, t);
    match spec.input.plant {
        PlantInput::Manipulator {
            mass,
            length,
            gravity,
            damping,
        } => {
            let inertia = 4.0 / 3.0 * mass * length * length;
            Some(inertia * yd2 + damping * yd1 + mass * gravity * length * yd.cos())
        }
        PlantInput::Example1 => {
            let x2 = (yd1 - yd * yd - 0.5 * (yd * yd).sin()) / 5.0;
            let x2_dot = (yd2 - 2.0 * yd * yd1 - (yd * yd).cos() * yd * yd1) / 5.0;
            let target = x2_dot - x2 * x2 * (x2 * x2).sin();
            let mut u = target / 3.0;
            for _ in 0..50 {
                let residual = 3.0 * u + (u * u).sin() - target;
                let slope = 3.0 + 2.0 * u * (u * u).cos();
                if slope <= 0.0 {
                    return None;
                }
                let step = residual / slope;
                u -= step;
                if step.abs() <= 1e-15 * u.abs().max(1.0) {
                    return Some(u);
                }
            }
            None
        }
        PlantInput::Custom { .. } => None,
    }
}

/// The control effort index (sum of u^2 over the samples, SPEC 2.6) of perfect tracking:
/// what following y_d alone costs, whatever the law.
pub(super) fn tracking_effort(spec: &Spec) -> Option<f64> {
    let samples = (spec.t_end / spec.sample_dt).round() as u64;
    (0..=samples)
        .map(|k| tracking_input(spec, k as f64 * spec.sample_dt).map(|u| u * u))
        .sum()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn preset(name: &str) -> Spec {
        let body = serde_json::json!({"preset": name});
        crate::sim::prepare(&body, &crate::sim::Limits::default())
            .unwrap()
            .0
    }

    /// The tracking input makes the noise-free plant follow y_d: each plant's drift
    /// integrated by rk4 (dt = 1e-3 s, u*(t) at every stage) from x(0) = (y_d(0), x2*(0))
    /// stays on y_d to 1e-6, over 10 s for Example 1 and 2 s for the arm (open loop the arm
    /// is unstable where gravity pulls it away, so rounding grows there like exp(5 t)), and the arm's input is the closed form
    /// -I sin t + m g l cos(sin t) for y_d = sin t.
    #[test]
    fn the_tracking_input_makes_each_plant_follow_the_reference() {
        for (name, horizon) in [("example1", 10_000), ("example2", 2_000)] {
            let spec = preset(name);
            let drift = |t: f64, x: [f64; 2]| -> [f64; 2] {
                let u = tracking_input(&spec, t).unwrap();
                match spec.input.plant {
                    PlantInput::Example1 => [
                        x[0] * x[0] + 5.0 * x[1] + 0.5 * (x[0] * x[0]).sin(),
                        x[1] * x[1] * (x[1] * x[1]).sin() + 3.0 * u + (u * u).sin(),
                    ],
                    PlantInput::Manipulator {
                        mass,
                        length,
                        gravity,
                        damping,
                    } => [
                        x[1],
                        (u - damping * x[1] - mass * gravity * length * x[0].cos())
                            / (4.0 / 3.0 * mass * length * length),
                    ],
                    PlantInput::Custom { .. } => unreachable!(),
                }
            };
            let [yd, yd1, _] = reference(&spec.input.reference, 0.0);
            let x2 = match spec.input.plant {
                PlantInput::Example1 => (yd1 - yd * yd - 0.5 * (yd * yd).sin()) / 5.0,
                _ => yd1,
            };
            let (mut x, dt) = ([yd, x2], 1e-3);
            let mut worst: f64 = 0.0;
            for k in 0..horizon {
                let t = k as f64 * dt;
                let add = |x: [f64; 2], k: [f64; 2], h: f64| [x[0] + h * k[0], x[1] + h * k[1]];
                let k1 = drift(t, x);
                let k2 = drift(t + dt / 2.0, add(x, k1, dt / 2.0));
                let k3 = drift(t + dt / 2.0, add(x, k2, dt / 2.0));
                let k4 = drift(t + dt, add(x, k3, dt));
                for i in 0..2 {
                    x[i] += dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
                }
                let yd = reference(&spec.input.reference, t + dt)[0];
                worst = worst.max((x[0] - yd).abs());
            }
            assert!(worst < 1e-6, "{name}: {worst}");
        }
        let spec = preset("example2");
        for t in [0.0f64, 0.3, 1.7, 12.5] {
            let (m, l, g) = (1.0, 0.25, 9.8);
            let closed = -4.0 / 3.0 * m * l * l * t.sin() + m * g * l * t.sin().cos();
            assert!((tracking_input(&spec, t).unwrap() - closed).abs() < 1e-12);
        }
    }

    /// The relative size and its interval: -2 [-3, -1] over 10 [8, 12] is -20 % within
    /// [-37.5 %, -8.3 %]; a baseline interval through 0 gives none; the resolution of n = 16
    /// paths with sd 4 is (t_{0.975, 15} + t_{0.8, 15}) sd / 4 = 2.131450 + 0.866245.
    #[test]
    fn the_size_of_a_difference_follows_its_intervals() {
        let [lo, hi] = quotient_interval([-3.0, -1.0], [8.0, 12.0]).unwrap();
        assert!((lo + 0.375).abs() < 1e-12 && (hi + 1.0 / 12.0).abs() < 1e-12);
        assert_eq!(quotient_interval([1.0, 2.0], [-1.0, 1.0]), None);
        let difference: DifferenceSummary = serde_json::from_value(serde_json::json!({
            "mean": -2.0, "sd": 4.0, "ci95": [-3.0, -1.0], "n": 16}))
        .unwrap();
        let baseline: MetricSummary = serde_json::from_value(serde_json::json!({
            "mean": 10.0, "sd": 1.0, "ci95": [8.0, 12.0], "min": 8.0, "max": 12.0, "n": 16}))
        .unwrap();
        let size = Size::of(&difference, &baseline).unwrap();
        assert!((size.relative + 0.2).abs() < 1e-12);
        assert!((size.resolves - (2.131_450 + 0.866_245)).abs() < 2e-6);
        assert!(!size.is_small());
        assert_eq!(
            size.text("beta = 1's mean"),
            "-20 % [-38, -8.3] of beta = 1's mean; 16 paths resolve 3.0 (30 %)"
        );
    }

    /// The resolving factor against closed forms and tables of Student's t: with one degree
    /// of freedom t_p = tan(pi (p - 1/2)), with two t_p = (2p - 1) / sqrt(2 p (1 - p)); the
    /// 97.5 % quantile agrees with the table of the study's intervals at every df to 30 and
    /// past it; for large n the factor tends to z_0.975 + z_0.8.
    #[test]
    fn the_resolving_factor_is_the_sum_of_two_t_quantiles() {
        use crate::study::student_t_975;
        use std::f64::consts::PI;
        let t1 = |p: f64| (PI * (p - 0.5)).tan();
        let t2 = |p: f64| (2.0 * p - 1.0) / (2.0 * p * (1.0 - p)).sqrt();
        assert!((resolving_factor(2) - (t1(0.975) + t1(0.8))).abs() < 1e-6);
        assert!((resolving_factor(3) - (t2(0.975) + t2(0.8))).abs() < 1e-8);
        for df in [3usize, 10, 19, 30, 31, 60, 199] {
            let t80 = resolving_factor(df + 1) - student_t_975(df);
            // t_0.8 falls with df towards z_0.8 = 0.841621 and lies between it and df 3's.
            assert!((0.841_621..0.978_5).contains(&t80), "{df}: {t80}");
        }
        assert!((resolving_factor(20) - (2.093_024 + 0.860_951)).abs() < 2e-6);
        assert!((resolving_factor(100_000) - (1.959_964 + 0.841_621)).abs() < 1e-4);
        assert!(resolving_factor(1).is_nan());
    }
}
