//! The step doorbell steps exactly as a Step RPC with `shared_results`: the
//! same results in the region, the same refusals (bad actions lose nothing
//! and keep the socket), and a wrong token, an unknown session or an
//! unreadable frame is refused; a client that vanishes mid-frame, or sends
//! frames without reading the answers, wedges nothing.
#![cfg(target_os = "linux")]

mod common;

use common::doorbell::*;
use common::region::{arrays, read_region};
use common::*;
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use uavsim_proto::v1 as pb;
use uavsim_server::ServerConfig;

const INVALID_ARGUMENT: u8 = 3;
const NOT_FOUND: u8 = 5;
const FAILED_PRECONDITION: u8 = 9;

#[tokio::test]
async fn doorbell_steps_equal_the_network_steps() {
    let server = start().await;
    let mut c = client(&server).await;
    let (s_net, a_net, _) = ready_session(&mut c, 50, 8).await;
    let (_, _, region, mut sock) = bound(&mut c, 50, 8).await;
    for k in 0..40 {
        let acts = pack(&vec![if k % 4 == 0 { 0.95 } else { 0.35 }; 100]);
        let net = step(&mut c, &s_net, &a_net, acts.clone()).await.unwrap();
        let tick = match call(&mut sock, &step_frame(&acts)).await {
            Answer::Tick(t) => t,
            other => panic!("step {k}: {other:?}"),
        };
        assert_eq!(tick, net.tick);
        assert_eq!(
            read_region(&region.path, region.token, tick),
            arrays(&net),
            "step {k}"
        );
    }
    server.shutdown().await;
}

#[tokio::test]
async fn bad_actions_are_refused_and_lose_nothing() {
    let server = start().await;
    let mut c = client(&server).await;
    let (s, a, _, mut sock) = bound(&mut c, 3, 5).await;
    let short = pack(&[0.5; 5]);
    assert_refused(
        call(&mut sock, &step_frame(&short)).await,
        INVALID_ARGUMENT,
        "INVALID_ACTION",
    );
    let nan = pack(&[0.5, 0.5, f64::NAN, 0.5, 0.5, 0.5]);
    assert_refused(
        call(&mut sock, &step_frame(&nan)).await,
        INVALID_ARGUMENT,
        "INVALID_ACTION",
    );
    // Longer than the session takes (1 MB): read past without a buffer, refused, socket kept.
    let long = vec![0u8; 1 << 20];
    assert_refused(
        call(&mut sock, &step_frame(&long)).await,
        INVALID_ARGUMENT,
        "INVALID_ACTION",
    );
    // The socket still serves, and nothing advanced: this is every world's first step.
    assert!(matches!(
        call(&mut sock, &step_frame(&actions(3))).await,
        Answer::Tick(_)
    ));
    let r = step(&mut c, &s, &a, actions(3)).await.unwrap();
    assert_eq!(unpack_u32(&r.episode_steps), vec![2, 2, 2]);
    server.shutdown().await;
}

#[tokio::test]
async fn a_wrong_token_or_session_is_refused_and_closed() {
    let server = start().await;
    let mut c = client(&server).await;
    let (s, a, region, _sock) = bound(&mut c, 2, 1).await;
    let mut wrong = connect(&region.doorbell).await;
    assert_refused(
        call(&mut wrong, &hello(region.token ^ 1, &s, &a)).await,
        FAILED_PRECONDITION,
        "NOT_SHARED",
    );
    assert_eq!(
        wrong.read(&mut [0u8; 1]).await.unwrap(),
        0,
        "closed after the refusal"
    );
    let mut unknown = connect(&region.doorbell).await;
    assert_refused(
        call(&mut unknown, &hello(region.token, "no-such-session", &a)).await,
        NOT_FOUND,
        "SESSION_NOT_FOUND",
    );
    server.shutdown().await;
}

#[tokio::test]
async fn an_unknown_frame_kind_is_refused_and_closed() {
    let server = start().await;
    let mut c = client(&server).await;
    let (_, _, _, mut sock) = bound(&mut c, 2, 1).await;
    let mut frame = step_frame(&actions(2));
    frame[0] = 7;
    match call(&mut sock, &frame).await {
        Answer::Refused { code, message, .. } => {
            assert_eq!(code, INVALID_ARGUMENT);
            assert!(message.contains("kind 7"), "{message}");
        }
        other => panic!("{other:?}"),
    }
    assert_eq!(sock.read(&mut [0u8; 1]).await.unwrap(), 0);
    server.shutdown().await;
}

#[tokio::test]
async fn a_client_vanishing_mid_frame_wedges_nothing() {
    let server = start().await;
    let mut c = client(&server).await;
    let (s, a, region, mut sock) = bound(&mut c, 4, 2).await;
    let frame = step_frame(&actions(4));
    sock.write_all(&frame[..frame.len() / 2]).await.unwrap();
    drop(sock);
    // The session steps over gRPC and through a new doorbell socket.
    let net = step(&mut c, &s, &a, actions(4)).await.unwrap();
    let mut again = connect(&region.doorbell).await;
    assert_eq!(
        call(&mut again, &hello(region.token, &s, &a)).await,
        Answer::Tick(0)
    );
    let next = call(&mut again, &step_frame(&actions(4))).await;
    assert_eq!(next, Answer::Tick(net.tick + 1));
    server.shutdown().await;
}

#[tokio::test]
async fn a_client_that_never_reads_is_closed_after_the_reader_timeout() {
    let server = start_with(ServerConfig {
        reader_timeout: std::time::Duration::from_millis(300),
        ..config()
    })
    .await;
    let mut c = client(&server).await;
    let (s, a, _, sock) = bound(&mut c, 1, 2).await;
    let (_rd, mut wr) = sock.into_split();
    let frame = step_frame(&actions(1));
    // Frames without end, answers never read: the server's writes back up.
    let flood = tokio::spawn(async move {
        loop {
            if wr.write_all(&frame).await.is_err() {
                return;
            }
        }
    });
    tokio::time::timeout(std::time::Duration::from_secs(20), flood)
        .await
        .expect("the server closes a socket whose answers go unread")
        .unwrap();
    // The session was not wedged by it.
    step(&mut c, &s, &a, actions(1)).await.unwrap();
    server.shutdown().await;
}

#[tokio::test]
async fn no_doorbell_when_turned_off() {
    let server = start_with(ServerConfig {
        doorbell: false,
        ..config()
    })
    .await;
    let mut c = client(&server).await;
    let (s, a, _) = ready_session(&mut c, 2, 1).await;
    let region = c
        .share_step_results(pb::ShareStepResultsRequest {
            session_id: s,
            agent_id: a,
        })
        .await
        .unwrap()
        .into_inner();
    assert_eq!(region.doorbell, "");
    assert!(!region.path.is_empty());
    server.shutdown().await;
}
