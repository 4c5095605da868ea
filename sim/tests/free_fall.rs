//! With the rotors off the UAV falls as the analytic solutions say: a
//! parabola without drag, v = -v_t tanh(g t / v_t) with drag at constant density.

use uavsim::config::SimConfig;
use uavsim::dynamics::{Dynamics, UavState};

#[test]
fn falls_on_a_parabola_without_drag() {
    let mut cfg = SimConfig::default();
    cfg.uav.drag_area = 0.0;
    let d = Dynamics::new(&cfg.uav, &cfg.atmosphere);
    let mut s = UavState {
        x: 0.0,
        h: 2000.0,
        vx: 3.0,
        vy: 5.0,
        ..Default::default()
    };
    let g = cfg.atmosphere.gravity;
    for k in 1..=200 {
        d.integrate(&mut s, 0.0, 0.0, cfg.control_period, cfg.substeps);
        let t = k as f64 * cfg.control_period;
        let h = 2000.0 + 5.0 * t - 0.5 * g * t * t;
        assert!((s.h - h).abs() < 1e-9, "t={t}: {} vs {h}", s.h);
        assert!((s.x - 3.0 * t).abs() < 1e-9);
        assert!((s.vy - (5.0 - g * t)).abs() < 1e-9);
    }
}

#[test]
fn falls_with_tanh_velocity_under_drag() {
    let mut cfg = SimConfig::default();
    // Constant density: no lapse.
    cfg.atmosphere.lapse_rate = 0.0;
    let d = Dynamics::new(&cfg.uav, &cfg.atmosphere);
    let g = cfg.atmosphere.gravity;
    let k = cfg.uav.drag_area * cfg.atmosphere.rho0 / (2.0 * cfg.uav.mass);
    let vt = (g / k).sqrt();
    let mut s = UavState {
        h: 2500.0,
        ..Default::default()
    };
    for step in 1..=400 {
        d.integrate(&mut s, 0.0, 0.0, cfg.control_period, cfg.substeps);
        let t = step as f64 * cfg.control_period;
        let v = -vt * (g * t / vt).tanh();
        let h = 2500.0 - vt * vt / g * (g * t / vt).cosh().ln();
        assert!((s.vy - v).abs() < 1e-6 * vt, "t={t}: v {} vs {v}", s.vy);
        assert!((s.h - h).abs() < 1e-5, "t={t}: h {} vs {h}", s.h);
    }
}
