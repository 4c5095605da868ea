//! In the 3-D world, as in 2-D, an episode's rewards telescope: their sum is
//! dt_min(s0) - dt_min(s_end), plus the terminal bonus on arrival, minus the
//! penalty on a crash, whatever the actions.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use uavsim::world3d::{Pilot3, Quad3Params, World3, World3Context, OBS3_SIZE};
use uavsim::{Outcome, Scenario, SimConfig};

#[test]
fn episode_rewards_sum_to_the_dt_min_drop_and_the_end_terms() {
    let cfg = SimConfig::default();
    let quad = Quad3Params::default();
    let pilot = Pilot3::new(&cfg, &quad);
    let ctx = World3Context::new(cfg, quad, Scenario::FlyToPoint).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let mut obs = [0.0; OBS3_SIZE];
    let mut ends = std::collections::BTreeSet::new();
    for i in 0..40 {
        let mut w = World3::default();
        w.reset(&ctx, 77, i, 0);
        let dt0 = w.current_dt_min();
        let mut sum = 0.0;
        // A third of the episodes the pilot, a third it with noise, a third
        // a roll command that tumbles the UAV into a crash.
        let noise = if i % 3 == 1 { 0.6 } else { 0.0 };
        let tumble = i % 3 == 2;
        let last = loop {
            w.observe(&mut obs);
            let a = if tumble {
                [1.0, 1.0, 0.2, 0.2]
            } else {
                pilot
                    .act(&obs)
                    .map(|v| (v + rng.random_range(-noise..=noise)).clamp(0.0, 1.0))
            };
            let rep = w.step(&ctx, &a);
            sum += rep.reward;
            if rep.outcome.is_done() {
                break rep;
            }
        };
        let rep = last;
        let end_terms = match rep.outcome {
            // The bonus of the state reached (its velocity and dt_min left).
            Outcome::Reached => w.terminal_bonus(&ctx, rep.dt_min),
            Outcome::EvaderOutOfBounds | Outcome::EvaderSpin => -ctx.cfg.penalty,
            _ => 0.0,
        };
        let want = dt0 - rep.dt_min + end_terms;
        assert!(
            (sum - want).abs() < 1e-9 * dt0.max(1.0),
            "episode {i} ({:?}): sum {sum} vs {want}",
            rep.outcome
        );
        ends.insert(format!("{:?}", rep.outcome));
    }
    assert!(
        ends.contains("Reached") && ends.len() >= 2,
        "outcomes seen: {ends:?}"
    );
}
