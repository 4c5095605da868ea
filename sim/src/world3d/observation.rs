//! The 3-D analogue of the paper's 13 observations: 27 values, every
//! direction a unit vector in the body frame, so that nothing depends on the
//! heading (rotating the scene about the vertical leaves them unchanged).

use nalgebra::Vector3;

use crate::world3d::dynamics::Quad3State;

/// Observations per role and world in 3-D.
pub const OBS3_SIZE: usize = 27;
/// Actions per role and world in 3-D: one command per rotor.
pub const ACTION3_SIZE: usize = 4;

/// Names of the 3-D observations, in order. `_bx`, `_by`, `_bz` are a unit
/// vector's components in the body frame (x forward, y left, z thrust).
pub const OBSERVATION3_NAMES: [&str; OBS3_SIZE] = [
    "H", "p", "q", "r", "down_bx", "down_by", "down_bz", "speed", "vel_bx", "vel_by", "vel_bz",
    "L_D", "los_D_bx", "los_D_by", "los_D_bz", "v_D", "vel_D_bx", "vel_D_by", "vel_D_bz", "L_M",
    "los_M_bx", "los_M_by", "los_M_bz", "v_M", "vel_M_bx", "vel_M_by", "vel_M_bz",
];

/// Units of the 3-D observations.
pub const OBSERVATION3_UNITS: [&str; OBS3_SIZE] = [
    "m", "rad/s", "rad/s", "rad/s", "1", "1", "1", "m/s", "1", "1", "1", "m", "1", "1", "1", "m/s",
    "1", "1", "1", "m", "1", "1", "1", "m/s", "1", "1", "1",
];

/// Names of the 3-D actions, in rotor order (front-left, rear-left,
/// rear-right, front-right).
pub const ACTION3_NAMES: [&str; ACTION3_SIZE] = ["a0", "a1", "a2", "a3"];

/// A point an observation refers to in 3-D: a position and a velocity.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct Mover3 {
    /// Position (x, y, H), m.
    pub pos: Vector3<f64>,
    /// Velocity, m/s.
    pub vel: Vector3<f64>,
}

/// `v` as (norm, unit vector); the zero vector's direction is zero.
#[inline]
fn split(v: Vector3<f64>) -> (f64, Vector3<f64>) {
    let n = v.norm();
    if n > 0.0 {
        (n, v / n)
    } else {
        (0.0, Vector3::zeros())
    }
}

/// Writes the 27 raw observations of `uav` flying to `target` (with its
/// required velocity), with an optional opponent (its 8 values 0 without).
/// The world-frame vectors are expressed in the body frame: the direction of
/// gravity, the UAV's velocity, the lines of sight to D and to the opponent
/// and their velocities.
#[inline]
pub fn observe3(uav: &Quad3State, target: &Mover3, opponent: Option<&Mover3>, out: &mut [f64]) {
    let to_body = uav.attitude.inverse();
    let down = to_body * -Vector3::z();
    let (speed, vel) = split(to_body * uav.vel);
    out[0] = uav.pos.z;
    out[1..4].copy_from_slice(uav.rates.as_slice());
    out[4..7].copy_from_slice(down.as_slice());
    out[7] = speed;
    out[8..11].copy_from_slice(vel.as_slice());
    let mut relative = |m: &Mover3, at: usize| {
        let (dist, los) = split(to_body * (m.pos - uav.pos));
        let (v, dir) = split(to_body * m.vel);
        out[at] = dist;
        out[at + 1..at + 4].copy_from_slice(los.as_slice());
        out[at + 4] = v;
        out[at + 5..at + 8].copy_from_slice(dir.as_slice());
    };
    relative(target, 11);
    match opponent {
        Some(m) => relative(m, 19),
        None => out[19..27].fill(0.0),
    }
}
