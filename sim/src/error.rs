//! The simulation's error types. The server maps these onto gRPC status
//! codes in one place; every variant says which input was wrong.

use thiserror::Error;

/// A bad setting, named by its dotted path (e.g. `dt_min.v_max`).
#[derive(Clone, Debug, Error, PartialEq)]
#[error("setting {field}: {reason}")]
pub struct ConfigError {
    /// Dotted path of the offending setting.
    pub field: String,
    /// What is wrong with it.
    pub reason: String,
}

impl ConfigError {
    /// A new error for `field`.
    pub fn new(field: impl Into<String>, reason: impl Into<String>) -> Self {
        Self {
            field: field.into(),
            reason: reason.into(),
        }
    }
}

/// Everything the simulation can refuse.
#[derive(Clone, Debug, Error, PartialEq)]
pub enum SimError {
    /// A setting is invalid.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// An array has the wrong number of values.
    #[error("{field}: expected {expected} values, got {got}")]
    WrongLength {
        /// Which array.
        field: &'static str,
        /// Values expected.
        expected: usize,
        /// Values received.
        got: usize,
    },
    /// An action is NaN or infinite.
    #[error("{field}[{index}]: {value} is not finite")]
    NonFiniteAction {
        /// Which array.
        field: &'static str,
        /// Flat index of the value.
        index: usize,
        /// The value.
        value: f64,
    },
    /// An action lies outside [0, 1].
    #[error("{field}[{index}]: {value} is outside [0, 1]")]
    ActionOutOfRange {
        /// Which array.
        field: &'static str,
        /// Flat index of the value.
        index: usize,
        /// The value.
        value: f64,
    },
    /// A parameter of a batch is invalid (e.g. zero worlds).
    #[error("{field}: {reason}")]
    InvalidArgument {
        /// Which parameter.
        field: &'static str,
        /// What is wrong.
        reason: String,
    },
    /// The role does not exist in this scenario or is not agent-controlled.
    #[error("role {role} is not an agent role of this batch")]
    NotAnAgentRole {
        /// The role asked for.
        role: crate::Role,
    },
    /// The wrong number of action arrays was given to a step.
    #[error("expected actions for {expected} agent roles, got {got}")]
    WrongRoleCount {
        /// Agent roles of the batch.
        expected: usize,
        /// Arrays given.
        got: usize,
    },
    /// A world must be reset before it can be stepped.
    #[error("world {world} needs a reset before it can be stepped ({why})")]
    NeedsReset {
        /// Index of the first such world.
        world: usize,
        /// Why: never reset, or its episode ended with autoreset disabled.
        why: &'static str,
    },
}
