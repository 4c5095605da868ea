//! Request validation at the edge and conversions between the protocol's
//! messages and the sim crate's types: packed F64LE/U8 arrays, enums, specs.

use bytes::{BufMut, Bytes, BytesMut};
use uavsim::{
    AutoresetMode, Batch, ObservationScaling, Role, Scenario, ACTION_NAMES, ACTION_SIZE, OBS_SIZE,
};
use uavsim_proto::v1 as pb;

use crate::error::{Error, Result};

/// Decodes a packed F64LE array of exactly `expected` values; `field` names
/// the request field in the error.
pub fn decode_f64le(field: &str, bytes: &[u8], expected: usize) -> Result<Vec<f64>> {
    if bytes.len() != expected * 8 {
        return Err(f64le_length_error(field, expected, bytes.len()));
    }
    Ok(bytes
        .chunks_exact(8)
        .map(|c| f64::from_le_bytes(c.try_into().expect("chunk of 8")))
        .collect())
}

/// The error for a packed F64LE array of `got` bytes where `expected`
/// values were due.
pub fn f64le_length_error(field: &str, expected: usize, got: usize) -> Error {
    Error::invalid(
        field,
        format!(
            "expected {expected} F64LE values ({} bytes), got {got} bytes",
            expected * 8
        ),
    )
}

/// [`decode_f64le`] into a reused buffer (cleared first): the hot path's
/// version, which allocates nothing once `out` has grown to size.
pub fn decode_f64le_into(
    field: &str,
    bytes: &[u8],
    expected: usize,
    out: &mut Vec<f64>,
) -> Result<()> {
    if bytes.len() != expected * 8 {
        return Err(f64le_length_error(field, expected, bytes.len()));
    }
    out.clear();
    out.extend(
        bytes
            .chunks_exact(8)
            .map(|c| f64::from_le_bytes(c.try_into().expect("chunk of 8"))),
    );
    Ok(())
}

/// Encodes f64 values as a packed F64LE array.
pub fn encode_f64le(values: &[f64]) -> Bytes {
    let mut out = Vec::with_capacity(values.len() * 8);
    for v in values {
        out.extend_from_slice(&v.to_le_bytes());
    }
    Bytes::from(out)
}

/// Decodes a reset mask: empty means every world, otherwise exactly `n`
/// bytes each 0 or 1.
pub fn decode_mask(bytes: &[u8], n: usize) -> Result<Option<Vec<bool>>> {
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

/// The sim scenario for a protocol value (required).
pub fn scenario_from_pb(v: i32) -> Result<Scenario> {
    match pb::Scenario::try_from(v) {
        Ok(pb::Scenario::FlyToPoint) => Ok(Scenario::FlyToPoint),
        Ok(pb::Scenario::Evade) => Ok(Scenario::Evade),
        Ok(pb::Scenario::Intercept) => Ok(Scenario::Intercept),
        Ok(pb::Scenario::Unspecified) => Err(Error::invalid("scenario", "is required")),
        Err(_) => Err(Error::invalid("scenario", format!("unknown value {v}"))),
    }
}

/// The protocol value of a sim scenario.
pub fn scenario_to_pb(s: Scenario) -> pb::Scenario {
    match s {
        Scenario::FlyToPoint => pb::Scenario::FlyToPoint,
        Scenario::Evade => pb::Scenario::Evade,
        Scenario::Intercept => pb::Scenario::Intercept,
    }
}

/// The sim role for a protocol value; `field` names the request field.
pub fn role_from_pb(field: &str, v: i32) -> Result<Role> {
    match pb::Role::try_from(v) {
        Ok(pb::Role::Evader) => Ok(Role::Evader),
        Ok(pb::Role::Interceptor) => Ok(Role::Interceptor),
        Ok(pb::Role::Unspecified) => Err(Error::invalid(field, "role is required")),
        Err(_) => Err(Error::invalid(field, format!("unknown role value {v}"))),
    }
}

/// The protocol value of a sim role.
pub fn role_to_pb(r: Role) -> pb::Role {
    match r {
        Role::Evader => pb::Role::Evader,
        Role::Interceptor => pb::Role::Interceptor,
    }
}

/// The sim autoreset mode for a protocol value (unspecified = next step).
pub fn autoreset_from_pb(v: i32) -> Result<AutoresetMode> {
    match pb::AutoresetMode::try_from(v) {
        Ok(pb::AutoresetMode::Unspecified | pb::AutoresetMode::NextStep) => {
            Ok(AutoresetMode::NextStep)
        }
        Ok(pb::AutoresetMode::SameStep) => Ok(AutoresetMode::SameStep),
        Ok(pb::AutoresetMode::Disabled) => Ok(AutoresetMode::Disabled),
        Err(_) => Err(Error::invalid("autoreset", format!("unknown value {v}"))),
    }
}

/// The protocol value of a sim autoreset mode.
pub fn autoreset_to_pb(m: AutoresetMode) -> pb::AutoresetMode {
    match m {
        AutoresetMode::NextStep => pb::AutoresetMode::NextStep,
        AutoresetMode::SameStep => pb::AutoresetMode::SameStep,
        AutoresetMode::Disabled => pb::AutoresetMode::Disabled,
    }
}

/// The sim scaling for a protocol value (unspecified = raw).
pub fn scaling_from_pb(v: i32) -> Result<ObservationScaling> {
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

/// The protocol value of a sim scaling.
pub fn scaling_to_pb(s: ObservationScaling) -> pb::ObservationScaling {
    match s {
        ObservationScaling::Raw => pb::ObservationScaling::Raw,
        ObservationScaling::Normalized => pb::ObservationScaling::Normalized,
    }
}

/// The session spec of a batch.
pub fn session_spec(batch: &Batch) -> pb::SessionSpec {
    let opts = batch.options();
    let cfg = batch.config();
    let os = batch.observation_spec();
    let observation = pb::ArraySpec {
        names: os.names.iter().map(|s| s.to_string()).collect(),
        low: os.low.to_vec(),
        high: os.high.to_vec(),
        scale: os.scale.to_vec(),
        units: os.units.iter().map(|s| s.to_string()).collect(),
    };
    let action = pb::ArraySpec {
        names: ACTION_NAMES.iter().map(|s| s.to_string()).collect(),
        low: vec![0.0; ACTION_SIZE],
        high: vec![1.0; ACTION_SIZE],
        scale: vec![1.0; ACTION_SIZE],
        units: vec!["1".to_string(); ACTION_SIZE],
    };
    let roles = batch
        .roles()
        .iter()
        .map(|&r| pb::RoleSpec {
            role: role_to_pb(r) as i32,
            agent_controlled: batch.is_agent_role(r),
            observation: Some(observation.clone()),
            action: Some(action.clone()),
        })
        .collect();
    pb::SessionSpec {
        scenario: scenario_to_pb(opts.scenario) as i32,
        num_worlds: batch.num_worlds() as u32,
        seed: opts.seed,
        first_world_index: opts.first_world_index,
        autoreset: autoreset_to_pb(opts.autoreset) as i32,
        observation_scaling: scaling_to_pb(opts.scaling) as i32,
        control_period: cfg.control_period,
        roles,
        config_json: cfg.to_json(),
        observation_size: OBS_SIZE as u32,
        action_size: ACTION_SIZE as u32,
    }
}

/// Builds step responses whose arrays are slices of one reused buffer.
///
/// Each array is written into `buf` and split off as a [`Bytes`] that shares
/// the buffer. Once tonic has encoded and dropped the previous response, the
/// next [`StepEncoder::step_response`] reclaims the same memory, so a session
/// stepped one request at a time allocates nothing here after its first step.
/// If an earlier response is still alive, `reserve` falls back to a fresh
/// buffer: correctness never depends on the reuse.
#[derive(Debug, Default)]
pub struct StepEncoder {
    buf: BytesMut,
}

impl StepEncoder {
    /// One role's view of the batch after a step (the tests check it
    /// against a reference that allocates one `Bytes` per array).
    pub fn step_response(&mut self, batch: &Batch, role: Role, tick: u64) -> pb::StepResponse {
        let n = batch.num_worlds();
        let same_step = batch.options().autoreset == AutoresetMode::SameStep;
        // observations, rewards, dt_min (+ final ones), 4 flag/outcome bytes, episode_steps.
        let f64s = n * OBS_SIZE + 2 * n + if same_step { n * OBS_SIZE + n } else { 0 };
        self.buf.reserve(f64s * 8 + 4 * n + 4 * n);
        let observations = self.put_f64le(batch.observations(role));
        let rewards = self.put_f64le(batch.rewards(role));
        let terminated = self.put_flags(batch.terminated());
        let truncated = self.put_flags(batch.truncated());
        let dt_min = self.put_f64le(batch.dt_min(role));
        let outcome = {
            self.buf.extend(batch.outcomes().iter().map(|&o| o as u8));
            self.buf.split().freeze()
        };
        let (final_observations, final_dt_min) = if same_step {
            (
                self.put_f64le(batch.final_observations(role)),
                self.put_f64le(batch.final_dt_min(role)),
            )
        } else {
            (Bytes::new(), Bytes::new())
        };
        let reset = self.put_flags(batch.reset_flags());
        let episode_steps = {
            for v in batch.episode_steps() {
                self.buf.put_u32_le(*v);
            }
            self.buf.split().freeze()
        };
        pb::StepResponse {
            observations,
            rewards,
            terminated,
            truncated,
            dt_min,
            outcome,
            final_observations,
            final_dt_min,
            reset,
            tick,
            episode_steps,
        }
    }

    fn put_f64le(&mut self, values: &[f64]) -> Bytes {
        for v in values {
            self.buf.put_f64_le(*v);
        }
        self.buf.split().freeze()
    }

    fn put_flags(&mut self, values: &[bool]) -> Bytes {
        self.buf.extend(values.iter().map(|&b| u8::from(b)));
        self.buf.split().freeze()
    }
}

/// One role's view of the batch after a reset.
pub fn reset_response(batch: &Batch, role: Role, tick: u64) -> pb::ResetResponse {
    pb::ResetResponse {
        observations: encode_f64le(batch.observations(role)),
        dt_min: encode_f64le(batch.dt_min(role)),
        tick,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use uavsim::Outcome;

    /// Encodes flags as a packed U8 array of 0/1.
    fn encode_flags(values: &[bool]) -> Bytes {
        values
            .iter()
            .map(|&b| u8::from(b))
            .collect::<Vec<u8>>()
            .into()
    }

    /// Encodes outcomes as a packed U8 array of protocol `Outcome` values.
    fn encode_outcomes(values: &[Outcome]) -> Bytes {
        values.iter().map(|&o| o as u8).collect::<Vec<u8>>().into()
    }

    /// Encodes u32 values as a packed U32LE array.
    fn encode_u32le(values: &[u32]) -> Bytes {
        let mut out = Vec::with_capacity(values.len() * 4);
        for v in values {
            out.extend_from_slice(&v.to_le_bytes());
        }
        Bytes::from(out)
    }

    /// The reference: one freshly allocated `Bytes` per array, as the server
    /// encoded replies before [`StepEncoder`].
    fn step_response(batch: &Batch, role: Role, tick: u64) -> pb::StepResponse {
        let same_step = batch.options().autoreset == AutoresetMode::SameStep;
        pb::StepResponse {
            observations: encode_f64le(batch.observations(role)),
            rewards: encode_f64le(batch.rewards(role)),
            terminated: encode_flags(batch.terminated()),
            truncated: encode_flags(batch.truncated()),
            dt_min: encode_f64le(batch.dt_min(role)),
            outcome: encode_outcomes(batch.outcomes()),
            final_observations: if same_step {
                encode_f64le(batch.final_observations(role))
            } else {
                Bytes::new()
            },
            final_dt_min: if same_step {
                encode_f64le(batch.final_dt_min(role))
            } else {
                Bytes::new()
            },
            reset: encode_flags(batch.reset_flags()),
            tick,
            episode_steps: encode_u32le(batch.episode_steps()),
        }
    }

    #[test]
    fn f64le_round_trip_and_length_check() {
        let v = [0.0, 1.5, -2.25];
        let b = encode_f64le(&v);
        assert_eq!(decode_f64le("actions", &b, 3).unwrap(), v);
        let e = decode_f64le("actions", &b[..23], 3).unwrap_err();
        assert!(e.to_string().starts_with("actions:"), "{e}");
    }

    #[test]
    fn pooled_step_response_equals_the_allocating_one() {
        use uavsim::{BatchOptions, SimConfig};
        for autoreset in [AutoresetMode::NextStep, AutoresetMode::SameStep] {
            let mut opts = BatchOptions::new(Scenario::Intercept, 3, 7);
            opts.autoreset = autoreset;
            let mut batch = Batch::new(SimConfig::default(), opts).unwrap();
            batch.reset(None, None).unwrap();
            let mut enc = StepEncoder::default();
            let actions = vec![0.6; 3 * ACTION_SIZE];
            for tick in 1..40 {
                batch.step(&[&actions, &actions]).unwrap();
                for role in [Role::Evader, Role::Interceptor] {
                    let pooled = enc.step_response(&batch, role, tick);
                    assert_eq!(pooled, step_response(&batch, role, tick));
                }
            }
        }
    }

    #[test]
    fn decode_into_matches_decode() {
        let b = encode_f64le(&[1.0, -0.5]);
        let mut out = vec![9.0; 5];
        decode_f64le_into("actions", &b, 2, &mut out).unwrap();
        assert_eq!(out, vec![1.0, -0.5]);
        let e = decode_f64le_into("actions", &b[..9], 2, &mut out).unwrap_err();
        assert_eq!(
            e.to_string(),
            decode_f64le("actions", &b[..9], 2).unwrap_err().to_string()
        );
    }

    #[test]
    fn mask_rules() {
        assert_eq!(decode_mask(&[], 3).unwrap(), None);
        assert_eq!(
            decode_mask(&[1, 0, 1], 3).unwrap(),
            Some(vec![true, false, true])
        );
        assert!(decode_mask(&[1, 0], 3).is_err());
        let e = decode_mask(&[1, 2, 0], 3).unwrap_err();
        assert!(e.to_string().starts_with("mask[1]"), "{e}");
    }
}
