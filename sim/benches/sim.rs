//! Criterion benchmarks of the simulation core: one world step, batch steps
//! at N = 1, 64, 1024, 4096 (single thread and rayon), dt_min alone, and the
//! 3-D world's step (fly_to_point, dt_min and reward included).
//! `cargo bench -p uavsim`; figures are world-steps per second (Throughput::Elements).

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use nalgebra::SVector;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::hint::black_box;
use uavsim::bezier::{dt_min, DtMinLimits};
use uavsim::{Batch, BatchOptions, Role, Scenario, SimConfig, World, WorldContext};

fn hover_actions(n: usize) -> Vec<f64> {
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    (0..2 * n).map(|_| rng.random_range(0.55..0.62)).collect()
}

fn world_step(c: &mut Criterion) {
    let mut g = c.benchmark_group("world_step");
    g.throughput(Throughput::Elements(1));
    for scenario in [Scenario::FlyToPoint, Scenario::Evade, Scenario::Intercept] {
        let ctx = WorldContext::new(SimConfig::default(), scenario);
        let mut w = World::default();
        w.reset(&ctx, 1, 0, 0);
        let mut k = 0u64;
        g.bench_function(scenario.name(), |b| {
            b.iter(|| {
                let rep = w.step(&ctx, black_box([[0.59, 0.58], [0.58, 0.59]]));
                if rep.outcome.is_done() {
                    k += 1;
                    w.reset(&ctx, 1, 0, k);
                }
                rep
            })
        });
    }
    g.finish();
}

fn world3_step(c: &mut Criterion) {
    use uavsim::world3d::{Quad3Params, World3, World3Context};
    let mut g = c.benchmark_group("world3_step");
    g.throughput(Throughput::Elements(1));
    let ctx = World3Context::new(
        SimConfig::default(),
        Quad3Params::default(),
        Scenario::FlyToPoint,
    )
    .unwrap();
    let mut w = World3::default();
    w.reset(&ctx, 1, 0, 0);
    let mut k = 0u64;
    g.bench_function("fly_to_point", |b| {
        b.iter(|| {
            let rep = w.step(&ctx, black_box(&[0.59, 0.58, 0.585, 0.583]));
            if rep.outcome.is_done() {
                k += 1;
                w.reset(&ctx, 1, 0, k);
            }
            rep
        })
    });
    g.finish();
}

fn batch_step(c: &mut Criterion) {
    let mut g = c.benchmark_group("batch_step");
    for &n in &[1usize, 64, 1024, 4096] {
        for parallel in [false, true] {
            if parallel && n < 1024 {
                continue;
            }
            let mut opts = BatchOptions::new(Scenario::FlyToPoint, n, 3);
            opts.parallel = parallel;
            let mut batch = Batch::new(SimConfig::default(), opts).unwrap();
            batch.reset(None, None).unwrap();
            let actions = hover_actions(n);
            g.throughput(Throughput::Elements(n as u64));
            let name = if parallel {
                "fly_to_point_rayon"
            } else {
                "fly_to_point_1thread"
            };
            g.bench_with_input(BenchmarkId::new(name, n), &n, |b, _| {
                b.iter(|| {
                    batch.step(&[&actions]).unwrap();
                    black_box(batch.rewards(Role::Evader)[0])
                })
            });
        }
    }
    g.finish();
}

/// The batch's cost per world against the same 1,024 worlds stepped one by
/// one through `World::step` (the same seeds, actions and autoresets), with
/// and without writing their observations: what the batch adds over the
/// world, measured in one run.
fn batch_overhead(c: &mut Criterion) {
    const N: usize = 1024;
    let mut g = c.benchmark_group("batch_overhead");
    g.throughput(Throughput::Elements(N as u64));
    let cfg = SimConfig::default();
    let ctx = WorldContext::new(cfg.clone(), Scenario::FlyToPoint);
    let actions = hover_actions(N);
    for observe in [false, true] {
        let mut worlds: Vec<World> = (0..N)
            .map(|i| {
                let mut w = World::default();
                w.reset(&ctx, 3, i as u64, 0);
                w
            })
            .collect();
        let mut obs = vec![0.0; N * uavsim::OBS_SIZE];
        let name = if observe {
            "worlds_step_and_observe"
        } else {
            "worlds_step"
        };
        g.bench_function(name, |b| {
            b.iter(|| {
                for (i, w) in worlds.iter_mut().enumerate() {
                    if w.is_done() {
                        let ep = w.episode() + 1;
                        w.reset(&ctx, 3, i as u64, ep);
                        continue;
                    }
                    let a = [[actions[2 * i], actions[2 * i + 1]], [0.0, 0.0]];
                    let rep = w.step(&ctx, a);
                    if observe {
                        w.observe_role(&ctx, Role::Evader, &mut obs[i * 13..(i + 1) * 13]);
                    }
                    black_box(rep);
                }
                black_box(obs[0])
            })
        });
    }
    let mut opts = BatchOptions::new(Scenario::FlyToPoint, N, 3);
    opts.parallel = false;
    let mut batch = Batch::new(cfg, opts).unwrap();
    batch.reset(None, None).unwrap();
    g.bench_function("batch_1thread", |b| {
        b.iter(|| {
            batch.step(&[&actions]).unwrap();
            black_box(batch.rewards(Role::Evader)[0])
        })
    });
    g.finish();
}

fn dt_min_alone(c: &mut Criterion) {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let states: Vec<[SVector<f64, 2>; 4]> = (0..4096)
        .map(|_| {
            let v = |rng: &mut ChaCha8Rng, s: f64| {
                SVector::<f64, 2>::new(rng.random_range(-s..s), rng.random_range(-s..s))
            };
            [
                v(&mut rng, 4000.0),
                v(&mut rng, 25.0),
                v(&mut rng, 4000.0),
                v(&mut rng, 10.0),
            ]
        })
        .collect();
    let lim = DtMinLimits::paper();
    let mut g = c.benchmark_group("dt_min");
    g.throughput(Throughput::Elements(states.len() as u64));
    g.bench_function("random_arena_states_2d", |b| {
        b.iter(|| {
            let mut acc = 0.0;
            for s in &states {
                acc += dt_min(&s[0], &s[1], &s[2], &s[3], &lim);
            }
            black_box(acc)
        })
    });
    g.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20).measurement_time(std::time::Duration::from_secs(2)).warm_up_time(std::time::Duration::from_millis(500));
    targets = world_step, world3_step, batch_step, batch_overhead, dt_min_alone
}
criterion_main!(benches);
