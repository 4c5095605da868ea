//! In-process throughput of `Batch::step` for N = 1 to 4096 worlds, single
//! thread and on rayon's pool, as one JSON object per line:
//! `{"scenario":"fly_to_point","n":1024,"threads":1,"world_steps_per_s":...}`.
//! `cargo run --release -p uavsim --example batch_sweep [seconds_per_point] [n]`;
//! with `n`, only fly_to_point at N = n on one thread (the in-process side of
//! `make bench`'s paired vector-env windows).

use std::time::{Duration, Instant};
use uavsim::{Batch, BatchOptions, Role, Scenario, SimConfig};

fn measure(scenario: Scenario, n: usize, parallel: bool, budget: Duration) -> f64 {
    let mut opts = BatchOptions::new(scenario, n, 11);
    opts.parallel = parallel;
    let mut batch = Batch::new(SimConfig::default(), opts).expect("valid batch");
    batch.reset(None, None).expect("reset");
    let roles = batch.agent_roles().len();
    // Near-hover actions with a little per-world variety.
    let actions: Vec<f64> = (0..2 * n)
        .map(|k| 0.57 + 0.03 * ((k * 7919 % 13) as f64 / 13.0))
        .collect();
    let refs: Vec<&[f64]> = (0..roles).map(|_| actions.as_slice()).collect();
    // Warm up, then step until the time budget is spent.
    for _ in 0..3 {
        batch.step(&refs).expect("step");
    }
    let start = Instant::now();
    let mut steps = 0u64;
    while start.elapsed() < budget {
        batch.step(&refs).expect("step");
        steps += 1;
        std::hint::black_box(batch.rewards(Role::Evader)[0]);
    }
    (steps * n as u64) as f64 / start.elapsed().as_secs_f64()
}

fn main() {
    let secs: f64 = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(0.5);
    let budget = Duration::from_secs_f64(secs);
    if let Some(n) = std::env::args()
        .nth(2)
        .and_then(|s| s.parse::<usize>().ok())
    {
        let rate = measure(Scenario::FlyToPoint, n, false, budget);
        println!(
            r#"{{"scenario":"fly_to_point","n":{n},"threads":1,"world_steps_per_s":{rate:.0}}}"#
        );
        return;
    }
    let threads = rayon::current_num_threads();
    for scenario in [Scenario::FlyToPoint, Scenario::Evade, Scenario::Intercept] {
        for n in [1usize, 4, 16, 64, 256, 1024, 4096] {
            let rate = measure(scenario, n, false, budget);
            println!(
                r#"{{"scenario":"{scenario}","n":{n},"threads":1,"world_steps_per_s":{rate:.0}}}"#
            );
            if n >= 1024 && threads > 1 {
                let rate = measure(scenario, n, true, budget);
                println!(
                    r#"{{"scenario":"{scenario}","n":{n},"threads":{threads},"world_steps_per_s":{rate:.0}}}"#
                );
            }
        }
    }
}
