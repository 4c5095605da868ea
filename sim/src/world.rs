//! One world: the episode state of one scenario instance, its reset from a
//! seeded generator, its step, rewards and episode ends.

use std::f64::consts::PI;

use nalgebra::Vector2;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::atmosphere;
use crate::bezier::{dt_min, DtMinLimits};
use crate::config::{AccelBound, SimConfig, TerminalBonusKind};
use crate::dynamics::{Dynamics, UavState};
use crate::intercept::Aim;
use crate::interceptor::ScriptedInterceptor;
use crate::observation::{observe, Mover, OBS_SIZE};
use crate::spawn::{draw, draw_start_and_target, spawn_near, spawn_uav, MAX_SPAWN_DRAWS};
use crate::types::{Outcome, Role, Scenario};

/// Largest dt_min reported, s: keeps rewards finite in degenerate states
/// (for instance a thrust bound that even an infinite time cannot meet).
pub const DT_MIN_CAP: f64 = 1.0e6;

/// Per-world constants shared by all worlds of a batch.
#[derive(Clone, Debug)]
pub struct WorldContext {
    /// The settings.
    pub cfg: SimConfig,
    /// The scenario.
    pub scenario: Scenario,
    /// Equations of motion.
    pub dynamics: Dynamics,
}

impl WorldContext {
    /// Context for `scenario` under `cfg` (validated by the caller).
    pub fn new(cfg: SimConfig, scenario: Scenario) -> Self {
        let dynamics = Dynamics::new(&cfg.uav, &cfg.atmosphere);
        Self {
            cfg,
            scenario,
            dynamics,
        }
    }

    /// The dt_min bounds for a UAV at height `h`.
    #[inline]
    pub fn limits(&self, h: f64) -> DtMinLimits {
        let p = &self.cfg.dt_min;
        let a_max = match p.bound {
            AccelBound::Acceleration => p.a_max,
            AccelBound::Thrust => {
                2.0 * self.cfg.uav.max_thrust_sea_level
                    * atmosphere::thrust_ratio(&self.cfg.atmosphere, h)
                    / self.cfg.uav.mass
            }
        };
        DtMinLimits {
            v_max: p.v_max,
            bound: p.bound,
            a_max,
            gravity: self.cfg.atmosphere.gravity,
        }
    }
}

/// What one world step produced, per role (index = [`Role::index`]).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StepReport {
    /// Reward per role.
    pub reward: [f64; 2],
    /// dt_min per role in the new state.
    pub dt_min: [f64; 2],
    /// Why the episode ended, or running.
    pub outcome: Outcome,
}

/// One scenario instance.
#[derive(Clone, Debug)]
pub struct World {
    seed: u64,
    episode: u64,
    ever_reset: bool,
    done: bool,
    time: f64,
    steps: u32,
    time_limit: f64,
    uav: [UavState; 2],
    target: Mover,
    scripted: Option<ScriptedInterceptor>,
    prev_dt_min: [f64; 2],
    outcome: Outcome,
}

impl Default for World {
    fn default() -> Self {
        Self {
            seed: 0,
            episode: 0,
            ever_reset: false,
            done: false,
            time: 0.0,
            steps: 0,
            time_limit: 0.0,
            uav: [UavState::default(); 2],
            target: Mover::default(),
            scripted: None,
            prev_dt_min: [0.0; 2],
            outcome: Outcome::Running,
        }
    }
}

/// The generator of episode `episode` of world `world` under `seed`.
///
/// ChaCha is a keyed pseudo-random function, so structured seeds are fine;
/// the tag keeps these streams apart from any other use of the same seed.
pub fn episode_rng(seed: u64, world: u64, episode: u64) -> ChaCha8Rng {
    let mut key = [0u8; 32];
    key[..8].copy_from_slice(&seed.to_le_bytes());
    key[8..16].copy_from_slice(&world.to_le_bytes());
    key[16..24].copy_from_slice(&episode.to_le_bytes());
    key[24..32].copy_from_slice(b"uavsimv1");
    ChaCha8Rng::from_seed(key)
}

fn vec2(x: f64, y: f64) -> Vector2<f64> {
    Vector2::new(x, y)
}

impl World {
    /// Seed of the current episode series.
    pub fn seed(&self) -> u64 {
        self.seed
    }
    /// Index of the current episode in its series.
    pub fn episode(&self) -> u64 {
        self.episode
    }
    /// True once the world has been reset at least once.
    pub fn ever_reset(&self) -> bool {
        self.ever_reset
    }
    /// True when the current episode has ended.
    pub fn is_done(&self) -> bool {
        self.done
    }
    /// Simulated time since the episode started, s.
    pub fn time(&self) -> f64 {
        self.time
    }
    /// Steps taken in the current episode.
    pub fn steps(&self) -> u32 {
        self.steps
    }
    /// The episode's truncation time, s.
    pub fn time_limit(&self) -> f64 {
        self.time_limit
    }
    /// State of a role's UAV (the interceptor's only in scenario 3).
    pub fn uav(&self, role: Role) -> &UavState {
        &self.uav[role.index()]
    }
    /// The evader's target point and required velocity.
    pub fn target(&self) -> &Mover {
        &self.target
    }
    /// The scripted interceptor (scenario 2).
    pub fn scripted(&self) -> Option<&ScriptedInterceptor> {
        self.scripted.as_ref()
    }
    /// How the last episode ended (or `Running`).
    pub fn outcome(&self) -> Outcome {
        self.outcome
    }
    /// dt_min of each role in the current state.
    pub fn current_dt_min(&self) -> [f64; 2] {
        self.prev_dt_min
    }

    /// Overwrites the state (tests and tools that need a chosen start). The
    /// states should be finite and within [`STATE_LIMIT`]: a step that blows
    /// up restores the state it started from (see [`World::step`]).
    pub fn set_state(&mut self, ctx: &WorldContext, uav: [UavState; 2], target: Mover) {
        self.uav = uav;
        self.target = target;
        self.ever_reset = true;
        self.done = false;
        self.outcome = Outcome::Running;
        self.prev_dt_min = self.dt_min_all(ctx);
    }

    /// Starts episode `episode` of series `seed` for world index `index`.
    pub fn reset(&mut self, ctx: &WorldContext, seed: u64, index: u64, episode: u64) {
        let cfg = &ctx.cfg;
        let mut rng = episode_rng(seed, index, episode);
        self.seed = seed;
        self.episode = episode;
        self.ever_reset = true;
        self.done = false;
        self.time = 0.0;
        self.steps = 0;
        self.outcome = Outcome::Running;
        let sp = &cfg.spawn;
        let (a, d) = draw_start_and_target(&mut rng, sp, cfg.l_stop, MAX_SPAWN_DRAWS);
        self.uav[0] = spawn_uav(&mut rng, cfg, a);
        let vd_angle = rng.random_range(-PI..=PI);
        let vd = draw(&mut rng, &sp.target_speed);
        self.target = Mover {
            pos: [d.x, d.y],
            vel: [vd * vd_angle.cos(), vd * vd_angle.sin()],
        };
        self.uav[1] = UavState::default();
        self.scripted = None;
        let dt0 = self.dt_min_role(ctx, Role::Evader);
        match ctx.scenario {
            Scenario::FlyToPoint => {}
            Scenario::Evade => {
                let e = &cfg.evade;
                let speed = draw(&mut rng, &e.speed);
                let lateral = draw(&mut rng, &e.lateral_accel);
                let lead = draw(&mut rng, &e.lead);
                let dead_zone = draw(&mut rng, &e.dead_zone_deg).to_radians();
                let heading = rng.random_range(-PI..=PI);
                let radius = (e.spawn_factor * dt0 * speed).max(2.0 * e.min_spawn_distance);
                let m = spawn_near(&mut rng, cfg, a, e.min_spawn_distance, radius);
                self.scripted = Some(ScriptedInterceptor {
                    x: m.x,
                    h: m.y,
                    heading,
                    speed,
                    lateral_accel: lateral,
                    lead,
                    dead_zone,
                    guidance: e.guidance,
                    pn_gain: e.pn_gain,
                });
            }
            Scenario::Intercept => {
                let min_gap = 2.0 * cfg.intercept_radius;
                let radius = cfg.intercept.spawn_radius.max(2.0 * min_gap);
                let mut m = spawn_near(&mut rng, cfg, d, 0.0, radius);
                if (m - a).norm() <= min_gap {
                    // Target drawn next to the start: keep the interceptor clear of the evader.
                    m = spawn_near(&mut rng, cfg, a, min_gap, radius + min_gap);
                }
                self.uav[1] = spawn_uav(&mut rng, cfg, m);
            }
        }
        // The evader's dt_min was computed for the spawn radius already.
        let di = if ctx.scenario == Scenario::Intercept {
            self.dt_min_role(ctx, Role::Interceptor)
        } else {
            0.0
        };
        self.prev_dt_min = [dt0, di];
        let tl = &cfg.time_limit;
        self.time_limit = (tl.factor * self.prev_dt_min[0] + tl.margin).min(tl.cap);
    }

    /// The target (position, required velocity) of a role: the evader flies to
    /// D with v_D; the interceptor of scenario 3 flies to the evader's current
    /// position with a required velocity of `speed_ratio` |v_evader| along its
    /// line of sight to the evader, or to D at rest when its objective
    /// ([`InterceptorObjective`](crate::intercept::InterceptorObjective))
    /// aims there.
    pub fn role_target(&self, ctx: &WorldContext, role: Role) -> Mover {
        match role {
            Role::Evader => self.target,
            Role::Interceptor if ctx.cfg.intercept.objective.aim() == Aim::TargetAtRest => Mover {
                pos: self.target.pos,
                vel: [0.0, 0.0],
            },
            Role::Interceptor => {
                let e = &self.uav[0];
                let i = &self.uav[1];
                let (dx, dy) = (e.x - i.x, e.h - i.h);
                let dist = dx.hypot(dy);
                let speed = ctx.cfg.intercept.speed_ratio * e.speed();
                let vel = if dist > 0.0 {
                    [speed * dx / dist, speed * dy / dist]
                } else {
                    [0.0, 0.0]
                };
                Mover {
                    pos: [e.x, e.h],
                    vel,
                }
            }
        }
    }

    /// Writes a role's 13 raw observations. The target terms are the role's
    /// [`World::role_target`], except for an interceptor whose objective
    /// shows it the evader's target (`defend`).
    pub fn observe_role(&self, ctx: &WorldContext, role: Role, out: &mut [f64]) {
        let seen = if role == Role::Interceptor && ctx.cfg.intercept.objective.sees_evader_target()
        {
            Role::Evader
        } else {
            role
        };
        let target = self.role_target(ctx, seen);
        let opponent = match ctx.scenario {
            Scenario::FlyToPoint => None,
            Scenario::Evade => self.scripted.as_ref().map(|m| Mover {
                pos: [m.x, m.h],
                vel: m.velocity(),
            }),
            Scenario::Intercept => {
                let other = &self.uav[1 - role.index()];
                Some(Mover {
                    pos: [other.x, other.h],
                    vel: [other.vx, other.vy],
                })
            }
        };
        observe(
            &self.uav[role.index()],
            &target,
            opponent.as_ref(),
            &mut out[..OBS_SIZE],
        );
    }

    /// dt_min of one role in the current state, capped at [`DT_MIN_CAP`].
    pub fn dt_min_role(&self, ctx: &WorldContext, role: Role) -> f64 {
        let u = &self.uav[role.index()];
        let t = self.role_target(ctx, role);
        let v = dt_min(
            &vec2(u.x, u.h),
            &vec2(u.vx, u.vy),
            &vec2(t.pos[0], t.pos[1]),
            &vec2(t.vel[0], t.vel[1]),
            &ctx.limits(u.h),
        );
        if v.is_finite() {
            v.min(DT_MIN_CAP)
        } else {
            DT_MIN_CAP
        }
    }

    fn dt_min_all(&self, ctx: &WorldContext) -> [f64; 2] {
        let e = self.dt_min_role(ctx, Role::Evader);
        let i = if ctx.scenario == Scenario::Intercept {
            self.dt_min_role(ctx, Role::Interceptor)
        } else {
            0.0
        };
        [e, i]
    }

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
        let cfg = &ctx.cfg;
        // Two small Copy values: the state to restore if integration blows up.
        let before = (self.uav, self.scripted);
        let dynm = &ctx.dynamics;
        let n = cfg.substeps;
        let h = cfg.control_period / n as f64;
        let two_uavs = ctx.scenario == Scenario::Intercept;
        let local0 = dynm.local_atmosphere(self.uav[0].h);
        // The second expansion costs a log and two exps: only when flown.
        let local1 = if two_uavs {
            dynm.local_atmosphere(self.uav[1].h)
        } else {
            local0
        };
        let r2 = cfg.intercept_radius * cfg.intercept_radius;
        let mut intercepted = false;
        for _ in 0..n {
            let rate = self.scripted.as_ref().map(|m| m.turn_rate(&self.uav[0]));
            dynm.rk4_substep(&mut self.uav[0], actions[0][0], actions[0][1], h, &local0);
            if two_uavs {
                dynm.rk4_substep(&mut self.uav[1], actions[1][0], actions[1][1], h, &local1);
            }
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
            if let Some((mx, mh)) = other {
                let (dx, dy) = (self.uav[0].x - mx, self.uav[0].h - mh);
                if dx * dx + dy * dy < r2 {
                    intercepted = true;
                    break;
                }
            }
        }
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
        let outcome = if let Some(blown) = blown {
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
        };

        let now = self.dt_min_all(ctx);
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
