//! The protocol's view of the domain: sessions' specs and descriptions
//! and the enums, as messages.

use uavsim::{AutoresetMode, ObservationScaling, Role, Scenario};
use uavsim_proto::v1 as pb;

use crate::session::{SessionInfo, SessionSpec};

/// A session's spec as the protocol sends it (CreateSession, JoinSession,
/// GetSession, ListSessions).
pub fn session_spec(spec: &SessionSpec) -> pb::SessionSpec {
    let opts = &spec.options;
    let os = &spec.observation;
    let observation = pb::ArraySpec {
        names: os.names.iter().map(|s| s.to_string()).collect(),
        low: os.low.to_vec(),
        high: os.high.to_vec(),
        scale: os.scale.to_vec(),
        units: os.units.iter().map(|s| s.to_string()).collect(),
    };
    let k = spec.action_names.len();
    let action = pb::ArraySpec {
        names: spec.action_names.iter().map(|s| s.to_string()).collect(),
        low: vec![0.0; k],
        high: vec![1.0; k],
        scale: vec![1.0; k],
        units: vec!["1".to_string(); k],
    };
    let roles = spec
        .roles
        .iter()
        .map(|&(role, agent_controlled)| pb::RoleSpec {
            role: role_to_pb(role) as i32,
            agent_controlled,
            observation: Some(observation.clone()),
            action: Some(action.clone()),
        })
        .collect();
    pb::SessionSpec {
        scenario: scenario_to_pb(opts.scenario) as i32,
        num_worlds: opts.num_worlds as u32,
        seed: opts.seed,
        first_world_index: opts.first_world_index,
        autoreset: autoreset_to_pb(opts.autoreset) as i32,
        observation_scaling: scaling_to_pb(opts.scaling) as i32,
        control_period: spec.control_period,
        roles,
        config_json: spec.config_json.clone(),
        observation_size: os.names.len() as u32,
        action_size: k as u32,
        action_repeat: opts.action_repeat,
        dimensions: opts.dimensions,
    }
}

/// A session's description as GetSession and ListSessions send it.
pub fn session_info(info: &SessionInfo<'_>) -> pb::SessionInfo {
    pb::SessionInfo {
        session_id: info.id.to_string(),
        spec: Some(session_spec(info.spec)),
        joined_roles: info
            .joined_roles
            .iter()
            .map(|&r| role_to_pb(r) as i32)
            .collect(),
        ticks: info.ticks,
        label: info.label.to_string(),
        idle_ms: info.idle.as_millis() as u64,
    }
}

/// The protocol's role.
pub fn role_to_pb(r: Role) -> pb::Role {
    match r {
        Role::Evader => pb::Role::Evader,
        Role::Interceptor => pb::Role::Interceptor,
    }
}

/// The protocol's scenario.
pub fn scenario_to_pb(s: Scenario) -> pb::Scenario {
    match s {
        Scenario::FlyToPoint => pb::Scenario::FlyToPoint,
        Scenario::Evade => pb::Scenario::Evade,
        Scenario::Intercept => pb::Scenario::Intercept,
    }
}

/// The protocol's autoreset mode.
pub fn autoreset_to_pb(m: AutoresetMode) -> pb::AutoresetMode {
    match m {
        AutoresetMode::NextStep => pb::AutoresetMode::NextStep,
        AutoresetMode::SameStep => pb::AutoresetMode::SameStep,
        AutoresetMode::Disabled => pb::AutoresetMode::Disabled,
    }
}

/// The protocol's observation scaling.
pub fn scaling_to_pb(s: ObservationScaling) -> pb::ObservationScaling {
    match s {
        ObservationScaling::Raw => pb::ObservationScaling::Raw,
        ObservationScaling::Normalized => pb::ObservationScaling::Normalized,
    }
}
