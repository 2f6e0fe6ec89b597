//! The lane kernels of `sim::batch`, for the default target and for AVX2.

use crate::sim::actuator::Backlash;
use crate::sim::controller::{Controller, LawLanes};
use crate::sim::expr::Expression;
use crate::sim::math::F;
use crate::sim::plant::{Evaluated, LanePlant};

/// The lane kernels of a step (the law, the hysteresis, the plant, the fault model's
/// expressions), compiled for the
/// default target and, on x86_64, for AVX2 (four doubles a register instead of two), which
/// a batch chooses once: the same IEEE operations either way (no fused multiply-add), so
/// the same bits. The loop around them is compiled once a plant and lane count.
#[derive(Debug, Clone, Copy)]
pub(super) struct Kernels {
    /// Set only when the processor has AVX2.
    avx2: bool,
}

impl Kernels {
    pub(super) fn new(avx2: bool) -> Kernels {
        #[cfg(target_arch = "x86_64")]
        let avx2 = avx2 && std::arch::is_x86_feature_detected!("avx2");
        #[cfg(not(target_arch = "x86_64"))]
        let avx2 = {
            let _ = avx2;
            false
        };
        Kernels { avx2 }
    }

    /// Whether the kernels are AVX2's (only when the processor has it).
    #[inline(always)]
    pub(super) fn avx2(self) -> bool {
        self.avx2
    }

    /// [`Controller::evaluate_lanes`].
    pub(super) fn law<const L: usize>(
        self,
        controller: &Controller,
        x: &[F<L>; 2],
        theta: &[F<L>; 2],
        reference: [F<L>; 3],
        out: &mut LawLanes<L>,
    ) {
        #[cfg(target_arch = "x86_64")]
        if self.avx2 {
            // SAFETY: `avx2` is set only when the processor has AVX2 (`Kernels::new`).
            return unsafe { avx2::law(controller, x, theta, reference, out) };
        }
        controller.evaluate_lanes(x, theta, reference, out)
    }

    /// [`Backlash::update_lanes`].
    pub(super) fn backlash<const L: usize>(
        self,
        backlash: &Backlash,
        rho: F<L>,
        v_prev: F<L>,
        v: F<L>,
    ) -> F<L> {
        #[cfg(target_arch = "x86_64")]
        if self.avx2 {
            // SAFETY: as in `law`.
            return unsafe { avx2::backlash(backlash, rho, v_prev, v) };
        }
        backlash.update_lanes(rho, v_prev, v)
    }

    /// [`LanePlant::evaluate_lanes`].
    pub(super) fn plant<const L: usize, P: LanePlant>(
        self,
        plant: &P,
        x: [F<L>; 2],
        u: F<L>,
    ) -> Evaluated<L> {
        #[cfg(target_arch = "x86_64")]
        if self.avx2 {
            // SAFETY: as in `law`.
            return unsafe { avx2::plant(plant, x, u) };
        }
        plant.evaluate_lanes(x, u)
    }

    /// [`LanePlant::drift_lanes`].
    pub(super) fn drift<const L: usize, P: LanePlant>(
        self,
        plant: &P,
        x: [F<L>; 2],
        u: F<L>,
    ) -> [F<L>; 2] {
        #[cfg(target_arch = "x86_64")]
        if self.avx2 {
            // SAFETY: as in `law`.
            return unsafe { avx2::drift(plant, x, u) };
        }
        plant.drift_lanes(x, u)
    }

    /// [`Expression::eval_lanes`].
    pub(super) fn expression<const L: usize>(
        self,
        expression: &Expression,
        env: &[F<L>; 4],
        values: &mut Vec<F<L>>,
    ) -> F<L> {
        #[cfg(target_arch = "x86_64")]
        if self.avx2 {
            // SAFETY: as in `law`.
            return unsafe { avx2::expression(expression, env, values) };
        }
        expression.eval_lanes(env, values)
    }
}

/// The kernels of [`Kernels`] compiled for AVX2: each the same inlined body as the default
/// target's.
#[cfg(target_arch = "x86_64")]
mod avx2 {
    use super::{Backlash, Controller, Evaluated, Expression, LanePlant, LawLanes, F};

    #[target_feature(enable = "avx2")]
    pub(super) unsafe fn law<const L: usize>(
        controller: &Controller,
        x: &[F<L>; 2],
        theta: &[F<L>; 2],
        reference: [F<L>; 3],
        out: &mut LawLanes<L>,
    ) {
        controller.evaluate_lanes(x, theta, reference, out)
    }

    #[target_feature(enable = "avx2")]
    pub(super) unsafe fn backlash<const L: usize>(
        backlash: &Backlash,
        rho: F<L>,
        v_prev: F<L>,
        v: F<L>,
    ) -> F<L> {
        backlash.update_lanes(rho, v_prev, v)
    }

    #[target_feature(enable = "avx2")]
    pub(super) unsafe fn plant<const L: usize, P: LanePlant>(
        plant: &P,
        x: [F<L>; 2],
        u: F<L>,
    ) -> Evaluated<L> {
        plant.evaluate_lanes(x, u)
    }

    #[target_feature(enable = "avx2")]
    pub(super) unsafe fn drift<const L: usize, P: LanePlant>(
        plant: &P,
        x: [F<L>; 2],
        u: F<L>,
    ) -> [F<L>; 2] {
        plant.drift_lanes(x, u)
    }

    #[target_feature(enable = "avx2")]
    pub(super) unsafe fn expression<const L: usize>(
        expression: &Expression,
        env: &[F<L>; 4],
        values: &mut Vec<F<L>>,
    ) -> F<L> {
        expression.eval_lanes(env, values)
    }
}
