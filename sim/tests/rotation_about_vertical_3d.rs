//! Rotating the whole 3-D scene about the vertical axis changes nothing but
//! the heading: the quadrotor's flight under the same commands is the rotated
//! flight, and dt_min (so the reward, its difference) is the same for the
//! rotated UAV and target, under either acceleration bound; the 27
//! observations, the rewards and the outcome of a piloted 3-D episode too.

use nalgebra::{UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use uavsim::config::{AccelBound, SimConfig};
use uavsim::world3d::{Dynamics3, Quad3Params, Quad3State};
use uavsim::{dt_min, Scenario, WorldContext};

#[path = "support/rotate3.rs"]
mod rotate3;
use rotate3::rotated;

#[test]
fn flight_rotates_with_the_scene() {
    let cfg = SimConfig::default();
    let d = Dynamics3::new(&Quad3Params::default(), &cfg.atmosphere);
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let start = Quad3State {
        pos: Vector3::new(30.0, -70.0, 600.0),
        vel: Vector3::new(5.0, 8.0, -1.0),
        attitude: UnitQuaternion::from_euler_angles(0.2, -0.1, 0.7),
        rates: Vector3::new(0.3, -0.2, 0.1),
    };
    for psi in [0.4, 2.0, -2.9] {
        let r = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), psi);
        let (mut a, mut b) = (start, rotated(&start, &r));
        for _ in 0..300 {
            let u: [f64; 4] = std::array::from_fn(|_| rng.random_range(0.5..0.7));
            d.integrate(&mut a, &u, cfg.control_period, cfg.substeps);
            d.integrate(&mut b, &u, cfg.control_period, cfg.substeps);
            let want = rotated(&a, &r);
            assert!(
                (b.pos - want.pos).norm() < 1e-8,
                "psi {psi}: {:?} vs {:?}",
                b.pos,
                want.pos
            );
            assert!((b.vel - want.vel).norm() < 1e-9);
            assert!((b.rates - want.rates).norm() < 1e-9);
            assert!(b.attitude.angle_to(&want.attitude) < 1e-9);
        }
        // A rotation about anything but the vertical does change the flight
        // (gravity is along z): the invariance above is not a tautology.
        let tilt = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), 0.3);
        let (mut a, mut c) = (start, rotated(&start, &tilt));
        for _ in 0..100 {
            d.integrate(&mut a, &[0.6; 4], cfg.control_period, cfg.substeps);
            d.integrate(&mut c, &[0.6; 4], cfg.control_period, cfg.substeps);
        }
        assert!((c.pos - rotated(&a, &tilt).pos).norm() > 1.0);
    }
}

#[test]
fn dt_min_is_unchanged_by_a_heading_rotation() {
    for bound in [AccelBound::Acceleration, AccelBound::Thrust] {
        let mut cfg = SimConfig::default();
        cfg.dt_min.bound = bound;
        let ctx = WorldContext::new(cfg, Scenario::FlyToPoint);
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let mut tilted_changed = 0;
        for _ in 0..500 {
            let mut v = || Vector3::from_fn(|_, _| rng.random_range(-1.0..1.0));
            let up = Vector3::new(0.0, 0.0, 1000.0);
            let (a, va, d, vd) = (v() * 500.0 + up, v() * 30.0, v() * 500.0 + up, v() * 10.0);
            let psi = rng.random_range(-3.1..3.1);
            let r = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), psi);
            let limits = ctx.limits(a.z);
            let t0 = dt_min(&a, &va, &d, &vd, &limits);
            let t1 = dt_min(&(r * a), &(r * va), &(r * d), &(r * vd), &limits);
            assert!(t0.is_finite() && t0 > 0.0);
            // dt_min's root finding is exact to about 1e-9 relative.
            assert!(
                (t0 - t1).abs() <= 1e-7 * t0,
                "{bound:?}: dt_min {t0} vs {t1} after {psi} rad"
            );
            let tilt = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), 0.5);
            let t2 = dt_min(
                &(tilt * a),
                &(tilt * va),
                &(tilt * d),
                &(tilt * vd),
                &limits,
            );
            if (t0 - t2).abs() > 1e-4 * t0 {
                tilted_changed += 1;
            }
        }
        // Under the thrust bound gravity acts along z, so tilting the scene
        // does change dt_min: the invariance is the vertical's alone.
        if bound == AccelBound::Thrust {
            assert!(
                tilted_changed > 100,
                "a tilt changed dt_min in only {tilted_changed} of 500 states"
            );
        }
    }
}

#[test]
fn observations_rewards_and_outcome_ignore_the_heading() {
    // The pilot flies a scene and the same scene rotated about the vertical:
    // its observations (all in the body frame) are the same, so are its
    // commands, and so the rewards and the outcome.
    use uavsim::world3d::{Mover3, Pilot3, World3, World3Context, OBS3_SIZE};
    let cfg = SimConfig::default();
    let quad = Quad3Params::default();
    let pilot = Pilot3::new(&cfg, &quad);
    let ctx = World3Context::new(cfg, quad, Scenario::FlyToPoint).unwrap();
    let mut base = World3::default();
    base.reset(&ctx, 1, 0, 0);
    let uav = Quad3State {
        pos: Vector3::new(300.0, -200.0, 800.0),
        vel: Vector3::new(4.0, -1.0, 0.5),
        attitude: UnitQuaternion::from_euler_angles(0.1, 0.05, 1.0),
        rates: Vector3::new(0.01, 0.0, -0.01),
    };
    let target = Mover3 {
        pos: Vector3::new(-900.0, 1200.0, 1500.0),
        vel: Vector3::new(3.0, 5.0, -2.0),
    };
    let r = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 2.2);
    let (mut a, mut b) = (base.clone(), base);
    a.set_state(&ctx, uav, target);
    b.set_state(
        &ctx,
        rotated(&uav, &r),
        Mover3 {
            pos: r * target.pos,
            vel: r * target.vel,
        },
    );
    let (mut oa, mut ob) = ([0.0; OBS3_SIZE], [0.0; OBS3_SIZE]);
    let mut steps = 0;
    loop {
        a.observe(&mut oa);
        b.observe(&mut ob);
        for k in 0..OBS3_SIZE {
            assert!(
                (oa[k] - ob[k]).abs() < 1e-6 * oa[k].abs().max(1.0),
                "step {steps}, obs {k}: {} vs {}",
                oa[k],
                ob[k]
            );
        }
        let (ra, rb) = (a.step(&ctx, &pilot.act(&oa)), b.step(&ctx, &pilot.act(&ob)));
        assert!(
            (ra.reward - rb.reward).abs() < 1e-6,
            "step {steps}: reward {} vs {}",
            ra.reward,
            rb.reward
        );
        assert_eq!(ra.outcome, rb.outcome, "step {steps}");
        steps += 1;
        if ra.outcome.is_done() {
            break;
        }
    }
    assert_eq!(a.outcome(), uavsim::Outcome::Reached, "after {steps} steps");
}
