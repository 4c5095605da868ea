//! Decoded answers of Reset and Step.

use uavsim_proto::v1 as pb;

use crate::codec::{self, check_len};
use crate::error::Result;
use crate::types::{outcome_from_u8, Outcome};

/// What a reset returns, decoded.
#[derive(Clone, Debug, PartialEq)]
pub struct ResetOutput {
    /// N x 13 observations of this role, row-major (worlds outside the mask
    /// keep their current observation).
    pub observations: Vec<f64>,
    /// N: this role's dt_min in the current state.
    pub dt_min: Vec<f64>,
    /// The tick this reset completed.
    pub tick: u64,
    obs_size: usize,
}

impl ResetOutput {
    pub(crate) fn decode(m: pb::ResetResponse, n: usize, obs_size: usize) -> Result<Self> {
        let observations = codec::decode_f64_le(&m.observations)?;
        check_len("reset.observations", &observations, n * obs_size)?;
        let dt_min = codec::decode_f64_le(&m.dt_min)?;
        check_len("reset.dt_min", &dt_min, n)?;
        Ok(Self {
            observations,
            dt_min,
            tick: m.tick,
            obs_size,
        })
    }

    /// The observation row of world `i`.
    pub fn obs(&self, i: usize) -> &[f64] {
        &self.observations[i * self.obs_size..(i + 1) * self.obs_size]
    }

    /// N, the number of worlds.
    pub fn num_worlds(&self) -> usize {
        self.dt_min.len()
    }
}

/// What a step returns, decoded: all arrays have one entry (or one row) per
/// world.
#[derive(Clone, Debug, PartialEq)]
pub struct StepOutput {
    /// N x 13 observations after the step, row-major.
    pub observations: Vec<f64>,
    /// N: this role's reward for the step.
    pub rewards: Vec<f64>,
    /// N: the episode ended by a terminal condition.
    pub terminated: Vec<bool>,
    /// N: the episode hit the time limit.
    pub truncated: Vec<bool>,
    /// N: this role's dt_min in the new state.
    pub dt_min: Vec<f64>,
    /// N: why (or whether) each episode ended.
    pub outcome: Vec<Outcome>,
    /// SAME_STEP autoreset only: N x 13 final observation of each world that
    /// ended this step (zeros elsewhere). Empty in other modes.
    pub final_observations: Vec<f64>,
    /// SAME_STEP autoreset only: N dt_min values in that final state.
    pub final_dt_min: Vec<f64>,
    /// N: this step reset the world instead of stepping it (NEXT_STEP), or
    /// reset it after it ended (SAME_STEP).
    pub reset: Vec<bool>,
    /// N: steps taken in the current episode.
    pub episode_steps: Vec<u32>,
    /// The tick this step completed.
    pub tick: u64,
    obs_size: usize,
}

impl StepOutput {
    pub(crate) fn decode(m: pb::StepResponse, n: usize, obs_size: usize) -> Result<Self> {
        let observations = codec::decode_f64_le(&m.observations)?;
        check_len("step.observations", &observations, n * obs_size)?;
        let rewards = codec::decode_f64_le(&m.rewards)?;
        check_len("step.rewards", &rewards, n)?;
        let terminated = codec::decode_bool_u8(&m.terminated);
        check_len("step.terminated", &terminated, n)?;
        let truncated = codec::decode_bool_u8(&m.truncated);
        check_len("step.truncated", &truncated, n)?;
        let dt_min = codec::decode_f64_le(&m.dt_min)?;
        check_len("step.dt_min", &dt_min, n)?;
        let outcome = m
            .outcome
            .iter()
            .map(|&b| outcome_from_u8(b))
            .collect::<Result<Vec<_>>>()?;
        check_len("step.outcome", &outcome, n)?;
        let final_observations = codec::decode_f64_le(&m.final_observations)?;
        if !final_observations.is_empty() {
            check_len("step.final_observations", &final_observations, n * obs_size)?;
        }
        let final_dt_min = codec::decode_f64_le(&m.final_dt_min)?;
        if !final_dt_min.is_empty() {
            check_len("step.final_dt_min", &final_dt_min, n)?;
        }
        let reset = codec::decode_bool_u8(&m.reset);
        if !reset.is_empty() {
            check_len("step.reset", &reset, n)?;
        }
        let episode_steps = codec::decode_u32_le(&m.episode_steps)?;
        if !episode_steps.is_empty() {
            check_len("step.episode_steps", &episode_steps, n)?;
        }
        Ok(Self {
            observations,
            rewards,
            terminated,
            truncated,
            dt_min,
            outcome,
            final_observations,
            final_dt_min,
            reset,
            episode_steps,
            tick: m.tick,
            obs_size,
        })
    }

    /// N, the number of worlds.
    pub fn num_worlds(&self) -> usize {
        self.rewards.len()
    }

    /// The observation row of world `i`.
    pub fn obs(&self, i: usize) -> &[f64] {
        &self.observations[i * self.obs_size..(i + 1) * self.obs_size]
    }

    /// The final observation row of world `i` (SAME_STEP autoreset only).
    pub fn final_obs(&self, i: usize) -> Option<&[f64]> {
        self.final_observations
            .get(i * self.obs_size..(i + 1) * self.obs_size)
    }

    /// True when world `i`'s episode ended this step (terminated or
    /// truncated).
    pub fn done(&self, i: usize) -> bool {
        self.terminated[i] || self.truncated[i]
    }

    /// True when this step reset world `i` (`reset` may be empty on servers
    /// that omit it; then false).
    pub fn was_reset(&self, i: usize) -> bool {
        self.reset.get(i).copied().unwrap_or(false)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn decodes_and_checks_lengths() {
        let n = 2;
        let m = pb::StepResponse {
            observations: codec::encode_f64_le(&[1.0; 26]),
            rewards: codec::encode_f64_le(&[0.5, -1.0]),
            terminated: vec![0, 1].into(),
            truncated: vec![0, 0].into(),
            dt_min: codec::encode_f64_le(&[3.0, 4.0]),
            outcome: vec![0, 1].into(),
            reset: vec![0, 0].into(),
            episode_steps: [3u32, 9]
                .iter()
                .flat_map(|v| v.to_le_bytes())
                .collect::<Vec<u8>>()
                .into(),
            tick: 12,
            ..Default::default()
        };
        let out = StepOutput::decode(m.clone(), n, 13).unwrap();
        assert_eq!(out.outcome, vec![Outcome::Running, Outcome::Reached]);
        assert!(out.done(1) && !out.done(0));
        assert_eq!(out.obs(1).len(), 13);
        assert_eq!(out.episode_steps, vec![3, 9]);
        assert!(out.final_obs(0).is_none());
        let err = StepOutput::decode(m.clone(), 3, 13).unwrap_err();
        assert!(err.message().contains("step.observations"), "{err}");
        let bad = pb::StepResponse {
            outcome: vec![0, 99].into(),
            ..m
        };
        assert!(StepOutput::decode(bad, n, 13)
            .unwrap_err()
            .message()
            .contains("outcome"));
    }
}

/// Each world's bodies in world coordinates (GetWorldStates), decoded.
#[derive(Clone, Debug, PartialEq)]
pub struct WorldStates {
    /// The tick the states follow.
    pub tick: u64,
    /// The names of one world's values, in order (`t`, `evader_x`, ...).
    pub names: Vec<String>,
    /// N x `names.len()` values, row-major.
    pub states: Vec<f64>,
}

impl WorldStates {
    pub(crate) fn decode(m: pb::WorldStates, n: usize) -> Result<Self> {
        let states = codec::decode_f64_le(&m.states)?;
        check_len("world_states.states", &states, n * m.names.len())?;
        Ok(Self {
            tick: m.tick,
            names: m.names,
            states,
        })
    }

    /// The values of world `i`.
    pub fn world(&self, i: usize) -> &[f64] {
        let k = self.names.len();
        &self.states[i * k..(i + 1) * k]
    }

    /// World `i`'s value called `name`, if the server sends one.
    pub fn value(&self, i: usize, name: &str) -> Option<f64> {
        let j = self.names.iter().position(|n| n == name)?;
        Some(self.world(i)[j])
    }
}
