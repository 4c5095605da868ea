//! A tick is routed, capped and counted by its cost (worlds x substeps x
//! action repeat x UAVs x the model's cost), not its world count: dear ticks
//! never run on a tokio worker, one over the server's cap is refused naming
//! the product, and a tenant's cost quota bounds its CPU.
//!
//! The cost bomb is two 3-D sessions of 32 worlds (within a 64-world quota,
//! and within the old 64-world inline limit) with 1,000 substeps and an
//! action repeat of 100: each step is some 12.8 M work units, about a
//! second of one core, which used to run inline and stall both workers.

mod common;

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use common::*;
use tonic::Code;
use tonic_types::StatusExt;
use uavsim_proto::v1 as pb;
use uavsim_server::{BearerToken, ServerConfig, Tenant, TenantToken};

/// A 3-D fly-to-point session request of `n` worlds at 1,000 substeps and
/// an action repeat of 100.
fn bomb_req(n: u32) -> pb::CreateSessionRequest {
    let mut req = create_req(pb::Scenario::FlyToPoint, n, 3);
    req.dimensions = 3;
    req.action_repeat = 100;
    req.settings = settings(&[("substeps", "1000")]);
    req
}

#[track_caller]
fn refused_with(s: tonic::Status, code: Code, reason: &str, words: &[&str]) {
    assert_eq!(s.code(), code, "{s:?}");
    let details = s.get_error_details();
    let info = details.error_info().expect("an ErrorInfo");
    assert_eq!(info.reason, reason, "{s:?}");
    for w in words {
        assert!(
            s.message().contains(w),
            "{w:?} missing from {:?}",
            s.message()
        );
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_cost_bomb_stalls_no_light_client() {
    let server = start_with(config()).await;
    let stop = Arc::new(AtomicBool::new(false));
    let bomb_steps = Arc::new(AtomicU64::new(0));
    let mut bombs = Vec::new();
    for _ in 0..2 {
        let mut c = client(&server).await;
        let s = create(&mut c, bomb_req(32)).await;
        let a = join(&mut c, &s, pb::Role::Evader).await;
        reset(&mut c, &s, &a).await.expect("reset");
        let (stop, done) = (Arc::clone(&stop), Arc::clone(&bomb_steps));
        bombs.push(tokio::spawn(async move {
            let mut longest = Duration::ZERO;
            while !stop.load(Ordering::Relaxed) {
                let t0 = Instant::now();
                let acts = pack(&vec![0.5; 32 * 4]);
                step(&mut c, &s, &a, acts).await.expect("bomb step");
                longest = longest.max(t0.elapsed());
                done.fetch_add(1, Ordering::Relaxed);
            }
            longest
        }));
    }
    let mut light = client(&server).await;
    let (s, a, _) = ready_session(&mut light, 1, 9).await;
    // Both bombs are in their first tick by now.
    tokio::time::sleep(Duration::from_millis(100)).await;
    let mut slowest = Duration::ZERO;
    let t_light = Instant::now();
    for _ in 0..40 {
        let t0 = Instant::now();
        step(&mut light, &s, &a, actions(1))
            .await
            .expect("light step");
        slowest = slowest.max(t0.elapsed());
        tokio::time::sleep(Duration::from_millis(10)).await;
    }
    let light_window = t_light.elapsed();
    stop.store(true, Ordering::Relaxed);
    let mut bomb_longest = Duration::ZERO;
    for b in bombs {
        bomb_longest = bomb_longest.max(b.await.unwrap());
    }
    // Meaningful only if the bombs' steps were long enough to stall it.
    assert!(
        bomb_longest > Duration::from_millis(300),
        "a bomb step took only {bomb_longest:?}"
    );
    assert!(
        slowest < Duration::from_millis(150),
        "a light 1-world step took {slowest:?} beside bomb steps of up to {bomb_longest:?} \
         (40 steps over {light_window:?}, {} bomb steps)",
        bomb_steps.load(Ordering::Relaxed)
    );
    server.shutdown().await;
}

#[tokio::test]
async fn a_step_over_the_cap_is_refused_naming_the_product() {
    let server = start_with(ServerConfig {
        max_tick_cost: 1_000_000,
        ..config()
    })
    .await;
    let mut c = client(&server).await;
    let e = c.create_session(bomb_req(32)).await.unwrap_err();
    refused_with(
        e,
        Code::ResourceExhausted,
        "SERVER_LIMIT",
        &[
            "32 worlds x 100 action_repeat x 1 UAVs x (1000 substeps x 4 + 6) (3-D) = 12819200 work units",
            "max_tick_cost of 1000000",
        ],
    );
    assert!(server.registry().is_empty(), "nothing was created");
    // Within the cap, the same settings are served.
    let s = create(&mut c, bomb_req(1)).await;
    assert_eq!(server.registry().len(), 1, "{s}");
    server.shutdown().await;
}

#[tokio::test]
async fn a_tenant_cost_quota_bounds_its_cpu_not_its_worlds() {
    let token = BearerToken::new("cost-quota-token").unwrap();
    let server = start_with(ServerConfig {
        tenants: vec![TenantToken {
            token,
            tenant: Tenant {
                name: "carol".into(),
                max_worlds: Some(64),
                max_cost: Some(20_000_000),
                ..Tenant::default()
            },
        }],
        ..config()
    })
    .await;
    let mut c = as_token(&server, "cost-quota-token").await;
    c.create_session(bomb_req(32))
        .await
        .expect("first bomb fits");
    // 64 worlds in all fit the world quota; the second bomb's cost does not.
    let e = c.create_session(bomb_req(32)).await.unwrap_err();
    refused_with(
        e,
        Code::ResourceExhausted,
        "TENANT_QUOTA",
        &[
            "12819200 work units",
            "quota of 20000000",
            "12819200 in use",
        ],
    );
    // Cheap sessions still fit beside the first.
    c.create_session(create_req(pb::Scenario::FlyToPoint, 16, 1))
        .await
        .expect("a cheap session");
    server.shutdown().await;
}
