//! One 3-D world: the quadrotor's episode, its reset from the episode's
//! generator, its step, reward and ends, with the 2-D world's settings
//! (spawn ranges, arena, l_stop, penalty, dt_min, terminal bonus, time limit)
//! carried into 3-D: the arena and spawn box extend along y over their x
//! ranges, and every direction drawn in 2-D on the circle is drawn here on
//! the sphere. All three scenarios: 1 (fly_to_point), 2 (evade, against the
//! scripted interceptor in 3-D) and 3 (intercept: a second quadrotor,
//! flown by an agent or the pilot, pursues the evader).

use nalgebra::Vector3;

use crate::atmosphere;
use crate::bezier::{dt_min, DtMinLimits};
use crate::config::{AccelBound, Range, SimConfig, TerminalBonusKind};
use crate::error::ConfigError;
use crate::intercept::Aim;
use crate::spawn::draw;
use crate::types::{Outcome, Role, Scenario};
use crate::world::{episode_rng, StepReport, DT_MIN_CAP, STATE_LIMIT};
use crate::world3d::dynamics::{Dynamics3, Quad3State, RotorCommands};
use crate::world3d::interceptor::ScriptedInterceptor3;
use crate::world3d::observation::{observe3, Mover3};
use crate::world3d::params::{Quad3Params, ROTOR_COUNT};
use crate::world3d::spawn::{draw_start_and_target, on_sphere, spawn_near, spawn_quad};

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
    /// The evader's quadrotor, then the interceptor's (scenario 3 only).
    uav: [Quad3State; 2],
    target: Mover3,
    scripted: Option<ScriptedInterceptor3>,
    prev_dt_min: [f64; 2],
    outcome: Outcome,
    /// Scenario 3: the interceptor's quadrotor flies.
    two_uavs: bool,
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
    /// The evader's quadrotor.
    pub fn uav(&self) -> &Quad3State {
        &self.uav[0]
    }
    /// A role's quadrotor (the interceptor's only in scenario 3).
    pub fn uav_of(&self, role: Role) -> &Quad3State {
        &self.uav[role.index()]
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
    /// The evader's dt_min in the current state.
    pub fn current_dt_min(&self) -> f64 {
        self.prev_dt_min[0]
    }
    /// dt_min of each role in the current state (the interceptor's 0
    /// outside scenario 3).
    pub fn current_dt_min_roles(&self) -> [f64; 2] {
        self.prev_dt_min
    }

    /// Overwrites the evader's state and D (tests and tools that need a
    /// chosen start).
    pub fn set_state(&mut self, ctx: &World3Context, uav: Quad3State, target: Mover3) {
        let interceptor = self.uav[1];
        self.set_states(ctx, [uav, interceptor], target);
    }

    /// Overwrites both quadrotors' states and D.
    pub fn set_states(&mut self, ctx: &World3Context, uav: [Quad3State; 2], target: Mover3) {
        self.uav = uav;
        self.target = target;
        self.two_uavs = ctx.scenario == Scenario::Intercept;
        self.ever_reset = true;
        self.done = false;
        self.outcome = Outcome::Running;
        self.prev_dt_min = self.dt_min_all(ctx);
    }

    /// Starts episode `episode` of series `seed` for world index `index`:
    /// A and D uniform in the spawn box more than 2 `l_stop` apart, v_D's
    /// direction uniform on the sphere, the UAV's initial velocity likewise,
    /// its tilt drawn from `spawn.beta_deg` about a random horizontal axis,
    /// its heading uniform, each body rate from `spawn.omega`. Scenario 2
    /// adds the scripted interceptor in a shell around A; scenario 3 the
    /// interceptor's quadrotor, spawned as the evader's, within
    /// `intercept.spawn_radius` of D and clear of A (the 2-D rules).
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
        let (a, d) = draw_start_and_target(&mut rng, sp, cfg.l_stop);
        let vd = on_sphere(&mut rng) * draw(&mut rng, &sp.target_speed);
        self.target = Mover3 { pos: d, vel: vd };
        self.uav = [spawn_quad(&mut rng, sp, a), Quad3State::default()];
        self.scripted = None;
        self.two_uavs = ctx.scenario == Scenario::Intercept;
        let dt0 = self.dt_min_role(ctx, Role::Evader);
        match ctx.scenario {
            Scenario::FlyToPoint => {}
            Scenario::Evade => {
                let e = &cfg.evade;
                let speed = draw(&mut rng, &e.speed);
                let lateral_accel = draw(&mut rng, &e.lateral_accel);
                let lead = draw(&mut rng, &e.lead);
                let dead_zone = draw(&mut rng, &e.dead_zone_deg).to_radians();
                let heading = on_sphere(&mut rng);
                let radius = (e.spawn_factor * dt0 * speed).max(2.0 * e.min_spawn_distance);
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
            Scenario::Intercept => {
                let min_gap = 2.0 * cfg.intercept_radius;
                let radius = cfg.intercept.spawn_radius.max(2.0 * min_gap);
                let mut m = spawn_near(&mut rng, ctx, d, 0.0, radius);
                if (m - a).norm() <= min_gap {
                    // D drawn next to A: keep the interceptor clear of the evader.
                    m = spawn_near(&mut rng, ctx, a, min_gap, radius + min_gap);
                }
                self.uav[1] = spawn_quad(&mut rng, sp, m);
            }
        }
        let di = if self.two_uavs {
            self.dt_min_role(ctx, Role::Interceptor)
        } else {
            0.0
        };
        self.prev_dt_min = [dt0, di];
        let tl = &cfg.time_limit;
        self.time_limit = (tl.factor * dt0 + tl.margin).min(tl.cap);
    }

    /// The target (position, required velocity) of a role, as in 2-D: the
    /// evader flies to D with v_D; the interceptor to the evader's position
    /// with `speed_ratio` |v_evader| along its line of sight to the evader,
    /// or to D at rest when its objective aims there.
    pub fn role_target(&self, ctx: &World3Context, role: Role) -> Mover3 {
        match role {
            Role::Evader => self.target,
            Role::Interceptor if ctx.cfg.intercept.objective.aim() == Aim::TargetAtRest => Mover3 {
                pos: self.target.pos,
                vel: Vector3::zeros(),
            },
            Role::Interceptor => {
                let (e, i) = (&self.uav[0], &self.uav[1]);
                let los = (e.pos - i.pos).try_normalize(0.0).unwrap_or_default();
                Mover3 {
                    pos: e.pos,
                    vel: los * (ctx.cfg.intercept.speed_ratio * e.vel.norm()),
                }
            }
        }
    }

    /// The evader's dt_min to D with v_D in the current state, capped at [`DT_MIN_CAP`].
    pub fn dt_min(&self, ctx: &World3Context) -> f64 {
        self.dt_min_role(ctx, Role::Evader)
    }

    /// A role's dt_min to its [`World3::role_target`], capped at [`DT_MIN_CAP`].
    pub fn dt_min_role(&self, ctx: &World3Context, role: Role) -> f64 {
        let u = &self.uav[role.index()];
        let t = self.role_target(ctx, role);
        let v = dt_min(&u.pos, &u.vel, &t.pos, &t.vel, &ctx.limits(u.pos.z));
        if v.is_finite() {
            v.min(DT_MIN_CAP)
        } else {
            DT_MIN_CAP
        }
    }

    fn dt_min_all(&self, ctx: &World3Context) -> [f64; 2] {
        let e = self.dt_min_role(ctx, Role::Evader);
        let i = if ctx.scenario == Scenario::Intercept {
            self.dt_min_role(ctx, Role::Interceptor)
        } else {
            0.0
        };
        [e, i]
    }

    /// Writes the evader's 27 raw observations (the opponent's terms: the
    /// scripted interceptor's in scenario 2, the interceptor's in scenario 3).
    pub fn observe(&self, out: &mut [f64]) {
        let opponent = match &self.scripted {
            Some(m) => Some(Mover3 {
                pos: m.pos,
                vel: m.velocity(),
            }),
            None if self.two_uavs => Some(self.mover(Role::Interceptor)),
            None => None,
        };
        observe3(&self.uav[0], &self.target, opponent.as_ref(), out);
    }

    /// Writes a role's 27 raw observations: its target terms are its
    /// [`World3::role_target`] (D and v_D for an interceptor whose objective
    /// shows it the evader's target), its opponent terms the other UAV's.
    pub fn observe_role(&self, ctx: &World3Context, role: Role, out: &mut [f64]) {
        if role == Role::Evader {
            return self.observe(out);
        }
        let seen = if ctx.cfg.intercept.objective.sees_evader_target() {
            Role::Evader
        } else {
            role
        };
        let target = self.role_target(ctx, seen);
        let opponent = self.mover(Role::Evader);
        observe3(&self.uav[1], &target, Some(&opponent), out);
    }

    fn mover(&self, role: Role) -> Mover3 {
        let u = &self.uav[role.index()];
        Mover3 {
            pos: u.pos,
            vel: u.vel,
        }
    }

    /// Advances one control period under the evader's rotor commands `a`
    /// (the interceptor's rotors, in scenario 3, at 0: use
    /// [`World3::step_roles`] there), reporting the evader's reward.
    pub fn step(&mut self, ctx: &World3Context, a: &RotorCommands) -> StepReport3 {
        let rep = self.step_roles(ctx, &[*a, [0.0; ROTOR_COUNT]]);
        StepReport3 {
            reward: rep.reward[0],
            dt_min: rep.dt_min[0],
            outcome: rep.outcome,
        }
    }

    /// Advances one control period under each role's rotor commands (in
    /// [0, 1], a running episode: the caller checks both; the interceptor's
    /// are ignored outside scenario 3). Ends as the 2-D world does: a state
    /// that blows up is restored and ends out of bounds; then interception,
    /// leaving the arena or |omega| above `omega_limit` (the evader before
    /// the interceptor), arrival within `l_stop`, the time limit, in that
    /// order. Each reward is the drop in its role's dt_min; the evader gains
    /// the terminal bonus on arrival; a crash costs its role `penalty`, and
    /// an interception moves `penalty` from the evader to the interceptor.
    pub fn step_roles(&mut self, ctx: &World3Context, a: &[RotorCommands; 2]) -> StepReport {
        let cfg = &ctx.cfg;
        let before = (self.uav, self.scripted);
        let n = cfg.substeps;
        let h = cfg.control_period / n as f64;
        let two = self.two_uavs;
        let local0 = ctx.dynamics.local_atmosphere(self.uav[0].pos.z);
        let local1 = if two {
            ctx.dynamics.local_atmosphere(self.uav[1].pos.z)
        } else {
            local0
        };
        let r2 = cfg.intercept_radius * cfg.intercept_radius;
        let mut intercepted = false;
        for _ in 0..n {
            // The interceptor steers on the UAV's state at the sub-step's start, as in 2-D.
            let turn = self.scripted.as_ref().map(|m| m.turn(&self.uav[0]));
            ctx.dynamics
                .rk4_substep(&mut self.uav[0], &a[0], h, &local0);
            if two {
                ctx.dynamics
                    .rk4_substep(&mut self.uav[1], &a[1], h, &local1);
            }
            if let (Some(m), Some((rate, towards))) = (self.scripted.as_mut(), turn) {
                m.advance(rate, &towards, h);
            }
            let other = match (&self.scripted, two) {
                (Some(m), _) => Some(m.pos),
                (None, true) => Some(self.uav[1].pos),
                _ => None,
            };
            if other.is_some_and(|p| (self.uav[0].pos - p).norm_squared() < r2) {
                intercepted = true;
                break;
            }
        }
        self.time += cfg.control_period;
        self.steps += 1;
        let wild = |v: f64| v.is_nan() || v.abs() > STATE_LIMIT;
        let blown_up = |u: &Quad3State| u.to_array().iter().any(|&v| wild(v));
        let blown = if blown_up(&self.uav[0]) {
            Some(Outcome::EvaderOutOfBounds)
        } else if (two && blown_up(&self.uav[1]))
            || self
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
        let spinning = |u: &Quad3State| u.rates.norm() > cfg.omega_limit;
        let (e, i) = (&self.uav[0], &self.uav[1]);
        let outcome = if let Some(blown) = blown {
            blown
        } else if intercepted {
            Outcome::Intercepted
        } else if !ctx.inside(&e.pos) {
            Outcome::EvaderOutOfBounds
        } else if spinning(e) {
            Outcome::EvaderSpin
        } else if two && !ctx.inside(&i.pos) {
            Outcome::InterceptorOutOfBounds
        } else if two && spinning(i) {
            Outcome::InterceptorSpin
        } else if (e.pos - self.target.pos).norm_squared() < cfg.l_stop * cfg.l_stop {
            Outcome::Reached
        } else if self.time >= self.time_limit - 1e-9 {
            Outcome::TimeLimit
        } else {
            Outcome::Running
        };
        let now = self.dt_min_all(ctx);
        let mut reward = [self.prev_dt_min[0] - now[0], 0.0];
        if two {
            reward[1] = self.prev_dt_min[1] - now[1];
        }
        match outcome {
            Outcome::Reached => {
                reward[0] += self.terminal_bonus(ctx, now[0]);
                if two {
                    reward[1] -= cfg.intercept.arrival_penalty();
                }
            }
            Outcome::Intercepted => {
                reward[0] -= cfg.penalty;
                if two {
                    reward[1] += cfg.penalty;
                }
            }
            Outcome::EvaderOutOfBounds | Outcome::EvaderSpin => reward[0] -= cfg.penalty,
            Outcome::InterceptorOutOfBounds | Outcome::InterceptorSpin => {
                reward[1] -= if two { cfg.penalty } else { 0.0 }
            }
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

    /// The bonus paid on reaching D with dt_min `dt_n` left: the 2-D
    /// world's, with 3-D velocities.
    pub fn terminal_bonus(&self, ctx: &World3Context, dt_n: f64) -> f64 {
        let b = &ctx.cfg.terminal_bonus;
        let (ve, vd) = (self.uav[0].vel, self.target.vel);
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
