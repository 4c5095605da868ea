//! Rigid-body dynamics of one UAV in the (x, H) plane and its integrator.

use crate::atmosphere::LocalAtmosphere;

pub mod lanes;
use crate::config::{AtmosphereParams, UavParams};

/// The state of one UAV.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct UavState {
    /// Horizontal position x, m.
    pub x: f64,
    /// Height H above ground, m.
    pub h: f64,
    /// Horizontal velocity, m/s.
    pub vx: f64,
    /// Vertical velocity, m/s.
    pub vy: f64,
    /// Inclination beta, rad, counter-clockwise; 0 = thrust straight up.
    /// Integrated unwrapped; observations report it wrapped.
    pub beta: f64,
    /// Angular velocity omega, rad/s.
    pub omega: f64,
}

impl UavState {
    /// |v|, m/s.
    #[inline]
    pub fn speed(&self) -> f64 {
        (self.vx * self.vx + self.vy * self.vy).sqrt()
    }

    #[inline]
    fn to_array(self) -> [f64; 6] {
        [self.x, self.h, self.vx, self.vy, self.beta, self.omega]
    }

    #[inline]
    fn from_array(a: [f64; 6]) -> Self {
        Self {
            x: a[0],
            h: a[1],
            vx: a[2],
            vy: a[3],
            beta: a[4],
            omega: a[5],
        }
    }

    /// True when every component is finite.
    pub fn is_finite(&self) -> bool {
        self.to_array().iter().all(|v| v.is_finite())
    }
}

/// Constants of the equations of motion, precomputed once per world.
#[derive(Clone, Debug)]
pub struct Dynamics {
    inv_mass: f64,
    /// h / Iz.
    arm_over_inertia: f64,
    /// CxS / (2 m).
    drag_over_2m: f64,
    fmax0: f64,
    gravity: f64,
    atmosphere: AtmosphereParams,
}

impl Dynamics {
    /// Dynamics of a UAV with parameters `uav` in atmosphere `atmosphere`.
    pub fn new(uav: &UavParams, atmosphere: &AtmosphereParams) -> Self {
        Self {
            inv_mass: 1.0 / uav.mass,
            arm_over_inertia: uav.arm / uav.inertia,
            drag_over_2m: uav.drag_area / (2.0 * uav.mass),
            fmax0: uav.max_thrust_sea_level,
            gravity: atmosphere.gravity,
            atmosphere: atmosphere.clone(),
        }
    }

    /// Time derivative of the state under rotor commands (a1, a2):
    /// dv/dt = Fmax(H) (a1 + a2) / m n - g e_H - CxS rho(H) |v| v / (2 m),
    /// n = (-sin beta, cos beta); d omega / dt = h Fmax(H) (a2 - a1) / Iz.
    #[inline]
    pub fn derivative(
        &self,
        s: &[f64; 6],
        sum: f64,
        diff: f64,
        local: &LocalAtmosphere,
    ) -> [f64; 6] {
        let sc = s[4].sin_cos();
        self.derivative_with(s, sc, sum, diff, local)
    }

    /// [`Dynamics::derivative`] with (sin beta, cos beta) supplied.
    #[inline]
    fn derivative_with(
        &self,
        s: &[f64; 6],
        (sin_b, cos_b): (f64, f64),
        sum: f64,
        diff: f64,
        local: &LocalAtmosphere,
    ) -> [f64; 6] {
        let (rho, thrust_ratio) = local.at(s[1]);
        let fmax = self.fmax0 * thrust_ratio;
        let thrust = fmax * sum * self.inv_mass;
        let speed = (s[2] * s[2] + s[3] * s[3]).sqrt();
        let drag = self.drag_over_2m * rho * speed;
        [
            s[2],
            s[3],
            -sin_b * thrust - drag * s[2],
            cos_b * thrust - self.gravity - drag * s[3],
            s[5],
            self.arm_over_inertia * fmax * diff,
        ]
    }

    /// Advances `state` by `dt` seconds in `substeps` classical RK4 steps with
    /// the rotor commands held.
    #[inline]
    pub fn integrate(&self, state: &mut UavState, a1: f64, a2: f64, dt: f64, substeps: u32) {
        let local = LocalAtmosphere::new(&self.atmosphere, state.h);
        let h = dt / substeps as f64;
        let mut y = state.to_array();
        for _ in 0..substeps {
            y = self.rk4(&y, a1 + a2, a2 - a1, h, &local);
        }
        *state = UavState::from_array(y);
    }

    /// One RK4 sub-step of length `h`; exposed so a world can interleave its
    /// UAVs and the scripted interceptor sub-step by sub-step.
    #[inline]
    pub fn rk4_substep(
        &self,
        state: &mut UavState,
        a1: f64,
        a2: f64,
        h: f64,
        local: &LocalAtmosphere,
    ) {
        let y = state.to_array();
        *state = UavState::from_array(self.rk4(&y, a1 + a2, a2 - a1, h, local));
    }

    /// The local atmosphere expansion about this state's height.
    #[inline]
    pub fn local_atmosphere(&self, h: f64) -> LocalAtmosphere {
        LocalAtmosphere::new(&self.atmosphere, h)
    }

    /// One classical RK4 step. Only the first stage calls sin/cos; the
    /// later stages rotate that pair by their small angle offset
    /// (|delta| <= |omega| h, a fraction of a radian), whose sine and cosine
    /// come from Taylor series accurate to below 1e-16 there.
    #[inline]
    fn rk4(&self, y: &[f64; 6], sum: f64, diff: f64, h: f64, local: &LocalAtmosphere) -> [f64; 6] {
        let base = y[4].sin_cos();
        let k1 = self.derivative_with(y, base, sum, diff, local);
        let y2 = axpy(y, 0.5 * h, &k1);
        let k2 = self.derivative_with(&y2, rotate(base, y2[4] - y[4]), sum, diff, local);
        let y3 = axpy(y, 0.5 * h, &k2);
        let k3 = self.derivative_with(&y3, rotate(base, y3[4] - y[4]), sum, diff, local);
        let y4 = axpy(y, h, &k3);
        let k4 = self.derivative_with(&y4, rotate(base, y4[4] - y[4]), sum, diff, local);
        let mut out = [0.0; 6];
        for i in 0..6 {
            out[i] = y[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        }
        out
    }

    /// Maximum thrust of one rotor at height `h`, N.
    pub fn max_thrust(&self, h: f64) -> f64 {
        self.fmax0 * crate::atmosphere::thrust_ratio(&self.atmosphere, h)
    }
}

/// (sin(b + d), cos(b + d)) from (sin b, cos b) and a small d.
#[inline]
fn rotate((sb, cb): (f64, f64), d: f64) -> (f64, f64) {
    if d.abs() > 0.5 {
        // Not reached at sane spin rates; stay exact anyway.
        let (sd, cd) = d.sin_cos();
        return (sb * cd + cb * sd, cb * cd - sb * sd);
    }
    rotate_series((sb, cb), d)
}

/// [`rotate`]'s series branch, valid for |d| <= 0.5; branch-free so that
/// lanes of UAVs vectorise it (the lane integrator redoes wider angles exactly).
#[inline(always)]
fn rotate_series((sb, cb): (f64, f64), d: f64) -> (f64, f64) {
    let d2 = d * d;
    // sin d and cos d to d^13 / d^14: truncation below 1e-17 for |d| <= 0.5.
    let sd = d
        * (1.0
            - d2 / 6.0
                * (1.0
                    - d2 / 20.0
                        * (1.0
                            - d2 / 42.0
                                * (1.0 - d2 / 72.0 * (1.0 - d2 / 110.0 * (1.0 - d2 / 156.0))))));
    let cd = 1.0
        - d2 / 2.0
            * (1.0
                - d2 / 12.0
                    * (1.0
                        - d2 / 30.0
                            * (1.0
                                - d2 / 56.0
                                    * (1.0
                                        - d2 / 90.0 * (1.0 - d2 / 132.0 * (1.0 - d2 / 182.0))))));
    (sb * cd + cb * sd, cb * cd - sb * sd)
}

#[inline]
fn axpy(y: &[f64; 6], a: f64, k: &[f64; 6]) -> [f64; 6] {
    let mut out = [0.0; 6];
    for i in 0..6 {
        out[i] = y[i] + a * k[i];
    }
    out
}
