//! The reference y_d(t) = offset + sum_k a_k sin(w_k t + phi_k) with analytic derivatives
//! (SPEC 2.2; Assumption 2 asks for bounded y_d and derivatives).

/// A sum of sines.
#[derive(Debug, Clone, PartialEq)]
pub struct Reference {
    pub offset: f64,
    /// (amplitude, angular frequency, phase) of each term.
    pub sines: Vec<(f64, f64, f64)>,
}

/// y_d and its first two time derivatives at one instant.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ReferenceValue {
    pub yd: f64,
    pub yd_dot: f64,
    pub yd_ddot: f64,
}

impl Reference {
    /// y_d(t), y_d'(t) and y_d''(t).
    #[inline]
    pub fn at(&self, t: f64) -> ReferenceValue {
        let mut value = ReferenceValue {
            yd: self.offset,
            ..Default::default()
        };
        for &(a, w, phi) in &self.sines {
            let (s, c) = (w * t + phi).sin_cos();
            value.yd += a * s;
            value.yd_dot += a * w * c;
            value.yd_ddot -= a * w * w * s;
        }
        value
    }

    /// The bound A_1 >= max |y_d| of Assumption 2: |offset| + sum |a_k|.
    pub fn bound(&self) -> f64 {
        self.offset.abs() + self.sines.iter().map(|s| s.0.abs()).sum::<f64>()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn derivatives_match_finite_differences() {
        let r = Reference {
            offset: 0.1,
            sines: vec![(0.6, 0.5, 0.0), (0.5, 1.0, 0.3)],
        };
        let h = 1e-5;
        for t in [0.0, 1.3, 7.7, 42.0] {
            let (m, c, p) = (r.at(t - h), r.at(t), r.at(t + h));
            assert!(((p.yd - m.yd) / (2.0 * h) - c.yd_dot).abs() < 1e-8);
            assert!(((p.yd_dot - m.yd_dot) / (2.0 * h) - c.yd_ddot).abs() < 1e-8);
        }
        assert!((r.bound() - 1.2).abs() < 1e-15);
    }
}
