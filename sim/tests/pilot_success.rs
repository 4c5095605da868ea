//! The baseline pilot reaches the target in at least 90% of 1,000 seeded
//! scenario-1 episodes, flying from the 13 observations alone.

use uavsim::{Outcome, Pilot, Role, Scenario, SimConfig, World, WorldContext, OBS_SIZE};

#[test]
fn pilot_solves_fly_to_point() {
    let cfg = SimConfig::default();
    let pilot = Pilot::new(&cfg);
    let ctx = WorldContext::new(cfg, Scenario::FlyToPoint);
    let episodes = 1000;
    let mut tally = std::collections::BTreeMap::new();
    let mut reached = 0;
    let mut steps = 0u64;
    let mut obs = [0.0; OBS_SIZE];
    for i in 0..episodes {
        let mut w = World::default();
        w.reset(&ctx, 2024, i, 0);
        loop {
            w.observe_role(&ctx, Role::Evader, &mut obs);
            let a = pilot.act(&obs);
            let rep = w.step(&ctx, [a, [0.0; 2]]);
            steps += 1;
            if rep.outcome.is_done() {
                reached += usize::from(rep.outcome == Outcome::Reached);
                *tally.entry(format!("{:?}", rep.outcome)).or_insert(0) += 1;
                break;
            }
        }
    }
    println!("pilot outcomes over {episodes} episodes ({steps} steps): {tally:?}");
    assert!(
        reached >= 900,
        "pilot reached the target in only {reached} of {episodes} episodes: {tally:?}"
    );
}
