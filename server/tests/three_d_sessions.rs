//! CreateSession's `dimensions`: 3 serves the quadrotor world (27
//! observations, 4 actions, the spec saying so) stepping exactly as the
//! sim's 3-D batch does; 0 means 2; 3-D evade opens; 3-D intercept steps
//! two agents on their own connections as the sim's batch steps both
//! roles; anything but 0, 2 and 3 is INVALID_ARGUMENT naming the field,
//! and 2 actions per world are refused by a 3-D session.

mod common;

use common::*;
use tonic::Code;
use uavsim::{Batch, BatchOptions, Role, Scenario, SimConfig};
use uavsim_proto::v1 as pb;

#[tokio::test]
async fn a_3d_session_steps_as_the_sims_3d_batch() {
    let server = start().await;
    let mut c = client(&server).await;
    let mut req = create_req(pb::Scenario::FlyToPoint, 3, 21);
    req.dimensions = 3;
    let created = c.create_session(req).await.unwrap().into_inner();
    remember(&created);
    let spec = created.spec.as_ref().unwrap();
    assert_eq!(
        (spec.dimensions, spec.observation_size, spec.action_size),
        (3, 27, 4)
    );
    let role = &spec.roles[0];
    assert_eq!(role.observation.as_ref().unwrap().names.len(), 27);
    assert_eq!(
        role.action.as_ref().unwrap().names,
        ["a0", "a1", "a2", "a3"]
    );
    let s = created.session_id;
    let a = join(&mut c, &s, pb::Role::Evader).await;
    let r = reset(&mut c, &s, &a).await.unwrap();

    let mut opts = BatchOptions::new(Scenario::FlyToPoint, 3, 21);
    opts.dimensions = 3;
    let mut local = Batch::new(SimConfig::default(), opts).unwrap();
    local.reset(None, None).unwrap();
    assert_eq!(unpack(&r.observations), local.observations(Role::Evader));
    let act: Vec<f64> = (0..12).map(|k| 0.55 + 0.01 * (k % 5) as f64).collect();
    for _ in 0..20 {
        let r = step(&mut c, &s, &a, pack(&act)).await.unwrap();
        local.step(&[&act]).unwrap();
        assert_eq!(unpack(&r.observations), local.observations(Role::Evader));
        assert_eq!(unpack(&r.rewards), local.rewards(Role::Evader));
    }
    // Two actions per world (the 2-D width) are refused, and nothing moves.
    assert_status(
        step(&mut c, &s, &a, pack(&act[..6])).await,
        Code::InvalidArgument,
        "actions: expected 12 F64LE values",
    );
    let r = step(&mut c, &s, &a, pack(&act)).await.unwrap();
    local.step(&[&act]).unwrap();
    assert_eq!(unpack(&r.observations), local.observations(Role::Evader));
    server.shutdown().await;
}

#[tokio::test]
async fn zero_dimensions_mean_the_planar_world() {
    let server = start().await;
    let mut c = client(&server).await;
    let created = c
        .create_session(create_req(pb::Scenario::Evade, 2, 1))
        .await
        .unwrap()
        .into_inner();
    remember(&created);
    let spec = created.spec.unwrap();
    assert_eq!(
        (spec.dimensions, spec.observation_size, spec.action_size),
        (2, 13, 2)
    );
    server.shutdown().await;
}

#[tokio::test]
async fn bad_dimensions_are_invalid_arguments() {
    let server = start().await;
    let mut c = client(&server).await;
    for d in [1, 4, 7] {
        let mut req = create_req(pb::Scenario::FlyToPoint, 2, 1);
        req.dimensions = d;
        assert_status(
            c.create_session(req).await,
            Code::InvalidArgument,
            "dimensions: must be 2 or 3",
        );
    }
    let mut req = create_req(pb::Scenario::Evade, 2, 1);
    req.dimensions = 3;
    let created = c.create_session(req).await.unwrap().into_inner();
    remember(&created);
    assert_eq!(created.spec.unwrap().observation_size, 27);
    server.shutdown().await;
}

#[tokio::test]
async fn a_3d_intercept_session_steps_two_agents() {
    let server = start().await;
    let (s, mut ce, e, mut ci, i) = two_agents(&server, 2, 9, |r| r.dimensions = 3).await;
    let mut opts = BatchOptions::new(Scenario::Intercept, 2, 9);
    opts.dimensions = 3;
    let mut local = Batch::new(SimConfig::default(), opts).unwrap();
    local.reset(None, None).unwrap();
    let (re, ri) = tokio::join!(reset(&mut ce, &s, &e), reset(&mut ci, &s, &i));
    let (re, ri) = (re.unwrap(), ri.unwrap());
    assert_eq!(unpack(&re.observations), local.observations(Role::Evader));
    assert_eq!(
        unpack(&ri.observations),
        local.observations(Role::Interceptor)
    );
    for k in 0..20 {
        let ae: Vec<f64> = (0..8).map(|j| 0.55 + 0.01 * ((j + k) % 5) as f64).collect();
        let ai: Vec<f64> = (0..8).map(|j| 0.62 - 0.01 * ((j + k) % 3) as f64).collect();
        let (re, ri) = tokio::join!(
            step(&mut ce, &s, &e, pack(&ae)),
            step(&mut ci, &s, &i, pack(&ai))
        );
        let (re, ri) = (re.unwrap(), ri.unwrap());
        local.step(&[&ae, &ai]).unwrap();
        assert_eq!(unpack(&re.observations), local.observations(Role::Evader));
        assert_eq!(
            unpack(&ri.observations),
            local.observations(Role::Interceptor)
        );
        assert_eq!(unpack(&re.rewards), local.rewards(Role::Evader));
        assert_eq!(unpack(&ri.rewards), local.rewards(Role::Interceptor));
    }
    server.shutdown().await;
}
