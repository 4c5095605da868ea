//! Physical parameters of the 3-D quadrotor and its rotor layout.

use serde::{Deserialize, Serialize};

use crate::config::UavParams;
use crate::error::ConfigError;

/// Rotors of the X configuration.
pub const ROTOR_COUNT: usize = 4;

/// Where each rotor sits, as unit directions in the body's x-y plane, in
/// command order: 0 front-left, 1 rear-left, 2 rear-right, 3 front-right.
pub const ROTOR_DIRECTIONS: [[f64; 2]; ROTOR_COUNT] = [
    [
        std::f64::consts::FRAC_1_SQRT_2,
        std::f64::consts::FRAC_1_SQRT_2,
    ],
    [
        -std::f64::consts::FRAC_1_SQRT_2,
        std::f64::consts::FRAC_1_SQRT_2,
    ],
    [
        -std::f64::consts::FRAC_1_SQRT_2,
        -std::f64::consts::FRAC_1_SQRT_2,
    ],
    [
        std::f64::consts::FRAC_1_SQRT_2,
        -std::f64::consts::FRAC_1_SQRT_2,
    ],
];

/// Sign of each rotor's reaction torque about the body z axis: rotors 0 and 2
/// turn clockwise seen from above and so push the body counter-clockwise (+1);
/// rotors 1 and 3 turn the other way. Diagonal pairs share a direction, so
/// equal commands cancel.
pub const ROTOR_YAW_SIGNS: [f64; ROTOR_COUNT] = [1.0, -1.0, 1.0, -1.0];

/// Physical parameters of the 3-D quadrotor.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Quad3Params {
    /// Mass m, kg.
    pub mass: f64,
    /// Inertia tensor about the centre of mass in body axes, kg m^2
    /// (symmetric, positive definite; rows x, y, z).
    pub inertia: [[f64; 3]; 3],
    /// Drag coefficient times area, CxS, m^2, the same in every direction.
    pub drag_area: f64,
    /// Distance of each rotor from the centre of mass, m.
    pub arm: f64,
    /// Maximum thrust of ONE rotor at sea level, Fmax(0), N; it scales with
    /// height as the 2-D rotors' does.
    pub max_thrust_sea_level: f64,
    /// Reaction torque about the rotor axis per newton of thrust, m.
    pub yaw_torque_per_thrust: f64,
}

impl Default for Quad3Params {
    fn default() -> Self {
        Self::matching(&UavParams::default())
    }
}

impl Quad3Params {
    /// The quadrotor that matches a 2-D UAV: the same mass and drag; each
    /// rotor half a 2-D rotor, so the total thrust and the hover throttle are
    /// the same; the arm sqrt(2) times the 2-D arm, so that one side's pair of
    /// rotors has the 2-D rotor's lever about the pitch axis; Ixx = Iyy = Iz of
    /// the 2-D UAV and Izz their sum (a flat body). The yaw torque of 0.02 m
    /// per newton is the order of small propellers' (no 2-D counterpart).
    pub fn matching(uav: &UavParams) -> Self {
        let i = uav.inertia;
        Self {
            mass: uav.mass,
            inertia: [[i, 0.0, 0.0], [0.0, i, 0.0], [0.0, 0.0, 2.0 * i]],
            drag_area: uav.drag_area,
            arm: uav.arm * std::f64::consts::SQRT_2,
            max_thrust_sea_level: uav.max_thrust_sea_level / 2.0,
            yaw_torque_per_thrust: 0.02,
        }
    }

    /// Checks each field, naming the first bad one under `path`.
    pub fn validate(&self, path: &str) -> Result<(), ConfigError> {
        let field = |name: &str| format!("{path}.{name}");
        let positive = |name: &str, v: f64, max: f64| {
            if v.is_finite() && v > 0.0 && v <= max {
                Ok(())
            } else {
                Err(ConfigError::new(
                    field(name),
                    format!("must be in (0, {max}], got {v}"),
                ))
            }
        };
        positive("mass", self.mass, 1e4)?;
        positive("arm", self.arm, 100.0)?;
        positive("max_thrust_sea_level", self.max_thrust_sea_level, 1e6)?;
        if !(self.drag_area.is_finite() && (0.0..=100.0).contains(&self.drag_area)) {
            return Err(ConfigError::new(
                field("drag_area"),
                format!("must be in [0, 100], got {}", self.drag_area),
            ));
        }
        if !(self.yaw_torque_per_thrust.is_finite() && self.yaw_torque_per_thrust.abs() <= 10.0) {
            return Err(ConfigError::new(
                field("yaw_torque_per_thrust"),
                format!("must be in [-10, 10], got {}", self.yaw_torque_per_thrust),
            ));
        }
        let m = nalgebra::Matrix3::from_fn(|r, c| self.inertia[r][c]);
        if m.iter().any(|v| !v.is_finite()) || (m - m.transpose()).amax() > 1e-12 * m.amax() {
            return Err(ConfigError::new(
                field("inertia"),
                "must be finite and symmetric",
            ));
        }
        // Positive definite, and not so lopsided that the body rates' equation
        // turns stiff (a principal moment 1e6 times smaller than the largest).
        let eig = m.symmetric_eigenvalues();
        let (lo, hi) = (eig.min(), eig.max());
        if !(lo > 0.0 && hi <= 1e4 && lo >= 1e-6 * hi) {
            return Err(ConfigError::new(
                field("inertia"),
                format!(
                    "principal moments must be positive, at most 1e4 and within a factor 1e6 of each other, got {lo}..{hi}"
                ),
            ));
        }
        Ok(())
    }
}
