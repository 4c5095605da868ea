//! Rotor 2 sits on the +x side: a2 > a1 spins the body counter-clockwise at
//! d(omega)/dt = h Fmax(H) (a2 - a1) / Iz, and tilts the thrust towards -x.

use uavsim::config::SimConfig;
use uavsim::dynamics::{Dynamics, UavState};

#[test]
fn a2_above_a1_spins_counter_clockwise() {
    let cfg = SimConfig::default();
    let d = Dynamics::new(&cfg.uav, &cfg.atmosphere);
    let mut s = UavState {
        h: 1000.0,
        ..Default::default()
    };
    d.integrate(&mut s, 0.2, 0.8, cfg.control_period, cfg.substeps);
    let alpha = cfg.uav.arm * d.max_thrust(1000.0) * 0.6 / cfg.uav.inertia;
    let want = alpha * cfg.control_period;
    assert!(s.omega > 0.0);
    assert!(
        (s.omega - want).abs() < 1e-6 * want,
        "omega {} vs {want}",
        s.omega
    );
    assert!((s.beta - 0.5 * alpha * cfg.control_period.powi(2)).abs() < 1e-6);
}

#[test]
fn a1_above_a2_spins_clockwise_and_positive_beta_pushes_towards_minus_x() {
    let cfg = SimConfig::default();
    let d = Dynamics::new(&cfg.uav, &cfg.atmosphere);
    let mut s = UavState {
        h: 1000.0,
        ..Default::default()
    };
    d.integrate(&mut s, 0.8, 0.2, cfg.control_period, cfg.substeps);
    assert!(s.omega < 0.0);
    // n = (-sin beta, cos beta): a positive beta accelerates towards -x.
    let mut t = UavState {
        h: 1000.0,
        beta: 0.3,
        ..Default::default()
    };
    d.integrate(&mut t, 0.7, 0.7, cfg.control_period, cfg.substeps);
    assert!(t.vx < 0.0, "vx = {}", t.vx);
}
