//! Measures what a tick costs through `Session::submit` inline on the async
//! runtime versus on rayon's pool, to choose `inline_step_max_worlds`.
//! Run with `cargo test -p uavsim-server --test step_cost -- --ignored --nocapture`.

use std::sync::Arc;
use std::time::{Duration, Instant};

use uavsim::{Batch, BatchOptions, Scenario, SimConfig};
use uavsim_server::session::{Session, SessionOptions, TickKind};

async fn per_step(n: usize, inline_max: usize, steps: usize) -> Duration {
    let batch = Batch::new(
        SimConfig::default(),
        BatchOptions::new(Scenario::FlyToPoint, n, 1),
    )
    .unwrap();
    let s = Arc::new(Session::new(
        batch,
        String::new(),
        SessionOptions {
            barrier_deadline: Duration::from_secs(5),
            inline_step_max_worlds: inline_max,
        },
    ));
    let (agent, _left) = s
        .join(uavsim::Role::Evader, s.ownership().owner_token())
        .unwrap();
    s.submit(
        &agent,
        TickKind::Reset {
            mask: None,
            seed: None,
        },
        Vec::new(),
    )
    .await
    .unwrap();
    let act = vec![0.6; n * 2];
    let t0 = Instant::now();
    for _ in 0..steps {
        s.submit(&agent, TickKind::Step, act.clone()).await.unwrap();
    }
    t0.elapsed() / steps as u32
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
#[ignore = "a measurement, not a test"]
async fn inline_versus_pool() {
    for n in [1usize, 16, 64, 256, 1024] {
        let steps = (20_000 / n).max(50);
        let inline = per_step(n, usize::MAX, steps).await;
        let pool = per_step(n, 0, steps).await;
        eprintln!("N={n:5}: inline {inline:?}/tick, rayon pool {pool:?}/tick");
    }
}
