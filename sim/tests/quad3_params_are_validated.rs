//! The 3-D quadrotor's defaults match the 2-D UAV (mass, total thrust, hover
//! throttle, drag, pitch lever) and its validation refuses an inertia tensor
//! that is not symmetric positive definite, naming the field.

use uavsim::config::UavParams;
use uavsim::world3d::{Quad3Params, ROTOR_COUNT};

#[test]
fn defaults_match_the_2d_uav() {
    let uav = UavParams::default();
    let quad = Quad3Params::default();
    quad.validate("uav3").unwrap();
    assert_eq!(quad.mass, uav.mass);
    assert_eq!(quad.drag_area, uav.drag_area);
    // Total thrust 2 x 42 N = 4 x 21 N, so the same hover throttle.
    assert!(
        (ROTOR_COUNT as f64 * quad.max_thrust_sea_level - 2.0 * uav.max_thrust_sea_level).abs()
            < 1e-12
    );
    // A side's two rotors sit arm / sqrt(2) from the pitch axis: the 2-D arm.
    assert!((quad.arm / 2f64.sqrt() - uav.arm).abs() < 1e-12);
    assert_eq!(quad.inertia[1][1], uav.inertia);
}

#[test]
fn bad_inertia_is_refused() {
    let cases: [[[f64; 3]; 3]; 4] = [
        [[1.0, 0.2, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 2.0]], // not symmetric
        [[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, 2.0]], // a negative moment
        [[1.0, 2.0, 0.0], [2.0, 1.0, 0.0], [0.0, 0.0, 2.0]], // indefinite
        [[1.0, 0.0, 0.0], [0.0, f64::NAN, 0.0], [0.0, 0.0, 2.0]],
    ];
    for inertia in cases {
        let quad = Quad3Params {
            inertia,
            ..Quad3Params::default()
        };
        let err = quad.validate("uav3").unwrap_err();
        assert_eq!(err.field, "uav3.inertia", "{inertia:?}: {err}");
    }
}

#[test]
fn bad_scalars_are_refused_by_name() {
    let mut q = Quad3Params {
        mass: 0.0,
        ..Quad3Params::default()
    };
    assert_eq!(q.validate("uav3").unwrap_err().field, "uav3.mass");
    q.mass = 5.0;
    q.max_thrust_sea_level = f64::INFINITY;
    assert_eq!(
        q.validate("uav3").unwrap_err().field,
        "uav3.max_thrust_sea_level"
    );
    q.max_thrust_sea_level = 21.0;
    q.drag_area = -0.1;
    assert_eq!(q.validate("uav3").unwrap_err().field, "uav3.drag_area");
    q.drag_area = 0.2;
    q.yaw_torque_per_thrust = f64::NAN;
    assert_eq!(
        q.validate("uav3").unwrap_err().field,
        "uav3.yaw_torque_per_thrust"
    );
}
