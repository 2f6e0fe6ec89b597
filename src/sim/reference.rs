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

/// Values between two evaluations by [`Reference::at`] in a [`Walk`].
pub const WALK_RESYNC: u32 = 32;

/// The reference on an equally spaced grid of instants t_j = j H, visited in order: each
/// sine's (sin, cos) pair turns by the angle w H with four multiplications (the angle
/// addition formulas) instead of a call of `sin_cos`, and is taken afresh from
/// [`Reference::at`] every [`WALK_RESYNC`] instants and whenever an instant is not the next
/// one. A value differs from [`Reference::at`]'s by at most about 2 WALK_RESYNC ulp of the
/// amplitudes (SPEC 6.1); at every resynchronisation it is the same bit for bit.
#[derive(Debug, Clone)]
pub struct Walk {
    offset: f64,
    /// Per sine: (a, w, phi), (sin, cos) at the last instant, (sin, cos) of w H.
    terms: Vec<WalkTerm>,
    /// The index of the instant that comes next, and the walks since the last resync.
    next: Option<u64>,
    since: u32,
}

#[derive(Debug, Clone)]
struct WalkTerm {
    a: f64,
    w: f64,
    phi: f64,
    s: f64,
    c: f64,
    turn_s: f64,
    turn_c: f64,
}

impl Walk {
    /// A walk over instants `spacing` apart.
    pub fn new(reference: &Reference, spacing: f64) -> Walk {
        Walk {
            offset: reference.offset,
            terms: reference
                .sines
                .iter()
                .map(|&(a, w, phi)| {
                    let (turn_s, turn_c) = (w * spacing).sin_cos();
                    WalkTerm {
                        a,
                        w,
                        phi,
                        s: 0.0,
                        c: 1.0,
                        turn_s,
                        turn_c,
                    }
                })
                .collect(),
            next: None,
            since: 0,
        }
    }

    /// Brings a walk that visited every instant from 0 up to some instant before `j` (or
    /// none) to where visiting every instant before `j` leaves it, so that `at(j, ...)`
    /// gives what a walk over all of them gives, bit for bit: from the resynchronisation
    /// at the last multiple of [`WALK_RESYNC`] below j, walked on from there. `time(i)` is
    /// the time of instant i as the caller computes it (it matters at the
    /// resynchronisation). The members of a batch take the reference of the lane that
    /// walked to their instant (SPEC 6.1), and walk again themselves only when that lane
    /// has ended: at most WALK_RESYNC - 1 walks then.
    pub fn seek(&mut self, j: u64, time: impl Fn(u64) -> f64) {
        self.next = None;
        let Some(last) = j.checked_sub(1) else {
            return;
        };
        let from = last - last % u64::from(WALK_RESYNC);
        for i in from..=last {
            self.at(i, time(i));
        }
    }

    /// The reference at instant j, time `t` (= j H as the caller computes it).
    #[inline]
    pub fn at(&mut self, j: u64, t: f64) -> ReferenceValue {
        let walk = self.next == Some(j) && self.since < WALK_RESYNC;
        self.next = Some(j + 1);
        self.since = if walk { self.since + 1 } else { 1 };
        let mut value = ReferenceValue {
            yd: self.offset,
            ..Default::default()
        };
        for term in &mut self.terms {
            let (s, c) = if walk {
                (
                    term.s * term.turn_c + term.c * term.turn_s,
                    term.c * term.turn_c - term.s * term.turn_s,
                )
            } else {
                (term.w * t + term.phi).sin_cos()
            };
            (term.s, term.c) = (s, c);
            let a = term.a;
            value.yd += a * s;
            value.yd_dot += a * term.w * c;
            value.yd_ddot -= a * term.w * term.w * s;
        }
        value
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

    /// A walk over 200,000 instants stays within 1e-13 of the direct values (a relative
    /// error of a few ulp of the amplitudes), and is the direct value at every resync.
    #[test]
    fn walk_follows_the_direct_values() {
        let r = Reference {
            offset: 0.1,
            sines: vec![(0.6, 0.5, 0.0), (0.5, 1.0, 0.3)],
        };
        let dt = 0.001;
        let mut walk = Walk::new(&r, dt);
        let mut worst = 0.0f64;
        for k in 0..200_000u64 {
            let t = k as f64 * dt;
            let (a, b) = (walk.at(k, t), r.at(t));
            if k % WALK_RESYNC as u64 == 0 {
                assert_eq!(a, b, "k = {k}");
            }
            for (x, y) in [(a.yd, b.yd), (a.yd_dot, b.yd_dot), (a.yd_ddot, b.yd_ddot)] {
                worst = worst.max((x - y).abs());
            }
        }
        assert!(worst < 1e-13, "{worst:e}");
        assert!(worst > 0.0, "the walk computed nothing of its own");
        // An instant out of order is taken afresh.
        assert_eq!(walk.at(7, 7.0 * dt), r.at(7.0 * dt));
    }

    /// A walk left behind at any instant (or never walked) and brought to instant j by
    /// `seek` gives, from j on, the bits of a walk over every instant from 0: across
    /// resynchronisations, right at and after them.
    #[test]
    fn a_walk_sought_to_an_instant_is_the_walk_over_all_instants() {
        let r = Reference {
            offset: 0.1,
            sines: vec![(0.6, 0.5, 0.0), (0.5, 1.0, 0.3)],
        };
        let dt = 0.004;
        let time = |i: u64| (i * 2) as f64 * dt;
        let mut all = Walk::new(&r, 2.0 * dt);
        let values: Vec<ReferenceValue> = (0..200u64).map(|i| all.at(i, time(i))).collect();
        let r32 = u64::from(WALK_RESYNC);
        for j in [
            0,
            1,
            2,
            r32 - 1,
            r32,
            r32 + 1,
            2 * r32 - 1,
            2 * r32 + 5,
            150,
        ] {
            for behind in [None, Some(0), Some(j / 2), j.checked_sub(1)] {
                let mut walk = Walk::new(&r, 2.0 * dt);
                if let Some(to) = behind {
                    for i in 0..=to.min(j.saturating_sub(1)) {
                        walk.at(i, time(i));
                    }
                }
                walk.seek(j, time);
                for i in j..(j + 40).min(200) {
                    assert_eq!(
                        walk.at(i, time(i)),
                        values[i as usize],
                        "j {j}, {behind:?}: {i}"
                    );
                }
            }
        }
        // Walked values between resynchronisations are not the direct ones: the test would
        // see a seek that resynchronised at j itself.
        assert_ne!(values[r32 as usize + 5], r.at(time(r32 + 5)));
    }
}
