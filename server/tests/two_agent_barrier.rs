//! The two-agent tick barrier with two concurrent clients on their own
//! connections: ticks complete only when both roles sent, each agent gets
//! its own view, identical to a local `uavsim::Batch` fed the same actions,
//! and a reset tick resets the worlds exactly once.

mod common;

use common::*;
use uavsim::{Batch, BatchOptions, Role, Scenario, SimConfig};

fn evader_actions(n: usize, k: usize) -> Vec<f64> {
    (0..n * 2)
        .map(|j| 0.55 + 0.01 * ((j + k) % 5) as f64)
        .collect()
}

fn interceptor_actions(n: usize, k: usize) -> Vec<f64> {
    (0..n * 2)
        .map(|j| 0.62 - 0.01 * ((j * 3 + k) % 4) as f64)
        .collect()
}

async fn run(inline_max_cost: u64) {
    let n = 3usize;
    let seed = 77;
    let mut cfg = config();
    cfg.inline_max_cost = inline_max_cost;
    let server = start_with(cfg).await;
    let (s, mut ce, e, mut ci, i) = two_agents(&server, n as u32, seed, |_| {}).await;

    let mut local = Batch::new(
        SimConfig::default(),
        BatchOptions::new(Scenario::Intercept, n, seed),
    )
    .unwrap();

    // Two reset ticks in a row (no new seed): each resets exactly once, so
    // the second start is episode 1, not episode 2.
    for _ in 0..2 {
        let (re, ri) = tokio::join!(reset(&mut ce, &s, &e), reset(&mut ci, &s, &i));
        let (re, ri) = (re.unwrap(), ri.unwrap());
        local.reset(None, None).unwrap();
        assert_eq!(re.tick, ri.tick);
        assert_eq!(unpack(&re.observations), local.observations(Role::Evader));
        assert_eq!(
            unpack(&ri.observations),
            local.observations(Role::Interceptor)
        );
        assert_eq!(unpack(&re.dt_min), local.dt_min(Role::Evader));
        assert_eq!(unpack(&ri.dt_min), local.dt_min(Role::Interceptor));
        assert_ne!(
            re.observations, ri.observations,
            "each agent gets its own view"
        );
    }

    for k in 0..30 {
        let (ae, ai) = (evader_actions(n, k), interceptor_actions(n, k));
        // The interceptor sends late, so the evader really waits.
        let late = async {
            tokio::time::sleep(std::time::Duration::from_millis(if k < 3 {
                100
            } else {
                0
            }))
            .await;
            step(&mut ci, &s, &i, pack(&ai)).await
        };
        let (re, ri) = tokio::join!(step(&mut ce, &s, &e, pack(&ae)), late);
        let (re, ri) = (re.unwrap(), ri.unwrap());
        local.step(&[&ae, &ai]).unwrap();
        assert_eq!(re.tick, ri.tick);
        assert_eq!(re.tick, 3 + k as u64);
        assert_eq!(unpack(&re.observations), local.observations(Role::Evader));
        assert_eq!(
            unpack(&ri.observations),
            local.observations(Role::Interceptor)
        );
        assert_eq!(unpack(&re.rewards), local.rewards(Role::Evader));
        assert_eq!(unpack(&ri.rewards), local.rewards(Role::Interceptor));
        assert_eq!(unpack(&re.dt_min), local.dt_min(Role::Evader));
        assert_eq!(unpack(&ri.dt_min), local.dt_min(Role::Interceptor));
        // Per-world arrays are shared by the roles.
        assert_eq!(re.terminated, ri.terminated);
        assert_eq!(re.outcome, ri.outcome);
        let term: Vec<u8> = local.terminated().iter().map(|&b| b as u8).collect();
        assert_eq!(re.terminated.to_vec(), term);
    }
    server.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn two_agents_tick_together_inline() {
    run(64).await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn two_agents_tick_together_on_the_rayon_pool() {
    run(0).await;
}
