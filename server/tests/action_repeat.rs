//! CreateSession's `action_repeat`: 0 means 1, more than 100 is
//! INVALID_ARGUMENT naming the field, and a step of a session made with k
//! advances each world k control periods, as the sim's batch does.

mod common;

use common::*;
use tonic::Code;
use uavsim::{Batch, BatchOptions, Role, Scenario, SimConfig};
use uavsim_proto::v1 as pb;

#[tokio::test]
async fn out_of_range_repeat_is_invalid_argument() {
    let server = start().await;
    let mut c = client(&server).await;
    let mut req = create_req(pb::Scenario::FlyToPoint, 2, 1);
    req.action_repeat = 101;
    assert_status(
        c.create_session(req).await,
        Code::InvalidArgument,
        "action_repeat: 101 is more than 100",
    );
    server.shutdown().await;
}

#[tokio::test]
async fn zero_means_one_period() {
    let server = start().await;
    let mut c = client(&server).await;
    let created = c
        .create_session(create_req(pb::Scenario::FlyToPoint, 2, 1))
        .await
        .unwrap()
        .into_inner();
    remember(&created);
    assert_eq!(created.spec.unwrap().action_repeat, 1);
    server.shutdown().await;
}

#[tokio::test]
async fn a_step_flies_k_periods() {
    let server = start().await;
    let mut c = client(&server).await;
    let mut req = create_req(pb::Scenario::FlyToPoint, 3, 9);
    req.action_repeat = 5;
    let created = c.create_session(req).await.unwrap().into_inner();
    remember(&created);
    assert_eq!(created.spec.as_ref().unwrap().action_repeat, 5);
    let s = created.session_id;
    let a = join(&mut c, &s, pb::Role::Evader).await;
    reset(&mut c, &s, &a).await.unwrap();

    let mut opts = BatchOptions::new(Scenario::FlyToPoint, 3, 9);
    opts.action_repeat = 5;
    let mut local = Batch::new(SimConfig::default(), opts).unwrap();
    local.reset(None, None).unwrap();
    let act = vec![0.6, 0.58, 0.5, 0.5, 0.62, 0.6];
    for k in 1..=4u32 {
        let r = step(&mut c, &s, &a, pack(&act)).await.unwrap();
        local.step(&[&act]).unwrap();
        assert_eq!(unpack_u32(&r.episode_steps), vec![5 * k; 3]);
        assert_eq!(unpack(&r.observations), local.observations(Role::Evader));
        assert_eq!(unpack(&r.rewards), local.rewards(Role::Evader));
    }
    server.shutdown().await;
}
