//! Gaussian RBF networks and the squared norm ||P(Z)||^2 that enters the law (Remark 4).
//!
//! Node k: P_k(Z) = exp(-||Z - c_k||^2 / eta^2), so P_k^2 = exp(-a ||Z - c_k||^2) with
//! a = 2 / eta^2. On a tensor grid the sum over all nodes factorises exactly:
//!
//!     ||P(Z)||^2 = prod_axes sum_points exp(-a (Z_axis - g)^2).
//!
//! The per-axis sum is evaluated from the grid point nearest to Z_axis outwards with the
//! exact recurrence of consecutive Gaussian terms, so an axis costs two `exp` calls
//! instead of one per point.

use super::math::{self, F};

/// Centres of a network.
#[derive(Debug, Clone)]
pub enum Centres {
    /// `per_axis` points from `lo` to `hi` on each of `dims` axes.
    Grid(GridAxis),
    /// One centre per row, row-major, `dims` values each.
    List { dims: usize, values: Vec<f64> },
}

/// One axis of a uniform grid with its precomputed recurrence factors.
#[derive(Debug, Clone)]
pub struct GridAxis {
    pub dims: usize,
    pub lo: f64,
    pub spacing: f64,
    pub points: usize,
    inverse_spacing: f64,
    /// q_m = exp(-a (2m - 1) h^2) for m = 1..points-1 (index m - 1).
    steps: Vec<f64>,
    /// The grid points lo + k h, k = 0..points-1, exactly as the sum computes them.
    nodes: Vec<f64>,
    /// -a and 2 a (both exact from a), a = 2 / eta^2 of the owning network.
    neg_a: f64,
    two_a: f64,
    /// points - 1 as a float.
    last: f64,
}

/// A network: its width and centres.
#[derive(Debug, Clone)]
pub struct Network {
    /// a = 2 / eta^2.
    a: f64,
    pub width: f64,
    pub centres: Centres,
}

impl Network {
    /// A network on a tensor grid of `per_axis` points from `lo` to `hi` on each of `dims` axes.
    pub fn grid(dims: usize, lo: f64, hi: f64, per_axis: usize, width: f64) -> Network {
        let a = 2.0 / (width * width);
        let spacing = if per_axis > 1 {
            (hi - lo) / (per_axis - 1) as f64
        } else {
            0.0
        };
        let steps = (1..per_axis)
            .map(|m| (-a * (2 * m - 1) as f64 * spacing * spacing).exp())
            .collect();
        let nodes = (0..per_axis).map(|k| lo + k as f64 * spacing).collect();
        Network {
            a,
            width,
            centres: Centres::Grid(GridAxis {
                dims,
                lo,
                spacing,
                points: per_axis,
                inverse_spacing: if spacing > 0.0 { 1.0 / spacing } else { 0.0 },
                steps,
                nodes,
                neg_a: -a,
                two_a: 2.0 * a,
                last: per_axis.saturating_sub(1) as f64,
            }),
        }
    }

    /// A network on an explicit list of centres, each of length `dims`.
    pub fn list(dims: usize, centres: &[Vec<f64>], width: f64) -> Network {
        Network {
            a: 2.0 / (width * width),
            width,
            centres: Centres::List {
                dims,
                values: centres.iter().flatten().copied().collect(),
            },
        }
    }

    /// Number of input axes.
    pub fn dims(&self) -> usize {
        match &self.centres {
            Centres::Grid(g) => g.dims,
            Centres::List { dims, .. } => *dims,
        }
    }

    /// Number of nodes.
    pub fn nodes(&self) -> usize {
        match &self.centres {
            Centres::Grid(g) => g.points.pow(g.dims as u32),
            Centres::List { dims, values } => values.len() / (*dims).max(1),
        }
    }

    /// True when both networks are grids with the same width and axes, so that their
    /// per-axis sums for the same input value are equal.
    pub fn same_axes(&self, other: &Network) -> bool {
        match (&self.centres, &other.centres) {
            (Centres::Grid(a), Centres::Grid(b)) => {
                self.width == other.width
                    && a.lo == b.lo
                    && a.spacing == b.spacing
                    && a.points == b.points
            }
            _ => false,
        }
    }

    /// The grid's per-axis sum at one input value (1 for a list network, whose norm is
    /// not a product).
    #[inline]
    pub fn grid_axis_sum(&self, value: f64) -> f64 {
        match &self.centres {
            Centres::Grid(g) => self.axis_sum(g, value),
            Centres::List { .. } => 1.0,
        }
    }

    /// The grid axis of a tensor-grid network.
    #[inline]
    pub fn grid_axis(&self) -> Option<&GridAxis> {
        match &self.centres {
            Centres::Grid(g) => Some(g),
            Centres::List { .. } => None,
        }
    }

    /// True for a tensor-grid network.
    pub fn is_grid(&self) -> bool {
        matches!(self.centres, Centres::Grid(_))
    }

    /// ||P(Z)||^2 (Remark 4): factorised on a grid, the direct sum on a list.
    #[inline]
    pub fn norm_sq(&self, z: &[f64]) -> f64 {
        match &self.centres {
            Centres::Grid(g) => {
                let mut product = 1.0;
                for &value in z {
                    product *= self.axis_sum(g, value);
                }
                product
            }
            Centres::List { dims, values } => direct_sum(self.a, *dims, values, z),
        }
    }

    /// ||P(Z)||^2 as the plain sum over every node, whatever the centres (the reference
    /// against which the factorisation is tested and benchmarked).
    pub fn norm_sq_direct(&self, z: &[f64]) -> f64 {
        match &self.centres {
            Centres::Grid(g) => {
                let nodes = g.points.pow(g.dims as u32);
                let mut sum = 0.0;
                for node in 0..nodes {
                    let mut rest = node;
                    let mut dist = 0.0;
                    for &value in z {
                        let k = rest % g.points;
                        rest /= g.points;
                        let d = value - (g.lo + k as f64 * g.spacing);
                        dist += d * d;
                    }
                    sum += (-self.a * dist).exp();
                }
                sum
            }
            Centres::List { dims, values } => direct_sum(self.a, *dims, values, z),
        }
    }

    /// sum_k exp(-a (value - g_k)^2) over one grid axis.
    #[inline]
    fn axis_sum(&self, g: &GridAxis, value: f64) -> f64 {
        debug_assert_eq!(g.neg_a, -self.a);
        g.sum(value)
    }
}

impl GridAxis {
    /// sum_k exp(-a (value - g_k)^2) over this axis.
    #[inline]
    pub fn sum(&self, value: f64) -> f64 {
        let neg_a = self.neg_a;
        if self.points == 1 || self.spacing == 0.0 {
            let d = value - self.lo;
            return self.points as f64 * (neg_a * d * d).exp();
        }
        let nearest = self.nearest(value);
        // nodes[k] is lo + k h, the same rounding as computing it here.
        let d = value - self.nodes[nearest];
        let centre = (neg_a * d * d).exp();
        if centre == 0.0 || !centre.is_finite() {
            // Every other node is farther away than the nearest one, so its term is
            // smaller still: the sum is zero to double precision (or NaN for NaN input).
            return centre;
        }
        // 2 a d h, in the order (2 a) d h.
        let ratio = (self.two_a * d * self.spacing).exp();
        self.walk_out(value, nearest, centre, ratio, f64::exp)
    }

    /// [`GridAxis::sum`] of `L` values at once (the members of a batch, SPEC 6.1), with
    /// the own exp of `sim::math` ([`math::exp_lanes`] for the two exponentials of every
    /// lane): a value's sum is the same bits in every lane at every width.
    #[inline(always)]
    // The walk's passes index the lanes of several arrays.
    #[allow(clippy::needless_range_loop)]
    pub fn sum_lanes<const L: usize>(&self, value: F<L>) -> F<L> {
        let neg_a = F::splat(self.neg_a);
        if self.points == 1 || self.spacing == 0.0 {
            let d = value - F::splat(self.lo);
            return F::splat(self.points as f64) * math::exp_lanes(neg_a * d * d);
        }
        // The nearest grid point of every lane as a float index, by [`GridAxis::nearest`]'s
        // comparisons (NaN and values below the grid give 0), and the node lo + k h by the
        // operations that made `nodes`: no lane leaves the registers (masks and selects).
        let s = F::<L>::splat;
        let position = (value - s(self.lo)) * s(self.inverse_spacing) + s(0.5);
        let below_last = s(self.last).select(
            position.mask(s(self.last), |a, b| a < b),
            F(position.0.map(f64::trunc)),
        );
        let nearest = s(0.0).select(position.mask(s(1.0), |a, b| a >= b), below_last);
        let node = s(self.lo) + nearest * s(self.spacing);
        let d = value - node;
        let centre = math::exp_lanes(neg_a * d * d);
        let ratio = math::exp_lanes(s(self.two_a) * d * s(self.spacing));
        // [`GridAxis::walk_out`] in lanes: every lane walks as far as the farthest lane of the
        // batch, a term counting where the lane's own walk reaches it (the same operations in
        // the same order as a lane's walk alone; a term left out adds +0, which leaves the
        // positive sum as it is, so the walk stops where no lane's reaches).
        let up = s(self.last) - nearest;
        let (up_steps, down_steps) = (up.max_lane(), nearest.max_lane());
        let steps = &self.steps[..self.points - 1];
        let mut sum = centre;
        let mut term = centre;
        let mut m = 0.0;
        for &step in steps {
            if m >= up_steps {
                break;
            }
            term = term * (ratio * s(step));
            sum = sum + where_below(m, up, term);
            m += 1.0;
        }
        let inverse = s(1.0) / ratio;
        let mut term = centre;
        let mut m = 0.0;
        for &step in steps {
            if m >= down_steps {
                break;
            }
            term = term * (inverse * s(step));
            sum = sum + where_below(m, nearest, term);
            m += 1.0;
        }
        // A centre term of 0 (or not finite) is the sum; a sum that overflowed takes the
        // plain sum (rare: both as in [`GridAxis::sum`]). The centre is exp of -a d^2 <= 0
        // (or NaN), so in [0, 1] or NaN: "not 0 and finite" is centre > 0 (one comparison:
        // two on one double become a classification lane by lane). A sum of such a
        // centre's positive terms is finite below inf.
        debug_assert!(self.neg_a <= 0.0);
        let plain = centre.mask(s(0.0), |a, b| a > b);
        let sum = centre.select(plain, sum);
        let not_below = |a: f64, b: f64| a.partial_cmp(&b) != Some(std::cmp::Ordering::Less);
        let rare = (plain & sum.mask(s(f64::INFINITY), not_below)).any();
        let mut sum = sum;
        if rare {
            self.overflowed(value, centre, &mut sum);
        }
        sum
    }

    /// The lanes of [`GridAxis::sum_lanes`] whose recurrence overflowed: the plain sum.
    #[cold]
    #[inline(never)]
    #[allow(clippy::needless_range_loop)]
    fn overflowed<const L: usize>(&self, value: F<L>, centre: F<L>, sum: &mut F<L>) {
        for j in 0..L {
            let centre = centre.0[j];
            if centre != 0.0 && centre.is_finite() && !sum.0[j].is_finite() {
                sum.0[j] = self.plain_sum(value.0[j], math::exp);
            }
        }
    }

    /// The index of the grid point nearest to `value`; NaN and values below the grid
    /// give 0.
    #[inline(always)]
    fn nearest(&self, value: f64) -> usize {
        let position = (value - self.lo) * self.inverse_spacing + 0.5;
        if position.is_nan() || position < 1.0 {
            0
        } else if position >= self.last {
            self.points - 1
        } else {
            // 1 <= position < last: the conversion truncates exactly as `as usize` would.
            position as i64 as usize
        }
    }

    /// The sum from the nearest point's term `centre` (finite, non-zero) outwards by the
    /// recurrence with `ratio` = exp(2 a d h); `exp` for the plain sum of the fallback.
    #[inline(always)]
    fn walk_out(
        &self,
        value: f64,
        nearest: usize,
        centre: f64,
        ratio: f64,
        exp: impl Fn(f64) -> f64,
    ) -> f64 {
        let last = self.points - 1;
        let mut sum = centre;
        let (up, down) = (&self.steps[..last - nearest], &self.steps[..nearest]);
        // Towards higher grid points: term_m = term_{m-1} * ratio * q_m.
        let mut term = centre;
        for step in up {
            term *= ratio * step;
            sum += term;
        }
        // Towards lower grid points: term_m = term_{m-1} / ratio * q_m.
        let inverse = 1.0 / ratio;
        let mut term = centre;
        for step in down {
            term *= inverse * step;
            sum += term;
        }
        if sum.is_finite() {
            sum
        } else {
            // Spacing far wider than the width: fall back to the plain sum on this axis.
            self.plain_sum(value, exp)
        }
    }

    /// The sum over the axis's nodes term by term.
    #[inline(always)]
    fn plain_sum(&self, value: f64, exp: impl Fn(f64) -> f64) -> f64 {
        let neg_a = self.neg_a;
        self.nodes
            .iter()
            .map(|node| {
                let d = value - node;
                exp(neg_a * d * d)
            })
            .sum()
    }
}

fn direct_sum(a: f64, dims: usize, values: &[f64], z: &[f64]) -> f64 {
    values
        .chunks_exact(dims.max(1))
        .map(|centre| {
            let dist: f64 = centre.iter().zip(z).map(|(c, v)| (v - c) * (v - c)).sum();
            (-a * dist).exp()
        })
        .sum()
}

/// `term` in the lanes where m < limit, +0 in the others (a select, not a branch).
#[inline(always)]
fn where_below<const L: usize>(m: f64, limit: F<L>, term: F<L>) -> F<L> {
    let mut out = [0.0; L];
    for ((out, &limit), &term) in out.iter_mut().zip(&limit.0).zip(&term.0) {
        *out = if m < limit { term } else { 0.0 };
    }
    F(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    /// The factorised norm equals the direct sum over all 7^3 nodes of the paper's second
    /// network, on random inputs inside, near and far outside the grid.
    #[test]
    fn factorised_norm_equals_direct_sum() {
        let mut rng = rand_pcg::Pcg64::seed_from_u64(7);
        for (dims, per_axis, width) in [(2, 7, 2.0), (3, 7, 2.0), (3, 5, 0.7), (1, 1, 1.0)] {
            let net = Network::grid(dims, -5.0, 5.0, per_axis, width);
            for _ in 0..2000 {
                let scale = [1.0, 6.0, 20.0][rng.random_range(0..3)];
                let z: Vec<f64> = (0..dims).map(|_| rng.random_range(-scale..scale)).collect();
                let fast = net.norm_sq(&z);
                let direct = net.norm_sq_direct(&z);
                let tolerance = 1e-12 * direct.abs() + 1e-300;
                assert!(
                    (fast - direct).abs() <= tolerance,
                    "z = {z:?}: factorised {fast:e} vs direct {direct:e}"
                );
            }
        }
    }

    #[test]
    fn explicit_list_of_the_grid_gives_the_same_norm() {
        let grid = Network::grid(2, -5.0, 5.0, 7, 2.0);
        let mut centres = Vec::new();
        for j in 0..7 {
            for i in 0..7 {
                centres.push(vec![
                    -5.0 + i as f64 * 10.0 / 6.0,
                    -5.0 + j as f64 * 10.0 / 6.0,
                ]);
            }
        }
        let list = Network::list(2, &centres, 2.0);
        assert_eq!(list.nodes(), 49);
        for z in [[0.3, -0.2], [4.9, 5.5], [-7.0, 1.0]] {
            let (a, b) = (grid.norm_sq(&z), list.norm_sq(&z));
            assert!((a - b).abs() <= 1e-12 * b, "{a} vs {b}");
        }
    }

    /// [`GridAxis::sum_lanes`] (the walk in lanes) is, in every lane at widths 1 and 4,
    /// the scalar walk of [`GridAxis::sum`] with the own exp of `sim::math`, bit for bit: on
    /// values inside, near and far outside the grid, NaN, and a spacing far wider than the
    /// width (the plain sum's fallback).
    #[test]
    fn the_walk_in_lanes_is_the_scalar_walk() {
        use crate::sim::math::{self, F};
        let scalar = |g: &GridAxis, value: f64| {
            if g.points == 1 || g.spacing == 0.0 {
                let d = value - g.lo;
                return g.points as f64 * math::exp(g.neg_a * d * d);
            }
            let nearest = g.nearest(value);
            let d = value - g.nodes[nearest];
            let centre = math::exp(g.neg_a * d * d);
            if centre == 0.0 || !centre.is_finite() {
                return centre;
            }
            let ratio = math::exp(g.two_a * d * g.spacing);
            g.walk_out(value, nearest, centre, ratio, math::exp)
        };
        let mut rng = rand_pcg::Pcg64::seed_from_u64(24);
        let (mut walked, mut fallback) = (0, 0);
        for (per_axis, width) in [(7, 2.0), (5, 0.7), (1, 1.0), (9, 0.05), (2, 3.0)] {
            let net = Network::grid(1, -5.0, 5.0, per_axis, width);
            let g = net.grid_axis().unwrap();
            for _ in 0..500 {
                let values: [f64; 4] = std::array::from_fn(|_| match rng.random_range(0..6) {
                    0 => f64::NAN,
                    1 => rng.random_range(-60.0..60.0),
                    _ => rng.random_range(-6.0..6.0),
                });
                let lanes = g.sum_lanes(F(values));
                for (j, &value) in values.iter().enumerate() {
                    let want = scalar(g, value);
                    let one = g.sum_lanes(F([value])).0[0];
                    assert_eq!(lanes.0[j].to_bits(), want.to_bits(), "{per_axis}, {value}");
                    assert_eq!(one.to_bits(), want.to_bits(), "{per_axis}, {value}: 1 lane");
                    walked += usize::from(want.is_finite() && want != 0.0);
                    // The ratio overflowed (or its inverse): the walk's sum is not finite
                    // where it has steps that way, and the plain sum stands in.
                    if g.points > 1 && want > 0.0 {
                        let d = value - g.nodes[g.nearest(value)];
                        let ratio = math::exp(g.two_a * d * g.spacing);
                        fallback += usize::from(ratio.is_infinite() || ratio == 0.0);
                    }
                }
            }
        }
        assert!(walked > 5000, "{walked}");
        assert!(fallback > 0, "{fallback}");
    }

    #[test]
    fn single_node_is_a_gaussian() {
        let net = Network::list(1, &[vec![1.0]], 2.0);
        // P^2 = exp(-2 (z - c)^2 / eta^2) = exp(-2 * 4 / 4) at z = 3.
        assert!((net.norm_sq(&[3.0]) - (-2.0f64).exp()).abs() < 1e-15);
    }
}
