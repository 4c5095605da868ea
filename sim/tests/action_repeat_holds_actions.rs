//! A step with `action_repeat` k is k control periods with the agents'
//! actions held: the same states as k single steps, the rewards summed, the
//! pilot-flown role deciding every period, and a world stopping where its
//! episode ends.

use uavsim::{
    AutoresetMode, Batch, BatchOptions, Pilot, Role, Scenario, SimConfig, SimError, World,
    WorldContext, MAX_ACTION_REPEAT, OBS_SIZE,
};

/// A reference world, stepped one period at a time by hand.
struct Reference {
    world: World,
    ctx: WorldContext,
    pilot: Pilot,
}

impl Reference {
    fn new(cfg: &SimConfig, scenario: Scenario, seed: u64, index: u64) -> Self {
        let ctx = WorldContext::new(cfg.clone(), scenario);
        let mut world = World::default();
        world.reset(&ctx, seed, index, 0);
        Self {
            world,
            ctx,
            pilot: Pilot::new(cfg),
        }
    }

    /// Up to `k` periods with the evader's action held (the interceptor, if
    /// any, flown by the pilot every period); the summed evader reward.
    fn fly(&mut self, action: [f64; 2], k: u32) -> f64 {
        let mut total = 0.0;
        for _ in 0..k {
            let mut acts = [action, [0.0; 2]];
            if self.ctx.scenario == Scenario::Intercept {
                let mut raw = [0.0; OBS_SIZE];
                self.world
                    .observe_role(&self.ctx, Role::Interceptor, &mut raw);
                acts[1] = self.pilot.act_as(Role::Interceptor, &raw);
            }
            let rep = self.world.step(&self.ctx, acts);
            total += rep.reward[0];
            if rep.outcome.is_done() {
                break;
            }
        }
        total
    }
}

/// Deterministic pseudo-random actions in [0, 1], extreme often enough that
/// some episodes end by spinning within a few steps.
fn action(step: usize, world: usize) -> [f64; 2] {
    let h = (step as u64 * 2654435761 + world as u64 * 40503) % 1000;
    if h < 300 {
        [1.0, 0.0]
    } else {
        [h as f64 / 1000.0, 1.0 - h as f64 / 2000.0]
    }
}

fn check_against_reference(scenario: Scenario, k: u32) {
    let cfg = SimConfig::default();
    let n = 6;
    let mut opts = BatchOptions::new(scenario, n, 77);
    opts.autoreset = AutoresetMode::Disabled;
    opts.action_repeat = k;
    opts.agent_roles = vec![Role::Evader];
    let mut batch = Batch::new(cfg.clone(), opts).unwrap();
    batch.reset(None, None).unwrap();
    let mut refs: Vec<Reference> = (0..n as u64)
        .map(|i| Reference::new(&cfg, scenario, 77, i))
        .collect();
    let (mut ended, mut ended_mid_repeat) = (0, 0);
    for step in 0..(240 / k as usize) {
        let flat: Vec<f64> = (0..n).flat_map(|i| action(step, i)).collect();
        batch.step(&[&flat]).unwrap();
        let mut obs = [0.0; OBS_SIZE];
        for (i, r) in refs.iter_mut().enumerate() {
            let reward = r.fly(action(step, i), k);
            assert_eq!(
                batch.rewards(Role::Evader)[i],
                reward,
                "world {i} step {step}"
            );
            assert_eq!(batch.episode_steps()[i], r.world.steps());
            assert_eq!(batch.outcomes()[i], r.world.outcome());
            r.world.observe_role(&r.ctx, Role::Evader, &mut obs);
            assert_eq!(
                &batch.observations(Role::Evader)[i * OBS_SIZE..(i + 1) * OBS_SIZE],
                &obs[..]
            );
            if r.world.is_done() {
                ended += 1;
                ended_mid_repeat += usize::from(r.world.steps() % k != 0);
            }
        }
        let done: Vec<bool> = (0..n).map(|i| refs[i].world.is_done()).collect();
        if done.iter().any(|d| *d) {
            batch.reset(Some(&done), None).unwrap();
            for (i, r) in refs.iter_mut().enumerate() {
                if done[i] {
                    let ep = r.world.episode() + 1;
                    let ctx = r.ctx.clone();
                    r.world.reset(&ctx, 77, i as u64, ep);
                }
            }
        }
    }
    assert!(ended > 0, "no episode ended: the test saw no stop");
    if k > 1 {
        assert!(ended_mid_repeat > 0, "no episode ended inside a repeat");
    }
}

#[test]
fn fly_to_point_matches_single_periods() {
    check_against_reference(Scenario::FlyToPoint, 4);
}

#[test]
fn the_pilot_still_decides_every_period() {
    check_against_reference(Scenario::Intercept, 3);
}

#[test]
fn one_period_is_the_plain_step() {
    check_against_reference(Scenario::Evade, 1);
}

#[test]
fn out_of_range_repeats_are_refused() {
    for k in [0, MAX_ACTION_REPEAT + 1] {
        let mut opts = BatchOptions::new(Scenario::FlyToPoint, 1, 0);
        opts.action_repeat = k;
        match Batch::new(SimConfig::default(), opts) {
            Err(SimError::InvalidArgument { field, .. }) => assert_eq!(field, "action_repeat"),
            other => panic!("action_repeat {k}: expected InvalidArgument, got {other:?}"),
        }
    }
}
