//! RESOURCE_EXHAUSTED: the session cap, the worlds cap and replies that
//! would exceed the message size.

mod common;

use common::*;
use tonic::Code;
use uavsim_proto::v1 as pb;

#[tokio::test]
async fn caps_give_resource_exhausted() {
    let mut cfg = config();
    cfg.max_sessions = 2;
    cfg.max_worlds_per_session = 100;
    let server = start_with(cfg).await;
    let mut c = client(&server).await;

    assert_status(
        c.create_session(create_req(pb::Scenario::FlyToPoint, 101, 0))
            .await,
        Code::ResourceExhausted,
        "num_worlds: 101 exceeds",
    );
    let s1 = create(&mut c, create_req(pb::Scenario::FlyToPoint, 100, 0)).await;
    create(&mut c, create_req(pb::Scenario::FlyToPoint, 1, 0)).await;
    assert_status(
        c.create_session(create_req(pb::Scenario::FlyToPoint, 1, 0))
            .await,
        Code::ResourceExhausted,
        "maximum of 2 sessions",
    );
    // Closing one frees a slot.
    c.close_session(close_req(&s1)).await.unwrap();
    create(&mut c, create_req(pb::Scenario::FlyToPoint, 1, 0)).await;
    server.shutdown().await;

    // Replies that would not fit the message size.
    let mut cfg = config();
    cfg.max_message_bytes = 64 * 1024;
    let server = start_with(cfg).await;
    let mut c = client(&server).await;
    assert_status(
        c.create_session(create_req(pb::Scenario::FlyToPoint, 1000, 0))
            .await,
        Code::ResourceExhausted,
        "max message size",
    );
    create(&mut c, create_req(pb::Scenario::FlyToPoint, 100, 0)).await;
    server.shutdown().await;
}

#[tokio::test]
async fn oversized_requests_are_refused_by_the_transport() {
    let mut cfg = config();
    cfg.max_message_bytes = 16 * 1024;
    let server = start_with(cfg).await;
    let mut c = client(&server).await;
    let (s, a, _) = ready_session(&mut c, 4, 0).await;
    // 4 worlds take 64 bytes of actions; 32 KiB is over the server's limit
    // and is refused by tonic's decoder before it reaches the service.
    let r = step(&mut c, &s, &a, pack(&vec![0.5; 4096])).await;
    let e = r.unwrap_err();
    assert_eq!(e.code(), Code::OutOfRange, "{e:?}");
    step(&mut c, &s, &a, actions(4)).await.unwrap();
    server.shutdown().await;
}
