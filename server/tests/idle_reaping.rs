//! Idle-session reaping: a session untouched for longer than the TTL is
//! closed by the server; one in use stays.

mod common;

use std::time::Duration;

use common::*;
use tonic::Code;
use uavsim_proto::v1 as pb;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn idle_sessions_are_reaped() {
    let mut cfg = config();
    cfg.session_idle_ttl = Duration::from_millis(400);
    let server = start_with(cfg).await;
    let mut c = client(&server).await;
    let idle = create(&mut c, create_req(pb::Scenario::FlyToPoint, 1, 0)).await;
    let (busy, a, _) = ready_session(&mut c, 1, 0).await;
    for _ in 0..12 {
        tokio::time::sleep(Duration::from_millis(100)).await;
        step(&mut c, &busy, &a, actions(1)).await.unwrap();
    }
    assert_status(
        c.get_session(pb::GetSessionRequest { session_id: idle })
            .await,
        Code::NotFound,
        "no session",
    );
    let listed = c.list_sessions(list_req()).await.unwrap().into_inner();
    assert_eq!(listed.sessions.len(), 1);
    assert_eq!(listed.sessions[0].session_id, busy);
    assert!(listed.sessions[0].idle_ms < 400);
    server.shutdown().await;
}

/// The reaper decides and closes under the session's lock: a session in a
/// tick or used within the TTL stays open, an idle one closes.
#[tokio::test]
async fn close_if_idle_spares_busy_and_recent_sessions() {
    use std::sync::Arc;
    use uavsim::{Batch, BatchOptions, Role, Scenario, SimConfig};
    use uavsim_server::session::{Session, SessionOptions, TickKind};

    let batch = Batch::new(
        SimConfig::default(),
        BatchOptions::new(Scenario::Intercept, 2, 1),
    )
    .unwrap();
    let s = Arc::new(Session::new(
        batch,
        String::new(),
        SessionOptions {
            barrier_deadline: Duration::from_secs(5),
            inline_max_cost: uavsim_server::config::DEFAULT_INLINE_MAX_COST,
        },
    ));
    let (evader, _l1) = s.join(Role::Evader, s.ownership().owner_token()).unwrap();
    let (_interceptor, _l2) = s
        .join(Role::Interceptor, s.ownership().owner_token())
        .unwrap();
    assert!(
        !s.close_if_idle(Duration::from_secs(60), "idle"),
        "just used"
    );
    // The evader's reset waits for the interceptor: a pending tick.
    let waiting = {
        let s = Arc::clone(&s);
        tokio::spawn(async move {
            let reset = TickKind::Reset {
                mask: None,
                seed: None,
            };
            s.submit(&evader, reset, Vec::new()).await
        })
    };
    tokio::time::sleep(Duration::from_millis(50)).await;
    assert!(s.busy());
    assert!(
        !s.close_if_idle(Duration::ZERO, "idle"),
        "a tick is pending"
    );
    waiting.abort();
    let _ = waiting.await;
    tokio::time::sleep(Duration::from_millis(20)).await;
    assert!(!s.busy(), "the aborted arrival was withdrawn");
    assert!(s.close_if_idle(Duration::from_millis(10), "idle"));
    assert!(!s.close_if_idle(Duration::ZERO, "idle"), "already closed");
}

/// `reap_idle` removes what it closes at once, counts it, spares sessions in
/// use, and drops sessions already closed in place (a panicked tick) without
/// counting them as reaped.
#[test]
fn reap_idle_removes_closed_and_idle_sessions() {
    use std::sync::Arc;
    use uavsim_server::session::SessionOptions;
    use uavsim_server::{Metrics, Registry, RegistryLimits};

    let metrics = Arc::new(Metrics::new());
    let registry = Registry::with_metrics(
        RegistryLimits {
            max_sessions: 10,
            max_worlds_per_session: 10,
            max_total_worlds: 100,
            max_message_bytes: 1 << 20,
            max_tick_cost: uavsim_server::config::DEFAULT_MAX_TICK_COST,
            session: SessionOptions {
                barrier_deadline: Duration::from_secs(5),
                inline_max_cost: uavsim_server::config::DEFAULT_INLINE_MAX_COST,
            },
        },
        Some(Arc::clone(&metrics)),
    );
    let req = create_req(pb::Scenario::FlyToPoint, 1, 0);
    let create = || {
        let new = uavsim_server::edge::create_session(&req, registry.create_limits()).unwrap();
        registry.create(new, &Default::default()).unwrap()
    };
    let idle = create();
    let broken = create();
    std::thread::sleep(Duration::from_millis(60));
    let fresh = create();
    broken.close("failed: the simulation panicked");
    let reaped = registry.reap_idle(Duration::from_millis(40));
    assert_eq!(reaped, vec![idle.id().to_string()]);
    assert!(idle.is_closed());
    assert!(!fresh.is_closed());
    assert_eq!(registry.len(), 1, "only the fresh session stays listed");
    assert!(registry.get(broken.id()).is_err());
    assert!(metrics
        .render(&registry)
        .contains("uavsim_sessions_reaped_total 1"));
}
