//! Typed views of the protocol's messages: server info, specs, session info,
//! and the builder for new sessions.

use std::collections::HashMap;
use std::time::Duration;

use uavsim_proto::v1 as pb;

use crate::error::{Error, Result};

pub use pb::{AutoresetMode, ObservationScaling, Outcome, Role, Scenario};

/// Convenience predicates on [`Outcome`].
pub trait OutcomeExt {
    /// True while the episode goes on ([`Outcome::Running`]).
    fn is_running(&self) -> bool;
    /// True for outcomes that terminate the episode (all but running and
    /// the time limit).
    fn is_terminal(&self) -> bool;
    /// True when the episode is over, by termination or truncation.
    fn is_done(&self) -> bool;
}

impl OutcomeExt for Outcome {
    fn is_running(&self) -> bool {
        *self == Outcome::Running
    }
    fn is_terminal(&self) -> bool {
        !matches!(*self, Outcome::Running | Outcome::TimeLimit)
    }
    fn is_done(&self) -> bool {
        *self != Outcome::Running
    }
}

pub(crate) fn enum_from_i32<E: TryFrom<i32>>(what: &str, v: i32) -> Result<E> {
    E::try_from(v).map_err(|_| Error::protocol(format!("{what}: unknown value {v}")))
}

/// Decodes one U8 outcome byte.
pub(crate) fn outcome_from_u8(b: u8) -> Result<Outcome> {
    enum_from_i32("outcome", i32::from(b))
}

/// The server's caps; exceeding one gives RESOURCE_EXHAUSTED.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Limits {
    /// Live sessions at most.
    pub max_sessions: u32,
    /// Worlds per session at most.
    pub max_worlds_per_session: u32,
    /// Largest request or response message, bytes.
    pub max_message_bytes: u64,
    /// How long an agent waits in a two-agent tick before DEADLINE_EXCEEDED.
    pub barrier_deadline: Duration,
    /// A session untouched for this long is closed by the server.
    pub session_idle_ttl: Duration,
}

/// What a server is and what it allows (`GetServerInfo`).
#[derive(Clone, Debug, PartialEq)]
pub struct ServerInfo {
    /// Protocol version, `"uavsim.v1"`.
    pub protocol_version: String,
    /// The server's own version.
    pub server_version: String,
    /// Named features, e.g. `"step_stream"`, `"shared_sessions"`.
    pub capabilities: Vec<String>,
    /// The server's limits (`None` if the server sent none).
    pub limits: Option<Limits>,
    /// The scenarios the server hosts.
    pub scenarios: Vec<Scenario>,
    /// The default simulation settings as JSON.
    pub default_config_json: String,
}

impl ServerInfo {
    /// True when the server lists `capability`.
    pub fn has_capability(&self, capability: &str) -> bool {
        self.capabilities.iter().any(|c| c == capability)
    }
}

impl TryFrom<pb::ServerInfo> for ServerInfo {
    type Error = Error;
    fn try_from(m: pb::ServerInfo) -> Result<Self> {
        Ok(Self {
            protocol_version: m.protocol_version,
            server_version: m.server_version,
            capabilities: m.capabilities,
            limits: m.limits.map(|l| Limits {
                max_sessions: l.max_sessions,
                max_worlds_per_session: l.max_worlds_per_session,
                max_message_bytes: l.max_message_bytes,
                barrier_deadline: Duration::from_millis(l.barrier_deadline_ms),
                session_idle_ttl: Duration::from_millis(l.session_idle_ttl_ms),
            }),
            scenarios: m
                .scenarios
                .into_iter()
                .map(|s| enum_from_i32("scenarios", s))
                .collect::<Result<_>>()?,
            default_config_json: m.default_config_json,
        })
    }
}

/// Names, bounds, scales and units of the values of one array row.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct ArraySpec {
    /// One name per value, in order (e.g. `"H"`, `"omega"`, ...).
    pub names: Vec<String>,
    /// Lower bound of each value (may be `-inf`).
    pub low: Vec<f64>,
    /// Upper bound of each value (may be `+inf`).
    pub high: Vec<f64>,
    /// The divisor NORMALIZED scaling applies to each value.
    pub scale: Vec<f64>,
    /// Physical unit of each value (`"m"`, `"m/s"`, `"rad"`, `"rad/s"`, `"1"`).
    pub units: Vec<String>,
}

impl ArraySpec {
    /// Number of values in a row.
    pub fn len(&self) -> usize {
        self.names.len()
    }
    /// True when the row has no values.
    pub fn is_empty(&self) -> bool {
        self.names.is_empty()
    }
    /// Index of the value called `name`.
    pub fn index_of(&self, name: &str) -> Option<usize> {
        self.names.iter().position(|n| n == name)
    }
}

impl From<pb::ArraySpec> for ArraySpec {
    fn from(m: pb::ArraySpec) -> Self {
        Self {
            names: m.names,
            low: m.low,
            high: m.high,
            scale: m.scale,
            units: m.units,
        }
    }
}

/// The spec of one role in a session.
#[derive(Clone, Debug, PartialEq)]
pub struct RoleSpec {
    /// The role.
    pub role: Role,
    /// True when an agent controls it, false when the server's baseline
    /// pilot flies it.
    pub agent_controlled: bool,
    /// The 13 observations (bounds as reported, after scaling).
    pub observation: ArraySpec,
    /// The actions, each in `[0, 1]`: `(a1, a2)` in 2-D, one per rotor in 3-D.
    pub action: ArraySpec,
}

/// Everything a client needs to build its spaces.
#[derive(Clone, Debug, PartialEq)]
pub struct SessionSpec {
    /// The scenario.
    pub scenario: Scenario,
    /// N, the number of worlds.
    pub num_worlds: usize,
    /// The session's seed.
    pub seed: u64,
    /// Autoreset behaviour.
    pub autoreset: AutoresetMode,
    /// Observation scaling.
    pub observation_scaling: ObservationScaling,
    /// Seconds of simulated time per step.
    pub control_period: f64,
    /// Every role of the scenario, evader first.
    pub roles: Vec<RoleSpec>,
    /// The effective simulation settings as JSON.
    pub config_json: String,
    /// Width of one observation row (13 in 2-D, 27 in 3-D).
    pub observation_size: usize,
    /// Width of one action row (2 in 2-D, 4 in 3-D).
    pub action_size: usize,
    /// Control periods per step (1 unless the session asked for more).
    pub action_repeat: u32,
    /// 2 for the planar world, 3 for the quadrotor world.
    pub dimensions: u32,
}

impl SessionSpec {
    /// The spec of `role`, if the scenario has it.
    pub fn role(&self, role: Role) -> Option<&RoleSpec> {
        self.roles.iter().find(|r| r.role == role)
    }
    /// Roles an agent controls.
    pub fn agent_roles(&self) -> impl Iterator<Item = Role> + '_ {
        self.roles
            .iter()
            .filter(|r| r.agent_controlled)
            .map(|r| r.role)
    }
}

impl TryFrom<pb::SessionSpec> for SessionSpec {
    type Error = Error;
    fn try_from(m: pb::SessionSpec) -> Result<Self> {
        Ok(Self {
            scenario: enum_from_i32("spec.scenario", m.scenario)?,
            num_worlds: m.num_worlds as usize,
            seed: m.seed,
            autoreset: enum_from_i32("spec.autoreset", m.autoreset)?,
            observation_scaling: enum_from_i32("spec.observation_scaling", m.observation_scaling)?,
            control_period: m.control_period,
            roles: m
                .roles
                .into_iter()
                .map(|r| {
                    Ok(RoleSpec {
                        role: enum_from_i32("spec.roles.role", r.role)?,
                        agent_controlled: r.agent_controlled,
                        observation: r.observation.unwrap_or_default().into(),
                        action: r.action.unwrap_or_default().into(),
                    })
                })
                .collect::<Result<_>>()?,
            config_json: m.config_json,
            observation_size: m.observation_size as usize,
            action_size: m.action_size as usize,
            // (a server that predates the field sends 0: one period per step)
            action_repeat: m.action_repeat.max(1),
            // (likewise 0 from an older server: its worlds are 2-D)
            dimensions: m.dimensions.max(2),
        })
    }
}

pub(crate) fn spec_required(spec: Option<pb::SessionSpec>, what: &str) -> Result<SessionSpec> {
    spec.ok_or_else(|| Error::protocol(format!("{what}: missing spec")))?
        .try_into()
}

/// A session's spec and state (`GetSession`, `ListSessions`).
#[derive(Clone, Debug, PartialEq)]
pub struct SessionInfo {
    /// The session's id.
    pub session_id: String,
    /// Its spec.
    pub spec: SessionSpec,
    /// Roles an agent holds now.
    pub joined_roles: Vec<Role>,
    /// Completed ticks (steps and resets).
    pub ticks: u64,
    /// The free-form label given at creation.
    pub label: String,
    /// Time since the session was last used.
    pub idle: Duration,
}

impl TryFrom<pb::SessionInfo> for SessionInfo {
    type Error = Error;
    fn try_from(m: pb::SessionInfo) -> Result<Self> {
        Ok(Self {
            spec: spec_required(m.spec, "session info")?,
            session_id: m.session_id,
            joined_roles: m
                .joined_roles
                .into_iter()
                .map(|r| enum_from_i32("joined_roles", r))
                .collect::<Result<_>>()?,
            ticks: m.ticks,
            label: m.label,
            idle: Duration::from_millis(m.idle_ms),
        })
    }
}

/// Builder for `CreateSession`.
///
/// ```
/// use uavsim_client::{AutoresetMode, Role, Scenario, SessionConfig};
/// let cfg = SessionConfig::new(Scenario::Intercept)
///     .num_worlds(16)
///     .seed(7)
///     .setting("dt_min.v_max", "30")
///     .autoreset(AutoresetMode::SameStep)
///     .agent_roles([Role::Evader, Role::Interceptor])
///     .label("self-play");
/// assert_eq!(cfg.to_request().num_worlds, 16);
/// ```
#[derive(Clone, Debug, PartialEq)]
pub struct SessionConfig {
    /// The scenario (required by the server; `Unspecified` is rejected).
    pub scenario: Scenario,
    /// Number of worlds N (default 1).
    pub num_worlds: u32,
    /// Seed of every episode (default 0).
    pub seed: u64,
    /// Setting overrides by dotted path; values are JSON text (a value that
    /// is not valid JSON is taken as a string by the server).
    pub settings: HashMap<String, String>,
    /// Autoreset behaviour (default NEXT_STEP).
    pub autoreset: AutoresetMode,
    /// Observation scaling (default RAW).
    pub scaling: ObservationScaling,
    /// Roles agents control; empty means every role of the scenario.
    pub agent_roles: Vec<Role>,
    /// Free-form label shown by `ListSessions`.
    pub label: String,
    /// Global index of the session's first world when one vector env is
    /// spread over several sessions or replicas (default 0).
    pub first_world_index: u64,
    /// Control periods each step holds the actions for, 1 to 100 (default 1):
    /// the agents decide every `action_repeat` periods.
    pub action_repeat: u32,
    /// 2 (default) for the planar world, 3 for the quadrotor world
    /// (fly_to_point and evade so far; 27 observations and 4 actions per world).
    pub dimensions: u32,
}

impl SessionConfig {
    /// A config for `scenario` with one world, seed 0, NEXT_STEP autoreset,
    /// RAW observations and every role agent-controlled.
    pub fn new(scenario: Scenario) -> Self {
        Self {
            scenario,
            num_worlds: 1,
            seed: 0,
            settings: HashMap::new(),
            autoreset: AutoresetMode::NextStep,
            scaling: ObservationScaling::Raw,
            first_world_index: 0,
            action_repeat: 1,
            dimensions: 2,
            agent_roles: Vec::new(),
            label: String::new(),
        }
    }
    /// Sets the number of worlds N.
    pub fn num_worlds(mut self, n: u32) -> Self {
        self.num_worlds = n;
        self
    }
    /// Sets the seed.
    pub fn seed(mut self, seed: u64) -> Self {
        self.seed = seed;
        self
    }
    /// Adds one setting override, e.g. `("dt_min.v_max", "30")`.
    pub fn setting(mut self, path: impl Into<String>, json_value: impl Into<String>) -> Self {
        self.settings.insert(path.into(), json_value.into());
        self
    }
    /// Replaces all setting overrides.
    pub fn settings<K: Into<String>, V: Into<String>>(
        mut self,
        settings: impl IntoIterator<Item = (K, V)>,
    ) -> Self {
        self.settings = settings
            .into_iter()
            .map(|(k, v)| (k.into(), v.into()))
            .collect();
        self
    }
    /// Sets the autoreset mode.
    pub fn autoreset(mut self, mode: AutoresetMode) -> Self {
        self.autoreset = mode;
        self
    }
    /// Sets the observation scaling.
    pub fn scaling(mut self, scaling: ObservationScaling) -> Self {
        self.scaling = scaling;
        self
    }
    /// Sets the roles agents control (the others are flown by the server).
    pub fn agent_roles(mut self, roles: impl IntoIterator<Item = Role>) -> Self {
        self.agent_roles = roles.into_iter().collect();
        self
    }
    /// Sets the label.
    pub fn label(mut self, label: impl Into<String>) -> Self {
        self.label = label.into();
        self
    }
    /// Sets the global index of the first world (for sharding one vector env
    /// over replicas: world i replays world `first_world_index + i`).
    pub fn first_world_index(mut self, index: u64) -> Self {
        self.first_world_index = index;
        self
    }
    /// Sets the control periods each step holds the actions for (the server
    /// refuses more than 100; the step reward sums over them).
    pub fn action_repeat(mut self, periods: u32) -> Self {
        self.action_repeat = periods;
        self
    }
    /// Sets the world's dimensions: 2 or 3 (the server refuses others).
    pub fn dimensions(mut self, dimensions: u32) -> Self {
        self.dimensions = dimensions;
        self
    }
    /// The protocol request this config sends.
    pub fn to_request(&self) -> pb::CreateSessionRequest {
        pb::CreateSessionRequest {
            scenario: self.scenario as i32,
            num_worlds: self.num_worlds,
            seed: self.seed,
            settings: self.settings.clone(),
            autoreset: self.autoreset as i32,
            observation_scaling: self.scaling as i32,
            agent_roles: self.agent_roles.iter().map(|&r| r as i32).collect(),
            label: self.label.clone(),
            first_world_index: self.first_world_index,
            action_repeat: self.action_repeat,
            dimensions: self.dimensions,
        }
    }
}
