//! The scene rotation the 3-D invariance tests share: a quadrotor's state
//! with the whole world turned by `r` (body rates are in the body frame, so
//! they stay). Included by path from `rotation_about_vertical_3d.rs` and
//! `intercept_3d.rs`.

use nalgebra::UnitQuaternion;
use uavsim::world3d::Quad3State;

/// `s` with the world rotated by `r`.
pub fn rotated(s: &Quad3State, r: &UnitQuaternion<f64>) -> Quad3State {
    Quad3State {
        pos: r * s.pos,
        vel: r * s.vel,
        attitude: r * s.attitude,
        rates: s.rates,
    }
}
