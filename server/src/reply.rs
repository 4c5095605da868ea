//! The one response encoder of the session layer: a batch's state after a
//! tick as the protocol's Step and Reset replies.
//!
//! Sessions hand their batch to this module and get back a [`Reply`]; no
//! other protobuf type reaches them. The step encoder writes every array of
//! a reply into one reused buffer, so that a warm single-agent step
//! allocates nothing in this crate.

use bytes::{BufMut, Bytes, BytesMut};
use uavsim::{AutoresetMode, Batch, Role};
use uavsim_proto::v1 as pb;

use crate::error::{Error, Reason, Result};

/// What one agent receives when its tick completes.
// Not boxed: a reply is built once and moved once, and a Box would cost an
// allocation per agent and tick.
#[allow(clippy::large_enum_variant)]
#[derive(Clone, Debug)]
pub enum Reply {
    /// The agent's view of a step tick.
    Step(pb::StepResponse),
    /// The agent's view of a reset tick.
    Reset(pb::ResetResponse),
}

impl Reply {
    /// The step reply (INTERNAL if a step got a reset's: a bug).
    pub fn into_step(self) -> Result<pb::StepResponse> {
        match self {
            Reply::Step(r) => Ok(r),
            Reply::Reset(_) => Err(Error::refused(Reason::Internal, "a step got a reset reply")),
        }
    }

    /// The reset reply (INTERNAL if a reset got a step's: a bug).
    pub fn into_reset(self) -> Result<pb::ResetResponse> {
        match self {
            Reply::Reset(r) => Ok(r),
            Reply::Step(_) => Err(Error::refused(Reason::Internal, "a reset got a step reply")),
        }
    }
}

/// Encodes f64 values as a packed F64LE array.
pub(crate) fn encode_f64le(values: &[f64]) -> Bytes {
    let mut out = Vec::with_capacity(values.len() * 8);
    for v in values {
        out.extend_from_slice(&v.to_le_bytes());
    }
    Bytes::from(out)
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
        let k = batch.observation_size();
        let f64s = n * k + 2 * n + if same_step { n * k + n } else { 0 };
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
            shared_results: false,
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
            shared_results: false,
        }
    }

    #[test]
    fn pooled_step_response_equals_the_allocating_one() {
        use uavsim::{BatchOptions, Scenario, SimConfig, ACTION_SIZE};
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
}
