//! The 2-D world as a slice of the 3-D one: the (x, H) plane is the world's
//! x-z plane, and a 2-D state and rotor pair map onto a quadrotor flying in
//! it. With [`Quad3Params::matching`](crate::world3d::Quad3Params::matching)
//! parameters the two worlds' equations of motion then agree term by term.

use nalgebra::{UnitQuaternion, Vector3};

use crate::dynamics::UavState;
use crate::world3d::dynamics::{Quad3State, RotorCommands};

/// The 2-D inclination beta (counter-clockwise in the (x, H) plane, thrust
/// along (-sin beta, cos beta)) is a rotation by -beta about the world's y
/// axis; so the 2-D omega is minus the pitch rate.
pub fn embed(s: &UavState) -> Quad3State {
    Quad3State {
        pos: Vector3::new(s.x, 0.0, s.h),
        vel: Vector3::new(s.vx, 0.0, s.vy),
        attitude: UnitQuaternion::from_axis_angle(&Vector3::y_axis(), -s.beta),
        rates: Vector3::new(0.0, -s.omega, 0.0),
    }
}

/// The 2-D state of a quadrotor flying in the x-z plane (its y components
/// and roll and yaw dropped); beta comes back wrapped to (-pi, pi].
pub fn project(s: &Quad3State) -> UavState {
    let axis = s.thrust_axis();
    UavState {
        x: s.pos.x,
        h: s.pos.z,
        vx: s.vel.x,
        vy: s.vel.z,
        beta: (-axis.x).atan2(axis.z),
        omega: -s.rates.y,
    }
}

/// The rotor commands that fly the 2-D rotor pair (a1, a2): a2 raises beta,
/// so it drives the front pair (rotors 0 and 3), a1 the rear pair (1 and 2).
pub fn commands(a1: f64, a2: f64) -> RotorCommands {
    [a2, a1, a1, a2]
}
