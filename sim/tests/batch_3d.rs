//! A batch of 3-D worlds (`dimensions: 3`) is the 3-D world stepped N times:
//! the same episodes as [`World3`] alone, bit-identical whatever the batch
//! split or thread count, 27 x N observations and 4 x N actions, actions of
//! the wrong length or range refused without changing anything, and
//! normalised observations inside the spec's bounds, in fly_to_point and
//! evade; 3-D intercept is refused.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use uavsim::world3d::{Quad3Params, World3, World3Context, OBS3_SIZE};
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
fn intercept_and_other_dimensions_are_refused() {
    for (scenario, dims, field) in [
        (Scenario::Intercept, 3, "scenario"),
        (Scenario::FlyToPoint, 4, "dimensions"),
    ] {
        let mut o = BatchOptions::new(scenario, 1, 0);
        o.dimensions = dims;
        let err = Batch::new(SimConfig::default(), o).unwrap_err();
        assert!(err.to_string().contains(field), "{scenario} {dims}: {err}");
    }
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
