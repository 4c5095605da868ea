//! The learned interceptor of scenario 3: where it spawns, and what it is
//! rewarded and shown for ([`InterceptorObjective`]).
//!
//! The paper's interceptor pursues the evader and nothing else. The other
//! objectives are this project's additions for research on the self-play
//! race; each is one named task with its own reward and observation, so no
//! combination of independent switches is left undefined.

use serde::{Deserialize, Serialize};

/// What the interceptor of scenario 3 is rewarded for and what its target
/// terms (L_D, |v_D|, phi_D, gamma_D) describe.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum InterceptorObjective {
    /// The paper's task. Its dt_min reward and its target terms aim at the
    /// evader's current position, with a required velocity of `speed_ratio`
    /// |v_evader| along the line of sight (a pursuit reward). Nothing is taken
    /// when the evader reaches D.
    #[default]
    Pursue,
    /// The paper's pursuit reward, but its target terms show the evader's
    /// target D and v_D (which the paper's interceptor cannot see), and it
    /// loses `arrival_penalty` when the evader reaches D.
    Defend,
    /// A guard: its dt_min reward and its target terms aim at D at rest, and
    /// it loses `arrival_penalty` when the evader reaches D. The server's
    /// pilot interceptor flies to D under this objective too.
    Guard,
}

/// Where an interceptor's dt_min reward aims.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Aim {
    /// The evader, with `speed_ratio` |v_evader| along the line of sight.
    Evader,
    /// The evader's target point D, at rest.
    TargetAtRest,
}

impl InterceptorObjective {
    /// Where the reward aims.
    pub fn aim(self) -> Aim {
        match self {
            Self::Pursue | Self::Defend => Aim::Evader,
            Self::Guard => Aim::TargetAtRest,
        }
    }

    /// Whether the target terms show the evader's own target (D, v_D) rather
    /// than the interceptor's [`aim`](Self::aim).
    pub fn sees_evader_target(self) -> bool {
        self == Self::Defend
    }

    /// Whether `intercept.arrival_penalty` applies; the paper's pursuit has
    /// no such penalty, so a non-zero one is refused with it.
    pub fn has_arrival_penalty(self) -> bool {
        self != Self::Pursue
    }
}

/// The settings of the learned interceptor of scenario 3.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct InterceptParams {
    /// It starts uniformly within this distance of the evader's target D, m.
    pub spawn_radius: f64,
    /// Its required speed at its target is this times the evader's speed
    /// (when it aims at the evader).
    pub speed_ratio: f64,
    /// What it is rewarded for and shown.
    pub objective: InterceptorObjective,
    /// Taken from its reward on the step the evader reaches D (`defend` and
    /// `guard` only). With `penalty` (100) the terminal outcomes are
    /// symmetric, which gives the interceptor a reason to guard D.
    pub arrival_penalty: f64,
}

impl Default for InterceptParams {
    fn default() -> Self {
        Self {
            spawn_radius: 500.0,
            speed_ratio: 1.2,
            objective: InterceptorObjective::Pursue,
            arrival_penalty: 0.0,
        }
    }
}

impl InterceptParams {
    /// The penalty the interceptor loses when the evader reaches D.
    pub fn arrival_penalty(&self) -> f64 {
        if self.objective.has_arrival_penalty() {
            self.arrival_penalty
        } else {
            0.0
        }
    }
}
