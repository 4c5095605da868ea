//! The 3-D baseline pilot reaches D in at least 95% of 300 seeded 3-D
//! scenario-1 episodes, flying from the 27 observations alone.

use uavsim::world3d::{Pilot3, Quad3Params, World3, World3Context, OBS3_SIZE};
use uavsim::{Outcome, Scenario, SimConfig};

#[test]
fn pilot_solves_fly_to_point_in_3d() {
    let cfg = SimConfig::default();
    let quad = Quad3Params::default();
    let pilot = Pilot3::new(&cfg, &quad);
    let ctx = World3Context::new(cfg, quad, Scenario::FlyToPoint).unwrap();
    let episodes = 300;
    let mut tally = std::collections::BTreeMap::new();
    let mut reached = 0;
    let mut obs = [0.0; OBS3_SIZE];
    for i in 0..episodes {
        let mut w = World3::default();
        w.reset(&ctx, 2024, i, 0);
        loop {
            w.observe(&mut obs);
            let rep = w.step(&ctx, &pilot.act(&obs));
            if rep.outcome.is_done() {
                reached += usize::from(rep.outcome == Outcome::Reached);
                *tally.entry(format!("{:?}", rep.outcome)).or_insert(0) += 1;
                break;
            }
        }
    }
    println!("3-D pilot outcomes over {episodes} episodes: {tally:?}");
    assert!(
        reached * 100 >= 95 * episodes as usize,
        "the pilot reached D in only {reached} of {episodes} episodes: {tally:?}"
    );
}

#[test]
fn hovering_in_place_does_not_reach() {
    // The test above must be able to fail: hover commands reach nothing.
    let cfg = SimConfig::default();
    let ctx = World3Context::new(cfg, Quad3Params::default(), Scenario::FlyToPoint).unwrap();
    let mut w = World3::default();
    w.reset(&ctx, 2024, 0, 0);
    while !w.is_done() {
        w.step(&ctx, &[0.5837; 4]);
    }
    assert_ne!(w.outcome(), Outcome::Reached);
}
