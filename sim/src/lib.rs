//! # uavsim: the UAV world of Tovarnov & Bykov as a pure simulation library
//!
//! A 2-D quadrotor (thrust, gravity, drag, ISA air density) in the (x, H)
//! plane, the Bezier flight-time estimate [`dt_min`](bezier::dt_min) and the
//! reward built on it, and the paper's three scenarios
//! ([`Scenario::FlyToPoint`], [`Scenario::Evade`], [`Scenario::Intercept`]).
//! Where the paper is wrong or silent the model makes a choice, and every
//! such choice is a field of [`SimConfig`] (all listed, with their defaults
//! and bounds, in `docs/settings.md`).
//!
//! [`world3d`] is the same world in 3-D: a four-rotor quadrotor whose
//! planar flights are the 2-D UAV's, 27 observations, scenarios 1 and 2 with the
//! reward unchanged, and a pilot; a batch of it is `BatchOptions::dimensions = 3`.
//!
//! No async, no networking, no I/O: the server wraps [`Batch`], which steps N
//! independent worlds from flat arrays, deterministically from
//! (seed, world index, episode index) whatever the batch size or thread count.
//!
//! ```
//! use uavsim::{Batch, BatchOptions, Role, Scenario, SimConfig};
//! let mut batch = Batch::new(SimConfig::default(), BatchOptions::new(Scenario::FlyToPoint, 4, 7)).unwrap();
//! batch.reset(None, None).unwrap();
//! let actions = vec![0.6; 4 * 2];
//! batch.step(&[&actions]).unwrap();
//! assert_eq!(batch.observations(Role::Evader).len(), 4 * 13);
//! ```
#![warn(missing_docs)]

pub mod atmosphere;
pub mod batch;
pub mod bezier;
pub mod config;
pub mod dynamics;
pub mod error;
pub mod intercept;
pub mod interceptor;
pub mod observation;
pub mod overrides;
pub mod pilot;
pub mod poly;
pub mod spawn;
pub mod types;
pub mod validate;
pub mod world;
pub mod world3d;

pub use batch::{
    Batch, BatchOptions, TickCost, MAX_ACTION_REPEAT, MAX_WORLDS, WORLD_STATE_NAMES,
    WORLD_STATE_SIZE,
};
pub use bezier::{dt_min, DtMinLimits};
pub use config::SimConfig;
pub use error::{ConfigError, SimError};
pub use observation::{ObservationSpec, ACTION_NAMES, ACTION_SIZE, OBSERVATION_NAMES, OBS_SIZE};
pub use pilot::Pilot;
pub use types::{AutoresetMode, ObservationScaling, Outcome, Role, Scenario};
pub use world::{World, WorldContext};
