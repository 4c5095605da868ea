//! A session stuck in a long tick blocks nobody else: health stays SERVING,
//! List/GetSession answer, the reaper closes other idle sessions, and other
//! sessions create, step and close, all while that tick holds its session.
//!
//! The stalled session is one world larger than the inline limit, so its tick
//! runs on rayon's pool, as every tick that can take long does. A tick
//! stalled inline would block a runtime worker, and that can hold up tokio's
//! timer and I/O driver for every connection: why only small batches (bounded,
//! microseconds) step inline.

mod common;

use std::sync::Arc;
use std::time::{Duration, Instant};

use common::*;
use tonic::Code;
use uavsim_proto::v1 as pb;

const STALL: Duration = Duration::from_secs(3);

async fn health(addr: std::net::SocketAddr) -> i32 {
    let ch = tonic::transport::Channel::from_shared(format!("http://{addr}"))
        .unwrap()
        .connect()
        .await
        .unwrap();
    let mut h = tonic_health::pb::health_client::HealthClient::new(ch);
    h.check(tonic_health::pb::HealthCheckRequest {
        service: String::new(),
    })
    .await
    .unwrap()
    .into_inner()
    .status
}

/// Fails unless `f` finishes well before the stalled tick does.
async fn quick<T>(what: &str, f: impl std::future::Future<Output = T>) -> T {
    let t0 = Instant::now();
    let out = tokio::time::timeout(Duration::from_secs(1), f)
        .await
        .unwrap_or_else(|_| panic!("{what} waited for the stalled session"));
    assert!(t0.elapsed() < Duration::from_secs(1), "{what}");
    out
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_stalled_tick_blocks_nobody_else() {
    let mut cfg = config();
    cfg.session_idle_ttl = Duration::from_millis(300);
    // The fewest worlds whose step is over the inline budget, so on the tick pool.
    let one_world = uavsim::TickCost::step(
        uavsim::Scenario::FlyToPoint,
        2,
        1,
        uavsim::SimConfig::default().substeps,
        1,
    );
    let stalled_worlds = (cfg.inline_max_cost / one_world.units() + 1) as u32;
    let server = start_with(cfg).await;
    server
        .registry()
        .set_tick_hook(Some(Arc::new(|label: &str| {
            if label == "stall" {
                std::thread::sleep(STALL);
            }
        })));
    let mut c = client(&server).await;
    let mut stalled_req = create_req(pb::Scenario::FlyToPoint, stalled_worlds, 1);
    stalled_req.label = "stall".into();
    let stalled = create(&mut c, stalled_req).await;
    let agent = join(&mut c, &stalled, pb::Role::Evader).await;
    let idle = create(&mut c, create_req(pb::Scenario::FlyToPoint, 1, 2)).await;
    let mut c2 = client(&server).await;
    let (s, a) = (stalled.clone(), agent.clone());
    let stuck = tokio::spawn(async move { reset(&mut c2, &s, &a).await });
    tokio::time::sleep(Duration::from_millis(200)).await;

    assert_eq!(
        quick("health", health(server.local_addr())).await,
        1,
        "SERVING"
    );
    let mut c3 = client(&server).await;
    let info = quick(
        "GetSession",
        c3.get_session(pb::GetSessionRequest {
            session_id: stalled.clone(),
        }),
    )
    .await
    .unwrap()
    .into_inner();
    assert_eq!(info.joined_roles, vec![pb::Role::Evader as i32]);
    let listed = quick("ListSessions", c3.list_sessions(list_req()))
        .await
        .unwrap()
        .into_inner();
    assert!(listed.sessions.iter().any(|s| s.session_id == stalled));
    // Another session lives its whole life meanwhile.
    let (other, oa, _) = quick("create, join, reset", ready_session(&mut c3, 4, 3)).await;
    quick("step", step(&mut c3, &other, &oa, actions(4)))
        .await
        .unwrap();
    quick("close", c3.close_session(close_req(&other)))
        .await
        .unwrap();
    // The reaper runs past the stalled session: the idle one goes.
    tokio::time::sleep(Duration::from_millis(800)).await;
    let gone = quick(
        "GetSession of the idle one",
        c3.get_session(pb::GetSessionRequest { session_id: idle }),
    )
    .await;
    assert_eq!(gone.unwrap_err().code(), Code::NotFound, "reaped");
    // The stalled tick completes in the end, and its session was not reaped under it.
    let r = stuck.await.unwrap();
    assert!(r.is_ok(), "{r:?}");
    step(&mut c, &stalled, &agent, actions(stalled_worlds as usize))
        .await
        .unwrap();
    server.shutdown().await;
}
