//! What a tick costs through `Session::submit` stepped inline on the async
//! runtime against on rayon's pool, for N = 1 to 1,024 worlds: the figures
//! behind the default `inline_max_cost`.
//! `cargo bench -p uavsim-server --bench step_cost`; figures are world-steps
//! per second (Throughput::Elements).

use std::sync::Arc;
use std::time::Duration;

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use uavsim::{Batch, BatchOptions, Role, Scenario, SimConfig};
use uavsim_server::session::{Session, SessionOptions, TickKind};

/// A reset session of `n` worlds whose ticks step inline up to `inline_max` work units.
fn session(rt: &tokio::runtime::Runtime, n: usize, inline_max: u64) -> (Arc<Session>, String) {
    let batch = Batch::new(
        SimConfig::default(),
        BatchOptions::new(Scenario::FlyToPoint, n, 1),
    )
    .expect("valid batch");
    let s = Arc::new(Session::new(
        batch,
        String::new(),
        SessionOptions {
            barrier_deadline: Duration::from_secs(5),
            inline_max_cost: inline_max,
        },
    ));
    let (agent, _left) = s
        .join(Role::Evader, s.ownership().owner_token())
        .expect("join");
    let reset = TickKind::Reset {
        mask: None,
        seed: None,
    };
    rt.block_on(s.submit(&agent, reset, Vec::new()))
        .expect("reset");
    (s, agent)
}

fn tick(c: &mut Criterion) {
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .expect("runtime");
    let mut g = c.benchmark_group("tick");
    for n in [1usize, 16, 64, 256, 1024] {
        g.throughput(Throughput::Elements(n as u64));
        let act = vec![0.6; n * 2];
        for (path, inline_max) in [("inline", u64::MAX), ("pool", 0)] {
            let (s, agent) = session(&rt, n, inline_max);
            g.bench_function(BenchmarkId::new(path, n), |b| {
                b.iter(|| {
                    rt.block_on(s.submit(&agent, TickKind::Step, act.clone()))
                        .expect("step")
                })
            });
        }
    }
    g.finish();
}

criterion_group!(benches, tick);
criterion_main!(benches);
