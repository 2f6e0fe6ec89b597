//! Members in batches (SPEC 6.1): the closed loop of [`super::stepper`] for `L` members of
//! one spec (each with its own noise seed) side by side, the transcendental work of a step
//! (the law's ln and exp, the networks' axis sums, the hysteresis, the plant's sines) in
//! the lanes of `sim::math`, everything else member by member as the scalar loop does it.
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

use super::actuator::{ActuatorState, Backlash, Hysteresis};
use super::brownian::BrownianPath;
use super::controller::{ControlOutput, Controller, LawLanes};
use super::math::F;
use super::metrics::Metrics;
use super::numerics::Control;
use super::plant::{Arm, Evaluated, Example1, LanePlant, Plant};
use super::reference::{ReferenceValue, Walk};
use super::result::{EndedAt, Status};
use super::spec::{OnStateViolation, Scheme};
use super::stepper::{barrier_end, Flow, Observer, Outcome, CHECK_EVERY};
use super::validate::Spec;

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
        Plant::Example1 => run::<L, _>(spec, &Example1, seeds, observers, kernels),
        Plant::Manipulator {
            mass,
            length,
            gravity,
            damping,
        } => {
            let arm = Arm::new(*mass, *length, *gravity, *damping);
            run::<L, _>(spec, &arm, seeds, observers, kernels)
        }
        Plant::Custom { .. } => unreachable!("custom plants run the scalar loop"),
    }
}

/// The lane kernels of a step (the law, the hysteresis, the plant), compiled for the
/// default target and, on x86_64, for AVX2 (four doubles a register instead of two), which
/// a batch chooses once: the same IEEE operations either way (no fused multiply-add), so
/// the same bits. The loop around them is compiled once a plant and lane count.
#[derive(Debug, Clone, Copy)]
struct Kernels {
    /// Set only when the processor has AVX2.
    avx2: bool,
}

impl Kernels {
    fn new(avx2: bool) -> Kernels {
        #[cfg(target_arch = "x86_64")]
        let avx2 = avx2 && std::arch::is_x86_feature_detected!("avx2");
        #[cfg(not(target_arch = "x86_64"))]
        let avx2 = {
            let _ = avx2;
            false
        };
        Kernels { avx2 }
    }

    /// [`Controller::evaluate_lanes`].
    fn law<const L: usize>(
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
    fn backlash<const L: usize>(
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
    fn plant<const L: usize, P: LanePlant>(self, plant: &P, x: [F<L>; 2], u: F<L>) -> Evaluated<L> {
        #[cfg(target_arch = "x86_64")]
        if self.avx2 {
            // SAFETY: as in `law`.
            return unsafe { avx2::plant(plant, x, u) };
        }
        plant.evaluate_lanes(x, u)
    }

    /// [`LanePlant::drift_lanes`].
    fn drift<const L: usize, P: LanePlant>(self, plant: &P, x: [F<L>; 2], u: F<L>) -> [F<L>; 2] {
        #[cfg(target_arch = "x86_64")]
        if self.avx2 {
            // SAFETY: as in `law`.
            return unsafe { avx2::drift(plant, x, u) };
        }
        plant.drift_lanes(x, u)
    }
}

/// The kernels of [`Kernels`] compiled for AVX2: each the same inlined body as the default
/// target's.
#[cfg(target_arch = "x86_64")]
mod avx2 {
    use super::{Backlash, Controller, Evaluated, LanePlant, LawLanes, F};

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
}

/// One member in its lane: everything of the scalar loop's `Loop` but x and theta's
/// lanes, which the batch gathers for its kernels.
struct Lane {
    /// The member's index in the batch.
    member: usize,
    k: u64,
    started: std::time::Instant,
    path: BrownianPath,
    x: Vec<f64>,
    theta: Vec<f64>,
    state: ActuatorState,
    out: ControlOutput,
    rho: f64,
    reference: ReferenceValue,
    walk: Walk,
    drift: Vec<f64>,
    diffusion: Vec<f64>,
    env: Vec<f64>,
    sample: Vec<f64>,
    noise: Vec<f64>,
    /// rk4: the stage derivatives and the stage's x.
    stages: [Vec<f64>; 4],
    stage_x: Vec<f64>,
    /// kappa(t_k + dt/2) of this step's middle stages, once read.
    kappa_middle: Option<f64>,
    metrics: Metrics,
    control_instant: bool,
    u: f64,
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
            x: spec.x0.clone(),
            theta: spec.theta0.clone(),
            state: spec.actuator.initial_state(),
            out: ControlOutput::new(n),
            rho: 0.0,
            reference: spec.reference.at(0.0),
            walk: Walk::new(&spec.reference, control_every as f64 * spec.dt),
            drift: vec![0.0; n],
            diffusion: vec![0.0; n],
            env: vec![0.0; n + 2],
            sample: vec![0.0; 4 * n + 5],
            noise: vec![0.0; n],
            stages: std::array::from_fn(|_| vec![0.0; n]),
            stage_x: vec![0.0; n],
            kappa_middle: None,
            metrics: Metrics::new(spec),
            control_instant: false,
            u: 0.0,
            until_sample: 0,
            until_check: CHECK_EVERY,
            until_control: 0,
            substep: 0,
        }
    }

    /// The member's outcome, ended with `status` after `steps` steps.
    fn finish(self, spec: &Spec, status: Status, ended: Option<EndedAt>, steps: u64) -> Outcome {
        let wall_ms = self.started.elapsed().as_secs_f64() * 1e3;
        Outcome {
            status,
            summary: self.metrics.finish(spec, status, ended, steps, wall_ms),
            final_state: self.x,
        }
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
    next: usize,
    control_every: u64,
    law: LawLanes<L>,
    kernels: Kernels,
}

/// The members of `spec` with `seeds`, `L` lanes at a time.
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
        next: 0,
        control_every,
        law: LawLanes::<L>::new(&spec.controller, spec.n),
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

impl<const L: usize, P: LanePlant> Batch<'_, '_, L, P> {
    /// Empty lanes take the next members.
    fn refill(&mut self) {
        for lane in &mut self.lanes {
            if lane.is_none() && self.next < self.seeds.len() {
                let member = self.next;
                *lane = Some(Lane::new(
                    self.spec,
                    self.seeds[member],
                    member,
                    self.control_every,
                ));
                self.next += 1;
            }
        }
    }

    /// Lane `j` ends with `status`: its outcome is kept and the lane is free.
    fn end(&mut self, j: usize, ended: EndedAt, steps: Option<u64>) {
        let lane = self.lanes[j].take().expect("a running lane");
        let steps = steps.unwrap_or(lane.k + 1);
        let member = lane.member;
        self.outcomes[member] = Some(lane.finish(self.spec, ended.reason, Some(ended), steps));
    }

    /// The lanes of one value of every running lane (0 in a free lane).
    #[inline]
    fn gather(&self, value: impl Fn(&Lane) -> f64) -> F<L> {
        F(std::array::from_fn(|j| {
            self.lanes[j].as_ref().map_or(0.0, &value)
        }))
    }

    /// Step 1 of the scalar loop at every lane's control instant: the reference, the law in
    /// lanes, the barrier, the hysteresis in lanes.
    fn control(&mut self) {
        let (spec, every) = (self.spec, self.control_every);
        let mut any = false;
        for lane in self.lanes.iter_mut().flatten() {
            let instant = lane.until_control == 0;
            lane.until_control = if instant {
                every - 1
            } else {
                lane.until_control - 1
            };
            lane.control_instant = instant;
            if instant {
                let t = lane.k as f64 * spec.dt;
                lane.reference = lane.walk.at(lane.k / every, t);
                any = true;
            }
        }
        if !any {
            return;
        }
        let x = [self.gather(|l| l.x[0]), self.gather(|l| l.x[1])];
        let theta = [self.gather(|l| l.theta[0]), self.gather(|l| l.theta[1])];
        let reference = [
            self.gather(|l| l.reference.yd),
            self.gather(|l| l.reference.yd_dot),
            self.gather(|l| l.reference.yd_ddot),
        ];
        let kernels = self.kernels;
        kernels.law(&spec.controller, &x, &theta, reference, &mut self.law);
        let v = self.law.v;
        let rho = match &spec.actuator.hysteresis {
            Hysteresis::Backlash(backlash) => kernels.backlash(
                backlash,
                self.gather(|l| l.state.rho),
                self.gather(|l| l.state.v_prev),
                v,
            ),
            Hysteresis::None => v,
        };
        for j in 0..L {
            let Some(lane) = self.lanes[j].as_mut() else {
                continue;
            };
            if !lane.control_instant {
                continue;
            }
            let t = lane.k as f64 * spec.dt;
            if let Some(crossed) = self.law.crossed[j] {
                lane.metrics.crossed(&crossed);
                self.end(j, barrier_end(t, &crossed), None);
                continue;
            }
            self.law.write_lane(j, &mut lane.out);
            lane.state.v_prev = v.0[j];
            lane.state.rho = rho.0[j];
            lane.rho = rho.0[j];
            lane.metrics.control(t, &lane.out);
        }
    }

    /// Step 2: u_k by the fault model (member by member: its expressions are scalar), the
    /// plant in lanes, the control gain and the state constraints.
    fn actuate(&mut self) {
        let spec = self.spec;
        for j in 0..L {
            let Some(lane) = self.lanes[j].as_mut() else {
                continue;
            };
            let t = lane.k as f64 * spec.dt;
            if spec.actuator.reads_env(t) {
                lane.env[0] = t;
                lane.env[1] = lane.x[0];
                lane.env[2] = lane.x[1];
            }
            let u = spec
                .actuator
                .output(lane.out.v, lane.rho, t, Some(lane.k), &lane.env);
            if !u.is_finite() || !lane.out.v.is_finite() {
                self.end(j, EndedAt::without_channel(t, Status::Diverged), None);
                continue;
            }
            lane.u = u;
        }
        let x = [self.gather(|l| l.x[0]), self.gather(|l| l.x[1])];
        let u = self.gather(|l| l.u);
        let at = self.kernels.plant(self.plant, x, u);
        for j in 0..L {
            let Some(lane) = self.lanes[j].as_mut() else {
                continue;
            };
            let t = lane.k as f64 * spec.dt;
            for i in 0..2 {
                lane.drift[i] = at.drift[i].0[j];
                lane.diffusion[i] = at.diffusion[i].0[j];
            }
            let least = lane.metrics.least_gain();
            let skipped = matches!(
                (least, self.plant.gain_floor(lane.u)),
                (Some(least), Some(floor)) if floor >= least
            );
            if !skipped {
                lane.metrics.control_gain(t, at.gain.0[j]);
            }
            let violation = lane
                .metrics
                .step(t, &lane.x, &lane.out, lane.control_instant);
            if let Some((channel, bound)) = violation {
                if spec.on_state_violation == OnStateViolation::Stop {
                    let value = lane.x[channel];
                    let ended = EndedAt {
                        time: t,
                        reason: Status::StateViolation,
                        channel: Some(channel + 1),
                        value: Some(value),
                        bound: Some(bound),
                    };
                    self.end(j, ended, None);
                }
            }
        }
    }

    /// Step 3: a sample when one is due; the end of a lane at k = N.
    fn record(&mut self) {
        let spec = self.spec;
        for j in 0..L {
            let Some(lane) = self.lanes[j].as_mut() else {
                continue;
            };
            let t = lane.k as f64 * spec.dt;
            let record = lane.until_sample == 0;
            lane.until_sample = if record {
                spec.sample_every - 1
            } else {
                lane.until_sample - 1
            };
            if record {
                let yd = if lane.control_instant {
                    lane.reference.yd
                } else {
                    spec.reference.at(t).yd
                };
                super::stepper::write_sample(
                    &mut lane.sample,
                    t,
                    yd,
                    &lane.x,
                    &lane.out,
                    &lane.theta,
                    lane.rho,
                    lane.u,
                );
                lane.metrics.sample(lane.x[0] - yd, lane.u);
                if self.observers[lane.member].sample(&lane.sample) == Flow::Stop {
                    self.end(j, EndedAt::without_channel(t, Status::Cancelled), None);
                    continue;
                }
            }
            if lane.k == spec.steps {
                let lane = self.lanes[j].take().expect("a running lane");
                let (member, steps) = (lane.member, lane.k + 1);
                self.outcomes[member] = Some(lane.finish(spec, Status::Completed, None, steps));
            }
        }
    }

    /// Step 4: the observer's check, the Brownian increments, the scheme (the stages'
    /// drift in lanes), divergence; then the next step.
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
            if lane.path.motions() == 1 {
                lane.noise.fill(lane.path.increment(0, within));
            } else {
                for (channel, value) in lane.noise.iter_mut().enumerate() {
                    *value = lane.path.increment(channel, within);
                }
            }
        }
        match spec.numerics.scheme {
            Scheme::Rk4 => self.rk4(),
            _ => {
                for lane in self.lanes.iter_mut().flatten() {
                    for i in 0..2 {
                        lane.x[i] += lane.drift[i] * dt + lane.diffusion[i] * lane.noise[i];
                        lane.theta[i] += lane.out.theta_dot[i] * dt;
                    }
                }
            }
        }
        for j in 0..L {
            let Some(lane) = self.lanes[j].as_mut() else {
                continue;
            };
            let (x, theta) = (&lane.x, &lane.theta);
            if let Some(i) = (0..2).find(|&i| !(x[i].is_finite() && theta[i].is_finite())) {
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
        }
    }

    /// The classical Runge–Kutta step of the drift with v, rho held (the scalar loop's
    /// sampled `rk4`, SPEC 6.2): u at every stage member by member, the stage's drift in
    /// lanes; then theta by the rate at t_k and x by the diffusion's increment.
    fn rk4(&mut self) {
        let spec = self.spec;
        let dt = spec.dt;
        let half = 0.5 * dt;
        for lane in self.lanes.iter_mut().flatten() {
            lane.stages[0].copy_from_slice(&lane.drift);
            lane.kappa_middle = None;
        }
        for stage in 1..4 {
            for lane in self.lanes.iter_mut().flatten() {
                let t = lane.k as f64 * dt;
                let (step, at) = match stage {
                    1 | 2 => (half, t + half),
                    _ => (dt, t + dt),
                };
                for i in 0..2 {
                    lane.stage_x[i] = lane.x[i] + step * lane.stages[stage - 1][i];
                }
                lane.env[0] = at;
                lane.env[1] = lane.stage_x[0];
                lane.env[2] = lane.stage_x[1];
                let (v, rho, k) = (lane.out.v, lane.rho, lane.k);
                let env = &lane.env;
                lane.u = if stage == 3 {
                    spec.actuator.output(v, rho, at, Some(k + 1), env)
                } else {
                    let middle = &mut lane.kappa_middle;
                    spec.actuator.output_with(v, rho, at, env, |fault| {
                        *middle.get_or_insert_with(|| fault.kappa_middle(k, env))
                    })
                };
            }
            let x = [self.gather(|l| l.stage_x[0]), self.gather(|l| l.stage_x[1])];
            let u = self.gather(|l| l.u);
            let drift = self.kernels.drift(self.plant, x, u);
            for (j, lane) in self.lanes.iter_mut().enumerate() {
                if let Some(lane) = lane {
                    lane.stages[stage][0] = drift[0].0[j];
                    lane.stages[stage][1] = drift[1].0[j];
                }
            }
        }
        for lane in self.lanes.iter_mut().flatten() {
            let k = &lane.stages;
            for i in 0..2 {
                lane.x[i] += dt / 6.0 * (k[0][i] + 2.0 * k[1][i] + 2.0 * k[2][i] + k[3][i]);
            }
            for i in 0..2 {
                lane.theta[i] += lane.out.theta_dot[i] * dt;
            }
            for i in 0..2 {
                lane.x[i] += lane.diffusion[i] * lane.noise[i];
            }
        }
    }
}
