//! Idle or unauthenticated doorbell sockets cannot keep an honest agent out:
//! an agent holds at most its share of sockets (a hello beyond it is refused
//! with SERVER_LIMIT), a socket that sends nothing is closed after the idle
//! timeout, and one whose agent left or whose session closed is closed at once.
#![cfg(target_os = "linux")]

mod common;

use std::time::Duration;

use common::doorbell::*;
use common::*;
use tokio::net::UnixStream;
use uavsim_proto::v1 as pb;
use uavsim_server::ServerConfig;

const RESOURCE_EXHAUSTED: u8 = 8;
/// More than the old 512-socket pool, far more than those owing a hello get.
const PARKED: usize = 600;

#[tokio::test]
async fn idle_and_greedy_sockets_leave_room_for_honest_agents() {
    let idle = Duration::from_millis(2000);
    let server = start_with(ServerConfig {
        doorbell_idle_timeout: idle,
        doorbell_sockets_per_agent: 2,
        ..config()
    })
    .await;
    let mut c = client(&server).await;

    // A greedy agent takes its two sockets; its third hello is refused.
    let (s, a, region, mut greedy1) = bound(&mut c, 1, 1).await;
    let mut greedy2 = connect(&region.doorbell).await;
    assert_eq!(
        call(&mut greedy2, &hello(region.token, &s, &a)).await,
        Answer::Tick(0)
    );
    let mut third = connect(&region.doorbell).await;
    match call(&mut third, &hello(region.token, &s, &a)).await {
        Answer::Refused {
            code,
            reason,
            message,
        } => {
            assert_eq!(
                (code, reason.as_str()),
                (RESOURCE_EXHAUSTED, "SERVER_LIMIT")
            );
            assert!(
                message.contains("holds its 2 doorbell sockets"),
                "{message}"
            );
        }
        other => panic!("expected a refusal, got {other:?}"),
    }
    assert!(closed_within(&mut third, Duration::from_secs(1))
        .await
        .is_some());

    // Hundreds of sockets that never say hello.
    let mut parked: Vec<UnixStream> = Vec::with_capacity(PARKED);
    for _ in 0..PARKED {
        parked.push(connect(&region.doorbell).await);
    }
    tokio::time::sleep(Duration::from_millis(100)).await;

    // An honest agent still gets its doorbell and steps through it.
    let (_, _, _, mut honest) = bound(&mut c, 1, 2).await;
    assert!(matches!(
        call(&mut honest, &step_frame(&actions(1))).await,
        Answer::Tick(t) if t > 0
    ));

    // Its socket outlives the idle timeout while it steps...
    for _ in 0..3 {
        tokio::time::sleep(idle / 2).await;
        assert!(matches!(
            call(&mut honest, &step_frame(&actions(1))).await,
            Answer::Tick(_)
        ));
    }
    // ...while the greedy agent's silent ones were closed, and the parked ones.
    for sock in [&mut greedy1, &mut greedy2] {
        assert!(
            closed_within(sock, Duration::from_millis(100))
                .await
                .is_some(),
            "a hello'd socket without frames for {idle:?} is closed"
        );
    }
    for sock in parked.iter_mut() {
        assert!(
            closed_within(sock, Duration::from_millis(100))
                .await
                .is_some(),
            "a socket that never said hello is closed"
        );
    }
    // Closed sockets gave their places back: the greedy agent gets in again.
    let mut back = connect(&region.doorbell).await;
    assert_eq!(
        call(&mut back, &hello(region.token, &s, &a)).await,
        Answer::Tick(0)
    );

    // A socket goes with its agent, and with its session.
    let (s2, a2, _, mut leaves) = bound(&mut c, 1, 3).await;
    c.leave_session(pb::LeaveSessionRequest {
        session_id: s2,
        agent_id: a2,
    })
    .await
    .unwrap();
    let t = closed_within(&mut leaves, idle).await;
    assert!(
        t.is_some_and(|t| t < idle / 4),
        "closed as its agent left: {t:?}"
    );
    let (s3, _, _, mut closes) = bound(&mut c, 1, 4).await;
    c.close_session(close_req(&s3)).await.unwrap();
    let t = closed_within(&mut closes, idle).await;
    assert!(
        t.is_some_and(|t| t < idle / 4),
        "closed with its session: {t:?}"
    );

    server.shutdown().await;
}
