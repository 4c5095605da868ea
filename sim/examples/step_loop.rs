//! Steps one fly_to_point world a fixed number of times (hover-ish actions,
//! resetting when an episode ends) and prints steps/s. Used for profiling:
//! `valgrind --tool=callgrind target/release/examples/step_loop 200000`.

use uavsim::{Scenario, SimConfig, World, WorldContext};

fn main() {
    let steps: u64 = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(2_000_000);
    let scenario = match std::env::args().nth(2).as_deref() {
        Some("evade") => Scenario::Evade,
        Some("intercept") => Scenario::Intercept,
        _ => Scenario::FlyToPoint,
    };
    let ctx = WorldContext::new(SimConfig::default(), scenario);
    let mut w = World::default();
    w.reset(&ctx, 1, 0, 0);
    let mut episode = 0;
    let mut acc = 0.0;
    let t0 = std::time::Instant::now();
    for k in 0..steps {
        let wobble = 0.01 * ((k % 7) as f64 - 3.0);
        let rep = w.step(&ctx, [[0.59 + wobble, 0.59 - wobble], [0.6, 0.6]]);
        acc += rep.reward[0];
        if rep.outcome.is_done() {
            episode += 1;
            w.reset(&ctx, 1, 0, episode);
        }
    }
    let dt = t0.elapsed().as_secs_f64();
    println!("{scenario}: {steps} steps in {dt:.3} s = {:.0} steps/s ({episode} episodes, checksum {acc:.3})", steps as f64 / dt);
}
