//! Transcendental functions in lanes: `exp`, `ln`, `sin` and `cos` for several independent
//! values at once, with which `sim::batch` steps ensemble members side by side (SPEC 6.1:
//! the members of a batch in the lanes of one vector).
//!
//! Two sets behind one trait, [`Math`]: [`Libm`], the platform's `f64` methods, and [`Lanes`],
//! this module's own functions. The scalar loop of `sim::stepper` uses the platform's; the
//! batched loop uses the lane functions directly, for a member re-run alone too (a batch of its
//! own), so that a member's result does not depend on its batch. For one value at a time the
//! own functions cost about the instructions of glibc's FMA builds (exp 52 against 52, ln 79
//! against 58, sin_cos 132 against 153 on the development machine), and they pay in lanes (four
//! exp 152 against 229 for four glibc calls, four sin_cos 360 against 614); packing the values
//! of one member's step into lanes cost the preset 6.6 % more instructions a step
//! (docs/PERFORMANCE.md). The own functions are branch-free straight-line code on the bits of
//! their argument (the fdlibm algorithms: a Cody–Waite reduction and a minimax polynomial or
//! rational kernel, each within 1 ulp), written once for `L` lanes ([`F`], [`I`]: every
//! operation a loop over the lanes, which the compiler packs into vector instructions) by
//! [`exp_lanes`], [`ln_lanes`] and [`sin_cos_lanes`]; the scalar [`exp`], [`ln`] and
//! [`sin_cos`] are one lane of them. Every lane goes through the same IEEE operations in the
//! same order (no fused multiply-add: Rust never contracts; special cases by selection, not by
//! branches, but for `ln`, whose selects are left out when no lane needs them), so a value's
//! result is the same bits whatever the width and whichever lane it sits in.
//!
//! The one branch: `sin` and `cos` of |x| >= 2^20 pi/2 (about 1.6e6), beyond the reach of
//! the three-part reduction, and of non-finite x, are the platform's (still a function of
//! x alone).

// The constants as fdlibm prints them (more digits than a double holds, the same doubles).
#![allow(clippy::excessive_precision)]

use std::cmp::Ordering::Less;

/// The transcendental functions a step needs.
pub trait Math: Copy + 'static {
    fn exp(x: f64) -> f64;
    fn ln(x: f64) -> f64;
    fn sin(x: f64) -> f64;
    fn cos(x: f64) -> f64;
    /// (sin x, cos x) from one reduction.
    fn sin_cos(x: f64) -> (f64, f64);
    /// e^x of independent values at once: [`Lanes`]' are the scalar function's bits in
    /// every lane, packed into vector instructions.
    fn exp_lanes<const L: usize>(x: [f64; L]) -> [f64; L];
    /// ln x of independent values at once.
    fn ln_lanes<const L: usize>(x: [f64; L]) -> [f64; L];
    /// sin x of independent values at once.
    fn sin_lanes<const L: usize>(x: [f64; L]) -> [f64; L];
    /// (sin x, cos x) of independent values at once.
    fn sin_cos_lanes<const L: usize>(x: [f64; L]) -> ([f64; L], [f64; L]);
}

/// The platform's functions (`f64::exp` and the rest: the C library's).
#[derive(Debug, Clone, Copy)]
pub struct Libm;

/// This module's own branch-free functions, the same bits at any lane width.
#[derive(Debug, Clone, Copy)]
pub struct Lanes;

impl Math for Libm {
    #[inline(always)]
    fn exp(x: f64) -> f64 {
        x.exp()
    }
    #[inline(always)]
    fn ln(x: f64) -> f64 {
        x.ln()
    }
    #[inline(always)]
    fn sin(x: f64) -> f64 {
        x.sin()
    }
    #[inline(always)]
    fn cos(x: f64) -> f64 {
        x.cos()
    }
    #[inline(always)]
    fn sin_cos(x: f64) -> (f64, f64) {
        x.sin_cos()
    }
    #[inline(always)]
    fn exp_lanes<const L: usize>(x: [f64; L]) -> [f64; L] {
        x.map(f64::exp)
    }
    #[inline(always)]
    fn ln_lanes<const L: usize>(x: [f64; L]) -> [f64; L] {
        x.map(f64::ln)
    }
    #[inline(always)]
    fn sin_lanes<const L: usize>(x: [f64; L]) -> [f64; L] {
        x.map(f64::sin)
    }
    #[inline(always)]
    fn sin_cos_lanes<const L: usize>(x: [f64; L]) -> ([f64; L], [f64; L]) {
        (x.map(f64::sin), x.map(f64::cos))
    }
}

impl Math for Lanes {
    #[inline(always)]
    fn exp(x: f64) -> f64 {
        exp(x)
    }
    #[inline(always)]
    fn ln(x: f64) -> f64 {
        ln(x)
    }
    #[inline(always)]
    fn sin(x: f64) -> f64 {
        sin_cos(x).0
    }
    #[inline(always)]
    fn cos(x: f64) -> f64 {
        sin_cos(x).1
    }
    #[inline(always)]
    fn sin_cos(x: f64) -> (f64, f64) {
        sin_cos(x)
    }
    #[inline(always)]
    fn exp_lanes<const L: usize>(x: [f64; L]) -> [f64; L] {
        exp_lanes(F(x)).0
    }
    #[inline(always)]
    fn ln_lanes<const L: usize>(x: [f64; L]) -> [f64; L] {
        ln_lanes(F(x)).0
    }
    #[inline(always)]
    fn sin_lanes<const L: usize>(x: [f64; L]) -> [f64; L] {
        sin_cos_lanes(F(x)).0 .0
    }
    #[inline(always)]
    fn sin_cos_lanes<const L: usize>(x: [f64; L]) -> ([f64; L], [f64; L]) {
        let (s, c) = sin_cos_lanes(F(x));
        (s.0, c.0)
    }
}

/// `L` doubles, operated on lane by lane: each operation is a loop over the lanes, which
/// the compiler unrolls and, for two or more lanes, packs into vector instructions.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct F<const L: usize>(pub [f64; L]);

/// `L` 64-bit integers: bit patterns of doubles, exponents, quadrants, and the all-ones or
/// all-zeros masks of comparisons.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct I<const L: usize>(pub [i64; L]);

macro_rules! lanewise {
    ($name:ident, $t:ident, $op:tt) => {
        impl<const L: usize> std::ops::$name for $t<L> {
            type Output = $t<L>;
            #[inline(always)]
            fn $op(self, other: $t<L>) -> $t<L> {
                let mut out = self.0;
                for (a, b) in out.iter_mut().zip(other.0) {
                    *a = std::ops::$name::$op(*a, b);
                }
                $t(out)
            }
        }
    };
}
lanewise!(Add, F, add);
lanewise!(Sub, F, sub);
lanewise!(Mul, F, mul);
lanewise!(Div, F, div);
lanewise!(BitAnd, I, bitand);
lanewise!(BitOr, I, bitor);
lanewise!(BitXor, I, bitxor);

impl<const L: usize> F<L> {
    #[inline(always)]
    pub fn splat(value: f64) -> F<L> {
        F([value; L])
    }

    /// The lanes where `f(self, other)` holds.
    #[inline(always)]
    fn compare(self, other: F<L>, f: impl Fn(f64, f64) -> bool) -> [bool; L] {
        let mut out = [false; L];
        for ((m, a), b) in out.iter_mut().zip(self.0).zip(other.0) {
            *m = f(a, b);
        }
        out
    }

    #[inline(always)]
    fn bits(self) -> I<L> {
        I(self.0.map(|v| v.to_bits() as i64))
    }

    /// `a` in the lanes of `mask`, `self` in the others (a select, not a branch).
    #[inline(always)]
    pub fn or_where(self, mask: [bool; L], a: F<L>) -> F<L> {
        let mut out = self.0;
        for ((v, m), a) in out.iter_mut().zip(mask).zip(a.0) {
            *v = if m { a } else { *v };
        }
        F(out)
    }

    /// The lanes where `f(self, other)` holds, as a mask of 64-bit lanes (all ones where it
    /// holds, zeros elsewhere). Unlike [`F::compare`]'s bools, such a mask stays in the
    /// vector registers with the comparisons that make it and the selects that use it
    /// ([`F::select`], [`I::any`]); bools are unpacked lane by lane.
    #[inline(always)]
    pub fn mask(self, other: F<L>, f: impl Fn(f64, f64) -> bool) -> I<L> {
        let mut out = [0i64; L];
        for ((m, a), b) in out.iter_mut().zip(self.0).zip(other.0) {
            *m = -i64::from(f(a, b));
        }
        I(out)
    }

    /// `a` in the lanes of `mask` (all ones), `self` in the others: [`F::or_where`] by a
    /// mask of [`F::mask`], bit by bit.
    #[inline(always)]
    pub fn select(self, mask: I<L>, a: F<L>) -> F<L> {
        let mut out = self.0;
        for ((v, m), a) in out.iter_mut().zip(mask.0).zip(a.0) {
            let m = m as u64;
            *v = f64::from_bits((a.to_bits() & m) | (v.to_bits() & !m));
        }
        F(out)
    }

    /// The largest lane (lanes that are NaN left out; -inf for none).
    #[inline(always)]
    pub fn max_lane(self) -> f64 {
        self.0.iter().fold(f64::NEG_INFINITY, |m, &v| m.max(v))
    }
}

impl<const L: usize> I<L> {
    /// The lanes where `self > other` (as signed integers), as a mask ([`F::mask`]).
    #[inline(always)]
    pub fn greater(self, other: I<L>) -> I<L> {
        let mut out = [0i64; L];
        for ((m, a), b) in out.iter_mut().zip(self.0).zip(other.0) {
            *m = -i64::from(a > b);
        }
        I(out)
    }

    /// Whether some lane of a mask ([`F::mask`]) is set.
    #[inline(always)]
    pub fn any(self) -> bool {
        self.0.iter().fold(0, |acc, &m| acc | m) != 0
    }

    /// Whether every lane of a mask ([`F::mask`]) is set.
    #[inline(always)]
    pub fn all(self) -> bool {
        self.0.iter().fold(-1, |acc, &m| acc & m) == -1
    }

    /// A mask's lanes as bools (for per-lane work; bools leave the vector registers).
    #[inline(always)]
    pub fn lanes(self) -> [bool; L] {
        self.0.map(|m| m != 0)
    }

    #[inline(always)]
    fn splat(value: i64) -> I<L> {
        I([value; L])
    }

    #[inline(always)]
    fn to_f(self) -> F<L> {
        F(self.0.map(|v| f64::from_bits(v as u64)))
    }

    #[inline(always)]
    fn add(self, other: I<L>) -> I<L> {
        let mut out = self.0;
        for (a, b) in out.iter_mut().zip(other.0) {
            *a = a.wrapping_add(b);
        }
        I(out)
    }

    #[inline(always)]
    fn sub(self, other: I<L>) -> I<L> {
        let mut out = self.0;
        for (a, b) in out.iter_mut().zip(other.0) {
            *a = a.wrapping_sub(b);
        }
        I(out)
    }

    #[inline(always)]
    fn shl(self, by: u32) -> I<L> {
        I(self.0.map(|v| v << by))
    }

    /// Logical shift right (SSE2 has no arithmetic one for 64-bit lanes).
    #[inline(always)]
    fn shr(self, by: u32) -> I<L> {
        I(self.0.map(|v| ((v as u64) >> by) as i64))
    }

    /// The integers (|k| < 2^51) as doubles, exactly: SSE2 has no conversion of 64-bit
    /// lanes, so by the bits of SHIFT + k.
    #[inline(always)]
    fn to_f64(self) -> F<L> {
        self.add(I::splat(SHIFT.to_bits() as i64)).to_f() - F::splat(SHIFT)
    }
}

/// 1.5 * 2^52: adding and subtracting it rounds a number below 2^51 in magnitude to the
/// nearest integer (ties to even), and the sum's low bits are that integer.
const SHIFT: f64 = 6_755_399_441_055_744.0;

/// round(x) as a double and as an integer (|x| < 2^51), from the bits of x + SHIFT.
#[inline(always)]
fn round<const L: usize>(x: F<L>) -> (F<L>, I<L>) {
    let shifted = x + F::splat(SHIFT);
    (
        shifted - F::splat(SHIFT),
        shifted.bits().sub(I::splat(SHIFT.to_bits() as i64)),
    )
}

/// 2^k for -1022 <= k <= 1023.
#[inline(always)]
fn two_to<const L: usize>(k: I<L>) -> F<L> {
    k.add(I::splat(1023)).shl(52).to_f()
}

/// e^x of every lane, within 1 ulp (fdlibm's `__ieee754_exp`: x = k ln 2 + r,
/// |r| <= ln 2 / 2, and e^r = 1 + r + r c / (2 - c) with a degree-5 minimax c(r^2)); +inf
/// above 709.78, 0 below -745.13, subnormal results scaled in two exact halves; NaN gives
/// NaN.
#[inline(always)]
pub fn exp_lanes<const L: usize>(x: F<L>) -> F<L> {
    const LN2_HI: f64 = 6.931_471_803_691_238_164_90e-01; // 32 bits: k LN2_HI is exact
    const LN2_LO: f64 = 1.908_214_929_270_587_700_02e-10;
    const INV_LN2: f64 = std::f64::consts::LOG2_E;
    const P1: f64 = 1.666_666_666_666_660_190_37e-01;
    const P2: f64 = -2.777_777_777_701_559_338_42e-03;
    const P3: f64 = 6.613_756_321_437_934_361_17e-05;
    const P4: f64 = -1.653_390_220_546_525_153_90e-06;
    const P5: f64 = 4.138_136_797_057_238_460_39e-08;
    let s = F::<L>::splat;
    // Beyond [-746, 710] the result is 0 or +inf anyway; the comparisons keep NaN.
    let x = x.or_where(x.compare(s(710.0), |a, b| a > b), s(710.0));
    let x = x.or_where(x.compare(s(-746.0), |a, b| a < b), s(-746.0));
    let (kf, k) = round(x * s(INV_LN2));
    let hi = x - kf * s(LN2_HI);
    let lo = kf * s(LN2_LO);
    let r = hi - lo;
    let t = r * r;
    let c = r - t * (s(P1) + t * (s(P2) + t * (s(P3) + t * (s(P4) + t * s(P5)))));
    let y = s(1.0) - ((lo - (r * c) / (s(2.0) - c)) - hi);
    // y 2^k as y 2^(k1) 2^(k - k1): both factors normal for -1076 <= k <= 1024, the first
    // product exact, the second rounding once (to a subnormal, to +inf, or exact).
    // k1 = floor(k / 2) by a logical shift of k + 2048 > 0.
    let k1 = k.add(I::splat(2048)).shr(1).sub(I::splat(1024));
    y * two_to(k1) * two_to(k.sub(k1))
}

/// ln x of every lane, within 1 ulp (fdlibm's `__ieee754_log`: x = 2^k (1 + f) with
/// sqrt(2)/2 <= 1 + f < sqrt(2), s = f / (2 + f), and a degree-14 minimax polynomial in s);
/// subnormal x is scaled by 2^54 first; ln 0 = -inf, ln of a negative number or NaN is NaN,
/// ln +inf = +inf.
///
/// When every lane is a positive normal number (the law's every call), the scaling and the
/// special values are selects that choose nothing: they are left out, which gives the same
/// bits ([`ln_special`] is the whole of it).
#[inline(always)]
pub fn ln_lanes<const L: usize>(x: F<L>) -> F<L> {
    // x is a positive normal number when its bits, as a signed integer, lie in
    // [bits(MIN_POSITIVE), bits(inf)): tested on the integers, which stay in the vector
    // registers (the same two tests on the doubles become a classification lane by lane).
    let bits = x.bits();
    let least = I::splat(f64::MIN_POSITIVE.to_bits() as i64 - 1);
    let normal = bits.greater(least) & I::splat(f64::INFINITY.to_bits() as i64).greater(bits);
    if normal.all() {
        // 2^k (1 + f) of x itself, k not offset.
        return ln_reduced(x, F::splat(0.0));
    }
    ln_special(x)
}

/// [`ln_lanes`] with some lane zero, negative, subnormal, infinite or NaN, out of line.
#[cold]
#[inline(never)]
fn ln_special<const L: usize>(x: F<L>) -> F<L> {
    const TWO_54: f64 = 18_014_398_509_481_984.0;
    let s = F::<L>::splat;
    let subnormal = x.compare(s(f64::MIN_POSITIVE), |a, b| a < b);
    let scaled = x.or_where(subnormal, x * s(TWO_54));
    let value = ln_reduced(scaled, F::splat(0.0).or_where(subnormal, s(54.0)));
    // 0 < x < inf takes the value; otherwise -inf at 0, x at +inf, NaN below 0 or at NaN.
    let ordinary = x.compare(s(f64::INFINITY), |a, b| a > 0.0 && a < b);
    let special = s(f64::NAN)
        .or_where(x.compare(s(0.0), |a, b| a == b), s(f64::NEG_INFINITY))
        .or_where(x.compare(s(f64::INFINITY), |a, b| a == b), x);
    special.or_where(ordinary, value)
}

/// The polynomial of [`ln_lanes`] at `scaled` (x, or x 2^54 where x is subnormal), whose
/// exponent less `offset` (0, or 54) is k.
#[inline(always)]
fn ln_reduced<const L: usize>(scaled: F<L>, offset: F<L>) -> F<L> {
    const LN2_HI: f64 = 6.931_471_803_691_238_164_90e-01;
    const LN2_LO: f64 = 1.908_214_929_270_587_700_02e-10;
    const LG1: f64 = 6.666_666_666_666_735_130e-01;
    const LG2: f64 = 3.999_999_999_940_941_908e-01;
    const LG3: f64 = 2.857_142_874_366_239_149e-01;
    const LG4: f64 = 2.222_219_843_214_978_396e-01;
    const LG5: f64 = 1.818_357_216_161_805_012e-01;
    const LG6: f64 = 1.531_383_769_920_937_332e-01;
    const LG7: f64 = 1.479_819_860_511_658_591e-01;
    let s = F::<L>::splat;
    // Shift the binade boundary to sqrt(2)/2 (high word 0x3fe6a09e), then read k off the
    // exponent field and put the mantissa back into [sqrt(2)/2, sqrt(2)).
    let bits = scaled
        .bits()
        .add(I::splat(((0x3ff0_0000u64 - 0x3fe6_a09eu64) << 32) as i64));
    let k = bits.shr(52).sub(I::splat(0x3ff));
    let m = (bits & I::splat(0x000f_ffff_ffff_ffff))
        .add(I::splat((0x3fe6_a09eu64 << 32) as i64))
        .to_f();
    let f = m - s(1.0);
    let hfsq = s(0.5) * f * f;
    let q = f / (s(2.0) + f);
    let z = q * q;
    let w = z * z;
    let t1 = w * (s(LG2) + w * (s(LG4) + w * s(LG6)));
    let t2 = z * (s(LG1) + w * (s(LG3) + w * (s(LG5) + w * s(LG7))));
    let r = t2 + t1;
    let dk = k.to_f64() - offset;
    q * (hfsq + r) + dk * s(LN2_LO) - hfsq + f + dk * s(LN2_HI)
}

/// sin on [-pi/4, pi/4] of the head x and tail y of a reduced argument (fdlibm's
/// `__kernel_sin`, degree-13 odd minimax, within 1 ulp).
#[inline(always)]
fn kernel_sin<const L: usize>(x: F<L>, y: F<L>) -> F<L> {
    const S1: f64 = -1.666_666_666_666_663_243_48e-01;
    const S2: f64 = 8.333_333_333_322_489_461_24e-03;
    const S3: f64 = -1.984_126_982_985_794_931_34e-04;
    const S4: f64 = 2.755_731_370_707_006_767_89e-06;
    const S5: f64 = -2.505_076_025_340_686_341_95e-08;
    const S6: f64 = 1.589_690_995_211_550_102_21e-10;
    let s = F::<L>::splat;
    let z = x * x;
    let w = z * z;
    let r = s(S2) + z * (s(S3) + z * s(S4)) + z * w * (s(S5) + z * s(S6));
    let v = z * x;
    x - ((z * (s(0.5) * y - v * r) - y) - v * s(S1))
}

/// cos on [-pi/4, pi/4] of the head x and tail y of a reduced argument (fdlibm's
/// `__kernel_cos` as musl writes it, degree-14 even minimax, within 1 ulp).
#[inline(always)]
fn kernel_cos<const L: usize>(x: F<L>, y: F<L>) -> F<L> {
    const C1: f64 = 4.166_666_666_666_660_190_37e-02;
    const C2: f64 = -1.388_888_888_887_410_957_49e-03;
    const C3: f64 = 2.480_158_728_947_672_941_78e-05;
    const C4: f64 = -2.755_731_435_139_066_330_35e-07;
    const C5: f64 = 2.087_572_321_298_174_827_90e-09;
    const C6: f64 = -1.135_964_755_778_819_482_65e-11;
    let s = F::<L>::splat;
    let z = x * x;
    let w = z * z;
    let r = z * (s(C1) + z * (s(C2) + z * s(C3))) + w * w * (s(C4) + z * (s(C5) + z * s(C6)));
    let hz = s(0.5) * z;
    let w = s(1.0) - hz;
    w + (((s(1.0) - w) - hz) + (z * r - x * y))
}

/// a + b as the rounded sum and its exact error (Knuth's two-sum).
#[inline(always)]
fn two_sum<const L: usize>(a: F<L>, b: F<L>) -> (F<L>, F<L>) {
    let s = a + b;
    let bp = s - a;
    let ap = s - bp;
    (s, (a - ap) + (b - bp))
}

/// The largest |x| that [`sin_cos_lanes`] reduces itself: 2^20 pi/2, where n = round(x 2/pi)
/// still fits the 20 bits that keep n times each 33-bit part of pi/2 exact.
pub const SIN_COS_REDUCED: f64 = 1_647_099.0;

/// (sin x, cos x) of every lane, each within 1 ulp. x = n pi/2 + r with pi/2 in four parts
/// (three of 33 bits, whose products with n < 2^20 are exact, and a 53-bit tail: 152 bits,
/// as fdlibm's `__rem_pio2`), the subtractions by exact two-sums into r's head and tail; the
/// kernels on those, the quadrant n mod 4 by selection and sign. The one branch: the lanes
/// with |x| >= [`SIN_COS_REDUCED`] or non-finite x take the platform's `sin_cos` after.
#[inline(always)]
pub fn sin_cos_lanes<const L: usize>(x: F<L>) -> (F<L>, F<L>) {
    const INV_PIO2: f64 = std::f64::consts::FRAC_2_PI;
    const PIO2_1: f64 = 1.570_796_326_734_125_614_17e+00;
    const PIO2_2: f64 = 6.077_100_506_303_965_976_60e-11;
    const PIO2_3: f64 = 2.022_266_248_711_166_455_80e-21;
    const PIO2_3T: f64 = 8.478_427_660_368_899_569_97e-32;
    let s = F::<L>::splat;
    let (fnum, n) = round(x * s(INV_PIO2));
    // Exact: n PIO2_1 is, and x lies within a factor 2 of it (Sterbenz) unless n = 0.
    let r = x - fnum * s(PIO2_1);
    let (s1, e1) = two_sum(r, s(0.0) - fnum * s(PIO2_2));
    let (s2, e2) = two_sum(s1, s(0.0) - fnum * s(PIO2_3));
    let low = (e1 + e2) - fnum * s(PIO2_3T);
    let head = s2 + low;
    let tail = low - (head - s2);
    let ks = kernel_sin(head, tail);
    let kc = kernel_cos(head, tail);
    // n is odd when n / 2 (exact) is not an integer.
    let half = fnum * s(0.5);
    let odd = round(half).0.compare(half, |a, b| a != b);
    let sin = ks.or_where(odd, kc);
    let cos = kc.or_where(odd, ks);
    // The sign bit from bit 1 of n (sin) and of n + 1 (cos).
    let sin = (sin.bits() ^ (n & I::splat(2)).shl(62)).to_f();
    let cos = (cos.bits() ^ (n.add(I::splat(1)) & I::splat(2)).shl(62)).to_f();
    // sin(+-0) = +-0, which the reduction's sums turn into +0.
    let sin = sin.or_where(x.compare(s(0.0), |a, b| a == b), x);
    // |x| >= the limit, or NaN.
    let far = x.compare(s(SIN_COS_REDUCED), |a, b| {
        a.abs().partial_cmp(&b) != Some(Less)
    });
    if far.iter().any(|&far| far) {
        return platform_where(far, x, sin, cos);
    }
    (sin, cos)
}

/// The platform's `sin_cos` in the lanes of `far`, out of line: within the loop of
/// [`sin_cos_lanes`] the compiler would neither vectorise nor leave it uncalled.
#[cold]
#[inline(never)]
fn platform_where<const L: usize>(
    far: [bool; L],
    x: F<L>,
    mut sin: F<L>,
    mut cos: F<L>,
) -> (F<L>, F<L>) {
    for (lane, &far) in far.iter().enumerate() {
        if far {
            (sin.0[lane], cos.0[lane]) = x.0[lane].sin_cos();
        }
    }
    (sin, cos)
}

/// e^x, [`exp_lanes`] of one lane.
#[inline(always)]
pub fn exp(x: f64) -> f64 {
    exp_lanes(F([x])).0[0]
}

/// ln x, [`ln_lanes`] of one lane.
#[inline(always)]
pub fn ln(x: f64) -> f64 {
    ln_lanes(F([x])).0[0]
}

/// (sin x, cos x), [`sin_cos_lanes`] of one lane.
#[inline(always)]
pub fn sin_cos(x: f64) -> (f64, f64) {
    let (s, c) = sin_cos_lanes(F([x]));
    (s.0[0], c.0[0])
}

#[cfg(test)]
#[path = "math_tests.rs"]
mod tests;
