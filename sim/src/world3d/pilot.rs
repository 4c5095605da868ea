//! The 3-D baseline pilot: the 2-D pilot's cascade lifted to 3-D, flying
//! from the 27 observations alone, all in the body frame.
//!
//! Position loop: a desired velocity along the line of sight to D, slowing
//! on the approach, never diving into the ground. Velocity loop: the
//! acceleration that reaches it plus gravity and drag compensation gives the
//! desired thrust axis (tilted at most `max_tilt` from the vertical) and the
//! collective thrust. Attitude loop: the rotation from the body's thrust axis
//! to the desired one sets the desired roll and pitch accelerations (PD, yaw
//! rate damped); rate loop: torques from the inertia, mixed onto the four
//! rotors. Like the 2-D pilot it ignores v_D: a yardstick, not a competitor.
//! As the interceptor of scenario 3 it pursues as the 2-D pilot does.

use nalgebra::Vector3;

use crate::atmosphere;
use crate::config::{AtmosphereParams, SimConfig};
use crate::intercept::Aim;
use crate::types::Role;
use crate::world3d::params::Quad3Params;

/// The 3-D baseline controller's gains and the model constants it uses.
#[derive(Clone, Debug)]
pub struct Pilot3 {
    quad: Quad3Params,
    atmosphere: AtmosphereParams,
    floor: f64,
    /// The interceptor's objective aims at D at rest (`guard`).
    interceptor_guards: bool,
    /// Cruise speed, m/s.
    pub cruise_speed: f64,
    /// Deceleration planned for the approach, m/s^2.
    pub approach_decel: f64,
    /// Velocity-loop gain, 1/s.
    pub velocity_gain: f64,
    /// Largest commanded acceleration besides gravity, m/s^2.
    pub max_accel: f64,
    /// Largest commanded tilt of the thrust axis from the vertical, rad.
    pub max_tilt: f64,
    /// Attitude proportional gain, 1/s^2.
    pub attitude_kp: f64,
    /// Attitude derivative gain, 1/s.
    pub attitude_kd: f64,
    /// Yaw-rate damping gain, 1/s.
    pub yaw_kd: f64,
}

impl Pilot3 {
    /// A pilot for quadrotors `quad` in the world of `cfg`, with the 2-D
    /// pilot's gains.
    pub fn new(cfg: &SimConfig, quad: &Quad3Params) -> Self {
        Self {
            quad: quad.clone(),
            atmosphere: cfg.atmosphere.clone(),
            floor: cfg.arena.h.min,
            interceptor_guards: cfg.intercept.objective.aim() == Aim::TargetAtRest,
            cruise_speed: 25.0,
            approach_decel: 2.0,
            velocity_gain: 1.0,
            max_accel: 6.0,
            max_tilt: 0.8,
            attitude_kp: 30.0,
            attitude_kd: 11.0,
            yaw_kd: 2.0,
        }
    }

    /// Rotor commands in [0, 1] for one raw 27-value observation row: fly to
    /// D, slowing on the approach.
    pub fn act(&self, obs: &[f64]) -> [f64; 4] {
        let los = Vector3::new(obs[12], obs[13], obs[14]);
        let v_cmd = self
            .cruise_speed
            .min((2.0 * self.approach_decel * (obs[11] - 3.0).max(0.0)).sqrt() + 1.0);
        self.track(obs, los * v_cmd)
    }

    /// Rotor commands for one raw observation row of `role`. The
    /// interceptor pursues without slowing down, as in 2-D: 28 m/s along the
    /// line of sight to the evader plus the evader's own velocity (the M
    /// terms), capped at 34 m/s; under `intercept.objective: guard` it flies
    /// to its target terms, D at rest, as the evader flies to its own.
    pub fn act_as(&self, role: Role, obs: &[f64]) -> [f64; 4] {
        match role {
            Role::Evader => self.act(obs),
            Role::Interceptor if self.interceptor_guards => self.act(obs),
            Role::Interceptor => {
                let los = Vector3::new(obs[20], obs[21], obs[22]);
                let evader = Vector3::new(obs[24], obs[25], obs[26]) * obs[23];
                let want = los * 28.0 + evader;
                let n = want.norm();
                self.track(obs, if n > 34.0 { want * (34.0 / n) } else { want })
            }
        }
    }

    /// Rotor commands that track the desired velocity `want`, in the body
    /// frame, m/s, from one raw observation row.
    pub fn track(&self, obs: &[f64], want: Vector3<f64>) -> [f64; 4] {
        let h = obs[0];
        let rates = Vector3::new(obs[1], obs[2], obs[3]);
        let up = -Vector3::new(obs[4], obs[5], obs[6]);
        let speed = obs[7];
        let vel = Vector3::new(obs[8], obs[9], obs[10]) * speed;
        let mut want = want;
        let height = h - self.floor;
        if height < 40.0 {
            // Level off a few metres above the ground.
            let floor = -0.4 * (height - 4.0);
            let climb = want.dot(&up);
            if climb < floor {
                want += up * (floor - climb);
            }
        }
        // Velocity loop: acceleration, gravity and drag compensation.
        let g = self.atmosphere.gravity;
        let rho = atmosphere::density(&self.atmosphere, h);
        let k = self.quad.drag_area * rho / (2.0 * self.quad.mass);
        let mut acc = (want - vel) * self.velocity_gain;
        let n = acc.norm();
        if n > self.max_accel {
            acc *= self.max_accel / n;
        }
        acc += vel * (k * speed) + up * g;
        // Keep some lift, and the thrust axis within max_tilt of the vertical.
        let lift = acc.dot(&up);
        if lift < 0.3 * g {
            acc += up * (0.3 * g - lift);
        }
        let along = acc.dot(&up);
        let lateral = acc - up * along;
        let max_lateral = along * self.max_tilt.tan();
        let lateral = if lateral.norm() > max_lateral {
            lateral * (max_lateral / lateral.norm())
        } else {
            lateral
        };
        let axis_des = (up * along + lateral).normalize();
        // Collective thrust: the commanded acceleration's projection on the
        // current thrust axis (body z).
        let fmax = self.quad.max_thrust_sea_level * atmosphere::thrust_ratio(&self.atmosphere, h);
        let total = (acc.z.max(0.0) * self.quad.mass).min(4.0 * fmax);
        // Attitude loop: the rotation taking body z onto the desired axis.
        let z = Vector3::z();
        let cross = z.cross(&axis_des);
        let sin = cross.norm();
        let angle = sin.atan2(z.dot(&axis_des));
        let err = if sin > 1e-12 {
            cross * (angle / sin)
        } else {
            Vector3::zeros()
        };
        let ang_acc = Vector3::new(
            self.attitude_kp * err.x - self.attitude_kd * rates.x,
            self.attitude_kp * err.y - self.attitude_kd * rates.y,
            -self.yaw_kd * rates.z,
        );
        let i = nalgebra::Matrix3::from_fn(|r, c| self.quad.inertia[r][c]);
        let tau = i * ang_acc;
        self.mix(total, &tau, fmax)
    }

    /// Rotor commands giving collective thrust `total`, N, and body torque
    /// `tau`, N m (the inverse of the layout's torque map), clamped to [0, 1]:
    /// the collective yields first, so that the attitude torque survives.
    fn mix(&self, total: f64, tau: &Vector3<f64>, fmax: f64) -> [f64; 4] {
        let l = self.quad.arm * std::f64::consts::FRAC_1_SQRT_2;
        let (x, y) = (tau.x / (4.0 * l), tau.y / (4.0 * l));
        let k = self.quad.yaw_torque_per_thrust;
        let zt = if k != 0.0 { tau.z / (4.0 * k) } else { 0.0 };
        let diff = [x - y + zt, x + y - zt, -x + y + zt, -x - y - zt];
        let (lo, hi) = diff
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), d| {
                (lo.min(*d), hi.max(*d))
            });
        // The per-rotor share of the collective, kept where every rotor fits in [0, fmax].
        let share = if hi - lo <= fmax {
            (total / 4.0).clamp(-lo, fmax - hi)
        } else {
            0.5 * (fmax - hi - lo)
        };
        diff.map(|d| ((share + d) / fmax).clamp(0.0, 1.0))
    }
}
