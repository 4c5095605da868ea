//! One control period of a world: the scalar step, and the same step for
//! [`LANES`] worlds at once with their UAVs integrated side by side
//! ([`crate::dynamics::lanes`]), which the batch uses. Both run the same phases
//! (begin, sub-steps, finish) with the same arithmetic, so a world's episode
//! is the same to the bit whichever steps it.

use super::{World, WorldContext};
use crate::atmosphere::LocalAtmosphere;
use crate::config::TerminalBonusKind;
use crate::dynamics::lanes::{gather, lane};
use crate::dynamics::UavState;
use crate::interceptor::ScriptedInterceptor;
use crate::types::{Outcome, Role, Scenario};
use crate::world::StepReport;

/// Worlds [`World::step_lanes`] steps at once.
pub const LANES: usize = 4;

/// `[f(0), f(1), ...]` for the [`LANES`] lanes, written in place
/// (`std::array::from_fn` copies large elements several times over).
#[inline(always)]
fn per_lane<T>(mut f: impl FnMut(usize) -> T) -> [T; LANES] {
    const { assert!(LANES == 4) };
    [f(0), f(1), f(2), f(3)]
}

/// The state a step starts from, restored if integration blows up.
type Before = ([UavState; 2], Option<ScriptedInterceptor>);

impl World {
    /// Advances one control period with each role's (a1, a2) (the
    /// interceptor's are ignored outside scenario 3). The caller guarantees
    /// actions in [0, 1] and a running episode.
    ///
    /// Defence in depth: should integration leave any UAV or the scripted
    /// interceptor with a component that is not finite or exceeds
    /// [`STATE_LIMIT`] in magnitude (validated settings prevent it), the
    /// world is put back to its state before the step, so observations,
    /// dt_min and rewards stay finite, and the episode ends as if that UAV
    /// had left the arena: terminated with `penalty` taken from its role
    /// ([`Outcome::EvaderOutOfBounds`] for the evader,
    /// [`Outcome::InterceptorOutOfBounds`] for the interceptor UAV or the
    /// scripted interceptor). That outcome wins over every other.
    pub fn step(&mut self, ctx: &WorldContext, actions: [[f64; 2]; 2]) -> StepReport {
        // Two small Copy values: the state to restore if integration blows up.
        let before = (self.uav, self.scripted);
        let dynm = &ctx.dynamics;
        let n = ctx.cfg.substeps;
        let h = ctx.cfg.control_period / n as f64;
        let two_uavs = ctx.scenario == Scenario::Intercept;
        let local0 = dynm.local_atmosphere(self.uav[0].h);
        // The second expansion costs a log and two exps: only when flown.
        let local1 = if two_uavs {
            dynm.local_atmosphere(self.uav[1].h)
        } else {
            local0
        };
        let mut intercepted = false;
        for _ in 0..n {
            let rate = self.scripted.as_ref().map(|m| m.turn_rate(&self.uav[0]));
            let [a0, a1] = actions;
            dynm.rk4_substep(&mut self.uav[0], a0[0], a0[1], h, &local0);
            if two_uavs {
                dynm.rk4_substep(&mut self.uav[1], a1[0], a1[1], h, &local1);
            }
            if self.end_substep(ctx, rate, h) {
                intercepted = true;
                break;
            }
        }
        self.finish_step(ctx, before, intercepted)
    }

    /// [`World::step`] for the worlds of `worlds` whose `stepping` flag is
    /// set, each with its own actions; the others are left alone and get a
    /// default report. With all [`LANES`] worlds present their UAVs are
    /// integrated in lanes; a world's result is the same either way.
    pub fn step_lanes(
        ctx: &WorldContext,
        worlds: &mut [World],
        actions: &[[[f64; 2]; 2]; LANES],
        stepping: [bool; LANES],
    ) -> [StepReport; LANES] {
        let mut reports = [StepReport::default(); LANES];
        let lanes: Result<&mut [World; LANES], _> = worlds.try_into();
        let Ok(w) = lanes else {
            for (l, world) in worlds.iter_mut().enumerate().take(LANES) {
                if stepping[l] {
                    reports[l] = world.step(ctx, actions[l]);
                }
            }
            return reports;
        };
        let dynm = &ctx.dynamics;
        let n = ctx.cfg.substeps;
        let h = ctx.cfg.control_period / n as f64;
        let two_uavs = ctx.scenario == Scenario::Intercept;
        // Worlds not stepping fill their lanes with their own (unchanged) state.
        let before: [Before; LANES] = per_lane(|l| (w[l].uav, w[l].scripted));
        let local0: [LocalAtmosphere; LANES] = per_lane(|l| dynm.local_atmosphere(w[l].uav[0].h));
        let local1: [LocalAtmosphere; LANES] = if two_uavs {
            per_lane(|l| dynm.local_atmosphere(w[l].uav[1].h))
        } else {
            local0
        };
        let sum = |r: usize| per_lane(|l| actions[l][r][0] + actions[l][r][1]);
        let diff = |r: usize| per_lane(|l| actions[l][r][1] - actions[l][r][0]);
        let (sum0, diff0, sum1, diff1) = (sum(0), diff(0), sum(1), diff(1));
        let mut going = stepping;
        let mut intercepted = [false; LANES];
        for _ in 0..n {
            let rates: [Option<f64>; LANES] =
                per_lane(|l| w[l].scripted.as_ref().map(|m| m.turn_rate(&w[l].uav[0])));
            let mut y0 = gather(&per_lane(|l| &w[l].uav[0]));
            dynm.rk4_substep_lanes(&mut y0, &sum0, &diff0, h, &local0);
            let y1 = two_uavs.then(|| {
                let mut y1 = gather(&per_lane(|l| &w[l].uav[1]));
                dynm.rk4_substep_lanes(&mut y1, &sum1, &diff1, h, &local1);
                y1
            });
            for l in 0..LANES {
                if !going[l] {
                    continue;
                }
                w[l].uav[0] = lane(&y0, l);
                if let Some(y1) = &y1 {
                    w[l].uav[1] = lane(y1, l);
                }
                if w[l].end_substep(ctx, rates[l], h) {
                    intercepted[l] = true;
                    going[l] = false;
                }
            }
            if !going.iter().any(|&g| g) {
                break;
            }
        }
        let mut outcomes = [Outcome::Running; LANES];
        for l in 0..LANES {
            if stepping[l] {
                outcomes[l] = w[l].step_outcome(ctx, before[l], intercepted[l]);
            }
        }
        let evader = World::dt_min_lanes(ctx, w, Role::Evader, stepping);
        let interceptor = if two_uavs {
            World::dt_min_lanes(ctx, w, Role::Interceptor, stepping)
        } else {
            [0.0; LANES]
        };
        for l in 0..LANES {
            if stepping[l] {
                reports[l] = w[l].settle_step(ctx, outcomes[l], [evader[l], interceptor[l]]);
            }
        }
        reports
    }

    /// After the UAVs' sub-step of length `h`: the scripted interceptor
    /// turns at `rate` (taken before the sub-step) and moves; true when an
    /// opponent is within the interception radius.
    #[inline]
    fn end_substep(&mut self, ctx: &WorldContext, rate: Option<f64>, h: f64) -> bool {
        let two_uavs = ctx.scenario == Scenario::Intercept;
        if let (Some(m), Some(rate)) = (self.scripted.as_mut(), rate) {
            m.advance(rate, h);
        }
        // Interception is checked every sub-step (relative motion per
        // sub-step is about 1 m, far below the 10 m radius).
        let other = match (&self.scripted, two_uavs) {
            (Some(m), _) => Some((m.x, m.h)),
            (None, true) => Some((self.uav[1].x, self.uav[1].h)),
            _ => None,
        };
        let r2 = ctx.cfg.intercept_radius * ctx.cfg.intercept_radius;
        if let Some((mx, mh)) = other {
            let (dx, dy) = (self.uav[0].x - mx, self.uav[0].h - mh);
            return dx * dx + dy * dy < r2;
        }
        false
    }

    /// The end of a step: time, blow-up check, outcome, dt_min and rewards.
    fn finish_step(&mut self, ctx: &WorldContext, before: Before, intercepted: bool) -> StepReport {
        let outcome = self.step_outcome(ctx, before, intercepted);
        let now = self.dt_min_all(ctx);
        self.settle_step(ctx, outcome, now)
    }

    /// Time, the blow-up check and the outcome of a step whose sub-steps
    /// are done.
    fn step_outcome(&mut self, ctx: &WorldContext, before: Before, intercepted: bool) -> Outcome {
        let cfg = &ctx.cfg;
        let two_uavs = ctx.scenario == Scenario::Intercept;
        self.time += cfg.control_period;
        self.steps += 1;

        let blown = if blown_up(&self.uav[0]) {
            Some(Outcome::EvaderOutOfBounds)
        } else if (two_uavs && blown_up(&self.uav[1]))
            || self.scripted.as_ref().is_some_and(scripted_blown_up)
        {
            Some(Outcome::InterceptorOutOfBounds)
        } else {
            None
        };
        if blown.is_some() {
            (self.uav, self.scripted) = before;
        }

        // Finite states only from here on (`blown` restored the others).
        let outside = |u: &UavState| {
            !(u.x >= cfg.arena.x.min
                && u.x <= cfg.arena.x.max
                && u.h >= cfg.arena.h.min
                && u.h <= cfg.arena.h.max)
        };
        let spinning = |u: &UavState| u.omega.abs() > cfg.omega_limit;
        let e = &self.uav[0];
        let reached = {
            let (dx, dy) = (e.x - self.target.pos[0], e.h - self.target.pos[1]);
            dx * dx + dy * dy < cfg.l_stop * cfg.l_stop
        };
        // Order: a blown-up state voids the step; the interception happened
        // first in time (integration stopped there); then crashes, evader
        // before interceptor; then arrival; then the time limit.
        if let Some(blown) = blown {
            blown
        } else if intercepted {
            Outcome::Intercepted
        } else if outside(e) {
            Outcome::EvaderOutOfBounds
        } else if spinning(e) {
            Outcome::EvaderSpin
        } else if two_uavs && outside(&self.uav[1]) {
            Outcome::InterceptorOutOfBounds
        } else if two_uavs && spinning(&self.uav[1]) {
            Outcome::InterceptorSpin
        } else if reached {
            Outcome::Reached
        } else if self.time >= self.time_limit - 1e-9 {
            Outcome::TimeLimit
        } else {
            Outcome::Running
        }
    }

    /// Rewards from the new dt_min `now` and the `outcome`; ends the episode
    /// where the outcome does.
    fn settle_step(&mut self, ctx: &WorldContext, outcome: Outcome, now: [f64; 2]) -> StepReport {
        let cfg = &ctx.cfg;
        let two_uavs = ctx.scenario == Scenario::Intercept;
        let mut reward = [self.prev_dt_min[0] - now[0], 0.0];
        if two_uavs {
            reward[1] = self.prev_dt_min[1] - now[1];
        }
        let penalty = cfg.penalty;
        match outcome {
            Outcome::Reached => {
                reward[0] += self.terminal_bonus(ctx, now[0]);
                if two_uavs {
                    reward[1] -= cfg.intercept.arrival_penalty();
                }
            }
            Outcome::Intercepted => {
                reward[0] -= penalty;
                reward[1] += penalty;
            }
            Outcome::EvaderOutOfBounds | Outcome::EvaderSpin => reward[0] -= penalty,
            Outcome::InterceptorOutOfBounds | Outcome::InterceptorSpin => reward[1] -= penalty,
            Outcome::Running | Outcome::TimeLimit => {}
        }
        self.prev_dt_min = now;
        self.outcome = outcome;
        self.done = outcome.is_done();
        StepReport {
            reward,
            dt_min: now,
            outcome,
        }
    }

    /// The bonus paid on reaching the target with dt_min `dt_n` left.
    pub fn terminal_bonus(&self, ctx: &WorldContext, dt_n: f64) -> f64 {
        let b = &ctx.cfg.terminal_bonus;
        let e = &self.uav[0];
        let vd = self.target.vel;
        match b.kind {
            TerminalBonusKind::Paper => {
                let mean = (vd[0] + e.vx).hypot(vd[1] + e.vy).max(b.speed_floor);
                let ratio = (2.0 * ctx.cfg.l_stop / mean) / dt_n.max(b.dt_min_floor);
                b.scale * ratio.min(b.ratio_cap)
            }
            TerminalBonusKind::VelocityMatch => {
                let err = (vd[0] - e.vx).hypot(vd[1] - e.vy);
                b.scale * (-err / b.speed_scale).exp()
            }
            TerminalBonusKind::None => 0.0,
        }
    }
}

/// Largest magnitude of a state component a step accepts: beyond it the
/// squares in observations and dt_min would overflow. Validated settings
/// stay many orders of magnitude below it.
pub const STATE_LIMIT: f64 = 1e100;

/// A component not finite or beyond [`STATE_LIMIT`].
#[inline]
fn wild(v: f64) -> bool {
    v.is_nan() || v.abs() > STATE_LIMIT
}

#[inline]
fn blown_up(u: &UavState) -> bool {
    wild(u.x) | wild(u.h) | wild(u.vx) | wild(u.vy) | wild(u.beta) | wild(u.omega)
}

#[inline]
fn scripted_blown_up(m: &ScriptedInterceptor) -> bool {
    wild(m.x) | wild(m.h) | wild(m.heading)
}
