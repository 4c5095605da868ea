//! Small domain enums shared by the whole crate.

use serde::{Deserialize, Serialize};
use std::fmt;

/// The paper's three scenarios.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Scenario {
    /// Scenario 1: fly to a random fixed point with a required velocity.
    FlyToPoint,
    /// Scenario 2: fly to the point while a scripted interceptor chases the UAV.
    Evade,
    /// Scenario 3: a second UAV with its own agent intercepts the first.
    Intercept,
}

impl Scenario {
    /// Every role present in this scenario, evader first.
    pub fn roles(self) -> &'static [Role] {
        match self {
            Scenario::FlyToPoint | Scenario::Evade => &[Role::Evader],
            Scenario::Intercept => &[Role::Evader, Role::Interceptor],
        }
    }

    /// The snake_case name.
    pub fn name(self) -> &'static str {
        match self {
            Scenario::FlyToPoint => "fly_to_point",
            Scenario::Evade => "evade",
            Scenario::Intercept => "intercept",
        }
    }
}

impl fmt::Display for Scenario {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// A UAV an agent (or the baseline pilot) can control.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Role {
    /// The UAV flying to its target point (all scenarios).
    Evader,
    /// The intercepting UAV of scenario 3.
    Interceptor,
}

impl Role {
    /// Index of the role's UAV inside a world (evader 0, interceptor 1).
    pub fn index(self) -> usize {
        match self {
            Role::Evader => 0,
            Role::Interceptor => 1,
        }
    }

    /// The snake_case name.
    pub fn name(self) -> &'static str {
        match self {
            Role::Evader => "evader",
            Role::Interceptor => "interceptor",
        }
    }
}

impl fmt::Display for Role {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// Why an episode ended; `Running` while it goes on. The discriminants are
/// the protocol's `Outcome` values.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
#[repr(u8)]
pub enum Outcome {
    /// The episode goes on.
    #[default]
    Running = 0,
    /// The evader came within L_stop of its target.
    Reached = 1,
    /// The interceptor came within the interception radius of the evader.
    Intercepted = 2,
    /// The evader left the arena.
    EvaderOutOfBounds = 3,
    /// The evader's |omega| exceeded the limit.
    EvaderSpin = 4,
    /// The interceptor UAV left the arena.
    InterceptorOutOfBounds = 5,
    /// The interceptor UAV's |omega| exceeded the limit.
    InterceptorSpin = 6,
    /// The time limit was reached (truncation).
    TimeLimit = 7,
}

impl Outcome {
    /// True for outcomes that terminate the episode (all but running and the time limit).
    pub fn is_terminal(self) -> bool {
        !matches!(self, Outcome::Running | Outcome::TimeLimit)
    }

    /// True when the episode is over, by termination or truncation.
    pub fn is_done(self) -> bool {
        self != Outcome::Running
    }
}

/// What happens to a world on the step after its episode ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AutoresetMode {
    /// The next step resets the world, ignoring its actions (gymnasium's default).
    #[default]
    NextStep,
    /// The terminal step resets at once and reports the final observation aside.
    SameStep,
    /// Ended worlds must be reset explicitly; stepping one is an error.
    Disabled,
}

/// How observations are reported.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ObservationScaling {
    /// SI units and radians.
    #[default]
    Raw,
    /// Each value divided by its spec's `scale`.
    Normalized,
}
