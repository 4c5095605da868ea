//! A classical baseline pilot: a cascaded velocity / attitude controller that
//! flies from the 13 observations alone.
//!
//! Outer loop: a desired velocity along the line of sight to the target,
//! slowing on approach and never diving into the ground. Middle loop: the
//! acceleration that reaches it, plus gravity and drag compensation, gives a
//! thrust direction (the desired inclination) and a thrust magnitude. Inner
//! loop: a PD law on the inclination sets the rotor difference. It ignores
//! the required velocity at the target and any opponent: it is a yardstick
//! for learned policies, not a competitor.

use crate::atmosphere;
use crate::config::{AtmosphereParams, SimConfig, UavParams};
use crate::intercept::Aim;
use crate::observation::wrap_angle;

/// The baseline controller's gains and the model constants it uses.
#[derive(Clone, Debug)]
pub struct Pilot {
    uav: UavParams,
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
    /// Largest commanded inclination, rad.
    pub max_tilt: f64,
    /// Attitude proportional gain, 1/s^2.
    pub attitude_kp: f64,
    /// Attitude derivative gain, 1/s.
    pub attitude_kd: f64,
}

impl Pilot {
    /// A pilot for UAVs with the parameters of `cfg`.
    pub fn new(cfg: &SimConfig) -> Self {
        Self {
            uav: cfg.uav.clone(),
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
        }
    }

    /// Rotor commands (a1, a2) in [0, 1] for one raw observation row of the
    /// evader: fly to the target, slowing on the approach.
    pub fn act(&self, obs: &[f64]) -> [f64; 2] {
        let los = obs[7] + obs[3];
        let v_cmd = self
            .cruise_speed
            .min((2.0 * self.approach_decel * (obs[5] - 3.0).max(0.0)).sqrt() + 1.0);
        self.track(obs, los.cos() * v_cmd, los.sin() * v_cmd)
    }

    /// Rotor commands for one raw observation row of `role`. The interceptor
    /// pursues without slowing down: 28 m/s along the line of sight plus the
    /// evader's own velocity (read from the M terms), capped at 34 m/s. Under
    /// `intercept.objective: guard` it flies to its target terms, D at
    /// rest, as the evader flies to its own: it guards D.
    pub fn act_as(&self, role: crate::Role, obs: &[f64]) -> [f64; 2] {
        match role {
            crate::Role::Evader => self.act(obs),
            crate::Role::Interceptor if self.interceptor_guards => self.act(obs),
            crate::Role::Interceptor => {
                let beta = obs[3];
                let los = obs[11] + beta;
                let theta_m = los - obs[12];
                let (mut dvx, mut dvy) = (
                    28.0 * los.cos() + obs[10] * theta_m.cos(),
                    28.0 * los.sin() + obs[10] * theta_m.sin(),
                );
                let n = dvx.hypot(dvy);
                if n > 34.0 {
                    dvx *= 34.0 / n;
                    dvy *= 34.0 / n;
                }
                self.track(obs, dvx, dvy)
            }
        }
    }

    /// The middle and inner loops: rotor commands that track the desired
    /// world-frame velocity (dvx, dvy), m/s, from one raw observation row.
    pub fn track(&self, obs: &[f64], dvx: f64, dvy: f64) -> [f64; 2] {
        let (h, omega, alpha, beta, speed) = (obs[0], obs[1], obs[2], obs[3], obs[4]);
        let theta_v = alpha + beta;
        let (vx, vy) = (speed * theta_v.cos(), speed * theta_v.sin());
        let mut dvy = dvy;
        let height = h - self.floor;
        if height < 40.0 {
            // Level off a few metres above the ground.
            dvy = dvy.max(-0.4 * (height - 4.0));
        }
        // Middle loop: acceleration, gravity and drag compensation.
        let g = self.atmosphere.gravity;
        let rho = atmosphere::density(&self.atmosphere, h);
        let k = self.uav.drag_area * rho / (2.0 * self.uav.mass);
        let mut ax = self.velocity_gain * (dvx - vx);
        let mut ay = self.velocity_gain * (dvy - vy);
        let norm = ax.hypot(ay);
        if norm > self.max_accel {
            ax *= self.max_accel / norm;
            ay *= self.max_accel / norm;
        }
        ax += k * speed * vx;
        ay += k * speed * vy + g;
        ay = ay.max(0.3 * g);
        let beta_des = (-ax).atan2(ay).clamp(-self.max_tilt, self.max_tilt);
        // Thrust along the current body axis that delivers the commanded
        // acceleration's projection.
        let (sb, cb) = beta.sin_cos();
        let along = (-sb * ax + cb * ay).max(0.0);
        let fmax = self.uav.max_thrust_sea_level * atmosphere::thrust_ratio(&self.atmosphere, h);
        let sum = (along * self.uav.mass / fmax).clamp(0.0, 2.0);
        // Inner loop: PD on the inclination.
        let ang_acc = self.attitude_kp * wrap_angle(beta_des - beta) - self.attitude_kd * omega;
        let diff = (ang_acc * self.uav.inertia / (self.uav.arm * fmax)).clamp(-1.0, 1.0);
        let sum = sum.clamp(diff.abs(), 2.0 - diff.abs());
        [
            ((sum - diff) * 0.5).clamp(0.0, 1.0),
            ((sum + diff) * 0.5).clamp(0.0, 1.0),
        ]
    }
}
