//! The 3-D analogue of the paper's 13 observations: 27 values, every
//! direction a unit vector in the body frame, so that nothing depends on the
//! heading (rotating the scene about the vertical leaves them unchanged).

use nalgebra::{Matrix3, Vector3};

use crate::config::SimConfig;
use crate::observation::ObservationSpec;
use crate::types::ObservationScaling;
use crate::world3d::dynamics::Quad3State;
use crate::world3d::params::Quad3Params;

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

/// Names, units, bounds and scales of the 27 observations under `cfg` and
/// `quad`, as reported under `scaling`. The bounds hold for every
/// observation, terminal steps included, as in 2-D: the arena plus 100 m;
/// the spin limit plus two control periods of the largest angular
/// acceleration (the rotors' torque and the gyroscopic term at that limit);
/// speeds up to 120 m/s; distances up to 3 arena diagonals plus 200 m.
pub fn spec3(cfg: &SimConfig, quad: &Quad3Params, scaling: ObservationScaling) -> ObservationSpec {
    let arena = &cfg.arena;
    let margin = 100.0;
    let (wx, wh) = (arena.x.width(), arena.h.width());
    let diag = (2.0 * wx * wx + wh * wh).sqrt();
    let l_max = 3.0 * diag + 2.0 * margin;
    let inertia = Matrix3::from_fn(|r, c| quad.inertia[r][c]);
    let eig = inertia.symmetric_eigenvalues();
    let (i_min, i_max) = (eig.min(), eig.max());
    let f = quad.max_thrust_sea_level;
    let lever = quad.arm * std::f64::consts::FRAC_1_SQRT_2;
    let torque =
        (8.0 * (lever * f).powi(2) + (2.0 * quad.yaw_torque_per_thrust * f).powi(2)).sqrt();
    let w = cfg.omega_limit;
    let omega_max = w + (torque / i_min + w * w * i_max / i_min) * cfg.control_period * 2.0;
    let speed_max = 120.0_f64.max(cfg.evade.speed.max * 1.5);
    let mut low = [-1.0; OBS3_SIZE];
    let mut high = [1.0; OBS3_SIZE];
    let mut scale = [1.0; OBS3_SIZE];
    let h_scale = arena.h.max.abs().max(arena.h.min.abs()).max(1.0);
    (low[0], high[0], scale[0]) = (arena.h.min - margin, arena.h.max + margin, h_scale);
    for k in 1..4 {
        (low[k], high[k], scale[k]) = (-omega_max, omega_max, w);
    }
    let v = cfg.dt_min.v_max;
    // speed, L_D, v_D, L_M, v_M.
    for (k, top, sc) in [
        (7, speed_max, v),
        (11, l_max, diag),
        (15, speed_max, v),
        (19, l_max, diag),
        (23, speed_max, v),
    ] {
        (low[k], high[k], scale[k]) = (0.0, top, sc);
    }
    ObservationSpec {
        names: OBSERVATION3_NAMES.to_vec(),
        units: OBSERVATION3_UNITS.to_vec(),
        low: low.to_vec(),
        high: high.to_vec(),
        scale: scale.to_vec(),
    }
    .scaled(scaling)
}
