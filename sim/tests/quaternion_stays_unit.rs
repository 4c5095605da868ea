//! The attitude quaternion stays unit to rounding through a minute of
//! violent, changing rotor commands (body rates past 10 rad/s on every axis),
//! and the full inertia tensor's gyroscopic term conserves angular momentum
//! in free rotation.

use nalgebra::Vector3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use uavsim::config::SimConfig;
use uavsim::world3d::{Dynamics3, Quad3Params, Quad3State};

#[test]
fn quaternion_norm_stays_one_under_random_commands() {
    let cfg = SimConfig::default();
    let d = Dynamics3::new(&Quad3Params::default(), &cfg.atmosphere);
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let mut s = Quad3State::default();
    s.pos.z = 1500.0;
    let mut fastest: f64 = 0.0;
    for _ in 0..1200 {
        let a: [f64; 4] = std::array::from_fn(|_| rng.random_range(0.0..=1.0));
        d.integrate(&mut s, &a, cfg.control_period, cfg.substeps);
        let q = s.attitude.quaternion();
        assert!((q.norm() - 1.0).abs() < 1e-14, "|q| = {}", q.norm());
        fastest = fastest.max(s.rates.amax());
        assert!(s.is_finite());
    }
    assert!(fastest > 10.0, "the commands must spin it: {fastest}");
}

#[test]
fn free_rotation_conserves_angular_momentum_and_energy() {
    // Rotors off, no drag, a full (non-diagonal) tensor, spinning about no
    // principal axis: the world-frame angular momentum R I omega and the
    // energy omega . I omega / 2 are invariants of the Euler equations.
    let cfg = SimConfig::default();
    let quad = Quad3Params {
        inertia: [[1.25, 0.1, -0.05], [0.1, 1.4, 0.08], [-0.05, 0.08, 2.5]],
        drag_area: 0.0,
        ..Quad3Params::default()
    };
    quad.validate("uav3").unwrap();
    let d = Dynamics3::new(&quad, &cfg.atmosphere);
    let i = nalgebra::Matrix3::from_fn(|r, c| quad.inertia[r][c]);
    let mut s = Quad3State {
        rates: Vector3::new(2.0, -1.0, 3.0),
        ..Default::default()
    };
    s.pos.z = 1000.0;
    let momentum = |s: &Quad3State| s.attitude * (i * s.rates);
    let energy = |s: &Quad3State| 0.5 * s.rates.dot(&(i * s.rates));
    let (l0, e0) = (momentum(&s), energy(&s));
    for _ in 0..200 {
        d.integrate(&mut s, &[0.0; 4], cfg.control_period, cfg.substeps);
    }
    let (l1, e1) = (momentum(&s), energy(&s));
    assert!((l1 - l0).norm() < 1e-6 * l0.norm(), "L {l0:?} -> {l1:?}");
    assert!((e1 - e0).abs() < 1e-6 * e0, "E {e0} -> {e1}");
    // And it did tumble: the rates moved in the body frame.
    assert!((s.rates - Vector3::new(2.0, -1.0, 3.0)).norm() > 0.1);
}
