//! Each rotor pair turns the quadrotor the way its layout says: more thrust on
//! the left pair rolls it right (+x rate) and it then drifts right (-y); more
//! at the front pitches the nose up (-y rate) and it drifts back (-x); more on
//! rotors 0 and 2 (clockwise-turning, seen from above) yaws it
//! counter-clockwise (+z rate) without tilting it. Equal commands turn nothing.

use uavsim::atmosphere::LocalAtmosphere;
use uavsim::config::SimConfig;
use uavsim::world3d::{Dynamics3, Quad3Params, Quad3State};

const HOVER: f64 = 0.5837;

fn fly(commands: [f64; 4], seconds: f64) -> Quad3State {
    let cfg = SimConfig::default();
    let d = Dynamics3::new(&Quad3Params::default(), &cfg.atmosphere);
    let mut s = Quad3State::default();
    s.pos.z = 500.0;
    let steps = (seconds / cfg.control_period).round() as usize;
    for _ in 0..steps {
        d.integrate(&mut s, &commands, cfg.control_period, cfg.substeps);
    }
    s
}

#[test]
fn left_pair_rolls_right() {
    let d = 0.02;
    let s = fly([HOVER + d, HOVER + d, HOVER - d, HOVER - d], 0.5);
    assert!(s.rates.x > 0.01, "{:?}", s.rates);
    assert!(
        s.rates.y.abs() < 1e-12 && s.rates.z.abs() < 1e-12,
        "{:?}",
        s.rates
    );
    assert!(s.vel.y < -0.01 && s.vel.x.abs() < 1e-12, "{:?}", s.vel);
}

#[test]
fn front_pair_pitches_nose_up() {
    let d = 0.02;
    let s = fly([HOVER + d, HOVER - d, HOVER - d, HOVER + d], 0.5);
    assert!(s.rates.y < -0.01, "{:?}", s.rates);
    assert!(
        s.rates.x.abs() < 1e-12 && s.rates.z.abs() < 1e-12,
        "{:?}",
        s.rates
    );
    assert!(s.vel.x < -0.01 && s.vel.y.abs() < 1e-12, "{:?}", s.vel);
    // The nose (body x) points up.
    assert!((s.attitude * nalgebra::Vector3::x()).z > 0.0);
}

#[test]
fn diagonal_pair_yaws_counter_clockwise_and_stays_level() {
    let d = 0.05;
    let s = fly([HOVER + d, HOVER - d, HOVER + d, HOVER - d], 1.0);
    assert!(s.rates.z > 0.01, "{:?}", s.rates);
    assert!(
        s.rates.x.abs() < 1e-12 && s.rates.y.abs() < 1e-12,
        "{:?}",
        s.rates
    );
    assert!(
        (s.thrust_axis().z - 1.0).abs() < 1e-12,
        "tilted: {:?}",
        s.thrust_axis()
    );
    // Body x turned towards +y: counter-clockwise seen from above.
    assert!((s.attitude * nalgebra::Vector3::x()).y > 0.0);
}

#[test]
fn torques_have_the_layout_magnitudes() {
    // tau_x = (arm / sqrt 2) (f0 + f1 - f2 - f3), tau_z = k (f0 - f1 + f2 - f3).
    let p = Quad3Params::default();
    let cfg = SimConfig::default();
    let d = Dynamics3::new(&p, &cfg.atmosphere);
    let t = d.torque(&[3.0, 2.0, 1.0, 0.5]);
    let lever = p.arm / 2f64.sqrt();
    assert!((t.x - lever * 3.5).abs() < 1e-12);
    assert!((t.y - lever * (-0.5)).abs() < 1e-12);
    assert!((t.z - p.yaw_torque_per_thrust * 1.5).abs() < 1e-12);
    // Angular acceleration about a principal axis is torque over its moment.
    let local = LocalAtmosphere::new(&cfg.atmosphere, 0.0);
    let f = p.max_thrust_sea_level;
    let y = Quad3State::default().to_array();
    let dy = d.derivative(&y, &[1.0, 1.0, 0.0, 0.0], &local);
    assert!(
        (dy[10] - lever * 2.0 * f / p.inertia[0][0]).abs() < 1e-9,
        "{}",
        dy[10]
    );
}

#[test]
fn equal_commands_turn_nothing() {
    let s = fly([0.7; 4], 2.0);
    assert_eq!(s.rates.norm(), 0.0);
    assert_eq!(s.attitude.angle(), 0.0);
}
