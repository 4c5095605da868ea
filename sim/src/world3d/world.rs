//! One 3-D world: the quadrotor's episode, its reset from the episode's
//! generator, its step, reward and ends, with the 2-D world's settings
//! (spawn ranges, arena, l_stop, penalty, dt_min, terminal bonus, time limit)
//! carried into 3-D: the arena and spawn box extend along y over their x
//! ranges, and every direction drawn in 2-D on the circle is drawn here on
//! the sphere. Scenarios 1 (fly_to_point) and 2 (evade, against the
//! scripted interceptor in 3-D) so far.

use std::f64::consts::PI;

use nalgebra::{Unit, UnitQuaternion, Vector3};
use rand::Rng;
use rand_chacha::ChaCha8Rng;

use crate::atmosphere;
use crate::bezier::{dt_min, DtMinLimits};
use crate::config::{AccelBound, Range, SimConfig, TerminalBonusKind};
use crate::error::ConfigError;
use crate::spawn::{draw, MAX_SPAWN_DRAWS};
use crate::types::{Outcome, Scenario};
use crate::world::{episode_rng, DT_MIN_CAP, STATE_LIMIT};
use crate::world3d::dynamics::{Dynamics3, Quad3State, RotorCommands};
use crate::world3d::interceptor::ScriptedInterceptor3;
use crate::world3d::observation::{observe3, Mover3};
use crate::world3d::params::{Quad3Params, ROTOR_COUNT};

/// Per-world constants shared by the worlds of a batch.
#[derive(Clone, Debug)]
pub struct World3Context {
    /// The settings shared with 2-D (see the module's doc for how they carry over).
    pub cfg: SimConfig,
    /// The quadrotor.
    pub quad: Quad3Params,
    /// The scenario.
    pub scenario: Scenario,
    /// Equations of motion.
    pub dynamics: Dynamics3,
}

impl World3Context {
    /// Context for `scenario` under `cfg` and `quad`, both validated here.
    pub fn new(cfg: SimConfig, quad: Quad3Params, scenario: Scenario) -> Result<Self, ConfigError> {
        cfg.validate()?;
        quad.validate("uav3")?;
        if scenario == Scenario::Intercept {
            return Err(ConfigError::new(
                "scenario",
                format!("the 3-D world has fly_to_point and evade only so far, not {scenario}"),
            ));
        }
        let dynamics = Dynamics3::new(&quad, &cfg.atmosphere);
        Ok(Self {
            cfg,
            quad,
            scenario,
            dynamics,
        })
    }

    /// The dt_min bounds for a UAV at height `h`; the thrust bound is the
    /// four rotors' full thrust there.
    #[inline]
    pub fn limits(&self, h: f64) -> DtMinLimits {
        let p = &self.cfg.dt_min;
        let a_max = match p.bound {
            AccelBound::Acceleration => p.a_max,
            AccelBound::Thrust => {
                ROTOR_COUNT as f64
                    * self.quad.max_thrust_sea_level
                    * atmosphere::thrust_ratio(&self.cfg.atmosphere, h)
                    / self.quad.mass
            }
        };
        DtMinLimits {
            v_max: p.v_max,
            bound: p.bound,
            a_max,
            gravity: self.cfg.atmosphere.gravity,
        }
    }

    /// True when `p` lies in the arena: x and y over `arena.x`, H over `arena.h`.
    #[inline]
    pub fn inside(&self, p: &Vector3<f64>) -> bool {
        let a = &self.cfg.arena;
        within(&a.x, p.x) && within(&a.x, p.y) && within(&a.h, p.z)
    }
}

#[inline]
fn within(r: &Range, v: f64) -> bool {
    v >= r.min && v <= r.max
}

/// What one 3-D world step produced.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StepReport3 {
    /// The UAV's reward.
    pub reward: f64,
    /// Its dt_min in the new state.
    pub dt_min: f64,
    /// Why the episode ended, or running.
    pub outcome: Outcome,
}

/// One 3-D scenario instance.
#[derive(Clone, Debug, Default)]
pub struct World3 {
    seed: u64,
    episode: u64,
    ever_reset: bool,
    done: bool,
    time: f64,
    steps: u32,
    time_limit: f64,
    uav: Quad3State,
    target: Mover3,
    scripted: Option<ScriptedInterceptor3>,
    prev_dt_min: f64,
    outcome: Outcome,
}

/// A point uniform in the shell [r_min, r_max] around `centre`, inside the
/// arena (rejection; after 64 misses, r_min, at least 1 m, from the centre
/// towards the arena's middle): the 2-D spawn rule of the interceptor in 3-D.
fn spawn_near(
    rng: &mut ChaCha8Rng,
    ctx: &World3Context,
    centre: Vector3<f64>,
    r_min: f64,
    r_max: f64,
) -> Vector3<f64> {
    let ar = &ctx.cfg.arena;
    let diag = (2.0 * ar.x.width() * ar.x.width() + ar.h.width() * ar.h.width()).sqrt();
    let r_max = r_max.min(2.0 * diag).max(r_min);
    let (lo, hi) = (r_min.powi(3), r_max.powi(3));
    for _ in 0..64 {
        let u: f64 = rng.random_range(0.0..=1.0);
        let r = (lo + u * (hi - lo)).cbrt();
        let p = centre + on_sphere(rng) * r;
        if ctx.inside(&p) {
            return p;
        }
    }
    let mid = Vector3::new(
        0.5 * (ar.x.min + ar.x.max),
        0.5 * (ar.x.min + ar.x.max),
        0.5 * (ar.h.min + ar.h.max),
    );
    let dir = (mid - centre).try_normalize(0.0).unwrap_or_else(Vector3::z);
    let half = 0.5 * ar.x.width().min(ar.h.width());
    let p = centre + dir * r_min.max(1.0).min(half);
    Vector3::new(
        p.x.clamp(ar.x.min, ar.x.max),
        p.y.clamp(ar.x.min, ar.x.max),
        p.z.clamp(ar.h.min, ar.h.max),
    )
}

/// A unit vector uniform on the sphere.
fn on_sphere(rng: &mut ChaCha8Rng) -> Vector3<f64> {
    let z: f64 = rng.random_range(-1.0..=1.0);
    let phi = rng.random_range(-PI..=PI);
    let r = (1.0 - z * z).max(0.0).sqrt();
    Vector3::new(r * phi.cos(), r * phi.sin(), z)
}

impl World3 {
    /// Seed of the current episode series.
    pub fn seed(&self) -> u64 {
        self.seed
    }
    /// True once the world has been reset at least once.
    pub fn ever_reset(&self) -> bool {
        self.ever_reset
    }
    /// Index of the current episode in its series.
    pub fn episode(&self) -> u64 {
        self.episode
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
    /// The quadrotor's state.
    pub fn uav(&self) -> &Quad3State {
        &self.uav
    }
    /// The target point D and its required velocity v_D.
    pub fn target(&self) -> &Mover3 {
        &self.target
    }
    /// The scripted interceptor (scenario 2).
    pub fn scripted(&self) -> Option<&ScriptedInterceptor3> {
        self.scripted.as_ref()
    }
    /// How the last episode ended (or `Running`).
    pub fn outcome(&self) -> Outcome {
        self.outcome
    }
    /// dt_min in the current state.
    pub fn current_dt_min(&self) -> f64 {
        self.prev_dt_min
    }

    /// Overwrites the state (tests and tools that need a chosen start).
    pub fn set_state(&mut self, ctx: &World3Context, uav: Quad3State, target: Mover3) {
        self.uav = uav;
        self.target = target;
        self.ever_reset = true;
        self.done = false;
        self.outcome = Outcome::Running;
        self.prev_dt_min = self.dt_min(ctx);
    }

    /// Starts episode `episode` of series `seed` for world index `index`:
    /// A and D uniform in the spawn box more than 2 `l_stop` apart, v_D's
    /// direction uniform on the sphere, the UAV's initial velocity likewise,
    /// its tilt drawn from `spawn.beta_deg` about a random horizontal axis,
    /// its heading uniform, each body rate from `spawn.omega`.
    pub fn reset(&mut self, ctx: &World3Context, seed: u64, index: u64, episode: u64) {
        let cfg = &ctx.cfg;
        let sp = &cfg.spawn;
        let mut rng = episode_rng(seed, index, episode);
        self.seed = seed;
        self.episode = episode;
        self.ever_reset = true;
        self.done = false;
        self.time = 0.0;
        self.steps = 0;
        self.outcome = Outcome::Running;
        let point = |rng: &mut ChaCha8Rng| {
            Vector3::new(draw(rng, &sp.x), draw(rng, &sp.x), draw(rng, &sp.h))
        };
        let (mut a, mut d) = (point(&mut rng), point(&mut rng));
        let mut draws = 1;
        while (a - d).norm() <= 2.0 * cfg.l_stop && draws < MAX_SPAWN_DRAWS {
            (a, d) = (point(&mut rng), point(&mut rng));
            draws += 1;
        }
        if (a - d).norm() <= 2.0 * cfg.l_stop {
            // The box corner farthest from A, at least half the box's
            // diagonal away (validation keeps that above 2 l_stop in 2-D,
            // and the 3-D diagonal is longer).
            let far = |v: f64, r: &Range| if v - r.min >= r.max - v { r.min } else { r.max };
            d = Vector3::new(far(a.x, &sp.x), far(a.y, &sp.x), far(a.z, &sp.h));
        }
        let vd = on_sphere(&mut rng) * draw(&mut rng, &sp.target_speed);
        self.target = Mover3 { pos: d, vel: vd };
        let vel = on_sphere(&mut rng) * draw(&mut rng, &sp.speed);
        let tilt_axis = rng.random_range(-PI..=PI);
        let tilt = draw(&mut rng, &sp.beta_deg).to_radians();
        let heading = rng.random_range(-PI..=PI);
        let axis = Unit::new_unchecked(Vector3::new(tilt_axis.cos(), tilt_axis.sin(), 0.0));
        let attitude = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), heading)
            * UnitQuaternion::from_axis_angle(&axis, tilt);
        let rates = Vector3::from_fn(|_, _| draw(&mut rng, &sp.omega));
        self.uav = Quad3State {
            pos: a,
            vel,
            attitude,
            rates,
        };
        self.prev_dt_min = self.dt_min(ctx);
        self.scripted = None;
        if ctx.scenario == Scenario::Evade {
            let e = &cfg.evade;
            let speed = draw(&mut rng, &e.speed);
            let lateral_accel = draw(&mut rng, &e.lateral_accel);
            let lead = draw(&mut rng, &e.lead);
            let dead_zone = draw(&mut rng, &e.dead_zone_deg).to_radians();
            let heading = on_sphere(&mut rng);
            let radius =
                (e.spawn_factor * self.prev_dt_min * speed).max(2.0 * e.min_spawn_distance);
            let pos = spawn_near(&mut rng, ctx, a, e.min_spawn_distance, radius);
            self.scripted = Some(ScriptedInterceptor3 {
                pos,
                heading,
                speed,
                lateral_accel,
                lead,
                dead_zone,
                guidance: e.guidance,
                pn_gain: e.pn_gain,
            });
        }
        let tl = &cfg.time_limit;
        self.time_limit = (tl.factor * self.prev_dt_min + tl.margin).min(tl.cap);
    }

    /// dt_min of the UAV to D with v_D in the current state, capped at [`DT_MIN_CAP`].
    pub fn dt_min(&self, ctx: &World3Context) -> f64 {
        let u = &self.uav;
        let v = dt_min(
            &u.pos,
            &u.vel,
            &self.target.pos,
            &self.target.vel,
            &ctx.limits(u.pos.z),
        );
        if v.is_finite() {
            v.min(DT_MIN_CAP)
        } else {
            DT_MIN_CAP
        }
    }

    /// Writes the 27 raw observations (the opponent's terms: the scripted
    /// interceptor's, in scenario 2).
    pub fn observe(&self, out: &mut [f64]) {
        let opponent = self.scripted.as_ref().map(|m| Mover3 {
            pos: m.pos,
            vel: m.velocity(),
        });
        observe3(&self.uav, &self.target, opponent.as_ref(), out);
    }

    /// Advances one control period under rotor commands `a` (in [0, 1], a
    /// running episode: the caller checks both). Ends as the 2-D world does:
    /// a state that blows up is restored and ends out of bounds; then leaving
    /// the arena, |omega| above `omega_limit`, arrival within `l_stop`, the
    /// time limit, in that order. The reward is the drop in dt_min, plus the
    /// terminal bonus on arrival, minus `penalty` on a crash.
    pub fn step(&mut self, ctx: &World3Context, a: &RotorCommands) -> StepReport3 {
        let cfg = &ctx.cfg;
        let before = (self.uav, self.scripted);
        let n = cfg.substeps;
        let h = cfg.control_period / n as f64;
        let local = ctx.dynamics.local_atmosphere(self.uav.pos.z);
        let r2 = cfg.intercept_radius * cfg.intercept_radius;
        let mut intercepted = false;
        for _ in 0..n {
            // The interceptor steers on the UAV's state at the sub-step's start, as in 2-D.
            let turn = self.scripted.as_ref().map(|m| m.turn(&self.uav));
            ctx.dynamics.rk4_substep(&mut self.uav, a, h, &local);
            if let (Some(m), Some((rate, towards))) = (self.scripted.as_mut(), turn) {
                m.advance(rate, &towards, h);
                if (self.uav.pos - m.pos).norm_squared() < r2 {
                    intercepted = true;
                    break;
                }
            }
        }
        self.time += cfg.control_period;
        self.steps += 1;
        let wild = |v: f64| v.is_nan() || v.abs() > STATE_LIMIT;
        let blown = if self.uav.to_array().iter().any(|&v| wild(v)) {
            Some(Outcome::EvaderOutOfBounds)
        } else if self
            .scripted
            .as_ref()
            .is_some_and(|m| m.pos.iter().chain(m.heading.iter()).any(|&v| wild(v)))
        {
            Some(Outcome::InterceptorOutOfBounds)
        } else {
            None
        };
        if blown.is_some() {
            (self.uav, self.scripted) = before;
        }
        let e = &self.uav;
        let outcome = if let Some(blown) = blown {
            blown
        } else if intercepted {
            Outcome::Intercepted
        } else if !ctx.inside(&e.pos) {
            Outcome::EvaderOutOfBounds
        } else if e.rates.norm() > cfg.omega_limit {
            Outcome::EvaderSpin
        } else if (e.pos - self.target.pos).norm_squared() < cfg.l_stop * cfg.l_stop {
            Outcome::Reached
        } else if self.time >= self.time_limit - 1e-9 {
            Outcome::TimeLimit
        } else {
            Outcome::Running
        };
        let now = self.dt_min(ctx);
        let mut reward = self.prev_dt_min - now;
        match outcome {
            Outcome::Reached => reward += self.terminal_bonus(ctx, now),
            Outcome::EvaderOutOfBounds | Outcome::EvaderSpin | Outcome::Intercepted => {
                reward -= cfg.penalty
            }
            _ => {}
        }
        self.prev_dt_min = now;
        self.outcome = outcome;
        self.done = outcome.is_done();
        StepReport3 {
            reward,
            dt_min: now,
            outcome,
        }
    }

    /// The bonus paid on reaching D with dt_min `dt_n` left: the 2-D
    /// world's, with 3-D velocities.
    pub fn terminal_bonus(&self, ctx: &World3Context, dt_n: f64) -> f64 {
        let b = &ctx.cfg.terminal_bonus;
        let (ve, vd) = (self.uav.vel, self.target.vel);
        match b.kind {
            TerminalBonusKind::Paper => {
                let mean = (vd + ve).norm().max(b.speed_floor);
                let ratio = (2.0 * ctx.cfg.l_stop / mean) / dt_n.max(b.dt_min_floor);
                b.scale * ratio.min(b.ratio_cap)
            }
            TerminalBonusKind::VelocityMatch => b.scale * (-(vd - ve).norm() / b.speed_scale).exp(),
            TerminalBonusKind::None => 0.0,
        }
    }
}
