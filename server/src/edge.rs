//! The edge: protocol requests in, validated domain arguments out.
//!
//! Every check of a request's own fields lives here: CreateSession's (enums,
//! label, settings, world counts against the server's per-session caps),
//! the role of a JoinSession, the page size of a ListSessions, the mask of a
//! Reset and the actions of a Step. What comes out is in the sim's terms
//! ([`Role`], [`SimConfig`], [`BatchOptions`]) or in this module's small
//! checked types, so that the registry and the sessions never see protobuf.
//! Checks that need the server's state (capacity, quotas, credentials, the
//! tick barrier) stay with the registry and the sessions.

use uavsim::{
    AutoresetMode, BatchOptions, ObservationScaling, Role, Scenario, SimConfig, TickCost,
    MAX_ACTION_REPEAT,
};
use uavsim_proto::v1 as pb;

use crate::error::{Error, Reason, Result};

/// Bytes a step reply takes per world at most with `observation_size`
/// observations (observations and final observations as F64LE, reward,
/// dt_min, final dt_min, the U8 flags and the U32 step count), used to refuse
/// sessions whose replies would not fit.
pub const fn reply_bytes_per_world(observation_size: usize) -> usize {
    2 * observation_size * 8 + 3 * 8 + 4 + 4
}

/// Observations per world in `dimensions` (2 or 3).
fn observation_size(dimensions: u32) -> usize {
    if dimensions == 3 {
        uavsim::world3d::OBS3_SIZE
    } else {
        uavsim::OBS_SIZE
    }
}
/// Slack for field tags and headers in a reply.
const REPLY_OVERHEAD_BYTES: usize = 1024;
/// Longest session label, bytes (labels are kept for the session's life).
pub const MAX_LABEL_BYTES: usize = 1024;
/// Most settings overrides in one CreateSession.
pub const MAX_SETTINGS: usize = 256;
/// ListSessions' page size when the request names none.
pub const DEFAULT_PAGE_SIZE: usize = 100;
/// ListSessions' largest page.
pub const MAX_PAGE_SIZE: usize = 1000;

/// The server's caps that a CreateSession is checked against here (the
/// ones that need no look at the live sessions).
#[derive(Clone, Copy, Debug)]
pub struct CreateLimits {
    /// Worlds per session at most.
    pub max_worlds_per_session: usize,
    /// Largest message the server sends: a step reply must fit.
    pub max_message_bytes: usize,
    /// Work units one step may cost at most ([`uavsim::TickCost`]).
    pub max_tick_cost: u64,
}

/// A validated CreateSession: everything the registry needs to build the
/// session's batch.
#[derive(Clone, Debug)]
pub struct NewSession {
    /// The session's label (at most [`MAX_LABEL_BYTES`]).
    pub label: String,
    /// The default config with the request's overrides applied.
    pub config: SimConfig,
    /// Scenario, N, seed, autoreset, scaling, agent roles, first world index.
    pub options: BatchOptions,
}

/// Checks a CreateSession request against `limits` and turns it into a
/// [`NewSession`]. The error names the first offending field.
pub fn create_session(req: &pb::CreateSessionRequest, limits: CreateLimits) -> Result<NewSession> {
    let scenario = scenario(req.scenario)?;
    let autoreset = autoreset(req.autoreset)?;
    let scaling = scaling(req.observation_scaling)?;
    let mut agent_roles = Vec::with_capacity(req.agent_roles.len());
    for (i, &r) in req.agent_roles.iter().enumerate() {
        agent_roles.push(role(&format!("agent_roles[{i}]"), r)?);
    }
    if req.label.len() > MAX_LABEL_BYTES {
        return Err(Error::invalid(
            "label",
            format!(
                "{} bytes is longer than {MAX_LABEL_BYTES} bytes",
                req.label.len()
            ),
        ));
    }
    if req.settings.len() > MAX_SETTINGS {
        return Err(Error::invalid(
            "settings",
            format!(
                "{} overrides are more than {MAX_SETTINGS}",
                req.settings.len()
            ),
        ));
    }
    let n = req.num_worlds as usize;
    if n == 0 {
        return Err(Error::invalid("num_worlds", "must be at least 1"));
    }
    if req.first_world_index.checked_add(n as u64).is_none() {
        return Err(Error::invalid(
            "first_world_index",
            format!(
                "{} + num_worlds {n} overflows a u64 world index",
                req.first_world_index
            ),
        ));
    }
    if n > limits.max_worlds_per_session {
        return Err(Error::refused(
            Reason::ServerLimit,
            format!(
                "num_worlds: {n} exceeds the server's max_worlds_per_session of {}",
                limits.max_worlds_per_session
            ),
        ));
    }
    let dimensions = match req.dimensions {
        0 | 2 => 2,
        3 => 3,
        d => {
            return Err(Error::invalid(
                "dimensions",
                format!("must be 2 or 3 (0 means 2), got {d}"),
            ))
        }
    };
    let reply_bytes =
        n * reply_bytes_per_world(observation_size(dimensions)) + REPLY_OVERHEAD_BYTES;
    if reply_bytes > limits.max_message_bytes {
        return Err(Error::refused(Reason::ServerLimit, format!(
            "num_worlds: a step reply for {n} worlds takes up to {reply_bytes} bytes, over the max message size of {} bytes",
            limits.max_message_bytes
        )));
    }
    let action_repeat = match req.action_repeat {
        0 => 1,
        k if k > MAX_ACTION_REPEAT => {
            return Err(Error::invalid(
                "action_repeat",
                format!("{k} is more than {MAX_ACTION_REPEAT} control periods per step"),
            ))
        }
        k => k,
    };
    // Sorted so that the error for a bad setting does not depend on map order.
    let mut settings: Vec<(&str, &str)> = req
        .settings
        .iter()
        .map(|(k, v)| (k.as_str(), v.as_str()))
        .collect();
    settings.sort_unstable();
    let config = SimConfig::default()
        .with_overrides(settings)
        .map_err(uavsim::SimError::from)?;
    let mut options = BatchOptions::new(scenario, n, req.seed);
    options.autoreset = autoreset;
    options.scaling = scaling;
    options.agent_roles = agent_roles;
    options.first_world_index = req.first_world_index;
    options.action_repeat = action_repeat;
    options.dimensions = dimensions;
    let new = NewSession {
        label: req.label.clone(),
        config,
        options,
    };
    let cost = new.step_cost();
    if cost.units() > limits.max_tick_cost {
        return Err(Error::refused(
            Reason::ServerLimit,
            format!(
                "a step of this session would cost {cost}, over the server's max_tick_cost of {} \
                 work units: lower num_worlds, substeps or action_repeat",
                limits.max_tick_cost
            ),
        ));
    }
    Ok(new)
}

impl NewSession {
    /// What one step of the session will cost.
    pub fn step_cost(&self) -> TickCost {
        let o = &self.options;
        TickCost::step(
            o.scenario,
            o.dimensions,
            o.num_worlds,
            self.config.substeps,
            o.action_repeat,
        )
    }
}

/// A ListSessions page size: 0 means [`DEFAULT_PAGE_SIZE`], at most
/// [`MAX_PAGE_SIZE`].
pub fn page_size(requested: u32) -> Result<usize> {
    match requested as usize {
        0 => Ok(DEFAULT_PAGE_SIZE),
        n if n > MAX_PAGE_SIZE => Err(Error::invalid(
            "page_size",
            format!("{n} is more than {MAX_PAGE_SIZE}"),
        )),
        n => Ok(n),
    }
}

/// A Step's actions: a packed F64LE array of exactly N x the session's
/// action size (2 in 2-D, 4 in 3-D) values (its length checked, its values
/// not yet: the batch checks those).
///
/// The one place actions are decoded. It stays a view of the request's
/// bytes until the session decodes it, so that the single-agent fast path
/// can decode into the session's reused buffer instead of a fresh one.
#[derive(Clone, Copy, Debug)]
pub struct Actions<'a> {
    bytes: &'a [u8],
}

impl<'a> Actions<'a> {
    /// Checks that `bytes` holds `action_size` actions per world of `num_worlds`.
    pub fn checked(bytes: &'a [u8], num_worlds: usize, action_size: usize) -> Result<Self> {
        let expected = num_worlds * action_size;
        if bytes.len() != expected * 8 {
            return Err(Error::invalid(
                "actions",
                format!(
                    "expected {expected} F64LE values ({} bytes), got {} bytes",
                    expected * 8,
                    bytes.len()
                ),
            ));
        }
        Ok(Self { bytes })
    }

    /// Decodes the values into `out` (cleared first); allocates nothing
    /// once `out` has grown to size.
    pub fn decode_into(self, out: &mut Vec<f64>) {
        out.clear();
        out.extend(
            self.bytes
                .chunks_exact(8)
                .map(|c| f64::from_le_bytes(c.try_into().expect("chunk of 8"))),
        );
    }

    /// The values in a new vector (the barrier path keeps them until its tick).
    pub fn to_vec(self) -> Vec<f64> {
        let mut out = Vec::with_capacity(self.bytes.len() / 8);
        self.decode_into(&mut out);
        out
    }
}

/// Decodes a reset mask: empty means every world (`None`), otherwise exactly
/// `n` bytes each 0 or 1.
pub fn reset_mask(bytes: &[u8], n: usize) -> Result<Option<Vec<bool>>> {
    if bytes.is_empty() {
        return Ok(None);
    }
    if bytes.len() != n {
        return Err(Error::invalid(
            "mask",
            format!(
                "expected {n} U8 values (one per world) or none, got {}",
                bytes.len()
            ),
        ));
    }
    bytes
        .iter()
        .enumerate()
        .map(|(i, &b)| match b {
            0 => Ok(false),
            1 => Ok(true),
            other => Err(Error::invalid(
                format!("mask[{i}]"),
                format!("{other} is not 0 or 1"),
            )),
        })
        .collect::<Result<Vec<bool>>>()
        .map(Some)
}

/// The sim role for a protocol value (required); `field` names the request
/// field in the error.
pub fn role(field: &str, v: i32) -> Result<Role> {
    match pb::Role::try_from(v) {
        Ok(pb::Role::Evader) => Ok(Role::Evader),
        Ok(pb::Role::Interceptor) => Ok(Role::Interceptor),
        Ok(pb::Role::Unspecified) => Err(Error::invalid(field, "role is required")),
        Err(_) => Err(Error::invalid(field, format!("unknown role value {v}"))),
    }
}

/// The sim scenario for a protocol value (required).
fn scenario(v: i32) -> Result<Scenario> {
    match pb::Scenario::try_from(v) {
        Ok(pb::Scenario::FlyToPoint) => Ok(Scenario::FlyToPoint),
        Ok(pb::Scenario::Evade) => Ok(Scenario::Evade),
        Ok(pb::Scenario::Intercept) => Ok(Scenario::Intercept),
        Ok(pb::Scenario::Unspecified) => Err(Error::invalid("scenario", "is required")),
        Err(_) => Err(Error::invalid("scenario", format!("unknown value {v}"))),
    }
}

/// The sim autoreset mode for a protocol value (unspecified = next step).
fn autoreset(v: i32) -> Result<AutoresetMode> {
    match pb::AutoresetMode::try_from(v) {
        Ok(pb::AutoresetMode::Unspecified | pb::AutoresetMode::NextStep) => {
            Ok(AutoresetMode::NextStep)
        }
        Ok(pb::AutoresetMode::SameStep) => Ok(AutoresetMode::SameStep),
        Ok(pb::AutoresetMode::Disabled) => Ok(AutoresetMode::Disabled),
        Err(_) => Err(Error::invalid("autoreset", format!("unknown value {v}"))),
    }
}

/// The sim scaling for a protocol value (unspecified = raw).
fn scaling(v: i32) -> Result<ObservationScaling> {
    match pb::ObservationScaling::try_from(v) {
        Ok(pb::ObservationScaling::Unspecified | pb::ObservationScaling::Raw) => {
            Ok(ObservationScaling::Raw)
        }
        Ok(pb::ObservationScaling::Normalized) => Ok(ObservationScaling::Normalized),
        Err(_) => Err(Error::invalid(
            "observation_scaling",
            format!("unknown value {v}"),
        )),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn le(values: &[f64]) -> Vec<u8> {
        values.iter().flat_map(|v| v.to_le_bytes()).collect()
    }

    #[test]
    fn actions_length_check_and_decoding() {
        let b = le(&[0.0, 1.5, -2.25, 4.0]);
        let a = Actions::checked(&b, 2, uavsim::ACTION_SIZE).unwrap();
        assert_eq!(a.to_vec(), vec![0.0, 1.5, -2.25, 4.0]);
        let mut out = vec![9.0; 7];
        a.decode_into(&mut out);
        assert_eq!(out, vec![0.0, 1.5, -2.25, 4.0]);
        let e = Actions::checked(&b[..23], 2, uavsim::ACTION_SIZE).unwrap_err();
        assert_eq!(
            e.to_string(),
            "actions: expected 4 F64LE values (32 bytes), got 23 bytes"
        );
    }

    #[test]
    fn mask_rules() {
        assert_eq!(reset_mask(&[], 3).unwrap(), None);
        assert_eq!(
            reset_mask(&[1, 0, 1], 3).unwrap(),
            Some(vec![true, false, true])
        );
        assert!(reset_mask(&[1, 0], 3).is_err());
        let e = reset_mask(&[1, 2, 0], 3).unwrap_err();
        assert!(e.to_string().starts_with("mask[1]"), "{e}");
    }

    #[test]
    fn page_sizes() {
        assert_eq!(page_size(0).unwrap(), DEFAULT_PAGE_SIZE);
        assert_eq!(page_size(7).unwrap(), 7);
        assert!(page_size(MAX_PAGE_SIZE as u32 + 1).is_err());
    }
}
