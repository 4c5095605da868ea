//! The 3-D quadrotor hovers at the 2-D hover throttle: four rotors at
//! m g / (4 Fmax3(H)) = m g / (2 Fmax(H)) (0.5837 at sea level) hold it within
//! 1 cm for 10 s, level and without turning.

use uavsim::config::SimConfig;
use uavsim::world3d::{Dynamics3, Quad3Params, Quad3State};

fn dynamics() -> (SimConfig, Dynamics3) {
    let cfg = SimConfig::default();
    let d = Dynamics3::new(&Quad3Params::default(), &cfg.atmosphere);
    (cfg, d)
}

#[test]
fn hover_throttle_is_the_2d_one() {
    let (cfg, d) = dynamics();
    let a = cfg.uav.mass * cfg.atmosphere.gravity / (4.0 * d.max_thrust(0.0));
    // m g / (2 * 42 N) with g = 9.80665: 0.58373.
    assert!((a - 0.5837).abs() < 5e-5, "hover command {a}");
}

#[test]
fn hover_holds_position_for_ten_seconds() {
    let (cfg, d) = dynamics();
    for h0 in [0.0, 1000.0, 2500.0] {
        let a = cfg.uav.mass * cfg.atmosphere.gravity / (4.0 * d.max_thrust(h0));
        let mut s = Quad3State::default();
        s.pos.x = 100.0;
        s.pos.y = -40.0;
        s.pos.z = h0;
        let steps = (10.0 / cfg.control_period).round() as usize;
        for _ in 0..steps {
            d.integrate(&mut s, &[a; 4], cfg.control_period, cfg.substeps);
        }
        let drift = (s.pos - nalgebra::Vector3::new(100.0, -40.0, h0)).norm();
        assert!(drift < 0.01, "drifted {drift} m at {h0} m");
        assert!(s.rates.norm() < 1e-12, "rates {:?}", s.rates);
        assert!(s.attitude.angle() < 1e-12);
    }
}

#[test]
fn slightly_less_thrust_sinks() {
    // The test above must be able to fail: 1% less thrust sinks visibly.
    let (cfg, d) = dynamics();
    let a = 0.99 * cfg.uav.mass * cfg.atmosphere.gravity / (4.0 * d.max_thrust(1000.0));
    let mut s = Quad3State::default();
    s.pos.z = 1000.0;
    for _ in 0..200 {
        d.integrate(&mut s, &[a; 4], cfg.control_period, cfg.substeps);
    }
    // 0.01 g for 10 s: about 4.9 m.
    assert!(
        (1000.0 - s.pos.z - 4.9).abs() < 0.2,
        "sank {}",
        1000.0 - s.pos.z
    );
}
