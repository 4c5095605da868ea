//! Diving straight down at full thrust, the UAV settles at the terminal
//! speed of the model: 32.95 m/s at sea level, 37.09 m/s at 3000 m.

use std::f64::consts::PI;
use uavsim::atmosphere::LocalAtmosphere;
use uavsim::config::SimConfig;
use uavsim::dynamics::{Dynamics, UavState};

#[test]
fn acceleration_vanishes_at_the_terminal_speed() {
    let cfg = SimConfig::default();
    let d = Dynamics::new(&cfg.uav, &cfg.atmosphere);
    for (h, vt) in [(0.0, 32.95), (3000.0, 37.09)] {
        let y = [0.0, h, 0.0, -vt, PI, 0.0];
        let local = LocalAtmosphere::new(&cfg.atmosphere, h);
        let dy = d.derivative(&y, 2.0, 0.0, &local);
        // 0.01 m/s of rounding in the quoted figure is about 0.016 m/s^2.
        assert!(dy[3].abs() < 0.02, "dv/dt at {h} m = {}", dy[3]);
    }
}

#[test]
fn dive_converges_to_the_terminal_speed() {
    let cfg = SimConfig::default();
    let d = Dynamics::new(&cfg.uav, &cfg.atmosphere);
    // (start height, check height, expected speed): the density changes
    // slowly enough on the way down for the speed to track it within 0.3%.
    for (start, check, vt) in [(3400.0, 3000.0, 37.09), (400.0, 0.0, 32.95)] {
        let mut s = UavState {
            h: start,
            beta: PI,
            ..Default::default()
        };
        while s.h > check {
            d.integrate(&mut s, 1.0, 1.0, cfg.control_period, cfg.substeps);
        }
        let speed = s.speed();
        assert!(
            (speed - vt).abs() / vt < 3e-3,
            "speed at {check} m: {speed}, want {vt}"
        );
    }
}
