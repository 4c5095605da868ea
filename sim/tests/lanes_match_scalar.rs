//! Stepping worlds side by side (`World::step_lanes`, the batch's path) and
//! one by one (`World::step`) give the same episodes to the bit, in every
//! scenario, with some lanes idle; and the lane RK4 sub-step equals the
//! scalar one where its branches are taken (fast spin, heights far from the
//! atmosphere's expansion point).

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use uavsim::dynamics::lanes::{gather, lane};
use uavsim::dynamics::UavState;
use uavsim::world::{StepReport, LANES};
use uavsim::{Role, Scenario, SimConfig, World, WorldContext};

fn state_bits(w: &World) -> Vec<u64> {
    let mut bits = Vec::new();
    for role in [Role::Evader, Role::Interceptor] {
        let u = w.uav(role);
        bits.extend([u.x, u.h, u.vx, u.vy, u.beta, u.omega].map(f64::to_bits));
    }
    if let Some(m) = w.scripted() {
        bits.extend([m.x, m.h, m.heading].map(f64::to_bits));
    }
    bits.extend([w.time().to_bits(), w.steps() as u64, w.outcome() as u64]);
    bits.extend(w.current_dt_min().map(f64::to_bits));
    bits
}

fn report_bits(r: &StepReport) -> Vec<u64> {
    let mut bits: Vec<u64> = r
        .reward
        .iter()
        .chain(&r.dt_min)
        .map(|v| v.to_bits())
        .collect();
    bits.push(r.outcome as u64);
    bits
}

fn episodes_agree(scenario: Scenario, seed: u64) {
    let ctx = WorldContext::new(SimConfig::default(), scenario);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let fresh = |k: u64| {
        let mut w = World::default();
        w.reset(&ctx, seed, k, 0);
        w
    };
    let mut lanes: Vec<World> = (0..LANES as u64).map(fresh).collect();
    let mut alone: Vec<World> = (0..LANES as u64).map(fresh).collect();
    let mut episodes = [0u64; LANES];
    let mut steps = 0;
    while episodes.iter().sum::<u64>() < 24 {
        // Some lanes sit a step out, as done worlds do in a batch.
        let stepping: [bool; LANES] = std::array::from_fn(|_| rng.random_bool(0.85));
        let actions: [[[f64; 2]; 2]; LANES] =
            std::array::from_fn(|_| std::array::from_fn(|_| [rng.random(), rng.random()]));
        let got = World::step_lanes(&ctx, &mut lanes, &actions, stepping);
        for l in 0..LANES {
            if stepping[l] {
                let want = alone[l].step(&ctx, actions[l]);
                assert_eq!(
                    report_bits(&got[l]),
                    report_bits(&want),
                    "{scenario:?} step {steps} lane {l}"
                );
            }
            assert_eq!(
                state_bits(&lanes[l]),
                state_bits(&alone[l]),
                "{scenario:?} step {steps} lane {l}"
            );
            if lanes[l].is_done() {
                episodes[l] += 1;
                for w in [&mut lanes[l], &mut alone[l]] {
                    w.reset(&ctx, seed, l as u64, episodes[l]);
                }
            }
        }
        steps += 1;
    }
    assert!(steps > 100, "{scenario:?}: only {steps} steps");
}

#[test]
fn fly_to_point_lanes_equal_scalar_steps() {
    episodes_agree(Scenario::FlyToPoint, 3);
}

#[test]
fn evade_lanes_equal_scalar_steps() {
    episodes_agree(Scenario::Evade, 4);
}

#[test]
fn intercept_lanes_equal_scalar_steps() {
    episodes_agree(Scenario::Intercept, 5);
}

#[test]
fn fewer_worlds_than_lanes_step_one_by_one() {
    let ctx = WorldContext::new(SimConfig::default(), Scenario::FlyToPoint);
    let mut pair: Vec<World> = (0..2)
        .map(|k| {
            let mut w = World::default();
            w.reset(&ctx, 9, k, 0);
            w
        })
        .collect();
    let mut copy = pair.clone();
    let actions = [[[0.6, 0.55], [0.0, 0.0]]; LANES];
    let got = World::step_lanes(&ctx, &mut pair, &actions, [true; LANES]);
    for l in 0..2 {
        let want = copy[l].step(&ctx, actions[l]);
        assert_eq!(report_bits(&got[l]), report_bits(&want));
        assert_eq!(state_bits(&pair[l]), state_bits(&copy[l]));
    }
}

#[test]
fn lane_substep_takes_the_scalar_branches() {
    let ctx = WorldContext::new(SimConfig::default(), Scenario::FlyToPoint);
    let d = &ctx.dynamics;
    let mut rng = ChaCha8Rng::seed_from_u64(6);
    for _ in 0..2_000 {
        let states: [UavState; LANES] = std::array::from_fn(|_| UavState {
            x: rng.random_range(-2000.0..2000.0),
            h: rng.random_range(0.0..3000.0),
            vx: rng.random_range(-40.0..40.0),
            vy: rng.random_range(-40.0..40.0),
            beta: rng.random_range(-30.0..30.0),
            // Up to 60 rad/s: angle steps past the rotation series' 0.5 rad.
            omega: rng.random_range(-60.0..60.0),
        });
        // Expansion points up to 400 m away: the exact-power branch.
        let local: [_; LANES] = std::array::from_fn(|l| {
            d.local_atmosphere(states[l].h + rng.random_range(-400.0..400.0))
        });
        let a: [(f64, f64); LANES] = std::array::from_fn(|_| (rng.random(), rng.random()));
        let h = rng.random_range(0.001..0.05);
        let mut y = gather(&std::array::from_fn(|l| &states[l]));
        let sum = std::array::from_fn(|l| a[l].0 + a[l].1);
        let diff = std::array::from_fn(|l| a[l].1 - a[l].0);
        d.rk4_substep_lanes(&mut y, &sum, &diff, h, &local);
        for l in 0..LANES {
            let mut want = states[l];
            d.rk4_substep(&mut want, a[l].0, a[l].1, h, &local[l]);
            let got = lane(&y, l);
            let bits = |u: &UavState| [u.x, u.h, u.vx, u.vy, u.beta, u.omega].map(f64::to_bits);
            assert_eq!(bits(&got), bits(&want), "lane {l} from {:?}", states[l]);
        }
    }
}
