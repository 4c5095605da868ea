//! A StepStream holds one of its connection's and one of the server's RPC
//! slots for its whole life: streams beyond the limits are refused with
//! RESOURCE_EXHAUSTED, and a slot comes back when its stream ends.

mod common;

use std::time::Duration;

use common::*;
use tokio::sync::mpsc;
use tokio_stream::wrappers::ReceiverStream;
use tonic::Code;
use uavsim_proto::v1 as pb;

type Open = (
    mpsc::Sender<pb::StreamRequest>,
    tonic::Streaming<pb::StreamResponse>,
);

async fn open(c: &mut Client) -> Result<Open, tonic::Status> {
    let (tx, rx) = mpsc::channel(4);
    let resp = c.step_stream(ReceiverStream::new(rx)).await?;
    Ok((tx, resp.into_inner()))
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn streams_are_counted_for_their_whole_life() {
    let mut cfg = config();
    cfg.max_concurrent_rpcs = 4;
    cfg.max_concurrent_rpcs_per_connection = 2;
    let server = start_with(cfg).await;
    let mut a = client(&server).await;
    let mut b = client(&server).await;
    let mut c = client(&server).await;
    let a1 = open(&mut a).await.unwrap();
    let _a2 = open(&mut a).await.unwrap();
    let r = open(&mut a).await.map(|_| ());
    assert_status(r, Code::ResourceExhausted, "this connection");
    // A unary call on the full connection is refused as well, at once.
    assert_status(
        a.get_server_info(pb::GetServerInfoRequest {}).await,
        Code::ResourceExhausted,
        "this connection",
    );
    let _b1 = open(&mut b).await.unwrap();
    let _b2 = open(&mut b).await.unwrap();
    let r = open(&mut c).await.map(|_| ());
    assert_status(r, Code::ResourceExhausted, "the server");
    // Ending a stream frees its slots.
    let (tx, mut rx) = a1;
    drop(tx);
    while rx.message().await.unwrap().is_some() {}
    drop(rx);
    let mut reopened = None;
    for _ in 0..50 {
        if let Ok(s) = open(&mut c).await {
            reopened = Some(s);
            break;
        }
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    let (tx, mut rx) = reopened.expect("a freed slot");
    // The reopened stream works.
    // The agent joins on its own connection, kept open to the end: an
    // agent whose connection closes has left its session.
    let mut d = client(&server).await;
    drop(_b1);
    tokio::time::sleep(Duration::from_millis(100)).await;
    let (s, agent, _) = ready_session(&mut d, 1, 3).await;
    tx.send(pb::StreamRequest {
        request_id: 1,
        kind: Some(pb::stream_request::Kind::Step(pb::StepRequest {
            session_id: s,
            agent_id: agent,
            actions: actions(1),
            shared_results: false,
        })),
    })
    .await
    .unwrap();
    let reply = rx.message().await.unwrap().unwrap();
    assert!(
        matches!(reply.kind, Some(pb::stream_response::Kind::Step(_))),
        "{:?}",
        reply.kind
    );
    drop(d);
    server.shutdown().await;
}
