//! Rigid-body dynamics of the 3-D quadrotor and its integrator: the 2-D
//! world's classical RK4 with the rotor commands held over a control period,
//! the attitude quaternion renormalised after every sub-step.

use nalgebra::{Matrix3, Quaternion, UnitQuaternion, Vector3};

use crate::atmosphere::{self, LocalAtmosphere};
use crate::config::AtmosphereParams;
use crate::world3d::params::{Quad3Params, ROTOR_COUNT};

/// Rotor commands, each in [0, 1], in [`ROTOR_DIRECTIONS`](crate::world3d::params::ROTOR_DIRECTIONS) order.
pub type RotorCommands = [f64; ROTOR_COUNT];

/// The state of one quadrotor.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Quad3State {
    /// Position (x, y, H) in the world frame, m.
    pub pos: Vector3<f64>,
    /// Velocity in the world frame, m/s.
    pub vel: Vector3<f64>,
    /// Attitude: the rotation taking body vectors to world vectors.
    pub attitude: UnitQuaternion<f64>,
    /// Body rates (roll, pitch, yaw about the body's x, y, z), rad/s.
    pub rates: Vector3<f64>,
}

impl Default for Quad3State {
    fn default() -> Self {
        Self {
            pos: Vector3::zeros(),
            vel: Vector3::zeros(),
            attitude: UnitQuaternion::identity(),
            rates: Vector3::zeros(),
        }
    }
}

impl Quad3State {
    /// |v|, m/s.
    #[inline]
    pub fn speed(&self) -> f64 {
        self.vel.norm()
    }

    /// Height H above ground, m.
    #[inline]
    pub fn height(&self) -> f64 {
        self.pos.z
    }

    /// The thrust axis (body z) in the world frame.
    #[inline]
    pub fn thrust_axis(&self) -> Vector3<f64> {
        self.attitude * Vector3::z()
    }

    /// True when every component is finite.
    pub fn is_finite(&self) -> bool {
        self.to_array().iter().all(|v| v.is_finite())
    }

    /// (pos, vel, quaternion w i j k, rates): the integrator's layout.
    #[inline]
    pub fn to_array(&self) -> [f64; 13] {
        let q = self.attitude.quaternion();
        [
            self.pos.x,
            self.pos.y,
            self.pos.z,
            self.vel.x,
            self.vel.y,
            self.vel.z,
            q.w,
            q.i,
            q.j,
            q.k,
            self.rates.x,
            self.rates.y,
            self.rates.z,
        ]
    }

    /// The state of an integrator array, its quaternion normalised.
    #[inline]
    pub fn from_array(a: &[f64; 13]) -> Self {
        Self {
            pos: Vector3::new(a[0], a[1], a[2]),
            vel: Vector3::new(a[3], a[4], a[5]),
            attitude: UnitQuaternion::from_quaternion(Quaternion::new(a[6], a[7], a[8], a[9])),
            rates: Vector3::new(a[10], a[11], a[12]),
        }
    }
}

/// Constants of the equations of motion, precomputed once per world.
#[derive(Clone, Debug)]
pub struct Dynamics3 {
    inv_mass: f64,
    inertia: Matrix3<f64>,
    inv_inertia: Matrix3<f64>,
    /// arm / sqrt(2): each rotor's lever about the roll and the pitch axis.
    lever: f64,
    yaw_torque_per_thrust: f64,
    /// CxS / (2 m).
    drag_over_2m: f64,
    fmax0: f64,
    gravity: f64,
    atmosphere: AtmosphereParams,
}

impl Dynamics3 {
    /// Dynamics of a quadrotor with parameters `quad` (validated) in `atmosphere`.
    pub fn new(quad: &Quad3Params, atmosphere: &AtmosphereParams) -> Self {
        let inertia = Matrix3::from_fn(|r, c| quad.inertia[r][c]);
        // Validated parameters are positive definite; the identity keeps an
        // unvalidated singular tensor from producing NaN here.
        let inv_inertia = inertia.try_inverse().unwrap_or_else(Matrix3::identity);
        Self {
            inv_mass: 1.0 / quad.mass,
            inertia,
            inv_inertia,
            lever: quad.arm * std::f64::consts::FRAC_1_SQRT_2,
            yaw_torque_per_thrust: quad.yaw_torque_per_thrust,
            drag_over_2m: quad.drag_area / (2.0 * quad.mass),
            fmax0: quad.max_thrust_sea_level,
            gravity: atmosphere.gravity,
            atmosphere: atmosphere.clone(),
        }
    }

    /// Maximum thrust of one rotor at height `h`, N.
    pub fn max_thrust(&self, h: f64) -> f64 {
        self.fmax0 * atmosphere::thrust_ratio(&self.atmosphere, h)
    }

    /// The local atmosphere expansion about height `h`.
    #[inline]
    pub fn local_atmosphere(&self, h: f64) -> LocalAtmosphere {
        LocalAtmosphere::new(&self.atmosphere, h)
    }

    /// Body torque (roll, pitch, yaw), N m, of rotor thrusts `f`, N. Each
    /// component pairs rotors so that equal thrusts cancel exactly: more
    /// thrust on the left rolls right side down (+x), more at the front
    /// pitches the nose up (-y), and rotors 0 and 2 yaw counter-clockwise (+z).
    #[inline]
    pub fn torque(&self, f: &[f64; ROTOR_COUNT]) -> Vector3<f64> {
        Vector3::new(
            self.lever * ((f[0] - f[3]) + (f[1] - f[2])),
            self.lever * ((f[1] - f[0]) + (f[2] - f[3])),
            self.yaw_torque_per_thrust * ((f[0] - f[1]) + (f[2] - f[3])),
        )
    }

    /// Time derivative of an integrator array under rotor commands `a`:
    /// dv/dt = R(q) e_z Fmax(H) sum(a) / m - g e_z - CxS rho(H) |v| v / (2 m);
    /// dq/dt = q (0, omega) / 2; I domega/dt = tau - omega x I omega.
    #[inline]
    pub fn derivative(
        &self,
        y: &[f64; 13],
        a: &RotorCommands,
        local: &LocalAtmosphere,
    ) -> [f64; 13] {
        let (rho, thrust_ratio) = local.at(y[2]);
        let fmax = self.fmax0 * thrust_ratio;
        let f = [fmax * a[0], fmax * a[1], fmax * a[2], fmax * a[3]];
        let (w, qi, qj, qk) = (y[6], y[7], y[8], y[9]);
        // Body z in the world, exact for a quaternion of any norm (the RK4
        // stages leave it slightly off unit length).
        let n2 = w * w + qi * qi + qj * qj + qk * qk;
        let axis = Vector3::new(
            2.0 * (qi * qk + w * qj),
            2.0 * (qj * qk - w * qi),
            w * w - qi * qi - qj * qj + qk * qk,
        ) / n2;
        let thrust = ((f[0] + f[1]) + (f[2] + f[3])) * self.inv_mass;
        let v = Vector3::new(y[3], y[4], y[5]);
        let drag = self.drag_over_2m * rho * v.norm();
        let acc = axis * thrust - v * drag - Vector3::z() * self.gravity;
        let omega = Vector3::new(y[10], y[11], y[12]);
        let (p, q, r) = (omega.x, omega.y, omega.z);
        let domega = self.inv_inertia * (self.torque(&f) - omega.cross(&(self.inertia * omega)));
        [
            y[3],
            y[4],
            y[5],
            acc.x,
            acc.y,
            acc.z,
            0.5 * (-qi * p - qj * q - qk * r),
            0.5 * (w * p + qj * r - qk * q),
            0.5 * (w * q + qk * p - qi * r),
            0.5 * (w * r + qi * q - qj * p),
            domega.x,
            domega.y,
            domega.z,
        ]
    }

    /// One RK4 sub-step of length `h`, the quaternion renormalised after it.
    #[inline]
    pub fn rk4_substep(
        &self,
        state: &mut Quad3State,
        a: &RotorCommands,
        h: f64,
        local: &LocalAtmosphere,
    ) {
        let y = state.to_array();
        let k1 = self.derivative(&y, a, local);
        let k2 = self.derivative(&axpy(&y, 0.5 * h, &k1), a, local);
        let k3 = self.derivative(&axpy(&y, 0.5 * h, &k2), a, local);
        let k4 = self.derivative(&axpy(&y, h, &k3), a, local);
        let mut out = [0.0; 13];
        for i in 0..13 {
            out[i] = y[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        }
        *state = Quad3State::from_array(&out);
    }

    /// Advances `state` by `dt` seconds in `substeps` RK4 steps with the rotor
    /// commands held (the atmosphere expanded about the starting height, as in 2-D).
    #[inline]
    pub fn integrate(&self, state: &mut Quad3State, a: &RotorCommands, dt: f64, substeps: u32) {
        let local = self.local_atmosphere(state.pos.z);
        let h = dt / substeps as f64;
        for _ in 0..substeps {
            self.rk4_substep(state, a, h, &local);
        }
    }
}

#[inline]
fn axpy(y: &[f64; 13], a: f64, k: &[f64; 13]) -> [f64; 13] {
    let mut out = [0.0; 13];
    for i in 0..13 {
        out[i] = y[i] + a * k[i];
    }
    out
}
