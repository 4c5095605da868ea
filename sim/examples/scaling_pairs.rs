//! `Batch::step` on rayon's pool against one thread, measured in alternating
//! short windows so that all sides of each ratio see the same machine: on a
//! shared VM one core's speed drifts by tens of percent within seconds, and two
//! figures taken one after the other then give a ratio that is mostly drift.
//!
//! Four sides per round: one thread; the pool stepped from one of its own
//! workers (the loop inside `rayon::scope`, as the server steps large ticks);
//! the pool called from outside it (each step injected into the pool and
//! waited for, which wakes its threads every step); and the machine's ceiling,
//! two threads each stepping its own single-thread batch of half the worlds
//! with nothing shared between them: what the two cores give at all while
//! both are busy.
//! Prints one JSON object per scenario and batch size: the per-round ratio of
//! the pool (from a worker) to one thread (median, lowest, highest), the same
//! from outside the pool, the ceiling's, the pool over the ceiling, and the
//! median world-steps/s of each side.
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

/// World-steps/s of two threads at once, each stepping its own batch for
/// about `window`: the two cores' ceiling with no work shared between them.
fn rate_apart(halves: &mut [Batch; 2], actions: &[&[f64]], window: Duration) -> f64 {
    let half: Vec<&[f64]> = actions.iter().map(|a| &a[..a.len() / 2]).collect();
    let start = std::sync::Barrier::new(2);
    let [a, b] = halves;
    let (ra, rb) = std::thread::scope(|s| {
        let ta = s.spawn(|| {
            start.wait();
            rate(a, &half, window)
        });
        let tb = s.spawn(|| {
            start.wait();
            rate(b, &half, window)
        });
        (ta.join().expect("thread"), tb.join().expect("thread"))
    });
    ra + rb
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
            let mut halves = [batch(scenario, n / 2, false), batch(scenario, n / 2, false)];
            let roles = one.agent_roles().len();
            let actions: Vec<f64> = (0..2 * n)
                .map(|k| 0.57 + 0.03 * ((k * 7919 % 13) as f64 / 13.0))
                .collect();
            let refs: Vec<&[f64]> = (0..roles).map(|_| actions.as_slice()).collect();
            // Warm-up of every side, then rounds of one window each, the
            // order rotating so that no side always runs first.
            let mut side = |k: usize| match k {
                0 => rate(&mut one, &refs, window),
                // `rayon::scope` runs its closure on a worker of the pool.
                1 => rayon::scope(|_| rate(&mut pool, &refs, window)),
                2 => rate(&mut pool, &refs, window),
                _ => rate_apart(&mut halves, &refs, window),
            };
            for k in 0..4 {
                side(k);
            }
            let mut got: [Vec<f64>; 4] = Default::default();
            for k in 0..rounds {
                for s in (0..4).map(|j| (j + k) % 4) {
                    got[s].push(side(s));
                }
            }
            let per_round = |a: usize, b: usize| -> Vec<f64> {
                got[a].iter().zip(&got[b]).map(|(x, y)| x / y).collect()
            };
            let mut ratio = per_round(1, 0);
            let (lo, hi) = ratio
                .iter()
                .fold((f64::MAX, f64::MIN), |(l, h), &x| (l.min(x), h.max(x)));
            let (mut outside, mut ceiling, mut of_ceiling) =
                (per_round(2, 0), per_round(3, 0), per_round(1, 3));
            let [mut r1, mut rp, mut ro, mut r2] = got;
            println!(
                r#"{{"scenario":"{scenario}","n":{n},"threads":{threads},"rounds":{rounds},"ratio_median":{:.3},"ratio_min":{lo:.3},"ratio_max":{hi:.3},"outside_ratio_median":{:.3},"ceiling_median":{:.3},"pool_of_ceiling_median":{:.3},"one_thread_median":{:.0},"pool_median":{:.0},"outside_median":{:.0},"apart_median":{:.0}}}"#,
                median(&mut ratio),
                median(&mut outside),
                median(&mut ceiling),
                median(&mut of_ceiling),
                median(&mut r1),
                median(&mut rp),
                median(&mut ro),
                median(&mut r2)
            );
        }
    }
}
