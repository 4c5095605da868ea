//! The 3-D quadrotor falls and dives as the 2-D UAV does, by the analytic
//! solutions: a parabola without drag, v = -v_t tanh(g t / v_t) with drag at
//! constant density, and the full-thrust dive's terminal speed of 32.95 m/s
//! at sea level and 37.09 m/s at 3000 m.

use std::f64::consts::PI;

use nalgebra::{Unit, UnitQuaternion, Vector3};
use uavsim::config::SimConfig;
use uavsim::world3d::{Dynamics3, Quad3Params, Quad3State};

#[test]
fn falls_on_a_parabola_without_drag() {
    let cfg = SimConfig::default();
    let quad = Quad3Params {
        drag_area: 0.0,
        ..Quad3Params::default()
    };
    let d = Dynamics3::new(&quad, &cfg.atmosphere);
    let mut s = Quad3State {
        pos: Vector3::new(0.0, 0.0, 2000.0),
        vel: Vector3::new(3.0, -2.0, 5.0),
        ..Default::default()
    };
    let g = cfg.atmosphere.gravity;
    for k in 1..=200 {
        d.integrate(&mut s, &[0.0; 4], cfg.control_period, cfg.substeps);
        let t = k as f64 * cfg.control_period;
        let h = 2000.0 + 5.0 * t - 0.5 * g * t * t;
        assert!((s.pos.z - h).abs() < 1e-9, "t={t}: {} vs {h}", s.pos.z);
        assert!((s.pos.x - 3.0 * t).abs() < 1e-9 && (s.pos.y + 2.0 * t).abs() < 1e-9);
        assert!((s.vel.z - (5.0 - g * t)).abs() < 1e-9);
    }
}

#[test]
fn falls_with_tanh_velocity_under_drag() {
    let mut cfg = SimConfig::default();
    cfg.atmosphere.lapse_rate = 0.0; // constant density
    let quad = Quad3Params::default();
    let d = Dynamics3::new(&quad, &cfg.atmosphere);
    let g = cfg.atmosphere.gravity;
    let k = quad.drag_area * cfg.atmosphere.rho0 / (2.0 * quad.mass);
    let vt = (g / k).sqrt();
    let mut s = Quad3State::default();
    s.pos.z = 2500.0;
    for step in 1..=400 {
        d.integrate(&mut s, &[0.0; 4], cfg.control_period, cfg.substeps);
        let t = step as f64 * cfg.control_period;
        let v = -vt * (g * t / vt).tanh();
        let h = 2500.0 - vt * vt / g * (g * t / vt).cosh().ln();
        assert!(
            (s.vel.z - v).abs() < 1e-6 * vt,
            "t={t}: v {} vs {v}",
            s.vel.z
        );
        assert!((s.pos.z - h).abs() < 1e-5, "t={t}: h {} vs {h}", s.pos.z);
    }
}

#[test]
fn full_thrust_dive_settles_at_the_terminal_speed() {
    let cfg = SimConfig::default();
    let d = Dynamics3::new(&Quad3Params::default(), &cfg.atmosphere);
    // Upside down about a horizontal axis that is neither body axis, so that
    // the check does not depend on the dive's plane.
    let flip =
        UnitQuaternion::from_axis_angle(&Unit::new_normalize(Vector3::new(1.0, 2.0, 0.0)), PI);
    for (start, check, vt) in [(3400.0, 3000.0, 37.09), (400.0, 0.0, 32.95)] {
        let mut s = Quad3State {
            pos: Vector3::new(0.0, 0.0, start),
            attitude: flip,
            ..Default::default()
        };
        while s.pos.z > check {
            d.integrate(&mut s, &[1.0; 4], cfg.control_period, cfg.substeps);
        }
        let speed = s.speed();
        assert!(
            (speed - vt).abs() / vt < 3e-3,
            "speed at {check} m: {speed}, want {vt}"
        );
        assert!(
            s.vel.xy().norm() < 1e-9,
            "the dive stays vertical: {:?}",
            s.vel
        );
    }
}
