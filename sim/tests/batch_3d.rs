//! A batch of 3-D worlds (`dimensions: 3`) is the 3-D world stepped N times:
//! the same episodes as [`World3`] alone, bit-identical whatever the batch
//! split or thread count, 27 x N observations and 4 x N actions, actions of
//! the wrong length or range refused without changing anything, and
//! normalised observations inside the spec's bounds, in all three
//! scenarios; in intercept both roles step as in the world, the pilot
//! flying the role no agent holds; other dimensions are refused.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use uavsim::world3d::{Pilot3, Quad3Params, World3, World3Context, OBS3_SIZE};
use uavsim::{Batch, BatchOptions, ObservationScaling, Role, Scenario, SimConfig, SimError};

fn batch(n: usize, first: u64, parallel: bool, scaling: ObservationScaling) -> Batch {
    let mut o = BatchOptions::new(Scenario::FlyToPoint, n, 13);
    o.dimensions = 3;
    o.first_world_index = first;
    o.parallel = parallel;
    o.scaling = scaling;
    let mut b = Batch::new(SimConfig::default(), o).unwrap();
    b.reset(None, None).unwrap();
    b
}

fn actions(rng: &mut ChaCha8Rng, n: usize) -> Vec<f64> {
    (0..4 * n).map(|_| rng.random_range(0.5..0.68)).collect()
}

#[test]
fn a_batch_steps_the_3d_world() {
    let mut b = batch(3, 0, false, ObservationScaling::Raw);
    assert_eq!(
        (b.observation_size(), b.action_size(), b.dimensions()),
        (27, 4, 3)
    );
    let ctx = World3Context::new(
        SimConfig::default(),
        Quad3Params::default(),
        Scenario::FlyToPoint,
    )
    .unwrap();
    let mut w = World3::default();
    w.reset(&ctx, 13, 1, 0);
    let mut obs = [0.0; OBS3_SIZE];
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    for _ in 0..200 {
        let a = actions(&mut rng, 3);
        b.step(&[&a]).unwrap();
        let rep = w.step(&ctx, &[a[4], a[5], a[6], a[7]]);
        w.observe(&mut obs);
        assert_eq!(&b.observations(Role::Evader)[27..54], &obs[..]);
        assert_eq!(b.rewards(Role::Evader)[1], rep.reward);
        if rep.outcome.is_done() {
            break;
        }
    }
}

#[test]
fn split_and_threads_give_the_same_bits() {
    let n = 600;
    let mut whole = batch(n, 0, true, ObservationScaling::Normalized);
    let mut serial = batch(n, 0, false, ObservationScaling::Normalized);
    let mut left = batch(250, 0, false, ObservationScaling::Normalized);
    let mut right = batch(350, 250, true, ObservationScaling::Normalized);
    let spec = whole.observation_spec().clone();
    let mut rng = ChaCha8Rng::seed_from_u64(8);
    for _ in 0..60 {
        let a = actions(&mut rng, n);
        whole.step(&[&a]).unwrap();
        serial.step(&[&a]).unwrap();
        left.step(&[&a[..1000]]).unwrap();
        right.step(&[&a[1000..]]).unwrap();
        let o = whole.observations(Role::Evader);
        assert_eq!(o, serial.observations(Role::Evader));
        assert_eq!(&o[..250 * 27], left.observations(Role::Evader));
        assert_eq!(&o[250 * 27..], right.observations(Role::Evader));
        for (k, v) in o.iter().enumerate() {
            let j = k % 27;
            assert!(
                v.is_finite() && *v >= spec.low[j] && *v <= spec.high[j],
                "obs {j} = {v}"
            );
        }
    }
}

#[test]
fn wrong_actions_are_refused_and_change_nothing() {
    let mut b = batch(2, 0, false, ObservationScaling::Raw);
    let before = b.observations(Role::Evader).to_vec();
    match b.step(&[&[0.5; 4]]) {
        Err(SimError::WrongLength {
            expected: 8,
            got: 4,
            ..
        }) => {}
        other => panic!("{other:?}"),
    }
    let mut a = vec![0.5; 8];
    a[6] = 1.5;
    assert!(matches!(
        b.step(&[&a]),
        Err(SimError::ActionOutOfRange { index: 6, .. })
    ));
    assert_eq!(b.observations(Role::Evader), &before[..]);
}

#[test]
fn other_dimensions_are_refused() {
    let mut o = BatchOptions::new(Scenario::FlyToPoint, 1, 0);
    o.dimensions = 4;
    let err = Batch::new(SimConfig::default(), o).unwrap_err();
    assert!(err.to_string().contains("dimensions"), "{err}");
}

fn intercept_batch(n: usize, agents: Vec<Role>) -> Batch {
    let mut o = BatchOptions::new(Scenario::Intercept, n, 21);
    o.dimensions = 3;
    o.agent_roles = agents;
    let mut b = Batch::new(SimConfig::default(), o).unwrap();
    b.reset(None, None).unwrap();
    b
}

fn intercept_world(index: u64) -> (World3Context, World3) {
    let ctx = World3Context::new(
        SimConfig::default(),
        Quad3Params::default(),
        Scenario::Intercept,
    )
    .unwrap();
    let mut w = World3::default();
    w.reset(&ctx, 21, index, 0);
    (ctx, w)
}

#[test]
fn an_intercept_batch_steps_both_roles() {
    let mut b = intercept_batch(2, vec![Role::Evader, Role::Interceptor]);
    let (ctx, mut w) = intercept_world(1);
    let mut rng = ChaCha8Rng::seed_from_u64(8);
    let mut obs = [0.0; OBS3_SIZE];
    for _ in 0..300 {
        let (ae, ai) = (actions(&mut rng, 2), actions(&mut rng, 2));
        b.step(&[&ae, &ai]).unwrap();
        let rep = w.step_roles(
            &ctx,
            &[[ae[4], ae[5], ae[6], ae[7]], [ai[4], ai[5], ai[6], ai[7]]],
        );
        for role in [Role::Evader, Role::Interceptor] {
            w.observe_role(&ctx, role, &mut obs);
            assert_eq!(&b.observations(role)[27..54], &obs[..], "{role:?}");
            assert_eq!(b.rewards(role)[1], rep.reward[role.index()], "{role:?}");
        }
        if rep.outcome.is_done() {
            break;
        }
    }
}

#[test]
fn the_pilot_flies_the_interceptor_no_agent_holds() {
    let mut b = intercept_batch(1, vec![Role::Evader]);
    let (ctx, mut w) = intercept_world(0);
    let pilot = Pilot3::new(&ctx.cfg, &ctx.quad);
    let mut obs = [0.0; OBS3_SIZE];
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    for _ in 0..300 {
        let ae = actions(&mut rng, 1);
        b.step(&[&ae]).unwrap();
        w.observe_role(&ctx, Role::Interceptor, &mut obs);
        let ai = pilot.act_as(Role::Interceptor, &obs);
        let rep = w.step_roles(&ctx, &[[ae[0], ae[1], ae[2], ae[3]], ai]);
        w.observe(&mut obs);
        assert_eq!(b.observations(Role::Evader), &obs[..]);
        if rep.outcome.is_done() {
            break;
        }
    }
    // A wrong number of action rows is refused.
    assert!(b.step(&[&[0.5; 4], &[0.5; 4]]).is_err());
}

#[test]
fn an_evade_batch_observes_its_interceptor_within_bounds() {
    let mut o = BatchOptions::new(Scenario::Evade, 64, 2);
    o.dimensions = 3;
    o.scaling = ObservationScaling::Normalized;
    let mut b = Batch::new(SimConfig::default(), o).unwrap();
    b.reset(None, None).unwrap();
    let spec = b.observation_spec().clone();
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    for _ in 0..400 {
        let a = actions(&mut rng, 64);
        b.step(&[&a]).unwrap();
        for (k, v) in b.observations(Role::Evader).iter().enumerate() {
            let j = k % 27;
            assert!(*v >= spec.low[j] && *v <= spec.high[j], "obs {j} = {v}");
        }
        // The interceptor's distance and speed are always observed.
        assert!(b
            .observations(Role::Evader)
            .chunks(27)
            .all(|r| r[19] > 0.0 && r[23] > 0.0));
    }
}

#[test]
fn an_intercept_batch_observes_both_roles_within_bounds() {
    let mut o = BatchOptions::new(Scenario::Intercept, 64, 5);
    o.dimensions = 3;
    o.scaling = ObservationScaling::Normalized;
    let mut b = Batch::new(SimConfig::default(), o).unwrap();
    b.reset(None, None).unwrap();
    let spec = b.observation_spec().clone();
    let mut rng = ChaCha8Rng::seed_from_u64(6);
    for _ in 0..400 {
        let (ae, ai) = (actions(&mut rng, 64), actions(&mut rng, 64));
        b.step(&[&ae, &ai]).unwrap();
        for role in [Role::Evader, Role::Interceptor] {
            for (k, v) in b.observations(role).iter().enumerate() {
                let j = k % 27;
                assert!(
                    *v >= spec.low[j] && *v <= spec.high[j],
                    "{role:?} obs {j} = {v}"
                );
            }
            // Each sees the other.
            assert!(b.observations(role).chunks(27).all(|r| r[19] > 0.0));
        }
    }
}
