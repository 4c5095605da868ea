//! The scripted interceptor of scenario 2 in 3-D: a point at constant speed
//! whose velocity turns at most a_M / |v_M| rad/s, about the axis that takes
//! it towards its aim, steered by lead pursuit or proportional navigation as
//! in 2-D. In the x-z plane it flies the 2-D interceptor's arcs.

use nalgebra::Vector3;

use crate::config::Guidance;
use crate::world3d::dynamics::Quad3State;

/// State and characteristics of one 3-D scripted interceptor.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ScriptedInterceptor3 {
    /// Position (x, y, H), m.
    pub pos: Vector3<f64>,
    /// Unit direction of flight.
    pub heading: Vector3<f64>,
    /// Constant speed |v_M|, m/s.
    pub speed: f64,
    /// Lateral acceleration limit a_M, m/s^2.
    pub lateral_accel: f64,
    /// Lead coefficient lambda in [0, 1].
    pub lead: f64,
    /// Dead-zone angle eps_M, rad.
    pub dead_zone: f64,
    /// Guidance law.
    pub guidance: Guidance,
    /// Proportional-navigation gain.
    pub pn_gain: f64,
}

/// The unit vector perpendicular to `u` nearest `v` (zero when `v` is along `u`).
#[inline]
fn perpendicular(u: &Vector3<f64>, v: &Vector3<f64>) -> Vector3<f64> {
    let p = v - u * u.dot(v);
    let n = p.norm();
    if n > 1e-12 {
        p / n
    } else {
        Vector3::zeros()
    }
}

impl ScriptedInterceptor3 {
    /// Velocity vector, m/s.
    #[inline]
    pub fn velocity(&self) -> Vector3<f64> {
        self.heading * self.speed
    }

    /// Largest turn rate a_M / |v_M|, rad/s.
    #[inline]
    pub fn max_turn_rate(&self) -> f64 {
        self.lateral_accel / self.speed
    }

    /// The turn commanded against `uav`: the rate, rad/s, and the unit
    /// direction (perpendicular to the heading) the heading turns towards.
    ///
    /// Lead pursuit: aim at A_t = A + mu v, mu = lambda |A - M| / |v_M|; turn at
    /// full rate towards it when it is more than eps_M / 2 off the heading.
    /// Proportional navigation: gain times the line-of-sight rate, limited;
    /// with the UAV more than 90 degrees off the nose, full rate towards it.
    #[inline]
    pub fn turn(&self, uav: &Quad3State) -> (f64, Vector3<f64>) {
        let max_rate = self.max_turn_rate();
        let r = uav.pos - self.pos;
        match self.guidance {
            Guidance::LeadPursuit => {
                let mu = self.lead * r.norm() / self.speed;
                let aim = r + uav.vel * mu;
                let n = aim.norm();
                if n == 0.0 {
                    return (0.0, Vector3::zeros());
                }
                let angle = (self.heading.dot(&aim) / n).clamp(-1.0, 1.0).acos();
                if angle <= 0.5 * self.dead_zone {
                    return (0.0, Vector3::zeros());
                }
                let towards = perpendicular(&self.heading, &aim);
                if towards == Vector3::zeros() {
                    // Straight behind: any perpendicular will do; pick one from the world axes.
                    let side = if self.heading.z.abs() < 0.9 {
                        Vector3::z()
                    } else {
                        Vector3::x()
                    };
                    return (max_rate, perpendicular(&self.heading, &side));
                }
                (max_rate, towards)
            }
            Guidance::ProportionalNavigation => {
                let r2 = r.norm_squared();
                if r2 == 0.0 {
                    return (0.0, Vector3::zeros());
                }
                if self.heading.dot(&r) < 0.0 {
                    return (max_rate, perpendicular(&self.heading, &r));
                }
                // The line of sight's angular velocity, and the turn it asks of
                // the heading: omega_turn = N omega_los, its component normal to v_M.
                let w = uav.vel - self.velocity();
                let los_rate = r.cross(&w) / r2;
                let turn_axis = los_rate * self.pn_gain;
                let along = turn_axis.cross(&self.heading); // d(heading)/dt for that rate
                let rate = along.norm();
                if rate < 1e-15 {
                    return (0.0, Vector3::zeros());
                }
                (rate.min(max_rate), along / rate)
            }
        }
    }

    /// Flies `dt` seconds turning at `rate` towards `towards` (an exact arc).
    #[inline]
    pub fn advance(&mut self, rate: f64, towards: &Vector3<f64>, dt: f64) {
        let turn = rate * dt;
        if turn.abs() < 1e-9 || towards.norm_squared() == 0.0 {
            self.pos += self.heading * (self.speed * dt);
            return;
        }
        let (s, c) = turn.sin_cos();
        let radius = self.speed / rate;
        self.pos += (self.heading * s + towards * (1.0 - c)) * radius;
        let h = self.heading * c + towards * s;
        self.heading = h / h.norm();
    }
}
