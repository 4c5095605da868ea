//! `Batch::step` on rayon's pool against one thread, measured in alternating
//! short windows so that both sides of each ratio see the same machine: on a
//! shared VM one core's speed drifts by tens of percent within seconds, and two
//! figures taken one after the other then give a ratio that is mostly drift.
//! Prints one JSON object per scenario and batch size: the median, lowest and
//! highest per-round ratio, and the median world-steps/s of each side.
//!
//! `cargo run --release -p uavsim --example scaling_pairs [rounds] [window_s]`

use std::time::{Duration, Instant};
use uavsim::{Batch, BatchOptions, Role, Scenario, SimConfig};

/// A reset batch of `n` worlds, stepped on rayon's pool when `parallel`.
fn batch(scenario: Scenario, n: usize, parallel: bool) -> Batch {
    let mut opts = BatchOptions::new(scenario, n, 11);
    opts.parallel = parallel;
    let mut b = Batch::new(SimConfig::default(), opts).expect("valid batch");
    b.reset(None, None).expect("reset");
    b
}

/// World-steps/s of `b` stepped with `actions` for about `window`.
fn rate(b: &mut Batch, actions: &[&[f64]], window: Duration) -> f64 {
    let start = Instant::now();
    let mut steps = 0u64;
    while start.elapsed() < window {
        b.step(actions).expect("step");
        steps += 1;
        std::hint::black_box(b.rewards(Role::Evader)[0]);
    }
    (steps * b.num_worlds() as u64) as f64 / start.elapsed().as_secs_f64()
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    let m = v.len() / 2;
    if v.len() % 2 == 1 {
        v[m]
    } else {
        (v[m - 1] + v[m]) / 2.0
    }
}

fn main() {
    let mut args = std::env::args().skip(1);
    let rounds: usize = args.next().and_then(|s| s.parse().ok()).unwrap_or(12);
    let window = Duration::from_secs_f64(args.next().and_then(|s| s.parse().ok()).unwrap_or(0.25));
    let threads = rayon::current_num_threads();
    for scenario in [Scenario::FlyToPoint, Scenario::Evade, Scenario::Intercept] {
        for n in [1024usize, 4096] {
            let (mut one, mut pool) = (batch(scenario, n, false), batch(scenario, n, true));
            let roles = one.agent_roles().len();
            let actions: Vec<f64> = (0..2 * n)
                .map(|k| 0.57 + 0.03 * ((k * 7919 % 13) as f64 / 13.0))
                .collect();
            let refs: Vec<&[f64]> = (0..roles).map(|_| actions.as_slice()).collect();
            // Warm-up of both, then rounds of one window each, the order
            // alternating so that neither side always runs first.
            rate(&mut one, &refs, window);
            rate(&mut pool, &refs, window);
            let (mut r1, mut rp, mut ratio) = (Vec::new(), Vec::new(), Vec::new());
            for k in 0..rounds {
                let (a, b) = if k % 2 == 0 {
                    let a = rate(&mut one, &refs, window);
                    (a, rate(&mut pool, &refs, window))
                } else {
                    let b = rate(&mut pool, &refs, window);
                    (rate(&mut one, &refs, window), b)
                };
                r1.push(a);
                rp.push(b);
                ratio.push(b / a);
            }
            let (lo, hi) = ratio
                .iter()
                .fold((f64::MAX, f64::MIN), |(l, h), &x| (l.min(x), h.max(x)));
            println!(
                r#"{{"scenario":"{scenario}","n":{n},"threads":{threads},"rounds":{rounds},"ratio_median":{:.3},"ratio_min":{lo:.3},"ratio_max":{hi:.3},"one_thread_median":{:.0},"pool_median":{:.0}}}"#,
                median(&mut ratio),
                median(&mut r1),
                median(&mut rp)
            );
        }
    }
}
