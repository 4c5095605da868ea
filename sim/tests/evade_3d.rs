//! Scenario 2 in 3-D: the scripted interceptor spawns at least
//! `evade.min_spawn_distance` from the UAV inside the arena, the opponent
//! terms of the observation are its own, it catches some of the pilot's
//! flights (the pilot ignores it), and an interception ends the episode with
//! the penalty, the rewards telescoping as in scenario 1.

use uavsim::world3d::{Pilot3, Quad3Params, World3, World3Context, OBS3_SIZE};
use uavsim::{Outcome, Scenario, SimConfig};

#[test]
fn the_interceptor_spawns_apart_and_catches_some_pilot_flights() {
    let cfg = SimConfig::default();
    let quad = Quad3Params::default();
    let pilot = Pilot3::new(&cfg, &quad);
    let min = cfg.evade.min_spawn_distance;
    let ctx = World3Context::new(cfg, quad, Scenario::Evade).unwrap();
    let mut obs = [0.0; OBS3_SIZE];
    let mut tally = std::collections::BTreeMap::new();
    for i in 0..120 {
        let mut w = World3::default();
        w.reset(&ctx, 31, i, 0);
        let m = *w.scripted().expect("an interceptor in evade");
        let gap = (m.pos - w.uav().pos).norm();
        assert!(
            gap >= min - 1e-9 && ctx.inside(&m.pos),
            "spawned {gap} m away at {:?}",
            m.pos
        );
        w.observe(&mut obs);
        assert!((obs[19] - gap).abs() < 1e-9 && (obs[23] - m.speed).abs() < 1e-12);
        let dt0 = w.current_dt_min();
        let mut sum = 0.0;
        let rep = loop {
            w.observe(&mut obs);
            let rep = w.step(&ctx, &pilot.act(&obs));
            sum += rep.reward;
            if rep.outcome.is_done() {
                break rep;
            }
        };
        let end = match rep.outcome {
            Outcome::Reached => w.terminal_bonus(&ctx, rep.dt_min),
            Outcome::Intercepted | Outcome::EvaderOutOfBounds | Outcome::EvaderSpin => {
                -ctx.cfg.penalty
            }
            _ => 0.0,
        };
        assert!(
            (sum - (dt0 - rep.dt_min + end)).abs() < 1e-9 * dt0.max(1.0),
            "episode {i}: {:?}",
            rep.outcome
        );
        *tally.entry(format!("{:?}", rep.outcome)).or_insert(0) += 1;
    }
    println!("3-D evade, pilot: {tally:?}");
    assert!(
        tally.get("Intercepted").copied().unwrap_or(0) >= 5,
        "{tally:?}"
    );
    assert!(
        tally.get("Reached").copied().unwrap_or(0) >= 30,
        "{tally:?}"
    );
}
