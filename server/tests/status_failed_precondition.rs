//! FAILED_PRECONDITION: stepping before any reset, stepping twice in one
//! tick, a step and a reset in one tick, mismatched reset ticks, and
//! stepping an ended world with autoreset disabled.

mod common;

use bytes::Bytes;
use common::*;
use tonic::Code;
use uavsim_proto::v1 as pb;

#[tokio::test]
async fn step_before_reset() {
    let server = start().await;
    let mut c = client(&server).await;
    let s = create(&mut c, create_req(pb::Scenario::FlyToPoint, 2, 0)).await;
    let a = join(&mut c, &s, pb::Role::Evader).await;
    assert_status(
        step(&mut c, &s, &a, actions(2)).await,
        Code::FailedPrecondition,
        "never reset",
    );
    reset(&mut c, &s, &a).await.unwrap();
    step(&mut c, &s, &a, actions(2)).await.unwrap();
    server.shutdown().await;
}

#[tokio::test]
async fn twice_in_one_tick_and_mixed_ticks() {
    let server = start().await;
    let (s, mut ce, e, mut ci, i) = two_agents(&server, 2, 5, |_| {}).await;
    // Both reset together.
    let (re, ri) = tokio::join!(reset(&mut ce, &s, &e), reset(&mut ci, &s, &i));
    re.unwrap();
    ri.unwrap();

    // The evader waits in a step tick; a second step from it is refused.
    let mut ce2 = ce.clone();
    let (s2, e2) = (s.clone(), e.clone());
    let waiting = tokio::spawn(async move { step(&mut ce2, &s2, &e2, actions(2)).await });
    tokio::time::sleep(std::time::Duration::from_millis(200)).await;
    assert_status(
        step(&mut ce, &s, &e, actions(2)).await,
        Code::FailedPrecondition,
        "already sent its step",
    );
    // A reset cannot join a step tick.
    assert_status(
        reset(&mut ci, &s, &i).await,
        Code::FailedPrecondition,
        "is a step",
    );
    // The interceptor's step completes the tick.
    let ri = step(&mut ci, &s, &i, actions(2)).await.unwrap();
    let re = waiting.await.unwrap().unwrap();
    assert_eq!(re.tick, ri.tick);

    // Reset ticks must agree on mask and seed.
    let mut ce2 = ce.clone();
    let (s2, e2) = (s.clone(), e.clone());
    let waiting = tokio::spawn(async move {
        ce2.reset(pb::ResetRequest {
            session_id: s2,
            agent_id: e2,
            mask: Bytes::from(vec![1u8, 0]),
            seed: Some(9),
        })
        .await
    });
    tokio::time::sleep(std::time::Duration::from_millis(200)).await;
    let mut req = pb::ResetRequest {
        session_id: s.clone(),
        agent_id: i.clone(),
        mask: Bytes::from(vec![1u8, 1]),
        seed: Some(9),
    };
    assert_status(
        ci.reset(req.clone()).await,
        Code::FailedPrecondition,
        "mask or seed differs",
    );
    req.mask = Bytes::from(vec![1u8, 0]);
    req.seed = Some(10);
    assert_status(
        ci.reset(req.clone()).await,
        Code::FailedPrecondition,
        "mask or seed differs",
    );
    // A step cannot join a reset tick.
    assert_status(
        step(&mut ci, &s, &i, actions(2)).await,
        Code::FailedPrecondition,
        "is a reset",
    );
    req.seed = Some(9);
    ci.reset(req).await.unwrap();
    waiting.await.unwrap().unwrap();
    server.shutdown().await;
}

#[tokio::test]
async fn ended_world_with_autoreset_disabled() {
    let server = start().await;
    let mut c = client(&server).await;
    let mut req = create_req(pb::Scenario::FlyToPoint, 1, 3);
    req.autoreset = pb::AutoresetMode::Disabled as i32;
    req.settings = settings(&[("time_limit.cap", "0.1")]);
    let s = create(&mut c, req).await;
    let a = join(&mut c, &s, pb::Role::Evader).await;
    reset(&mut c, &s, &a).await.unwrap();
    let mut ended = false;
    for _ in 0..5 {
        let r = step(&mut c, &s, &a, actions(1)).await.unwrap();
        if r.truncated[0] == 1 || r.terminated[0] == 1 {
            ended = true;
            break;
        }
    }
    assert!(ended);
    assert_status(
        step(&mut c, &s, &a, actions(1)).await,
        Code::FailedPrecondition,
        "autoreset is disabled",
    );
    reset(&mut c, &s, &a).await.unwrap();
    step(&mut c, &s, &a, actions(1)).await.unwrap();
    server.shutdown().await;
}
