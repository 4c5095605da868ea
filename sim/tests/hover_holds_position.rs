//! Hover thrust a1 = a2 = m g / (2 Fmax(H)) (0.5837 at sea level) holds the
//! UAV within 1 cm for 10 s.

use uavsim::config::SimConfig;
use uavsim::dynamics::{Dynamics, UavState};

#[test]
fn hover_command_at_sea_level_is_0_5837() {
    let cfg = SimConfig::default();
    let d = Dynamics::new(&cfg.uav, &cfg.atmosphere);
    let a = cfg.uav.mass * cfg.atmosphere.gravity / (2.0 * d.max_thrust(0.0));
    assert!((a - 0.5837).abs() < 5e-5, "hover command {a}");
}

#[test]
fn hover_holds_position_for_ten_seconds() {
    let cfg = SimConfig::default();
    let d = Dynamics::new(&cfg.uav, &cfg.atmosphere);
    for h0 in [0.0, 1000.0, 2500.0] {
        let a = cfg.uav.mass * cfg.atmosphere.gravity / (2.0 * d.max_thrust(h0));
        let mut s = UavState {
            x: 100.0,
            h: h0,
            ..Default::default()
        };
        let steps = (10.0 / cfg.control_period).round() as usize;
        for _ in 0..steps {
            d.integrate(&mut s, a, a, cfg.control_period, cfg.substeps);
        }
        let drift = (s.x - 100.0).hypot(s.h - h0);
        assert!(drift < 0.01, "drifted {drift} m at {h0} m");
        assert!(s.omega.abs() < 1e-12 && s.beta.abs() < 1e-12);
    }
}

#[test]
fn slightly_less_thrust_sinks() {
    // The test above must be able to fail: 1% less thrust sinks visibly.
    let cfg = SimConfig::default();
    let d = Dynamics::new(&cfg.uav, &cfg.atmosphere);
    let a = 0.99 * cfg.uav.mass * cfg.atmosphere.gravity / (2.0 * d.max_thrust(1000.0));
    let mut s = UavState {
        h: 1000.0,
        ..Default::default()
    };
    for _ in 0..200 {
        d.integrate(&mut s, a, a, cfg.control_period, cfg.substeps);
    }
    // 0.01 g for 10 s: about 4.9 m.
    assert!((1000.0 - s.h - 4.9).abs() < 0.2, "sank {}", 1000.0 - s.h);
}
