//! The 3-D quadrotor: a rigid body with four rotors in X configuration,
//! flying through the same atmosphere, drag and integrator as the 2-D UAV.
//!
//! Frames: the world is (x, y, z) with z the height H above ground; the body
//! has x forward, y left and z along the thrust. Attitude is the unit
//! quaternion taking body vectors to world vectors; body rates are in the
//! body frame. The default [`Quad3Params`] match the 2-D UAV's mass, total
//! thrust, hover throttle, drag (so its top speeds) and pitch response, so
//! that a 3-D flight kept in the x-z plane by symmetric rotor commands *is* a
//! 2-D flight ([`planar`] maps one onto the other).
//!
//! On that physics: the 27 observations ([`observation`]), the world of
//! all three scenarios ([`World3`], with the scripted interceptor
//! [`ScriptedInterceptor3`] of scenario 2 and the spawn rules in
//! [`spawn`]) and the baseline pilot ([`Pilot3`]), which flies either role.

pub mod dynamics;
pub mod interceptor;
pub mod observation;
pub mod params;
pub mod pilot;
pub mod planar;
pub mod spawn;
pub mod world;

pub use dynamics::{Dynamics3, Quad3State, RotorCommands};
pub use interceptor::ScriptedInterceptor3;
pub use observation::{Mover3, ACTION3_SIZE, OBS3_SIZE};
pub use params::{Quad3Params, ROTOR_COUNT};
pub use pilot::Pilot3;
pub use world::{StepReport3, World3, World3Context};
