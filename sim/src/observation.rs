//! The 13 observations of the paper, their names, units, bounds and scales.

use std::f64::consts::PI;

use crate::config::SimConfig;
use crate::dynamics::UavState;
use crate::types::ObservationScaling;

/// Number of observations per role and world.
pub const OBS_SIZE: usize = 13;
/// Number of actions per role and world.
pub const ACTION_SIZE: usize = 2;

/// Names of the observations, in the paper's order.
pub const OBSERVATION_NAMES: [&str; OBS_SIZE] = [
    "H", "omega", "alpha", "beta", "speed", "L_D", "v_D", "phi_D", "gamma_D", "L_M", "v_M",
    "phi_M", "gamma_M",
];

/// Units of the observations.
pub const OBSERVATION_UNITS: [&str; OBS_SIZE] = [
    "m", "rad/s", "rad", "rad", "m/s", "m", "m/s", "rad", "rad", "m", "m/s", "rad", "rad",
];

/// Names of the actions.
pub const ACTION_NAMES: [&str; ACTION_SIZE] = ["a1", "a2"];

/// Names, units, bounds and scales of one role's observation array (13
/// values in 2-D, 27 in 3-D).
#[derive(Clone, Debug, PartialEq)]
pub struct ObservationSpec {
    /// Names in order.
    pub names: Vec<&'static str>,
    /// Units in order.
    pub units: Vec<&'static str>,
    /// Lower bounds, as reported (after scaling).
    pub low: Vec<f64>,
    /// Upper bounds, as reported (after scaling).
    pub high: Vec<f64>,
    /// The divisor of each value under [`ObservationScaling::Normalized`].
    pub scale: Vec<f64>,
}

impl ObservationSpec {
    /// The spec for `cfg` under `scaling`.
    ///
    /// Bounds hold for every observation a world reports, terminal steps
    /// included: the arena plus a margin larger than one control period of
    /// motion, the spin limit plus one period of angular acceleration, and
    /// speeds up to 120 m/s (1.2 times the fastest UAV, which tops out near
    /// 37 m/s, or the scripted interceptor's top speed).
    pub fn new(cfg: &SimConfig, scaling: ObservationScaling) -> Self {
        let arena = &cfg.arena;
        let margin = 100.0;
        let diag = (arena.x.max - arena.x.min).hypot(arena.h.max - arena.h.min);
        // The scripted interceptor is not confined to the arena; it can trail by its spawn radius.
        let l_max = 3.0 * diag + 2.0 * margin;
        let omega_max = cfg.omega_limit
            + cfg.uav.arm * 2.0 * cfg.uav.max_thrust_sea_level / cfg.uav.inertia
                * cfg.control_period
                * 2.0;
        let speed_max = 120.0_f64.max(cfg.evade.speed.max * 1.5);
        let low = [
            arena.h.min - margin,
            -omega_max,
            -PI,
            -PI,
            0.0,
            0.0,
            0.0,
            -PI,
            -PI,
            0.0,
            0.0,
            -PI,
            -PI,
        ];
        let high = [
            arena.h.max + margin,
            omega_max,
            PI,
            PI,
            speed_max,
            l_max,
            speed_max,
            PI,
            PI,
            l_max,
            speed_max,
            PI,
            PI,
        ];
        let h_scale = arena.h.max.abs().max(arena.h.min.abs()).max(1.0);
        let l_scale = diag;
        let scale = [
            h_scale,
            cfg.omega_limit,
            PI,
            PI,
            cfg.dt_min.v_max,
            l_scale,
            cfg.dt_min.v_max,
            PI,
            PI,
            l_scale,
            cfg.dt_min.v_max,
            PI,
            PI,
        ];
        Self {
            names: OBSERVATION_NAMES.to_vec(),
            units: OBSERVATION_UNITS.to_vec(),
            low: low.to_vec(),
            high: high.to_vec(),
            scale: scale.to_vec(),
        }
        .scaled(scaling)
    }

    /// The bounds as reported under `scaling` (the spec is built raw).
    pub(crate) fn scaled(mut self, scaling: ObservationScaling) -> Self {
        if scaling == ObservationScaling::Normalized {
            for ((lo, hi), sc) in self
                .low
                .iter_mut()
                .zip(self.high.iter_mut())
                .zip(self.scale.iter())
            {
                *lo /= sc;
                *hi /= sc;
            }
        }
        self
    }
}

/// Maps an angle onto (-pi, pi].
#[inline]
pub fn wrap_angle(x: f64) -> f64 {
    if x > -PI && x <= PI {
        return x;
    }
    let two_pi = 2.0 * PI;
    // rem_euclid(x, 2 pi), with its fmod done by `rem_two_pi`.
    let r = rem_two_pi(x);
    let r = if r < 0.0 { r + two_pi } else { r };
    if r > PI {
        r - two_pi
    } else {
        r
    }
}

/// `x % (2 pi)` (C's fmod), to the bit, without the generic fmod loop for
/// |x| < 512 pi: subtracting 2^k 2 pi from an r in [2^k 2 pi, 2^(k+1) 2 pi)
/// is exact (Sterbenz), so the reduction from the top power down is exact,
/// as fmod is.
#[inline]
fn rem_two_pi(x: f64) -> f64 {
    let two_pi = 2.0 * PI;
    let a = x.abs();
    // NaN and infinities take fmod's own path too.
    if a.is_nan() || a >= 256.0 * two_pi {
        return x % two_pi;
    }
    let mut r = a;
    // Branch-free: which powers come off depends on the angle, unpredictably.
    for k in (0..8).rev() {
        let m = two_pi * (1u32 << k) as f64;
        let less = r - m;
        r = if r >= m { less } else { r };
    }
    r.copysign(x)
}

/// Direction of a vector, 0 for the zero vector.
#[inline]
fn direction(x: f64, y: f64) -> f64 {
    if x == 0.0 && y == 0.0 {
        0.0
    } else {
        y.atan2(x)
    }
}

/// A point the observation refers to: a position and a velocity.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct Mover {
    /// Position (x, H), m.
    pub pos: [f64; 2],
    /// Velocity, m/s.
    pub vel: [f64; 2],
}

/// A velocity's speed and direction (0 for the zero vector): constant for a
/// target that keeps its velocity, so a world computes it once per episode
/// instead of an `atan2` and a square root per observation.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct Motion {
    /// |v|, m/s.
    pub speed: f64,
    /// Direction of v, rad.
    pub direction: f64,
}

impl Motion {
    /// The speed and direction of `vel`.
    #[inline]
    pub fn of(vel: [f64; 2]) -> Self {
        Self {
            speed: (vel[0] * vel[0] + vel[1] * vel[1]).sqrt(),
            direction: direction(vel[0], vel[1]),
        }
    }
}

/// Writes the 13 raw observations of UAV `uav` flying to `target` (with its
/// required velocity) with an optional opposing aircraft.
///
/// Conventions (docs/settings.md): alpha = wrap(theta_v - beta) (0 at rest),
/// phi = wrap(theta_LOS - beta), gamma = wrap(theta_LOS - theta_v_other);
/// directions of zero vectors are 0; the four M values are 0 without an
/// opponent.
#[inline]
pub fn observe(uav: &UavState, target: &Mover, opponent: Option<&Mover>, out: &mut [f64]) {
    observe_moving(uav, target, Motion::of(target.vel), opponent, out);
}

/// [`observe`] with the target's [`Motion`] supplied (it must be
/// `Motion::of(target.vel)`); the values are the same to the bit.
#[inline]
pub fn observe_moving(
    uav: &UavState,
    target: &Mover,
    target_motion: Motion,
    opponent: Option<&Mover>,
    out: &mut [f64],
) {
    let speed = uav.speed();
    let alpha = if speed == 0.0 {
        0.0
    } else {
        wrap_angle(uav.vy.atan2(uav.vx) - uav.beta)
    };
    let (l_d, phi_d, gamma_d, v_d) = relative(uav, target.pos, target_motion);
    out[0] = uav.h;
    out[1] = uav.omega;
    out[2] = alpha;
    out[3] = wrap_angle(uav.beta);
    out[4] = speed;
    out[5] = l_d;
    out[6] = v_d;
    out[7] = phi_d;
    out[8] = gamma_d;
    if let Some(m) = opponent {
        let (l_m, phi_m, gamma_m, v_m) = relative(uav, m.pos, Motion::of(m.vel));
        out[9] = l_m;
        out[10] = v_m;
        out[11] = phi_m;
        out[12] = gamma_m;
    } else {
        out[9..13].fill(0.0);
    }
}

/// (distance, phi, gamma, other's speed).
#[inline]
fn relative(uav: &UavState, pos: [f64; 2], motion: Motion) -> (f64, f64, f64, f64) {
    let dx = pos[0] - uav.x;
    let dy = pos[1] - uav.h;
    let dist = (dx * dx + dy * dy).sqrt();
    let los = direction(dx, dy);
    (
        dist,
        wrap_angle(los - uav.beta),
        wrap_angle(los - motion.direction),
        motion.speed,
    )
}

/// Divides each value by its scale (in place).
#[inline]
pub fn apply_scaling(obs: &mut [f64], scale: &[f64]) {
    for (o, s) in obs.iter_mut().zip(scale.iter()) {
        *o /= s;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The reference: `rem_euclid` for every angle outside (-pi, pi].
    fn wrap_reference(x: f64) -> f64 {
        if x > -PI && x <= PI {
            return x;
        }
        let r = x.rem_euclid(2.0 * PI);
        if r > PI {
            r - 2.0 * PI
        } else {
            r
        }
    }

    #[test]
    fn wrap_angle_keeps_rem_euclids_bits() {
        let two_pi = 2.0 * PI;
        let mut xs = vec![
            PI,
            -PI,
            two_pi,
            -two_pi,
            3.0 * PI,
            -3.0 * PI,
            1e6,
            -1e6,
            f64::MIN_POSITIVE - two_pi,
        ];
        for k in [-2.0, -1.0, 1.0, 2.0] {
            let edge: f64 = k * PI;
            xs.extend([edge.next_up(), edge.next_down()]);
            let edge2 = k * two_pi;
            xs.extend([edge2.next_up(), edge2.next_down()]);
        }
        // A dense sweep of (-3 pi, 3 pi): the differences of wrapped angles.
        xs.extend((0..200_000).map(|i| -3.0 * PI + 6.0 * PI * i as f64 / 200_000.0));
        // Spun-up attitudes out to and past the fast reduction's range.
        xs.extend((0..200_000).map(|i| -2000.0 + 4000.0 * i as f64 / 200_000.0 + 1e-7 * i as f64));
        for k in 1..=512 {
            let m = k as f64 * two_pi;
            xs.extend([
                m,
                -m,
                m.next_up(),
                m.next_down(),
                -m.next_up(),
                -m.next_down(),
            ]);
        }
        for &x in &xs {
            let (got, want) = (rem_two_pi(x), x % two_pi);
            assert_eq!(
                got.to_bits(),
                want.to_bits(),
                "x = {x:e}: {got:e} vs fmod {want:e}"
            );
        }
        for x in xs {
            let (got, want) = (wrap_angle(x), wrap_reference(x));
            assert_eq!(
                got.to_bits(),
                want.to_bits(),
                "x = {x:e}: {got:e} vs {want:e}"
            );
            assert!(got > -PI && got <= PI, "x = {x:e} wraps to {got:e}");
        }
    }
}
