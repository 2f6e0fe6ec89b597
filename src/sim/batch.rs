//! Members in batches (SPEC 6.1): the closed loop of [`super::stepper`] for `L` members of
//! one spec (each with its own noise seed) side by side, the transcendental work of a step
//! (the law's ln and exp, the networks' axis sums, the hysteresis, the plant's sines, the
//! fault bias's expression) in the lanes of `sim::math`, the state and the scheme's
//! arithmetic in lanes too ([`Values`]: one array a quantity, a lane a member), the
//! running extremes of the metrics ([`LaneExtremes`]) and the law's held output
//! ([`Held`]) and the fault's kappa of each lane's step from its tables ([`StepKappa`]) too,
//! and the rest (the Brownian path, the sample sums, the observers) member by member as
//! the scalar loop does it. The whole loop is compiled
//! for AVX2 when the kernels are ([`run_on`]).
//!
//! Every lane goes through the same operations in the same order, and a member never reads
//! another's values, so a member's run is the same bits alone ([`super::simulate`] runs a
//! member of a supported spec, `study::member_spec`, here in a batch of its own), in any lane
//! of a batch and beside any other members, on any number of threads. A single run (not a
//! member) runs the scalar loop: a batch of one costs more time than the scalar loop
//! (docs/PERFORMANCE.md), and differs from it in the last bits only (SPEC 6.1). Each lane is at
//! its own step: a member that ends (barrier, state violation with `stop`, divergence, its
//! observer's stop) leaves its lane, and the next member of the batch starts there at t = 0.
//!
//! Supported: the built-in plants (`example1`, `manipulator`), `euler_maruyama` (sampled or
//! continuous control) and `rk4` with a sampled-data controller, the backstepping law on
//! grid networks (barrier or quartic, adaptive or not), any actuator. Everything else runs
//! the scalar loop.

// The stages index several equally long vectors by channel.
#![allow(clippy::needless_range_loop)]

use super::actuator::{Hysteresis, ResolvedTables};
use super::brownian::BrownianPath;
use super::controller::{BarrierCrossed, ControlOutput, LawLanes};
use super::expr::Expression;
use super::math::F;
use super::metrics::{LaneExtremes, Metrics};
use super::numerics::Control;
use super::plant::{Arm, Example1, LanePlant, Plant};
use super::reference::{ReferenceValue, Walk};
use super::result::{EndedAt, Status};
use super::spec::{OnStateViolation, Scheme};
use super::stepper::{barrier_end, Flow, Observer, Outcome, CHECK_EVERY};
use super::validate::Spec;

#[path = "batch_kernels.rs"]
mod kernels;
use kernels::Kernels;

/// Members a batch steps side by side.
pub const LANES: usize = 4;

/// Whether the spec's runs go through the batched loop (see the module's documentation).
pub fn supports(spec: &Spec) -> bool {
    let plant = matches!(spec.plant, Plant::Example1 | Plant::Manipulator { .. }) && spec.n == 2;
    let scheme = match spec.numerics.scheme {
        Scheme::EulerMaruyama => true,
        Scheme::Rk4 => matches!(spec.numerics.control, Control::Sampled { .. }),
        Scheme::Milstein | Scheme::Dopri5 => false,
    };
    plant && scheme && spec.controller.has_lanes()
}

/// Runs the members of `spec` with noise seeds `seeds` (member i: `spec.with_seed(seeds[i])`)
/// [`LANES`] at a time, member i reporting to `observers[i]`; the outcomes in member order.
/// Each outcome is [`super::simulate`]'s of that member alone (marked as a member,
/// `study::member_spec`), bit for bit but `wall_ms` (for a spec the batched loop does not
/// support, it is that call: the scalar loop).
pub fn simulate_seeds<O: Observer>(
    spec: &Spec,
    seeds: &[u64],
    observers: &mut [O],
) -> Vec<Outcome> {
    assert_eq!(seeds.len(), observers.len(), "one observer a member");
    if !supports(spec) {
        return seeds
            .iter()
            .zip(observers)
            .map(|(&seed, observer)| super::simulate(&spec.with_seed(seed), observer))
            .collect();
    }
    by_plant::<LANES, O>(spec, seeds, observers)
}

/// A supported member's run alone ([`super::simulate`]): a batch of [`LANES`] lanes with one
/// member, the same code as a full batch.
pub(super) fn simulate_alone(spec: &Spec, observer: &mut impl Observer) -> Outcome {
    debug_assert!(supports(spec));
    let observer: &mut dyn Observer = observer;
    let mut outcomes = by_plant_on::<LANES>(spec, &[spec.seed], &mut [observer], true);
    outcomes.pop().expect("one outcome")
}

/// The members of `spec` in batches of `L` lanes, by the spec's plant.
pub fn by_plant<const L: usize, O: Observer>(
    spec: &Spec,
    seeds: &[u64],
    observers: &mut [O],
) -> Vec<Outcome> {
    by_plant_on::<L>(spec, seeds, &mut as_dyn(observers), true)
}

/// [`by_plant`] by the default target's code whatever the processor: the same bits.
#[cfg(test)]
pub(super) fn portable<const L: usize, O: Observer>(
    spec: &Spec,
    seeds: &[u64],
    observers: &mut [O],
) -> Vec<Outcome> {
    by_plant_on::<L>(spec, seeds, &mut as_dyn(observers), false)
}

/// The observers behind one type: the loop is compiled once, not once an observer type
/// (an observer is called once a sample).
fn as_dyn<O: Observer>(observers: &mut [O]) -> Vec<&mut dyn Observer> {
    observers
        .iter_mut()
        .map(|observer| observer as &mut dyn Observer)
        .collect()
}

/// [`by_plant`], with the kernels' AVX2 build when `avx2` and the processor has it.
fn by_plant_on<const L: usize>(
    spec: &Spec,
    seeds: &[u64],
    observers: &mut [&mut dyn Observer],
    avx2: bool,
) -> Vec<Outcome> {
    let kernels = Kernels::new(avx2);
    match &spec.plant {
        Plant::Example1 => run_on::<L, _>(spec, &Example1, seeds, observers, kernels),
        Plant::Manipulator {
            mass,
            length,
            gravity,
            damping,
        } => {
            let arm = Arm::new(*mass, *length, *gravity, *damping);
            run_on::<L, _>(spec, &arm, seeds, observers, kernels)
        }
        Plant::Custom { .. } => unreachable!("custom plants run the scalar loop"),
    }
}

/// [`run`], the whole loop compiled for AVX2 when the kernels are (`Kernels::avx2`): the
/// lanes' arithmetic of the loop (the stages, the scheme, the gathering of lanes) then
/// takes one register where the default target takes two, and the kernels inline into it.
/// The same IEEE operations either way (no fused multiply-add), so the same bits.
fn run_on<const L: usize, P: LanePlant>(
    spec: &Spec,
    plant: &P,
    seeds: &[u64],
    observers: &mut [&mut dyn Observer],
    kernels: Kernels,
) -> Vec<Outcome> {
    #[cfg(target_arch = "x86_64")]
    if kernels.avx2() {
        // SAFETY: `Kernels::avx2` holds only when the processor has AVX2 (`Kernels::new`).
        return unsafe { run_avx2::<L, P>(spec, plant, seeds, observers, kernels) };
    }
    run::<L, P>(spec, plant, seeds, observers, kernels)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn run_avx2<const L: usize, P: LanePlant>(
    spec: &Spec,
    plant: &P,
    seeds: &[u64],
    observers: &mut [&mut dyn Observer],
    kernels: Kernels,
) -> Vec<Outcome> {
    run::<L, P>(spec, plant, seeds, observers, kernels)
}

/// One member in its lane: the scalar loop's bookkeeping of a member; its values (x,
/// theta, v, rho, u, ...) live in the batch's lanes ([`Values`]).
struct Lane {
    /// The member's index in the batch.
    member: usize,
    k: u64,
    started: std::time::Instant,
    path: BrownianPath,
    out: ControlOutput,
    reference: ReferenceValue,
    walk: Walk,
    /// The lane took its references from another lane's walk since its own last walked:
    /// [`Walk::seek`] brings it up to date.
    walk_behind: bool,
    sample: Vec<f64>,
    metrics: Metrics,
    control_instant: bool,
    until_sample: u64,
    until_check: u64,
    until_control: u64,
    substep: u64,
}

impl Lane {
    fn new(spec: &Spec, seed: u64, member: usize, control_every: u64) -> Lane {
        let n = spec.n;
        let numerics = &spec.numerics;
        Lane {
            member,
            k: 0,
            started: std::time::Instant::now(),
            path: BrownianPath::new(
                seed,
                spec.channels,
                n,
                numerics.path_interval,
                numerics.path_levels,
                spec.intensity,
            ),
            out: ControlOutput::new(n),
            reference: spec.reference.at(0.0),
            walk: Walk::new(&spec.reference, control_every as f64 * spec.dt),
            walk_behind: false,
            sample: vec![0.0; 4 * n + 5],
            metrics: Metrics::new(spec),
            control_instant: false,
            until_sample: 0,
            until_check: CHECK_EVERY,
            until_control: 0,
            substep: 0,
        }
    }

    /// The member's outcome, ended with `status` after `steps` steps in state `x`.
    fn finish(
        self,
        spec: &Spec,
        status: Status,
        ended: Option<EndedAt>,
        steps: u64,
        x: [f64; 2],
    ) -> Outcome {
        let wall_ms = self.started.elapsed().as_secs_f64() * 1e3;
        Outcome {
            status,
            summary: self.metrics.finish(spec, status, ended, steps, wall_ms),
            final_state: x.to_vec(),
        }
    }
}

/// The members' values by quantity, one lane a member (0 in a free lane): what the
/// kernels read and write, and what the scheme updates in lanes.
#[derive(Debug, Clone, Copy)]
struct Values<const L: usize> {
    x: [F<L>; 2],
    theta: [F<L>; 2],
    /// theta', v and rho of the member's last control instant (the hysteresis state is
    /// (v_prev, rho) = (v, rho)).
    theta_dot: [F<L>; 2],
    v: F<L>,
    rho: F<L>,
    /// y_d, y_d' and y_d'' at the member's last control instant.
    reference: [F<L>; 3],
    u: F<L>,
    drift: [F<L>; 2],
    diffusion: [F<L>; 2],
    /// This step's Brownian increments.
    noise: [F<L>; 2],
}

impl<const L: usize> Values<L> {
    fn zero() -> Values<L> {
        let z = F::splat(0.0);
        Values {
            x: [z; 2],
            theta: [z; 2],
            theta_dot: [z; 2],
            v: z,
            rho: z,
            reference: [z; 3],
            u: z,
            drift: [z; 2],
            diffusion: [z; 2],
            noise: [z; 2],
        }
    }

    /// Lane `j` to 0 (a free lane).
    fn clear(&mut self, j: usize) {
        let Values {
            x,
            theta,
            theta_dot,
            v,
            rho,
            reference,
            u,
            drift,
            diffusion,
            noise,
        } = self;
        let all = x.iter_mut().chain(theta).chain(theta_dot).chain(reference);
        let all = all.chain(drift).chain(diffusion).chain(noise);
        for value in all.chain([v, rho, u]) {
            value.0[j] = 0.0;
        }
    }

    /// Lane `j` at the start of a member: x0, theta0 and the actuator's initial state
    /// (v_prev = 0, rho0).
    fn start(&mut self, j: usize, spec: &Spec) {
        self.clear(j);
        for i in 0..2 {
            self.x[i].0[j] = spec.x0[i];
            self.theta[i].0[j] = spec.theta0[i];
        }
        let state = spec.actuator.initial_state();
        self.v.0[j] = state.v_prev;
        self.rho.0[j] = state.rho;
    }

    fn x_of(&self, j: usize) -> [f64; 2] {
        [self.x[0].0[j], self.x[1].0[j]]
    }
}

/// The lanes of a batch and what is shared: the spec, the plant and the law's scratch.
struct Batch<'a, 'o, const L: usize, P> {
    spec: &'a Spec,
    plant: &'a P,
    seeds: &'a [u64],
    observers: &'a mut [&'o mut dyn Observer],
    outcomes: Vec<Option<Outcome>>,
    lanes: [Option<Lane>; L],
    /// t_k of every running lane, -inf in a free lane.
    t: [f64; L],
    values: Values<L>,
    next: usize,
    control_every: u64,
    law: LawLanes<L>,
    /// The law's output at each lane's last control instant.
    held: Held<L>,
    /// The members' running extremes ([`Metrics`] folds the rest member by member).
    extremes: LaneExtremes<L>,
    /// The fault's effectiveness tables, resolved when a lane first reads kappa.
    tables: Option<ResolvedTables<'a>>,
    /// This step's kappa from those tables (read in `actuate`, for it and the stages).
    kappa: StepKappa<L>,
    /// The fault bias's step values ([`Expression::eval_lanes`]).
    scratch: Vec<F<L>>,
    kernels: Kernels,
}

/// What the law gave at each lane's last control instant beside v and theta' (which
/// [`Values`] holds): z, alpha, the barrier margins and V, written into a member's
/// [`ControlOutput`] only when a sample needs it.
#[derive(Debug, Clone, Copy)]
struct Held<const L: usize> {
    z: [F<L>; 2],
    alpha: F<L>,
    margin: [F<L>; 2],
    blf: F<L>,
}

impl<const L: usize> Held<L> {
    /// The law's values in the lanes of `mask`.
    #[inline(always)]
    fn take(&mut self, mask: [bool; L], law: &LawLanes<L>) {
        for i in 0..2 {
            self.z[i] = self.z[i].or_where(mask, law.z[i]);
            self.margin[i] = self.margin[i].or_where(mask, law.margin[i]);
        }
        self.alpha = self.alpha.or_where(mask, law.alpha[0]);
        self.blf = self.blf.or_where(mask, law.blf);
    }

    /// The law's values in every lane ([`Held::take`] with every lane in its mask).
    #[inline(always)]
    fn take_all(&mut self, law: &LawLanes<L>) {
        (self.z, self.margin) = ([law.z[0], law.z[1]], [law.margin[0], law.margin[1]]);
        (self.alpha, self.blf) = (law.alpha[0], law.blf);
    }

    /// Lane `j` (with its v and theta' from `values`) into a member's output.
    fn write_lane(&self, j: usize, values: &Values<L>, out: &mut ControlOutput) {
        for i in 0..2 {
            out.z[i] = self.z[i].0[j];
            out.margin[i] = self.margin[i].0[j];
            out.theta_dot[i] = values.theta_dot[i].0[j];
        }
        out.alpha[0] = self.alpha.0[j];
        out.v = values.v.0[j];
        out.blf = self.blf.0[j];
    }
}

/// kappa of every running lane's step from the fault's tables (NaN in a free lane, and
/// before the onset): at t_k, t_k + dt/2 (`rk4`'s middle stages) and t_k + dt (its last).
/// None where the fault has no such table (kappa then comes from the expression, lane by
/// lane), or when no lane reaches the onset by t_k + dt.
#[derive(Debug, Clone, Copy)]
struct StepKappa<const L: usize> {
    now: Option<F<L>>,
    middle: Option<F<L>>,
    end: Option<F<L>>,
}

impl<const L: usize> StepKappa<L> {
    const NONE: StepKappa<L> = StepKappa {
        now: None,
        middle: None,
        end: None,
    };
}

/// The members of `spec` with `seeds`, `L` lanes at a time (inlined into [`run_on`]'s two
/// builds, as are the steps below).
#[inline(always)]
fn run<const L: usize, P: LanePlant>(
    spec: &Spec,
    plant: &P,
    seeds: &[u64],
    observers: &mut [&mut dyn Observer],
    kernels: Kernels,
) -> Vec<Outcome> {
    let control_every = match spec.numerics.control {
        Control::Sampled { every } => every,
        Control::Continuous => 1,
    };
    let mut batch = Batch::<L, P> {
        spec,
        plant,
        seeds,
        observers,
        outcomes: (0..seeds.len()).map(|_| None).collect(),
        lanes: std::array::from_fn(|_| None),
        t: [f64::NEG_INFINITY; L],
        values: Values::zero(),
        next: 0,
        control_every,
        law: LawLanes::<L>::new(&spec.controller, spec.n),
        held: Held {
            z: [F::splat(0.0); 2],
            alpha: F::splat(0.0),
            margin: [F::splat(0.0); 2],
            blf: F::splat(0.0),
        },
        extremes: LaneExtremes::new(),
        tables: None,
        kappa: StepKappa::NONE,
        scratch: Vec::new(),
        kernels,
    };
    loop {
        batch.refill();
        if batch.lanes.iter().all(Option::is_none) {
            break;
        }
        batch.control();
        batch.actuate();
        batch.record();
        batch.advance();
    }
    batch
        .outcomes
        .into_iter()
        .map(|outcome| outcome.expect("every member ran"))
        .collect()
}

/// The fault's tables, resolved at the first read of kappa (a lane past the onset).
#[inline(always)]
fn resolved<'a>(tables: &mut Option<ResolvedTables<'a>>, spec: &'a Spec) -> ResolvedTables<'a> {
    *tables.get_or_insert_with(|| {
        let fault = spec.actuator.fault.as_ref();
        fault
            .expect("kappa is read past a fault's onset")
            .tables_now()
    })
}

/// `f(j)` in every lane j of `past`, NaN in the others.
#[inline(always)]
fn each_past<const L: usize>(past: [bool; L], mut f: impl FnMut(usize) -> f64) -> F<L> {
    let mut out = F::splat(f64::NAN);
    for j in 0..L {
        if past[j] {
            out.0[j] = f(j);
        }
    }
    out
}

/// Whether every lane of every value is finite: x * 0 is +-0 for a finite x and NaN for an
/// infinite or NaN one, so the sum of the products is 0 exactly when all are finite (vector
/// arithmetic and one comparison, where `is_finite` lane by lane classifies each lane).
#[inline(always)]
fn all_finite<const L: usize>(values: &[F<L>]) -> bool {
    let zero = F::splat(0.0);
    let sum = values.iter().fold(zero, |sum, &value| sum + value * zero);
    sum.mask(zero, |a, b| a == b).all()
}

/// The fault bias of every lane at `t` and state `x` (the environment `[t, x1, x2, u]`,
/// its u slot unused: 0).
#[inline(always)]
fn bias_lanes<const L: usize>(
    kernels: Kernels,
    bias: &Expression,
    t: [f64; L],
    x: [F<L>; 2],
    scratch: &mut Vec<F<L>>,
) -> F<L> {
    let env = [F(t), x[0], x[1], F::splat(0.0)];
    kernels.expression(bias, &env, scratch)
}

impl<const L: usize, P: LanePlant> Batch<'_, '_, L, P> {
    /// Empty lanes take the next members.
    #[inline(always)]
    fn refill(&mut self) {
        for (j, lane) in self.lanes.iter_mut().enumerate() {
            if lane.is_none() && self.next < self.seeds.len() {
                let member = self.next;
                *lane = Some(Lane::new(
                    self.spec,
                    self.seeds[member],
                    member,
                    self.control_every,
                ));
                self.t[j] = 0.0;
                self.values.start(j, self.spec);
                self.extremes.start(j);
                self.next += 1;
            }
        }
    }

    /// Lane `j` ends with `status`: its outcome is kept and the lane is free.
    fn end(&mut self, j: usize, ended: EndedAt, steps: Option<u64>) {
        self.end_lane(j, ended.reason, Some(ended), steps, None);
    }

    /// Lane `j` ends with `status` (after `steps` steps, or k + 1), its law having met
    /// the barrier `crossed` if given: the lane's extremes join its member's metrics, the
    /// outcome is kept and the lane is free.
    fn end_lane(
        &mut self,
        j: usize,
        status: Status,
        ended: Option<EndedAt>,
        steps: Option<u64>,
        crossed: Option<&BarrierCrossed>,
    ) {
        let mut lane = self.lanes[j].take().expect("a running lane");
        self.t[j] = f64::NEG_INFINITY;
        let steps = steps.unwrap_or(lane.k + 1);
        self.extremes.hand_over(j, &mut lane.metrics);
        if let Some(crossed) = crossed {
            lane.metrics.crossed(crossed);
        }
        let (member, x) = (lane.member, self.values.x_of(j));
        self.values.clear(j);
        self.outcomes[member] = Some(lane.finish(self.spec, status, ended, steps, x));
    }

    /// kappa of this step from the fault's tables ([`StepKappa`]), the tables resolved now
    /// if a lane reaches the onset by t_k + dt.
    #[inline(always)]
    fn step_kappa(&mut self) -> StepKappa<L> {
        let spec = self.spec;
        let Some(fault) = &spec.actuator.fault else {
            return StepKappa::NONE;
        };
        let dt = spec.dt;
        // The latest instant a step reads kappa at: rk4's last stage, t_k + dt.
        if self.t.iter().all(|&t| t + dt < fault.onset) {
            return StepKappa::NONE;
        }
        let tables = resolved(&mut self.tables, spec);
        let mut k = [0usize; L];
        let mut running = [false; L];
        for j in 0..L {
            if let Some(lane) = &self.lanes[j] {
                (k[j], running[j]) = (lane.k as usize, true);
            }
        }
        // Members in step (every lane running, at one k) read one entry a table.
        let in_step = running == [true; L] && k.iter().all(|&kj| kj == k[0]);
        let read = |table: Option<&[f64]>, ahead: usize| {
            table.map(|table| match in_step {
                true => F::splat(table.get(k[0] + ahead).copied().unwrap_or(f64::NAN)),
                false => F(std::array::from_fn(|j| match running[j] {
                    true => table.get(k[j] + ahead).copied().unwrap_or(f64::NAN),
                    false => f64::NAN,
                })),
            })
        };
        let rk4 = spec.numerics.scheme == Scheme::Rk4;
        StepKappa {
            now: read(tables.steps(), 0),
            middle: read(tables.middle().filter(|_| rk4), 0),
            end: read(tables.steps().filter(|_| rk4), 1),
        }
    }

    /// Step 1 of the scalar loop at every lane's control instant: the reference, the law in
    /// lanes, the barrier, the hysteresis in lanes.
    #[inline(always)]
    fn control(&mut self) {
        let (spec, every) = (self.spec, self.control_every);
        let mut any = false;
        // The reference that a lane walked to its instant this step, by k: a walk's state
        // is a function of the instants it walked, which for every member are all of them
        // from 0, so a lane at the same k takes its value and leaves its own walk behind
        // (brought up to date by `Walk::seek` when it next walks itself).
        let mut walked: Option<(u64, ReferenceValue)> = None;
        let dt = spec.dt;
        for j in 0..L {
            let Some(lane) = self.lanes[j].as_mut() else {
                continue;
            };
            let instant = lane.until_control == 0;
            lane.until_control = if instant {
                every - 1
            } else {
                lane.until_control - 1
            };
            lane.control_instant = instant;
            if instant {
                match walked {
                    Some((k, reference)) if k == lane.k => {
                        lane.reference = reference;
                        lane.walk_behind = true;
                    }
                    _ => {
                        let instant = lane.k / every;
                        if lane.walk_behind {
                            lane.walk.seek(instant, |i| (i * every) as f64 * dt);
                            lane.walk_behind = false;
                        }
                        lane.reference = lane.walk.at(instant, self.t[j]);
                        walked = Some((lane.k, lane.reference));
                    }
                }
                let reference = &mut self.values.reference;
                reference[0].0[j] = lane.reference.yd;
                reference[1].0[j] = lane.reference.yd_dot;
                reference[2].0[j] = lane.reference.yd_ddot;
                any = true;
            }
        }
        if !any {
            return;
        }
        let (kernels, values) = (self.kernels, &self.values);
        kernels.law(
            &spec.controller,
            &values.x,
            &values.theta,
            values.reference,
            &mut self.law,
        );
        let v = self.law.v;
        let rho = match &spec.actuator.hysteresis {
            Hysteresis::Backlash(backlash) => kernels.backlash(backlash, values.rho, values.v, v),
            Hysteresis::None => v,
        };
        let t = self.t;
        let mut taken = [false; L];
        for j in 0..L {
            let Some(lane) = self.lanes[j].as_ref() else {
                continue;
            };
            if !lane.control_instant {
                continue;
            }
            if let Some(crossed) = self.law.crossed[j] {
                let ended = barrier_end(t[j], &crossed);
                self.end_lane(j, ended.reason, Some(ended), None, Some(&crossed));
                continue;
            }
            taken[j] = true;
        }
        let values = &mut self.values;
        if taken == [true; L] {
            // Every lane took the law (members in step, none at its barrier): the law's
            // lanes as they are, without a select a lane.
            let theta_dot = &self.law.theta_dot;
            (values.v, values.rho) = (v, rho);
            values.theta_dot = [theta_dot[0], theta_dot[1]];
            self.held.take_all(&self.law);
        } else {
            values.v = values.v.or_where(taken, v);
            values.rho = values.rho.or_where(taken, rho);
            for i in 0..2 {
                values.theta_dot[i] = values.theta_dot[i].or_where(taken, self.law.theta_dot[i]);
            }
            self.held.take(taken, &self.law);
        }
        let held = &self.held;
        let band = spec.settling_band;
        self.extremes
            .control(taken, F(t), held.z[0], held.blf, band);
    }

    /// Step 2: u_k by the fault model in lanes (kappa from its tables member by member),
    /// the plant in lanes, the control gain and the state constraints.
    #[inline(always)]
    fn actuate(&mut self) {
        let spec = self.spec;
        let t = self.t;
        self.kappa = self.step_kappa();
        let (kernels, values) = (self.kernels, &self.values);
        let (lanes, scratch) = (&self.lanes, &mut self.scratch);
        let (tables, now) = (&mut self.tables, self.kappa.now);
        let u = spec.actuator.output_lanes(
            values.v,
            values.rho,
            t,
            |fault| bias_lanes(kernels, &fault.bias, t, values.x, scratch),
            |_, past| {
                now.unwrap_or_else(|| {
                    each_past(past, |j| {
                        let k = lanes[j].as_ref().expect("a running lane").k;
                        let x = values.x_of(j);
                        resolved(tables, spec).kappa(Some(k), &[t[j], x[0], x[1], 0.0])
                    })
                })
            },
        );
        let v = self.values.v;
        if !all_finite(&[u, v]) {
            let finite: [bool; L] =
                std::array::from_fn(|j| u.0[j].is_finite() && v.0[j].is_finite());
            for j in 0..L {
                if self.lanes[j].is_some() && !finite[j] {
                    self.end(j, EndedAt::without_channel(t[j], Status::Diverged), None);
                }
            }
        }
        self.values.u = u;
        let at = kernels.plant(self.plant, self.values.x, self.values.u);
        self.values.drift = at.drift;
        self.values.diffusion = at.diffusion;
        // Metrics::step and control_gain in lanes (a gain the scalar loop skips by its
        // floor cannot be below the least one: folding it changes nothing).
        let (mut running, mut instant) = ([false; L], [false; L]);
        for j in 0..L {
            if let Some(lane) = &self.lanes[j] {
                running[j] = true;
                instant[j] = lane.control_instant;
            }
        }
        let held = &self.held;
        let extremes = &mut self.extremes;
        extremes.instant(instant, held.z, held.margin, held.alpha);
        extremes.control_gain(running, F(t), at.gain);
        extremes.state(running, self.values.x);
        let Some(kc) = spec.kc.as_deref() else {
            return;
        };
        let mut any = false;
        for j in 0..L {
            let x = self.values.x_of(j);
            any |= running[j] && (x[0].abs() >= kc[0] || x[1].abs() >= kc[1]);
        }
        if !any {
            return;
        }
        for j in 0..L {
            let Some(lane) = self.lanes[j].as_mut() else {
                continue;
            };
            let x = self.values.x_of(j);
            let violation = lane.metrics.constraints(t[j], &x);
            if let Some((channel, bound)) = violation {
                if spec.on_state_violation == OnStateViolation::Stop {
                    let ended = EndedAt {
                        time: t[j],
                        reason: Status::StateViolation,
                        channel: Some(channel + 1),
                        value: Some(x[channel]),
                        bound: Some(bound),
                    };
                    self.end(j, ended, None);
                }
            }
        }
    }

    /// Step 3: a sample when one is due; the end of a lane at k = N.
    #[inline(always)]
    fn record(&mut self) {
        let spec = self.spec;
        for j in 0..L {
            let Some(lane) = self.lanes[j].as_mut() else {
                continue;
            };
            let t = self.t[j];
            let record = lane.until_sample == 0;
            lane.until_sample = if record {
                spec.sample_every - 1
            } else {
                lane.until_sample - 1
            };
            let values = &self.values;
            if record {
                let yd = if lane.control_instant {
                    lane.reference.yd
                } else {
                    spec.reference.at(t).yd
                };
                let (x, theta) = (values.x_of(j), [values.theta[0].0[j], values.theta[1].0[j]]);
                let (rho, u) = (values.rho.0[j], values.u.0[j]);
                self.held.write_lane(j, values, &mut lane.out);
                super::stepper::write_sample(
                    &mut lane.sample,
                    t,
                    yd,
                    &x,
                    &lane.out,
                    &theta,
                    rho,
                    u,
                );
                lane.metrics.sample(x[0] - yd, u);
                if self.observers[lane.member].sample(&lane.sample) == Flow::Stop {
                    self.end(j, EndedAt::without_channel(t, Status::Cancelled), None);
                    continue;
                }
            }
            if lane.k == spec.steps {
                let steps = lane.k + 1;
                self.end_completed(j, steps);
            }
        }
    }

    /// Lane `j` completed its `steps` steps.
    fn end_completed(&mut self, j: usize, steps: u64) {
        self.end_lane(j, Status::Completed, None, Some(steps), None);
    }

    /// Step 4: the observer's check, the Brownian increments, the scheme in lanes,
    /// divergence; then the next step.
    #[inline(always)]
    fn advance(&mut self) {
        let spec = self.spec;
        let dt = spec.dt;
        for j in 0..L {
            let Some(lane) = self.lanes[j].as_mut() else {
                continue;
            };
            lane.until_check -= 1;
            if lane.until_check == 0 {
                lane.until_check = CHECK_EVERY;
                if self.observers[lane.member].check() == Flow::Stop {
                    let t = lane.k as f64 * dt;
                    self.end(j, EndedAt::without_channel(t, Status::Cancelled), None);
                    continue;
                }
            }
            if lane.substep == 0 {
                lane.path.advance();
            }
            let within = lane.substep as usize;
            lane.substep = if lane.substep + 1 == lane.path.substeps() as u64 {
                0
            } else {
                lane.substep + 1
            };
            let noise = &mut self.values.noise;
            if lane.path.motions() == 1 {
                let increment = lane.path.increment(0, within);
                noise[0].0[j] = increment;
                noise[1].0[j] = increment;
            } else {
                for (channel, value) in noise.iter_mut().enumerate() {
                    value.0[j] = lane.path.increment(channel, within);
                }
            }
        }
        match spec.numerics.scheme {
            Scheme::Rk4 => self.rk4(),
            _ => {
                let s = F::<L>::splat;
                let v = &mut self.values;
                for i in 0..2 {
                    v.x[i] = v.x[i] + (v.drift[i] * s(dt) + v.diffusion[i] * v.noise[i]);
                    v.theta[i] = v.theta[i] + v.theta_dot[i] * s(dt);
                }
            }
        }
        let (x, theta) = (self.values.x, self.values.theta);
        let mut finite = [[true; 2]; L];
        if !all_finite(&[x[0], x[1], theta[0], theta[1]]) {
            for j in 0..L {
                for i in 0..2 {
                    finite[j][i] = x[i].0[j].is_finite() && theta[i].0[j].is_finite();
                }
            }
        }
        for j in 0..L {
            let Some(lane) = self.lanes[j].as_mut() else {
                // A free lane's values stay 0 (the scheme moved them).
                self.values.clear(j);
                continue;
            };
            if let Some(i) = (0..2).find(|&i| !finite[j][i]) {
                let ended = EndedAt {
                    time: lane.k as f64 * dt + dt,
                    reason: Status::Diverged,
                    channel: Some(i + 1),
                    value: None,
                    bound: None,
                };
                let steps = lane.k + 2;
                self.end(j, ended, Some(steps));
                continue;
            }
            lane.k += 1;
            self.t[j] = lane.k as f64 * dt;
        }
    }

    /// The classical Runge–Kutta step of the drift with v, rho held (the scalar loop's
    /// sampled `rk4`, SPEC 6.2), in lanes: u at every stage by the fault model in lanes,
    /// the stage's drift; then theta by the rate at t_k and x by the diffusion's increment.
    #[inline(always)]
    fn rk4(&mut self) {
        let spec = self.spec;
        let dt = spec.dt;
        let half = 0.5 * dt;
        let s = F::<L>::splat;
        let t = self.t;
        let (kernels, values) = (self.kernels, &self.values);
        let (lanes, scratch) = (&self.lanes, &mut self.scratch);
        let (tables, kappa) = (&mut self.tables, self.kappa);
        let mut stages = [values.drift; 4];
        // kappa(t_k + dt/2) of the two middle stages, read once.
        let mut kappa_middle: [Option<f64>; L] = [None; L];
        for stage in 1..4 {
            let step = if stage == 3 { dt } else { half };
            let mut at = t;
            for at in &mut at {
                *at += step;
            }
            let x = [
                values.x[0] + s(step) * stages[stage - 1][0],
                values.x[1] + s(step) * stages[stage - 1][1],
            ];
            let u = spec.actuator.output_lanes(
                values.v,
                values.rho,
                at,
                |fault| bias_lanes(kernels, &fault.bias, at, x, scratch),
                |_, past| match (stage == 3, kappa.end, kappa.middle) {
                    (true, Some(end), _) => end,
                    (false, _, Some(middle)) => middle,
                    _ => each_past(past, |j| {
                        let k = lanes[j].as_ref().expect("a running lane").k;
                        let env = [at[j], x[0].0[j], x[1].0[j], 0.0];
                        let tables = resolved(tables, spec);
                        if stage == 3 {
                            tables.kappa(Some(k + 1), &env)
                        } else {
                            *kappa_middle[j].get_or_insert_with(|| tables.kappa_middle(k, &env))
                        }
                    }),
                },
            );
            stages[stage] = kernels.drift(self.plant, x, u);
        }
        let v = &mut self.values;
        let k = &stages;
        for i in 0..2 {
            v.x[i] =
                v.x[i] + s(dt / 6.0) * (k[0][i] + s(2.0) * k[1][i] + s(2.0) * k[2][i] + k[3][i]);
        }
        for i in 0..2 {
            v.theta[i] = v.theta[i] + v.theta_dot[i] * s(dt);
        }
        for i in 0..2 {
            v.x[i] = v.x[i] + v.diffusion[i] * v.noise[i];
        }
    }
}
