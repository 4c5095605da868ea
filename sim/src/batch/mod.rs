//! N independent worlds of one scenario stepped from flat arrays.
//!
//! Layout: every per-role array is row-major over worlds (`N x 13`
//! observations, `N x 2` actions, `N` rewards); per-world arrays are shared by
//! the roles (episodes of both roles start and end together). The batch owns
//! its output buffers and rewrites them in place, so a caller (the server)
//! copies each result exactly once, into its reply.

use crate::config::SimConfig;
use crate::error::SimError;
use crate::observation::{apply_scaling, ObservationSpec, ACTION_SIZE, OBS_SIZE};
use crate::pilot::Pilot;
use crate::types::{AutoresetMode, ObservationScaling, Outcome, Role, Scenario};
use crate::world::{World, WorldContext};

mod kernel;

#[cfg(feature = "parallel")]
use kernel::{step_parallel, PAR_CHUNK};
use kernel::{step_run, Out, StepCtx};

/// Largest number of worlds one batch may hold.
pub const MAX_WORLDS: usize = 1 << 20;

/// Largest [`BatchOptions::action_repeat`]: 100 control periods (5 s at the default 0.05 s).
pub const MAX_ACTION_REPEAT: u32 = 100;

/// How a batch is built.
#[derive(Clone, Debug, PartialEq)]
pub struct BatchOptions {
    /// The scenario every world runs.
    pub scenario: Scenario,
    /// Number of worlds N.
    pub num_worlds: usize,
    /// Seed of every episode series (world i's k-th episode derives from (seed, i, k)).
    pub seed: u64,
    /// Autoreset behaviour.
    pub autoreset: AutoresetMode,
    /// Observation scaling.
    pub scaling: ObservationScaling,
    /// Roles whose actions the caller supplies; the scenario's other roles
    /// are flown by the baseline pilot. Empty means all roles.
    pub agent_roles: Vec<Role>,
    /// Step on rayon's pool when N is large (bit-identical either way).
    pub parallel: bool,
    /// Global index of this batch's first world: world i runs the episodes of
    /// world `first_world_index + i`, so a vector env split over several
    /// batches (or servers) replays exactly what one batch would.
    pub first_world_index: u64,
    /// Control periods each step holds the agents' actions for (1 to
    /// [`MAX_ACTION_REPEAT`]): the agent decides every `action_repeat`
    /// periods, the pilot-flown roles still every period. A world whose
    /// episode ends stops there; its reward is the sum over the periods flown.
    pub action_repeat: u32,
}

impl BatchOptions {
    /// Defaults for `scenario` with `num_worlds` worlds and `seed`.
    pub fn new(scenario: Scenario, num_worlds: usize, seed: u64) -> Self {
        Self {
            scenario,
            num_worlds,
            seed,
            autoreset: AutoresetMode::NextStep,
            scaling: ObservationScaling::Raw,
            agent_roles: Vec::new(),
            parallel: true,
            first_world_index: 0,
            action_repeat: 1,
        }
    }
}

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
    fn new(n: usize) -> Self {
        Self {
            obs: vec![0.0; n * OBS_SIZE],
            reward: vec![0.0; n],
            dt_min: vec![0.0; n],
            final_obs: vec![0.0; n * OBS_SIZE],
            final_dt_min: vec![0.0; n],
            actions: vec![0.0; n * ACTION_SIZE],
        }
    }
}

/// N worlds of one scenario.
#[derive(Clone, Debug)]
pub struct Batch {
    ctx: WorldContext,
    opts: BatchOptions,
    spec: ObservationSpec,
    roles: &'static [Role],
    agent: [bool; 2],
    agent_roles: Vec<Role>,
    worlds: Vec<World>,
    buf: [RoleBuffers; 2],
    terminated: Vec<bool>,
    truncated: Vec<bool>,
    outcome: Vec<Outcome>,
    reset_flag: Vec<bool>,
    episode_steps: Vec<u32>,
    pilot: Pilot,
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
        let spec = ObservationSpec::new(&cfg, opts.scaling);
        let pilot = Pilot::new(&cfg);
        let ctx = WorldContext::new(cfg, opts.scenario);
        let buf1 = if roles.len() > 1 {
            RoleBuffers::new(n)
        } else {
            RoleBuffers::default()
        };
        let agent_roles = roles.iter().copied().filter(|r| agent[r.index()]).collect();
        Ok(Self {
            ctx,
            spec,
            roles,
            agent,
            agent_roles,
            worlds: vec![World::default(); n],
            buf: [RoleBuffers::new(n), buf1],
            terminated: vec![false; n],
            truncated: vec![false; n],
            outcome: vec![Outcome::Running; n],
            reset_flag: vec![false; n],
            episode_steps: vec![0; n],
            pilot,
            opts,
        })
    }

    /// Number of worlds N.
    pub fn num_worlds(&self) -> usize {
        self.worlds.len()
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
        &self.ctx.cfg
    }
    /// The world context (settings, scenario, dynamics).
    pub fn context(&self) -> &WorldContext {
        &self.ctx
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
    /// One world (read-only).
    pub fn world(&self, i: usize) -> &World {
        &self.worlds[i]
    }

    fn role_buf(&self, role: Role) -> &RoleBuffers {
        &self.buf[role.index()]
    }
    /// Observations of `role`, N x 13.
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
        let expected = self.worlds.len() * ACTION_SIZE;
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
        for (world, w) in self.worlds.iter().enumerate() {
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
        let n = self.worlds.len();
        if let Some(m) = mask {
            if m.len() != n {
                return Err(SimError::WrongLength {
                    field: "mask",
                    expected: n,
                    got: m.len(),
                });
            }
        }
        let scale =
            (self.opts.scaling == ObservationScaling::Normalized).then_some(self.spec.scale);
        for i in 0..n {
            let selected = mask.is_none_or(|m| m[i]);
            self.reset_flag[i] = selected;
            if !selected {
                continue;
            }
            let w = &mut self.worlds[i];
            let (s, ep) = match seed {
                Some(s) => (s, 0),
                None if w.ever_reset() => (w.seed(), w.episode() + 1),
                None => (self.opts.seed, 0),
            };
            w.reset(&self.ctx, s, self.opts.first_world_index + i as u64, ep);
            self.terminated[i] = false;
            self.truncated[i] = false;
            self.outcome[i] = Outcome::Running;
            self.episode_steps[i] = 0;
            let dt = w.current_dt_min();
            for &role in self.roles {
                let b = &mut self.buf[role.index()];
                let row = &mut b.obs[i * OBS_SIZE..(i + 1) * OBS_SIZE];
                w.observe_role(&self.ctx, role, row);
                if let Some(sc) = &scale {
                    apply_scaling(row, sc);
                }
                b.dt_min[i] = dt[role.index()];
                b.reward[i] = 0.0;
            }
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
        let len = self.worlds.len() * ACTION_SIZE;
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
        let scale = self.spec.scale;
        let sc = StepCtx {
            ctx: &self.ctx,
            roles: self.roles,
            agent: self.agent,
            autoreset: self.opts.autoreset,
            scale: (self.opts.scaling == ObservationScaling::Normalized).then_some(&scale),
            pilot: &self.pilot,
            repeat: self.opts.action_repeat,
        };
        let [b0, b1] = &mut self.buf;
        let out = Out {
            obs: [&mut b0.obs, &mut b1.obs],
            reward: [&mut b0.reward, &mut b1.reward],
            dt_min: [&mut b0.dt_min, &mut b1.dt_min],
            final_obs: [&mut b0.final_obs, &mut b1.final_obs],
            final_dt_min: [&mut b0.final_dt_min, &mut b1.final_dt_min],
            actions: [&b0.actions, &b1.actions],
            terminated: &mut self.terminated,
            truncated: &mut self.truncated,
            outcome: &mut self.outcome,
            reset: &mut self.reset_flag,
            steps: &mut self.episode_steps,
        };
        let worlds = &mut self.worlds[..];
        let base = self.opts.first_world_index;
        #[cfg(feature = "parallel")]
        {
            if self.opts.parallel
                && worlds.len() >= 2 * PAR_CHUNK
                && rayon::current_num_threads() > 1
            {
                step_parallel(&sc, worlds, base, out);
                return;
            }
        }
        step_run(&sc, worlds, base, out);
    }
}
