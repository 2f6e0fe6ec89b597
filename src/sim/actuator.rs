//! The actuator between the controller output v and the plant input u: backlash-like
//! hysteresis, eqs. (6)–(8), and the actuator fault, eqs. (5)/(83).

use std::cmp::Ordering;
use std::sync::Arc;

use super::expr::Expression;
use super::math::{self, F};

/// Backlash-like hysteresis (Su et al. 2000), eq. (6) with the absolute value restored
/// (SPEC 4.1): d rho/dt = alpha |dv/dt| (c v - rho) + B1 dv/dt, c > B1 > 0.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Backlash {
    pub alpha: f64,
    pub c: f64,
    pub b1: f64,
}

impl Backlash {
    /// One exact update of rho for v moving linearly from `v_prev` to `v` (SPEC 2.3).
    ///
    /// With w = rho - c v the model reads dw/dv = -alpha sign(dv/dt) w + (B1 - c) sign(dv/dt),
    /// linear in w along a monotone piece of v, so
    /// w' = w e + (B1 - c) s (1 - e) / alpha with s = sign(dv), e = exp(-alpha |dv|).
    /// The update depends only on the values of v, not on time: the model is
    /// rate-independent.
    #[inline]
    pub fn update(&self, rho: f64, v_prev: f64, v: f64) -> f64 {
        let dv = v - v_prev;
        let w = rho - self.c * v_prev;
        let w_next = if self.alpha == 0.0 {
            w + (self.b1 - self.c) * dv
        } else {
            let s = if dv > 0.0 {
                1.0
            } else if dv < 0.0 {
                -1.0
            } else {
                0.0
            };
            let e = (-self.alpha * dv.abs()).exp();
            w * e + (self.b1 - self.c) * s * (1.0 - e) / self.alpha
        };
        self.c * v + w_next
    }

    /// [`Backlash::update`] of `L` members at once (a batch, SPEC 6.1), with the own exp
    /// of `sim::math`: a member's rho is the same bits in every lane at every width.
    #[inline(always)]
    pub fn update_lanes<const L: usize>(&self, rho: F<L>, v_prev: F<L>, v: F<L>) -> F<L> {
        let s = F::<L>::splat;
        let dv = v - v_prev;
        let w = rho - s(self.c) * v_prev;
        let w_next = if self.alpha == 0.0 {
            w + s(self.b1 - self.c) * dv
        } else {
            // The scalar update's sign: 0 for dv = 0 (and NaN).
            let sign = F(dv.0.map(|dv| {
                if dv > 0.0 {
                    1.0
                } else if dv < 0.0 {
                    -1.0
                } else {
                    0.0
                }
            }));
            let magnitude = dv.0.map(f64::abs);
            let e = math::exp_lanes(s(-self.alpha) * F(magnitude));
            w * e + s(self.b1 - self.c) * sign * (s(1.0) - e) / s(self.alpha)
        };
        s(self.c) * v + w_next
    }
}

/// The hysteresis stage.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Hysteresis {
    Backlash(Backlash),
    /// rho = v.
    None,
}

/// Actuator fault (83): from `onset` on, u = kappa(t) rho(v) + omega(t, x).
#[derive(Debug, Clone)]
pub struct Fault {
    pub onset: f64,
    /// kappa(t), compiled against the environment `[t, x1, .., xn, u]`.
    pub effectiveness: Expression,
    /// omega(t, x), compiled against the same environment.
    pub bias: Expression,
    pub hysteresis_before_onset: bool,
    /// kappa on the run's own time grid, built by the first member that reads it (on the
    /// thread that runs it, never by validation) and shared by the members of the job.
    pub tables: KappaTables,
}

/// The run's grid for the effectiveness tables: kappa depends on t alone, so a run of at
/// most [`crate::sim::validate::KAPPA_TABLE_STEPS`] steps reads kappa(t_k) from a table instead of
/// evaluating the expression every step (the values are the expression's, bit for bit).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KappaGrid {
    pub dt: f64,
    pub steps: u64,
    /// `rk4`: a second table of kappa(t_k + dt/2), the middle stages' time.
    pub middle: bool,
}

/// The effectiveness tables of one run grid, built lazily: validation only records the
/// grid (its cost is bounded by the size of the spec, SPEC 2.7), and the first member to
/// read a value builds both tables at once; the members of a job share them. A spec of
/// another grid (a convergence level) gets tables of its own ([`KappaTables::new`]).
#[derive(Debug, Clone, Default)]
pub struct KappaTables {
    grid: Option<KappaGrid>,
    built: std::sync::Arc<std::sync::OnceLock<BuiltTables>>,
}

#[derive(Debug)]
struct BuiltTables {
    steps: std::sync::Arc<[f64]>,
    middle: Option<std::sync::Arc<[f64]>>,
}

impl KappaTables {
    /// Tables on `grid` (None: no tables, the expression is evaluated every step).
    pub fn new(grid: Option<KappaGrid>) -> KappaTables {
        KappaTables {
            grid,
            built: Default::default(),
        }
    }

    pub fn grid(&self) -> Option<KappaGrid> {
        self.grid
    }

    /// Whether the tables have been built (by a member that ran).
    pub fn is_built(&self) -> bool {
        self.built.get().is_some()
    }

    fn get(&self, fault: &Fault) -> Option<&BuiltTables> {
        let grid = self.grid?;
        Some(self.built.get_or_init(|| {
            BuiltTables {
                steps: kappa_table(fault, grid.dt, grid.steps),
                middle: grid
                    .middle
                    .then(|| kappa_middle_table(fault, grid.dt, grid.steps)),
            }
        }))
    }
}

/// A fault's effectiveness tables resolved once ([`Fault::tables_now`]): what
/// [`Fault::kappa`] and [`Fault::kappa_middle`] read, without finding the tables again at
/// every read (the batches of SPEC 6.1 read kappa a lane and a stage at a time).
#[derive(Debug, Clone, Copy)]
pub struct ResolvedTables<'a> {
    fault: &'a Fault,
    steps: Option<&'a [f64]>,
    middle: Option<&'a [f64]>,
}

impl ResolvedTables<'_> {
    /// [`Fault::kappa`].
    #[inline(always)]
    pub fn kappa(&self, step: Option<u64>, env: &[f64]) -> f64 {
        match (self.steps, step) {
            (Some(steps), Some(step)) => steps[step as usize],
            _ => self.fault.effectiveness.eval(env),
        }
    }

    /// [`Fault::kappa_middle`].
    #[inline(always)]
    pub fn kappa_middle(&self, step: u64, env: &[f64]) -> f64 {
        match self.middle {
            Some(table) => table[step as usize],
            None => self.fault.effectiveness.eval(env),
        }
    }

    /// kappa(t_k) for k = 0..=steps, when the fault has that table ([`kappa_table`]).
    #[inline(always)]
    pub fn steps(&self) -> Option<&[f64]> {
        self.steps
    }

    /// kappa(t_k + dt/2) for k = 0..steps, when the fault has that table
    /// ([`kappa_middle_table`]).
    #[inline(always)]
    pub fn middle(&self) -> Option<&[f64]> {
        self.middle
    }
}

impl Fault {
    /// The tables (built now if they are not yet) for reads by [`ResolvedTables`].
    pub fn tables_now(&self) -> ResolvedTables<'_> {
        let tables = self.tables.get(self);
        ResolvedTables {
            fault: self,
            steps: tables.map(|tables| &tables.steps[..]),
            middle: tables.and_then(|tables| tables.middle.as_deref()),
        }
    }

    /// kappa(t) with `env` = `[t, ..]`: from the table when `step` is Some(k) and t = t_k on
    /// the run's own grid, otherwise by the expression.
    #[inline]
    pub fn kappa(&self, step: Option<u64>, env: &[f64]) -> f64 {
        match (self.tables.get(self), step) {
            (Some(tables), Some(step)) => tables.steps[step as usize],
            _ => self.effectiveness.eval(env),
        }
    }

    /// kappa(t_k + dt/2) of step k, with `env` = `[t_k + dt/2, ..]`: from the table of the
    /// middle stages when there is one, otherwise by the expression.
    #[inline]
    pub fn kappa_middle(&self, step: u64, env: &[f64]) -> f64 {
        match self
            .tables
            .get(self)
            .and_then(|tables| tables.middle.as_ref())
        {
            Some(table) => table[step as usize],
            None => self.effectiveness.eval(env),
        }
    }
}

/// Hysteresis state and fault model together.
#[derive(Debug, Clone)]
pub struct Actuator {
    pub hysteresis: Hysteresis,
    pub fault: Option<Fault>,
    /// rho just before t = 0 (with v = 0 then).
    pub rho0: f64,
}

/// The actuator's running state: the previous v and the hysteresis output rho.
#[derive(Debug, Clone, Copy)]
pub struct ActuatorState {
    pub v_prev: f64,
    pub rho: f64,
}

impl Actuator {
    /// The state just before t = 0: v_prev = 0 and rho = rho0 (SPEC 2.3).
    pub fn initial_state(&self) -> ActuatorState {
        ActuatorState {
            v_prev: 0.0,
            rho: match self.hysteresis {
                Hysteresis::Backlash(_) => self.rho0,
                Hysteresis::None => 0.0,
            },
        }
    }

    /// True when [`Actuator::apply`] at time `t` reads its environment (the fault model
    /// after its onset); otherwise the environment may be left stale.
    #[inline]
    pub fn reads_env(&self, t: f64) -> bool {
        match &self.fault {
            None => false,
            // The same test as `apply`: the fault acts unless t < onset.
            Some(fault) if t < fault.onset => false,
            Some(_) => true,
        }
    }

    /// Moves the hysteresis from the previous v to `v` and returns (rho, u) at step `step`,
    /// time `t`; `env` is `[t, x1, .., xn, u]` with the current t and x (its u slot is
    /// unused here).
    #[inline]
    pub fn apply(
        &self,
        state: &mut ActuatorState,
        v: f64,
        step: u64,
        t: f64,
        env: &[f64],
    ) -> (f64, f64) {
        let rho = self.advance(state, v);
        (rho, self.output(v, rho, t, Some(step), env))
    }

    /// Moves the hysteresis from the previous v to `v` by the exact update of SPEC 2.3
    /// (v may jump: the model is rate-independent) and returns rho.
    #[inline]
    pub fn advance(&self, state: &mut ActuatorState, v: f64) -> f64 {
        let rho = self.rho_towards(state, v);
        state.v_prev = v;
        state.rho = rho;
        rho
    }

    /// rho if v moved from the state's v to `v`, without moving the state: the stages of a
    /// continuous-time controller under `rk4` (SPEC 6.1).
    #[inline]
    pub fn rho_towards(&self, state: &ActuatorState, v: f64) -> f64 {
        match &self.hysteresis {
            Hysteresis::Backlash(b) => b.update(state.rho, state.v_prev, v),
            Hysteresis::None => v,
        }
    }

    /// The plant input u of the fault model (83) at time `t` for controller output `v` and
    /// hysteresis output `rho`. `step` is Some(k) when t = t_k on the run's own grid (kappa
    /// is then read from the table); `env` is `[t, x1, .., xn, u]` with the current t and x.
    #[inline]
    pub fn output(&self, v: f64, rho: f64, t: f64, step: Option<u64>, env: &[f64]) -> f64 {
        self.output_with(v, rho, t, env, |fault| fault.kappa(step, env))
    }

    /// [`Actuator::output`] with kappa(t) from `kappa`, which is called only from the onset
    /// on: the middle stages of `rk4` share one kappa(t_k + dt/2).
    #[inline]
    pub fn output_with(
        &self,
        v: f64,
        rho: f64,
        t: f64,
        env: &[f64],
        kappa: impl FnOnce(&Fault) -> f64,
    ) -> f64 {
        match &self.fault {
            None => rho,
            Some(fault) if t < fault.onset => {
                if fault.hysteresis_before_onset {
                    rho
                } else {
                    v
                }
            }
            Some(fault) => kappa(fault) * rho + fault.bias.eval(env),
        }
    }

    /// [`Actuator::output_with`] of `L` members (the batches of SPEC 6.1), each lane by the
    /// scalar operations: at times `t` (a free lane's -inf, before any onset), with the
    /// fault bias's lanes from `bias` and kappa's from `kappa(fault, past)` (both called
    /// when a lane is past the onset; kappa need only be right in the lanes of `past`).
    #[inline(always)]
    pub fn output_lanes<const L: usize>(
        &self,
        v: F<L>,
        rho: F<L>,
        t: [f64; L],
        bias: impl FnOnce(&Fault) -> F<L>,
        kappa: impl FnOnce(&Fault, [bool; L]) -> F<L>,
    ) -> F<L> {
        let Some(fault) = &self.fault else {
            return rho;
        };
        // The same test as `output_with`: the fault acts unless t < onset.
        let onset = F::splat(fault.onset);
        let past = F(t).mask(onset, |t, onset| {
            t.partial_cmp(&onset) != Some(Ordering::Less)
        });
        let before = if fault.hysteresis_before_onset {
            rho
        } else {
            v
        };
        if past.all() {
            // Every lane past the onset (members in step after it): no select.
            let bias = bias(fault);
            return kappa(fault, [true; L]) * rho + bias;
        }
        if !past.any() {
            return before;
        }
        let bias = bias(fault);
        let past_lanes = past.lanes();
        // kappa * rho + bias in every lane (the scalar operations), taken where past.
        before.select(past, kappa(fault, past_lanes) * rho + bias)
    }
}

/// Points of an effectiveness table between two evaluations of the expression itself when
/// the table follows by recurrence (see [`kappa_table`]).
pub const KAPPA_RESYNC: u64 = 64;

/// kappa(t_k) for k = 0..=steps at step dt (NaN before the onset), as the stepper reads it.
///
/// An effectiveness of the form a + b exp(c t) (the presets', [`Expression::exp_affine`])
/// follows on the grid by one multiplication a point: kappa(t_{k+1}) - a = (kappa(t_k) - a) q
/// with q = exp(c dt), from the expression's own value every [`KAPPA_RESYNC`] points. The
/// relative error of a value is then below about 70 ulp of b exp(c t) plus one of a (SPEC
/// 6.1); any other expression is evaluated at every point.
pub fn kappa_table(fault: &Fault, dt: f64, steps: u64) -> Arc<[f64]> {
    grid_table(fault, dt, steps + 1, |k| k as f64 * dt)
}

/// kappa(t_k + dt/2) for k = 0..steps (NaN before the onset): the middle stages of `rk4`,
/// whose time is k dt + 0.5 dt, computed as the stepper computes it; by recurrence as in
/// [`kappa_table`].
pub fn kappa_middle_table(fault: &Fault, dt: f64, steps: u64) -> Arc<[f64]> {
    let half = 0.5 * dt;
    grid_table(fault, dt, steps, |k| k as f64 * dt + half)
}

/// kappa at `time(k)` for k = 0..count, consecutive points dt apart.
fn grid_table(fault: &Fault, dt: f64, count: u64, time: impl Fn(u64) -> f64) -> Arc<[f64]> {
    // kappa depends on t alone (slot 0 of the environment).
    let mut env = [0.0f64; 1];
    let shape = fault.effectiveness.exp_affine(0);
    let factor = shape.map(|s| (s.rate * dt).exp()).filter(|q| q.is_finite());
    let mut values = Vec::with_capacity(count as usize);
    // kappa - a at the previous point, and the points since the last exact value.
    let (mut term, mut since) = (f64::NAN, KAPPA_RESYNC);
    for k in 0..count {
        let t = time(k);
        if t < fault.onset {
            values.push(f64::NAN);
            continue;
        }
        let value = match (shape, factor) {
            (Some(shape), Some(q)) if since < KAPPA_RESYNC => {
                since += 1;
                term *= q;
                shape.offset + term
            }
            _ => {
                env[0] = t;
                let value = fault.effectiveness.eval(&env);
                if let Some(shape) = shape {
                    since = 1;
                    term = value - shape.offset;
                }
                value
            }
        };
        values.push(value);
    }
    values.into()
}

#[cfg(test)]
mod tests {
    use super::*;

    const PAPER: Backlash = Backlash {
        alpha: 1.0,
        c: 3.1635,
        b1: 0.345,
    };

    /// On a monotone increasing input, (6) is the linear ODE d rho/dv = alpha (c v - rho) + B1,
    /// whose solution from rho(v0) = rho0 is
    /// rho(v) = c v - (c - B1)/alpha + (rho0 - c v0 + (c - B1)/alpha) exp(-alpha (v - v0)).
    /// Many small updates must land on it, and so must one large update.
    #[test]
    fn monotone_input_follows_the_closed_form() {
        let (v0, rho0) = (-0.4, 0.7);
        let closed = |v: f64, h: &Backlash| {
            let k = (h.c - h.b1) / h.alpha;
            h.c * v - k + (rho0 - h.c * v0 + k) * (-h.alpha * (v - v0)).exp()
        };
        for h in [
            PAPER,
            Backlash {
                alpha: 4.0,
                c: 2.0,
                b1: 1.5,
            },
        ] {
            let mut rho = rho0;
            let mut v = v0;
            for k in 1..=3000 {
                let next = v0 + k as f64 * 1e-3;
                rho = h.update(rho, v, next);
                v = next;
                let exact = closed(v, &h);
                assert!((rho - exact).abs() < 1e-12, "v = {v}: {rho} vs {exact}");
            }
            let one_step = h.update(rho0, v0, v);
            assert!((one_step - closed(v, &h)).abs() < 1e-12);
        }
        // Decreasing input: the mirror image, rho = c v + (c - B1)/alpha + ... exp(alpha (v - v0)).
        let h = PAPER;
        let k = (h.c - h.b1) / h.alpha;
        let rho = h.update(rho0, v0, v0 - 1.5);
        let exact = h.c * (v0 - 1.5) + k + (rho0 - h.c * v0 - k) * (-h.alpha * 1.5).exp();
        assert!((rho - exact).abs() < 1e-12);
    }

    /// Under a periodic input the loop's branches converge to c v -/+ (c - B1)/alpha:
    /// the ascending branch lies below c v, the descending one above, and the loop closes.
    #[test]
    fn periodic_input_traces_the_backlash_loop() {
        let h = Backlash {
            alpha: 1.0,
            c: 3.1635,
            b1: 0.345,
        };
        let k = (h.c - h.b1) / h.alpha;
        let amplitude = 12.0;
        let mut rho = 0.0;
        let mut v_prev = 0.0;
        let steps_per_period = 4000;
        let mut up_gap_at_top = 0.0;
        let mut down_gap_at_bottom = 0.0;
        let mut rho_at_zero_rising = Vec::new();
        for period in 0..6 {
            for k_step in 1..=steps_per_period {
                let phase = k_step as f64 / steps_per_period as f64 * std::f64::consts::TAU;
                let v = amplitude * phase.sin();
                rho = h.update(rho, v_prev, v);
                if period == 5 {
                    // Near the crest the ascending branch has run for a long way.
                    if k_step == steps_per_period / 4 - 1 {
                        up_gap_at_top = rho - h.c * v;
                    }
                    if k_step == 3 * steps_per_period / 4 - 1 {
                        down_gap_at_bottom = rho - h.c * v;
                    }
                }
                if k_step == steps_per_period {
                    rho_at_zero_rising.push(rho);
                }
                v_prev = v;
            }
        }
        assert!(
            (up_gap_at_top + k).abs() < 1e-3,
            "ascending gap {up_gap_at_top}"
        );
        assert!(
            (down_gap_at_bottom - k).abs() < 1e-3,
            "descending gap {down_gap_at_bottom}"
        );
        // The loop is periodic: rho at the same phase repeats once transients die out.
        let n = rho_at_zero_rising.len();
        assert!((rho_at_zero_rising[n - 1] - rho_at_zero_rising[n - 2]).abs() < 1e-9);
    }

    #[test]
    fn update_is_rate_independent() {
        // Splitting a monotone move into pieces gives the same result as one move.
        let h = PAPER;
        let whole = h.update(0.2, 0.0, 1.0);
        let halves = h.update(h.update(0.2, 0.0, 0.5), 0.5, 1.0);
        assert!((whole - halves).abs() < 1e-14);
    }

    fn fault(effectiveness: &str) -> Fault {
        Fault {
            onset: 10.0,
            effectiveness: Expression::compile(effectiveness, &[("t", 0)]).unwrap(),
            bias: Expression::compile("0", &[]).unwrap(),
            hysteresis_before_onset: false,
            tables: KappaTables::new(None),
        }
    }

    /// The recurrence-built tables are the expression's values to within 1e-14 relative
    /// over a long run (2 million steps past the onset), NaN before the onset, exact at every
    /// resync; an expression of another shape is tabulated bit for bit.
    #[test]
    fn recurrence_tables_are_the_expression_to_rounding() {
        let dt = 1e-4;
        let steps = 2_100_000;
        for text in [
            "0.2 + 0.8*exp(-0.2*t)",
            "1 - 0.5*exp(0.002*t - 1)",
            "0.5 + 0.4*sin(t)",
        ] {
            let f = fault(text);
            let recurrence = f.effectiveness.exp_affine(0).is_some();
            for (table, half) in [
                (kappa_table(&f, dt, steps), 0.0),
                (kappa_middle_table(&f, dt, steps), 0.5 * dt),
            ] {
                let mut worst = 0.0f64;
                for (k, &value) in table.iter().enumerate() {
                    let t = k as f64 * dt + half;
                    let exact = f.effectiveness.eval(&[t]);
                    if t < f.onset {
                        assert!(value.is_nan(), "{text}: k = {k}");
                        continue;
                    }
                    worst = worst.max((value - exact).abs() / exact.abs());
                    if !recurrence {
                        assert_eq!(value, exact, "{text}: k = {k}");
                    }
                }
                assert!(worst <= 1e-14, "{text}: {worst:e}");
                assert_eq!(recurrence, worst > 0.0, "{text}: {worst:e}");
            }
        }
    }
}
