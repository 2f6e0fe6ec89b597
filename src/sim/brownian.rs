//! The Brownian path of a run (SPEC 2.5, 6.1): one path that every step size refines.
//!
//! The path is built interval by interval. Interval j has length H (the control period of
//! a sampled-data run, or the spec's own dt for a continuous-time controller). Its
//! increment on each noise channel is drawn from the member's Pcg64 stream exactly as the
//! Euler–Maruyama stepper of SPEC 2.5 draws one step: one standard normal per channel, in
//! channel order, scaled by sqrt(H) times the noise intensity. With no bisection levels
//! these are the v1 draws, bit for bit.
//!
//! Within interval j the path is refined by `levels` rounds of bisection (the Lévy
//! construction of Brownian motion): an increment W over a piece of length h splits into
//! `W/2 + (sqrt(h)/2) xi` and `W - (W/2 + (sqrt(h)/2) xi)`, with xi ~ N(0, 1). Given W, the
//! midpoint of a Brownian motion is Gaussian with mean W/2 and variance h/4, so both halves
//! are independent N(0, h/2) increments and the refinement is exact in law. The xi come
//! from a SplitMix64 stream whose state starts at a mix of the member seed, j and the
//! channel alone (so starting it costs nothing, where seeding a Pcg64 per interval cost
//! about a tenth of a held step), drawn level by level, left to right; so the first L levels of a run with L + 1 levels are those of a
//! run with L levels, and a run at dt/2 refines the run at dt on the same path.

use rand::{RngCore, SeedableRng};
use rand_distr::{Distribution, StandardNormal};
use rand_pcg::Pcg64;

use super::spec::NoiseChannels;

/// The deepest bisection: 2^30 integration steps per path interval.
pub const MAX_LEVELS: u32 = 30;

/// The seed of the bisection generator of interval `interval` and noise channel `channel`
/// of the member whose noise seed is `seed`: a SplitMix64 mix of the three.
pub fn bisection_seed(seed: u64, interval: u64, channel: u64) -> u64 {
    fn mix(mut z: u64) -> u64 {
        z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    mix(mix(mix(seed ^ 0x5DEE_CE66_D1CE_B00C) ^ interval)
        ^ channel.wrapping_mul(0xA24B_AED4_963E_E407))
}

/// SplitMix64 (Steele, Lea and Flood, 2014): a Weyl sequence of step `GAMMA` through a
/// 64-bit finaliser. It passes BigCrush, and it starts from any 64-bit state at no cost,
/// which is what a generator started afresh for every interval and channel needs.
#[derive(Debug, Clone)]
pub struct SplitMix64 {
    state: u64,
}

impl SplitMix64 {
    const GAMMA: u64 = 0x9E37_79B9_7F4A_7C15;

    /// The stream that starts at `state`.
    pub fn new(state: u64) -> SplitMix64 {
        SplitMix64 { state }
    }
}

impl RngCore for SplitMix64 {
    #[inline]
    fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(Self::GAMMA);
        let mut z = self.state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    #[inline]
    fn next_u32(&mut self) -> u32 {
        (self.next_u64() >> 32) as u32
    }

    fn fill_bytes(&mut self, dest: &mut [u8]) {
        for chunk in dest.chunks_mut(8) {
            let bytes = self.next_u64().to_le_bytes();
            chunk.copy_from_slice(&bytes[..chunk.len()]);
        }
    }
}

/// The increments of one run's Brownian path, interval by interval.
#[derive(Debug, Clone)]
pub struct BrownianPath {
    /// The member's stream: the coarse increments of every interval.
    stream: Pcg64,
    seed: u64,
    /// Independent Brownian motions: 1 when shared, n when independent.
    motions: usize,
    /// Bisection rounds within each interval.
    levels: u32,
    /// sqrt(H) times the intensity: the scale of a coarse increment.
    coarse_scale: f64,
    /// The increments of the current interval, `buffer[motion * substeps + substep]`,
    /// already scaled by the intensity.
    buffer: Vec<f64>,
    substeps: usize,
    /// Index of the next interval to draw.
    next: u64,
}

impl BrownianPath {
    /// The path of noise seed `seed`, for `n` channels, over intervals of length
    /// `interval` refined by `levels` bisections, scaled by `intensity`.
    pub fn new(
        seed: u64,
        channels: NoiseChannels,
        n: usize,
        interval: f64,
        levels: u32,
        intensity: f64,
    ) -> BrownianPath {
        let motions = match channels {
            NoiseChannels::Shared => 1,
            NoiseChannels::Independent => n,
        };
        let substeps = 1usize << levels.min(MAX_LEVELS);
        BrownianPath {
            stream: Pcg64::seed_from_u64(seed),
            seed,
            motions,
            levels,
            // The same expression as the v1 stepper's dt.sqrt() * intensity.
            coarse_scale: interval.sqrt() * intensity,
            buffer: vec![0.0; motions * substeps],
            substeps,
            next: 0,
        }
    }

    /// Integration steps per interval, 2^levels.
    pub fn substeps(&self) -> usize {
        self.substeps
    }

    /// Independent Brownian motions (1 for shared noise).
    pub fn motions(&self) -> usize {
        self.motions
    }

    /// Draws the next interval; afterwards [`BrownianPath::increment`] gives its substeps.
    pub fn advance(&mut self) {
        let interval = self.next;
        self.next += 1;
        let substeps = self.substeps;
        // Coarse increments first, from the member's stream in channel order (SPEC 2.5).
        for motion in 0..self.motions {
            let xi: f64 = StandardNormal.sample(&mut self.stream);
            self.buffer[motion * substeps] = xi * self.coarse_scale;
        }
        if self.levels == 0 {
            return;
        }
        for motion in 0..self.motions {
            let mut rng = SplitMix64::new(bisection_seed(self.seed, interval, motion as u64));
            let slots = &mut self.buffer[motion * substeps..(motion + 1) * substeps];
            // At round l, the pieces sit at multiples of `stride` = substeps / 2^(l-1); each
            // splits into a left half in place and a right half at stride / 2.
            let mut stride = substeps;
            // sqrt(h) / 2 times the intensity, h the length of the pieces being split.
            let mut half_scale = self.coarse_scale * 0.5;
            while stride > 1 {
                let half = stride / 2;
                let mut at = 0;
                while at < substeps {
                    let whole = slots[at];
                    let xi: f64 = StandardNormal.sample(&mut rng);
                    let left = 0.5 * whole + half_scale * xi;
                    slots[at] = left;
                    slots[at + half] = whole - left;
                    at += stride;
                }
                stride = half;
                half_scale *= std::f64::consts::FRAC_1_SQRT_2;
            }
        }
    }

    /// The increment of substep `substep` of the current interval on Brownian motion
    /// `motion`, scaled by the intensity.
    #[inline]
    pub fn increment(&self, motion: usize, substep: usize) -> f64 {
        self.buffer[motion * self.substeps + substep]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Unit-intensity increments of `intervals` intervals at `levels`, motion by motion.
    fn draw(seed: u64, levels: u32, interval: f64, intervals: usize) -> Vec<f64> {
        let mut path = BrownianPath::new(seed, NoiseChannels::Shared, 2, interval, levels, 1.0);
        let mut out = Vec::new();
        for _ in 0..intervals {
            path.advance();
            out.extend((0..path.substeps()).map(|s| path.increment(0, s)));
        }
        out
    }

    /// Without bisection the increments are the v1 draws: one N(0, 1) a step from the
    /// member's Pcg64 stream, times sqrt(dt) times the intensity.
    #[test]
    fn level_zero_is_the_member_stream() {
        let (dt, intensity) = (1e-3f64, 0.1);
        let mut rng = Pcg64::seed_from_u64(42);
        let mut path = BrownianPath::new(42, NoiseChannels::Independent, 2, dt, 0, intensity);
        for _ in 0..100 {
            path.advance();
            for motion in 0..2 {
                let xi: f64 = StandardNormal.sample(&mut rng);
                assert_eq!(path.increment(motion, 0), xi * (dt.sqrt() * intensity));
            }
        }
    }

    /// Each pair of fine increments sums to the coarse one (to rounding), at every level.
    #[test]
    fn fine_increments_sum_to_the_coarse_ones() {
        let h = 1e-3;
        for levels in 0..6u32 {
            let coarse = draw(7, levels, h, 50);
            let fine = draw(7, levels + 1, h, 50);
            assert_eq!(fine.len(), 2 * coarse.len());
            for (k, &w) in coarse.iter().enumerate() {
                let sum = fine[2 * k] + fine[2 * k + 1];
                let scale = w.abs() + fine[2 * k].abs() + fine[2 * k + 1].abs();
                assert!(
                    (sum - w).abs() <= 2.0 * f64::EPSILON * scale,
                    "level {levels}, step {k}: {sum} vs {w}"
                );
            }
        }
    }

    /// The stream is SplitMix64 as published: the first outputs from state 1234567 are the
    /// values of the reference implementation (Vigna's splitmix64.c).
    #[test]
    fn splitmix64_matches_the_reference_outputs() {
        let mut rng = SplitMix64::new(1234567);
        let expected = [
            6457827717110365317u64,
            3203168211198807973,
            9817491932198370423,
            4593380528125082431,
            16408922859458223821,
        ];
        for value in expected {
            assert_eq!(rng.next_u64(), value);
        }
    }

    /// Sample correlation of two equally long series.
    fn correlation(a: &[f64], b: &[f64]) -> f64 {
        let n = a.len() as f64;
        let (ma, mb) = (a.iter().sum::<f64>() / n, b.iter().sum::<f64>() / n);
        let cov: f64 = a.iter().zip(b).map(|(x, y)| (x - ma) * (y - mb)).sum();
        let va: f64 = a.iter().map(|x| (x - ma).powi(2)).sum();
        let vb: f64 = b.iter().map(|y| (y - mb).powi(2)).sum();
        cov / (va * vb).sqrt()
    }

    /// The halves of a coarse increment over h are independent N(0, h/2) increments, and
    /// the bisection's new randomness is independent of the coarse increment.
    ///
    /// With N = 40,000 pairs, a sample variance of N(0, s^2) data has standard error
    /// s^2 sqrt(2/N), and a sample correlation of independent data has standard error
    /// 1/sqrt(N); each check allows 4.5 standard errors, a false-alarm rate below 7e-6
    /// per check (about 4e-5 for the six), and the seeds are fixed, so the test is
    /// repeatable.
    #[test]
    fn fine_increments_are_independent_with_half_the_variance() {
        let h = 0.01;
        let count = 40_000;
        for levels in [0u32, 3] {
            let coarse = draw(11, levels, h, count >> levels);
            let fine = draw(11, levels + 1, h, count >> levels);
            let piece = h / f64::from(1u32 << levels);
            let left: Vec<f64> = fine.iter().step_by(2).copied().collect();
            let right: Vec<f64> = fine.iter().skip(1).step_by(2).copied().collect();
            let bridge: Vec<f64> = left.iter().zip(&coarse).map(|(l, w)| l - w / 2.0).collect();
            let n = left.len() as f64;
            let tolerance = 4.5 * (piece / 2.0) * (2.0 / n).sqrt();
            for halves in [&left, &right] {
                let variance = halves.iter().map(|x| x * x).sum::<f64>() / n;
                assert!(
                    (variance - piece / 2.0).abs() < tolerance,
                    "variance {variance} vs {}",
                    piece / 2.0
                );
            }
            let limit = 4.5 / n.sqrt();
            assert!(correlation(&left, &right).abs() < limit);
            assert!(correlation(&bridge, &coarse).abs() < limit);
            // The coarse increments keep their own variance h / 2^levels.
            let variance = coarse.iter().map(|x| x * x).sum::<f64>() / n;
            assert!((variance - piece).abs() < 4.5 * piece * (2.0 / n).sqrt());
        }
    }

    /// The bisection of interval j depends on the seed, j and the channel alone: the same
    /// interval drawn within a longer run is the same.
    #[test]
    fn refinement_depends_on_seed_interval_and_channel_only() {
        let a = draw(3, 4, 0.002, 10);
        let b = draw(3, 4, 0.002, 20);
        assert_eq!(a[..], b[..a.len()]);
        let mut path = BrownianPath::new(3, NoiseChannels::Independent, 2, 0.002, 4, 1.0);
        path.advance();
        let first: Vec<f64> = (0..16).map(|s| path.increment(0, s)).collect();
        let second: Vec<f64> = (0..16).map(|s| path.increment(1, s)).collect();
        assert_ne!(first, second);
        assert_ne!(bisection_seed(3, 0, 0), bisection_seed(3, 1, 0));
        assert_ne!(bisection_seed(3, 0, 0), bisection_seed(4, 0, 0));
    }
}
