//! N independent worlds of one scenario stepped from flat arrays.
//!
//! Layout: every per-role array is row-major over worlds (`N x 13`
//! observations and `N x 2` actions in 2-D, `N x 27` and `N x 4` in 3-D, `N`
//! rewards); per-world arrays are shared by
//! the roles (episodes of both roles start and end together). The batch owns
//! its output buffers and rewrites them in place, so a caller (the server)
//! copies each result exactly once, into its reply.

use crate::config::SimConfig;
use crate::error::SimError;
use crate::observation::{ObservationSpec, ACTION_NAMES};
use crate::pilot::Pilot;
use crate::types::{AutoresetMode, ObservationScaling, Outcome, Role, Scenario};
use crate::world::{World, WorldContext};
use crate::world3d::observation::{spec3, ACTION3_NAMES};
use crate::world3d::{Pilot3, Quad3Params, World3, World3Context};

pub mod cost;
mod drive;
mod kernel;
pub mod model;
mod options;
mod states;

pub use cost::TickCost;
pub use options::{BatchOptions, MAX_ACTION_REPEAT, MAX_WORLDS};
pub use states::{WORLD_STATE_NAMES, WORLD_STATE_SIZE};

use drive::{reset_worlds, run, Flags, ResetOut, Shared};
use model::Model;

/// Per-role output buffers.
#[derive(Clone, Debug, Default)]
struct RoleBuffers {
    obs: Vec<f64>,
    reward: Vec<f64>,
    dt_min: Vec<f64>,
    final_obs: Vec<f64>,
    final_dt_min: Vec<f64>,
    actions: Vec<f64>,
}

impl RoleBuffers {
    fn new(n: usize, obs_size: usize, action_size: usize) -> Self {
        Self {
            obs: vec![0.0; n * obs_size],
            reward: vec![0.0; n],
            dt_min: vec![0.0; n],
            final_obs: vec![0.0; n * obs_size],
            final_dt_min: vec![0.0; n],
            actions: vec![0.0; n * action_size],
        }
    }
}

/// The worlds of a batch, with their context and pilot, in 2-D or 3-D.
// A batch holds exactly one, so the variants' sizes do not matter.
#[allow(clippy::large_enum_variant)]
#[derive(Clone, Debug)]
enum Engine {
    Planar {
        ctx: WorldContext,
        pilot: Pilot,
        worlds: Vec<World>,
    },
    Spatial {
        ctx: World3Context,
        pilot: Pilot3,
        worlds: Vec<World3>,
    },
}

/// N worlds of one scenario.
#[derive(Clone, Debug)]
pub struct Batch {
    engine: Engine,
    opts: BatchOptions,
    spec: ObservationSpec,
    roles: &'static [Role],
    agent: [bool; 2],
    agent_roles: Vec<Role>,
    obs_size: usize,
    action_size: usize,
    buf: [RoleBuffers; 2],
    terminated: Vec<bool>,
    truncated: Vec<bool>,
    outcome: Vec<Outcome>,
    reset_flag: Vec<bool>,
    episode_steps: Vec<u32>,
}

impl Batch {
    /// Builds a batch; every world awaits its first reset.
    pub fn new(cfg: SimConfig, opts: BatchOptions) -> Result<Self, SimError> {
        cfg.validate()?;
        if opts.num_worlds == 0 || opts.num_worlds > MAX_WORLDS {
            return Err(SimError::InvalidArgument {
                field: "num_worlds",
                reason: format!("must be within 1..={MAX_WORLDS}, got {}", opts.num_worlds),
            });
        }
        if opts
            .first_world_index
            .checked_add(opts.num_worlds as u64)
            .is_none()
        {
            return Err(SimError::InvalidArgument {
                field: "first_world_index",
                reason: format!("{} + num_worlds overflows", opts.first_world_index),
            });
        }
        if !(1..=MAX_ACTION_REPEAT).contains(&opts.action_repeat) {
            return Err(SimError::InvalidArgument {
                field: "action_repeat",
                reason: format!(
                    "must be within 1..={MAX_ACTION_REPEAT}, got {}",
                    opts.action_repeat
                ),
            });
        }
        let roles = opts.scenario.roles();
        let mut agent = [false; 2];
        if opts.agent_roles.is_empty() {
            for r in roles {
                agent[r.index()] = true;
            }
        } else {
            for r in &opts.agent_roles {
                if !roles.contains(r) {
                    return Err(SimError::NotAnAgentRole { role: *r });
                }
                if agent[r.index()] {
                    return Err(SimError::InvalidArgument {
                        field: "agent_roles",
                        reason: format!("role {r} listed twice"),
                    });
                }
                agent[r.index()] = true;
            }
        }
        let n = opts.num_worlds;
        let (engine, spec, obs_size, action_size) = match opts.dimensions {
            2 => {
                let spec = ObservationSpec::new(&cfg, opts.scaling);
                let pilot = Pilot::new(&cfg);
                let ctx = WorldContext::new(cfg, opts.scenario);
                let worlds = vec![World::default(); n];
                (
                    Engine::Planar { ctx, pilot, worlds },
                    spec,
                    World::OBS_SIZE,
                    World::ACTION_SIZE,
                )
            }
            3 => {
                let quad = Quad3Params::matching(&cfg.uav);
                let spec = spec3(&cfg, &quad, opts.scaling);
                let pilot = Pilot3::new(&cfg, &quad);
                let ctx = World3Context::new(cfg, quad, opts.scenario)?;
                let worlds = vec![World3::default(); n];
                (
                    Engine::Spatial { ctx, pilot, worlds },
                    spec,
                    World3::OBS_SIZE,
                    World3::ACTION_SIZE,
                )
            }
            d => {
                return Err(SimError::InvalidArgument {
                    field: "dimensions",
                    reason: format!("must be 2 or 3, got {d}"),
                })
            }
        };
        let buf1 = if roles.len() > 1 {
            RoleBuffers::new(n, obs_size, action_size)
        } else {
            RoleBuffers::default()
        };
        let agent_roles = roles.iter().copied().filter(|r| agent[r.index()]).collect();
        Ok(Self {
            engine,
            spec,
            roles,
            agent,
            agent_roles,
            obs_size,
            action_size,
            buf: [RoleBuffers::new(n, obs_size, action_size), buf1],
            terminated: vec![false; n],
            truncated: vec![false; n],
            outcome: vec![Outcome::Running; n],
            reset_flag: vec![false; n],
            episode_steps: vec![0; n],
            opts,
        })
    }

    /// What one step of this batch costs ([`TickCost`]).
    pub fn step_cost(&self) -> TickCost {
        TickCost::step(
            self.opts.scenario,
            self.opts.dimensions,
            self.num_worlds(),
            self.config().substeps,
            self.opts.action_repeat,
        )
    }

    /// What resetting `worlds` of this batch's worlds costs.
    pub fn reset_cost(&self, worlds: usize) -> TickCost {
        TickCost::reset(self.opts.scenario, self.opts.dimensions, worlds)
    }

    /// Number of worlds N.
    pub fn num_worlds(&self) -> usize {
        self.terminated.len()
    }
    /// 2 or 3.
    pub fn dimensions(&self) -> u32 {
        self.opts.dimensions
    }
    /// Observations per role and world: 13 in 2-D, 27 in 3-D.
    pub fn observation_size(&self) -> usize {
        self.obs_size
    }
    /// Actions per role and world: 2 in 2-D, 4 in 3-D.
    pub fn action_size(&self) -> usize {
        self.action_size
    }
    /// Names of the actions, in order.
    pub fn action_names(&self) -> &'static [&'static str] {
        match self.engine {
            Engine::Planar { .. } => &ACTION_NAMES,
            Engine::Spatial { .. } => &ACTION3_NAMES,
        }
    }
    /// The scenario.
    pub fn scenario(&self) -> Scenario {
        self.opts.scenario
    }
    /// The options the batch was built with.
    pub fn options(&self) -> &BatchOptions {
        &self.opts
    }
    /// The settings.
    pub fn config(&self) -> &SimConfig {
        match &self.engine {
            Engine::Planar { ctx, .. } => &ctx.cfg,
            Engine::Spatial { ctx, .. } => &ctx.cfg,
        }
    }
    /// The 2-D world context (settings, scenario, dynamics); `None` in 3-D.
    pub fn context(&self) -> Option<&WorldContext> {
        match &self.engine {
            Engine::Planar { ctx, .. } => Some(ctx),
            Engine::Spatial { .. } => None,
        }
    }
    /// The 3-D world context; `None` in 2-D.
    pub fn context3(&self) -> Option<&World3Context> {
        match &self.engine {
            Engine::Spatial { ctx, .. } => Some(ctx),
            Engine::Planar { .. } => None,
        }
    }
    /// Every role of the scenario, evader first.
    pub fn roles(&self) -> &'static [Role] {
        self.roles
    }
    /// The roles whose actions `step` takes, in the order it takes them.
    pub fn agent_roles(&self) -> Vec<Role> {
        self.roles
            .iter()
            .copied()
            .filter(|r| self.agent[r.index()])
            .collect()
    }
    /// Whether an agent (not the pilot) controls `role`.
    pub fn is_agent_role(&self, role: Role) -> bool {
        self.roles.contains(&role) && self.agent[role.index()]
    }
    /// Names, bounds and scales of the observations (as reported).
    pub fn observation_spec(&self) -> &ObservationSpec {
        &self.spec
    }
    /// 2-D world `i` (read-only); `None` in 3-D or past the end.
    pub fn world(&self, i: usize) -> Option<&World> {
        match &self.engine {
            Engine::Planar { worlds, .. } => worlds.get(i),
            Engine::Spatial { .. } => None,
        }
    }
    /// 3-D world `i` (read-only); `None` in 2-D or past the end.
    pub fn world3(&self, i: usize) -> Option<&World3> {
        match &self.engine {
            Engine::Spatial { worlds, .. } => worlds.get(i),
            Engine::Planar { .. } => None,
        }
    }

    fn role_buf(&self, role: Role) -> &RoleBuffers {
        &self.buf[role.index()]
    }
    /// Observations of `role`, N x [`Batch::observation_size`].
    pub fn observations(&self, role: Role) -> &[f64] {
        &self.role_buf(role).obs
    }
    /// Rewards of `role` for the last step, N.
    pub fn rewards(&self, role: Role) -> &[f64] {
        &self.role_buf(role).reward
    }
    /// dt_min of `role` in the current state, N.
    pub fn dt_min(&self, role: Role) -> &[f64] {
        &self.role_buf(role).dt_min
    }
    /// Same-step autoreset: final observations of worlds that ended in the last step.
    pub fn final_observations(&self, role: Role) -> &[f64] {
        &self.role_buf(role).final_obs
    }
    /// Same-step autoreset: dt_min in those final states.
    pub fn final_dt_min(&self, role: Role) -> &[f64] {
        &self.role_buf(role).final_dt_min
    }
    /// Terminated flags of the last step, N.
    pub fn terminated(&self) -> &[bool] {
        &self.terminated
    }
    /// Truncated flags of the last step, N.
    pub fn truncated(&self) -> &[bool] {
        &self.truncated
    }
    /// Outcomes of the last step, N.
    pub fn outcomes(&self) -> &[Outcome] {
        &self.outcome
    }
    /// Worlds the last step or reset started afresh, N.
    pub fn reset_flags(&self) -> &[bool] {
        &self.reset_flag
    }
    /// Steps taken in each world's current episode, N.
    pub fn episode_steps(&self) -> &[u32] {
        &self.episode_steps
    }

    /// Checks one role's action array without changing anything.
    pub fn validate_actions(&self, actions: &[f64]) -> Result<(), SimError> {
        let expected = self.num_worlds() * self.action_size;
        if actions.len() != expected {
            return Err(SimError::WrongLength {
                field: "actions",
                expected,
                got: actions.len(),
            });
        }
        for (index, &value) in actions.iter().enumerate() {
            if !value.is_finite() {
                return Err(SimError::NonFiniteAction {
                    field: "actions",
                    index,
                    value,
                });
            }
            if !(0.0..=1.0).contains(&value) {
                return Err(SimError::ActionOutOfRange {
                    field: "actions",
                    index,
                    value,
                });
            }
        }
        Ok(())
    }

    /// Checks that a step would be accepted (every world reset, none ended
    /// with autoreset disabled) without changing anything.
    pub fn check_steppable(&self) -> Result<(), SimError> {
        match &self.engine {
            Engine::Planar { worlds, .. } => self.check_worlds(worlds),
            Engine::Spatial { worlds, .. } => self.check_worlds(worlds),
        }
    }

    fn check_worlds<M: Model>(&self, worlds: &[M]) -> Result<(), SimError> {
        for (world, w) in worlds.iter().enumerate() {
            if !w.ever_reset() {
                return Err(SimError::NeedsReset {
                    world,
                    why: "it was never reset",
                });
            }
            if w.is_done() && self.opts.autoreset == AutoresetMode::Disabled {
                return Err(SimError::NeedsReset {
                    world,
                    why: "its episode ended and autoreset is disabled",
                });
            }
        }
        Ok(())
    }

    /// Resets the worlds in `mask` (all when `None`). With `seed`, their
    /// series restart at episode 0 of that seed; otherwise each moves on to
    /// its next episode (the first reset of a world is episode 0).
    pub fn reset(&mut self, mask: Option<&[bool]>, seed: Option<u64>) -> Result<(), SimError> {
        let n = self.num_worlds();
        if let Some(m) = mask {
            if m.len() != n {
                return Err(SimError::WrongLength {
                    field: "mask",
                    expected: n,
                    got: m.len(),
                });
            }
        }
        let Batch {
            engine,
            opts,
            spec,
            roles,
            buf,
            terminated,
            truncated,
            outcome,
            reset_flag,
            episode_steps,
            obs_size,
            ..
        } = self;
        let flags = Flags {
            terminated,
            truncated,
            outcome,
            reset: reset_flag,
            steps: episode_steps,
        };
        let scale = (opts.scaling == ObservationScaling::Normalized).then_some(&spec.scale[..]);
        let out = ResetOut {
            opts,
            scale,
            roles,
            obs_size: *obs_size,
            buf,
            flags,
        };
        match engine {
            Engine::Planar { ctx, worlds, .. } => reset_worlds(ctx, worlds, mask, seed, out),
            Engine::Spatial { ctx, worlds, .. } => reset_worlds(ctx, worlds, mask, seed, out),
        }
        Ok(())
    }

    /// Steps every world once (one step holds the actions for
    /// [`BatchOptions::action_repeat`] control periods). `actions[k]` is the N x 2 array of the k-th
    /// agent role (see [`Batch::agent_roles`]). Everything is validated
    /// before anything changes: on error the batch is untouched.
    pub fn step(&mut self, actions: &[&[f64]]) -> Result<(), SimError> {
        for a in actions {
            self.validate_actions(a)?;
        }
        self.step_prevalidated(actions)
    }

    /// [`Batch::step`] for callers that already ran [`Batch::validate_actions`]
    /// on every array (the server does so as each agent's request arrives):
    /// skips the per-value checks, keeps the count, length and reset checks.
    pub fn step_prevalidated(&mut self, actions: &[&[f64]]) -> Result<(), SimError> {
        let expected = self.agent_roles.len();
        if actions.len() != expected {
            return Err(SimError::WrongRoleCount {
                expected,
                got: actions.len(),
            });
        }
        let len = self.num_worlds() * self.action_size;
        if let Some(a) = actions.iter().find(|a| a.len() != len) {
            return Err(SimError::WrongLength {
                field: "actions",
                expected: len,
                got: a.len(),
            });
        }
        self.check_steppable()?;
        for (role, a) in self.agent_roles.iter().zip(actions) {
            self.buf[role.index()].actions.copy_from_slice(a);
        }
        self.step_validated();
        Ok(())
    }

    /// Steps with the actions already in place (validated by `step`).
    fn step_validated(&mut self) {
        let Batch {
            engine,
            opts,
            spec,
            roles,
            agent,
            buf,
            terminated,
            truncated,
            outcome,
            reset_flag,
            episode_steps,
            ..
        } = self;
        let flags = Flags {
            terminated,
            truncated,
            outcome,
            reset: reset_flag,
            steps: episode_steps,
        };
        let shared: Shared<'_> = (&*opts, &*spec, *roles, *agent, buf, flags);
        match engine {
            Engine::Planar { ctx, pilot, worlds } => run(ctx, pilot, worlds, shared),
            Engine::Spatial { ctx, pilot, worlds } => run(ctx, pilot, worlds, shared),
        }
    }
}
