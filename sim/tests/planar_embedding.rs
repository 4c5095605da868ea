//! A 3-D flight kept in the x-z plane by symmetric rotor commands is the 2-D
//! flight: with parameters matching the 2-D UAV, the same start and the same
//! (a1, a2) sequence the two worlds agree to integrator precision (the gap
//! shrinks as h^4 with the sub-step h), and nothing leaves the plane.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::f64::consts::{PI, TAU};
use uavsim::config::SimConfig;
use uavsim::dynamics::{Dynamics, UavState};
use uavsim::world3d::{planar, Dynamics3, Quad3Params};

/// Largest state difference over a 40 s flight with 3-D parameters `quad`,
/// `substeps` RK4 steps per control period and commands drawn every 0.5 s
/// within `spread` of hover.
fn worst_gap(quad: &Quad3Params, substeps: u32, spread: f64) -> f64 {
    let cfg = SimConfig::default();
    let d2 = Dynamics::new(&cfg.uav, &cfg.atmosphere);
    let d3 = Dynamics3::new(quad, &cfg.atmosphere);
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let mut s2 = UavState {
        x: -200.0,
        h: 800.0,
        vx: 12.0,
        vy: -3.0,
        beta: 0.3,
        omega: -0.4,
    };
    let mut s3 = planar::embed(&s2);
    let mut worst: f64 = 0.0;
    for _ in 0..80 {
        let a1 = 0.5837 + rng.random_range(-spread..spread);
        let a2 = 0.5837 + rng.random_range(-spread..spread);
        for _ in 0..10 {
            d2.integrate(&mut s2, a1, a2, cfg.control_period, substeps);
            d3.integrate(
                &mut s3,
                &planar::commands(a1, a2),
                cfg.control_period,
                substeps,
            );
            assert!(s3.pos.y == 0.0 && s3.vel.y == 0.0, "left the plane: {s3:?}");
            assert!(
                s3.rates.x == 0.0 && s3.rates.z == 0.0,
                "rolled or yawed: {s3:?}"
            );
            let p = planar::project(&s3);
            let beta_gap = (s2.beta - p.beta + PI).rem_euclid(TAU) - PI;
            let gap = [
                s2.x - p.x,
                s2.h - p.h,
                s2.vx - p.vx,
                s2.vy - p.vy,
                beta_gap,
                s2.omega - p.omega,
            ]
            .iter()
            .fold(0.0f64, |m, v| m.max(v.abs()));
            worst = worst.max(gap);
        }
    }
    worst
}

#[test]
fn gentle_planar_flight_matches_the_2d_world() {
    // Positions of hundreds of metres and speeds of tens of m/s agree to
    // about a micrometre (and a micrometre per second) after 40 s.
    let gap = worst_gap(&Quad3Params::default(), 2, 0.03);
    assert!(gap < 1e-5, "largest difference {gap}");
}

#[test]
fn tumbling_flight_differs_only_by_the_integrators_error() {
    // Commands 0.15 off hover tumble the UAV at up to 12 rad/s, where the two
    // fourth-order integrators (an angle in 2-D, a quaternion in 3-D) part by
    // about 1e-3 at 2 sub-steps; 4 times the sub-steps must cut that by about
    // 4^4 = 256, which no modelling difference would do.
    let coarse = worst_gap(&Quad3Params::default(), 2, 0.15);
    let fine = worst_gap(&Quad3Params::default(), 8, 0.15);
    assert!(
        fine < coarse / 100.0,
        "gap {coarse} at 2 sub-steps, {fine} at 8"
    );
}

#[test]
fn a_mismatched_arm_shows() {
    // The tests above must be able to fail: 1% more arm turns visibly faster.
    let quad = Quad3Params {
        arm: 1.01 * Quad3Params::default().arm,
        ..Quad3Params::default()
    };
    let gap = worst_gap(&quad, 2, 0.03);
    assert!(gap > 1e-2, "largest difference {gap}");
}

#[test]
fn embed_and_project_are_inverse() {
    let s = UavState {
        x: 1.0,
        h: 2.0,
        vx: 3.0,
        vy: 4.0,
        beta: -2.5,
        omega: 0.7,
    };
    let back = planar::project(&planar::embed(&s));
    for (a, b) in [
        (s.x, back.x),
        (s.h, back.h),
        (s.vx, back.vx),
        (s.vy, back.vy),
        (s.beta, back.beta),
        (s.omega, back.omega),
    ] {
        assert!((a - b).abs() < 1e-12, "{a} vs {b}");
    }
    // The thrust axis of the embedded state is the 2-D one, (-sin beta, cos beta).
    let axis = planar::embed(&s).thrust_axis();
    assert!((axis.x + s.beta.sin()).abs() < 1e-12 && (axis.z - s.beta.cos()).abs() < 1e-12);
}
