//! One world: the episode state of one scenario instance, its reset from a
//! seeded generator, its step, rewards and episode ends.

use std::f64::consts::PI;

use nalgebra::Vector2;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::atmosphere;
use crate::bezier::lanes::dt_min_lanes;
use crate::bezier::{dt_min, DtMinLimits};
use crate::config::{AccelBound, SimConfig};
use crate::dynamics::{Dynamics, UavState};
use crate::intercept::Aim;
use crate::interceptor::ScriptedInterceptor;
use crate::observation::{observe_moving, Motion, Mover, OBS_SIZE};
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
    /// `Motion::of(target.vel)`, kept with the target (it does not move in an episode).
    target_motion: Motion,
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
            target_motion: Motion::default(),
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

/// A dt_min as reported: at most [`DT_MIN_CAP`], which also stands for infinity.
#[inline]
fn cap_dt_min(v: f64) -> f64 {
    if v.is_finite() {
        v.min(DT_MIN_CAP)
    } else {
        DT_MIN_CAP
    }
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
        self.target_motion = Motion::of(target.vel);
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
        self.target_motion = Motion::of(self.target.vel);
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
        // The evader's target keeps its velocity, one at rest has none: only
        // a pursuing interceptor's target moves.
        let motion = match (seen, ctx.cfg.intercept.objective.aim()) {
            (Role::Evader, _) => self.target_motion,
            (Role::Interceptor, Aim::TargetAtRest) => Motion::default(),
            (Role::Interceptor, _) => Motion::of(target.vel),
        };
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
        observe_moving(
            &self.uav[role.index()],
            &target,
            motion,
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
        cap_dt_min(v)
    }

    /// [`World::dt_min_role`] of `role` for each world of `w` whose
    /// `active` flag is set (0 for the others), the searches run side by side.
    fn dt_min_lanes(
        ctx: &WorldContext,
        w: &[World; LANES],
        role: Role,
        active: [bool; LANES],
    ) -> [f64; LANES] {
        let states = std::array::from_fn(|l| {
            let u = &w[l].uav[role.index()];
            let t = w[l].role_target(ctx, role);
            [
                vec2(u.x, u.h),
                vec2(u.vx, u.vy),
                vec2(t.pos[0], t.pos[1]),
                vec2(t.vel[0], t.vel[1]),
            ]
        });
        let limits = std::array::from_fn(|l| ctx.limits(w[l].uav[role.index()].h));
        dt_min_lanes(&states, &limits, active).map(cap_dt_min)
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
}

mod step;
pub use step::{LANES, STATE_LIMIT};
