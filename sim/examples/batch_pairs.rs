//! `Batch::step` on one thread against `World::step`, measured in
//! alternating short windows so that both sides of each ratio see the same
//! machine (a shared VM's core speed drifts by tens of percent within
//! seconds): 1,024 fly_to_point worlds in one batch, one world stepped alone
//! (what criterion's `world_step` measures) and the same 1,024 worlds stepped
//! one by one through `World::step`. Prints one JSON object: the median,
//! lowest and highest per-round ratio of the batch to the lone world, the
//! median ratio to the loop, and each side's median world-steps/s.
//!
//! `cargo run --release -p uavsim --example batch_pairs [rounds] [window_s]`

use std::time::{Duration, Instant};
use uavsim::{Batch, BatchOptions, Role, Scenario, SimConfig, World, WorldContext};

const N: usize = 1024;

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    let m = v.len() / 2;
    if v.len() % 2 == 1 {
        v[m]
    } else {
        (v[m - 1] + v[m]) / 2.0
    }
}

/// World-steps/s of `step` (which steps `per_call` worlds) run for about `window`.
fn rate(window: Duration, per_call: usize, mut step: impl FnMut()) -> f64 {
    let start = Instant::now();
    let mut calls = 0u64;
    while start.elapsed() < window {
        step();
        calls += 1;
    }
    (calls * per_call as u64) as f64 / start.elapsed().as_secs_f64()
}

fn main() {
    let mut args = std::env::args().skip(1);
    let rounds: usize = args.next().and_then(|s| s.parse().ok()).unwrap_or(12);
    let window = Duration::from_secs_f64(args.next().and_then(|s| s.parse().ok()).unwrap_or(0.25));
    let cfg = SimConfig::default();
    let ctx = WorldContext::new(cfg.clone(), Scenario::FlyToPoint);
    let actions: Vec<f64> = (0..2 * N)
        .map(|k| 0.57 + 0.03 * ((k * 7919 % 13) as f64 / 13.0))
        .collect();
    let mut opts = BatchOptions::new(Scenario::FlyToPoint, N, 11);
    opts.parallel = false;
    let mut batch = Batch::new(cfg, opts).expect("valid batch");
    batch.reset(None, None).expect("reset");
    let mut worlds: Vec<World> = (0..N)
        .map(|i| {
            let mut w = World::default();
            w.reset(&ctx, 11, i as u64, 0);
            w
        })
        .collect();
    let mut alone = World::default();
    alone.reset(&ctx, 1, 0, 0);
    let mut alone_episode = 0;
    let mut step_batch = || {
        batch.step(&[&actions]).expect("step");
        std::hint::black_box(batch.rewards(Role::Evader)[0]);
    };
    let mut step_loop = || {
        for (i, w) in worlds.iter_mut().enumerate() {
            if w.is_done() {
                let ep = w.episode() + 1;
                w.reset(&ctx, 11, i as u64, ep);
                continue;
            }
            std::hint::black_box(w.step(&ctx, [[actions[2 * i], actions[2 * i + 1]], [0.0; 2]]));
        }
    };
    let mut step_alone = || {
        let rep = alone.step(&ctx, std::hint::black_box([[0.59, 0.58], [0.58, 0.59]]));
        if rep.outcome.is_done() {
            alone_episode += 1;
            alone.reset(&ctx, 1, 0, alone_episode);
        }
    };
    // Warm-up, then rounds whose order rotates so that no side always runs first.
    rate(window, N, &mut step_batch);
    rate(window, N, &mut step_loop);
    rate(window, 1, &mut step_alone);
    let (mut b, mut l, mut a, mut ratio, mut ratio_loop) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for k in 0..rounds {
        let mut r = [0.0; 3];
        for j in 0..3 {
            match (k + j) % 3 {
                0 => r[0] = rate(window, N, &mut step_batch),
                1 => r[1] = rate(window, N, &mut step_loop),
                _ => r[2] = rate(window, 1, &mut step_alone),
            }
        }
        b.push(r[0]);
        l.push(r[1]);
        a.push(r[2]);
        ratio.push(r[0] / r[2]);
        ratio_loop.push(r[0] / r[1]);
    }
    let (lo, hi) = ratio
        .iter()
        .fold((f64::MAX, f64::MIN), |(lo, hi), &x| (lo.min(x), hi.max(x)));
    println!(
        r#"{{"scenario":"fly_to_point","n":{N},"rounds":{rounds},"ratio_median":{:.3},"ratio_min":{lo:.3},"ratio_max":{hi:.3},"ratio_to_loop_median":{:.3},"batch_median":{:.0},"world_alone_median":{:.0},"worlds_loop_median":{:.0}}}"#,
        median(&mut ratio),
        median(&mut ratio_loop),
        median(&mut b),
        median(&mut a),
        median(&mut l)
    );
}
