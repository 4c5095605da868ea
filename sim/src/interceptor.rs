//! The scripted interceptor of scenario 2: a point with constant speed and a
//! lateral-acceleration limit, steered by lead pursuit (the paper) or by
//! proportional navigation.

use crate::config::Guidance;
use crate::dynamics::UavState;
use crate::observation::wrap_angle;

/// State and characteristics of one scripted interceptor.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ScriptedInterceptor {
    /// Position x, m.
    pub x: f64,
    /// Position H, m.
    pub h: f64,
    /// Heading theta_M, rad (counter-clockwise from +x).
    pub heading: f64,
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

impl ScriptedInterceptor {
    /// Velocity vector, m/s.
    #[inline]
    pub fn velocity(&self) -> [f64; 2] {
        let (s, c) = self.heading.sin_cos();
        [self.speed * c, self.speed * s]
    }

    /// Largest turn rate a_M / |v_M|, rad/s.
    #[inline]
    pub fn max_turn_rate(&self) -> f64 {
        self.lateral_accel / self.speed
    }

    /// The turn rate commanded against `uav`, rad/s.
    ///
    /// Lead pursuit: aim at A_t = A + mu v with mu = lambda |A - M| / |v_M|;
    /// turn at full rate, with the sign of the cross product v_M x (A_t - M),
    /// only when the angle to A_t exceeds eps_M / 2.
    /// Proportional navigation: gain times the line-of-sight rate, limited.
    #[inline]
    pub fn turn_rate(&self, uav: &UavState) -> f64 {
        let max_rate = self.max_turn_rate();
        let rx = uav.x - self.x;
        let ry = uav.h - self.h;
        match self.guidance {
            Guidance::LeadPursuit => {
                let dist = rx.hypot(ry);
                let mu = self.lead * dist / self.speed;
                let ax = rx + mu * uav.vx;
                let ay = ry + mu * uav.vy;
                if ax == 0.0 && ay == 0.0 {
                    return 0.0;
                }
                let angle = wrap_angle(ay.atan2(ax) - self.heading);
                if angle.abs() <= 0.5 * self.dead_zone {
                    0.0
                } else {
                    let (s, c) = self.heading.sin_cos();
                    let cross = c * ay - s * ax;
                    max_rate * cross.signum()
                }
            }
            Guidance::ProportionalNavigation => {
                let r2 = rx * rx + ry * ry;
                if r2 == 0.0 {
                    return 0.0;
                }
                let (s, c) = self.heading.sin_cos();
                // Target behind (beyond 90 degrees off the nose): PN's
                // line-of-sight rate vanishes when flying straight away, so
                // turn towards it at full rate first.
                if c * rx + s * ry < 0.0 {
                    let cross = c * ry - s * rx;
                    return if cross >= 0.0 { max_rate } else { -max_rate };
                }
                let [vmx, vmy] = self.velocity();
                let (wx, wy) = (uav.vx - vmx, uav.vy - vmy);
                let los_rate = (rx * wy - ry * wx) / r2;
                (self.pn_gain * los_rate).clamp(-max_rate, max_rate)
            }
        }
    }

    /// Flies `dt` seconds at constant turn rate `rate` (exact circular arc).
    #[inline]
    pub fn advance(&mut self, rate: f64, dt: f64) {
        let (s0, c0) = self.heading.sin_cos();
        let turn = rate * dt;
        if turn.abs() < 1e-9 {
            self.x += self.speed * dt * c0;
            self.h += self.speed * dt * s0;
        } else {
            let (s1, c1) = (self.heading + turn).sin_cos();
            let r = self.speed / rate;
            self.x += r * (s1 - s0);
            self.h += r * (c0 - c1);
        }
        self.heading = wrap_angle(self.heading + turn);
    }
}
