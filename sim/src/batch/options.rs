//! How a batch is built: [`BatchOptions`] and the limits on them.

use crate::types::{AutoresetMode, ObservationScaling, Role, Scenario};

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
    /// 2 for the paper's planar world, 3 for the quadrotor world
    /// ([`crate::world3d`], every scenario), whose UAVs take the
    /// settings' `uav` through [`Quad3Params::matching`](crate::world3d::Quad3Params::matching).
    pub dimensions: u32,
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
            dimensions: 2,
        }
    }
}
