//! INVALID_ARGUMENT, naming the field: wrong length, NaN, out-of-range
//! action, bad setting, unknown enum values, bad mask; nothing is stored.

mod common;

use bytes::Bytes;
use common::*;
use tonic::Code;
use uavsim_proto::v1 as pb;

#[tokio::test]
async fn invalid_arguments_name_the_field() {
    let server = start().await;
    let mut c = client(&server).await;
    let (s, a, _) = ready_session(&mut c, 4, 1).await;

    // Wrong length (bytes that are not 4 x 2 F64LE values).
    assert_status(
        step(&mut c, &s, &a, pack(&[0.5; 7])).await,
        Code::InvalidArgument,
        "actions:",
    );
    assert_status(
        step(&mut c, &s, &a, Bytes::from(vec![0u8; 63])).await,
        Code::InvalidArgument,
        "actions: expected 8 F64LE values (64 bytes), got 63 bytes",
    );
    // NaN and infinity.
    let mut v = vec![0.5; 8];
    v[3] = f64::NAN;
    assert_status(
        step(&mut c, &s, &a, pack(&v)).await,
        Code::InvalidArgument,
        "actions[3]: NaN is not finite",
    );
    v[3] = f64::INFINITY;
    assert_status(
        step(&mut c, &s, &a, pack(&v)).await,
        Code::InvalidArgument,
        "actions[3]",
    );
    // Out of range.
    v[3] = 0.5;
    v[7] = 1.5;
    assert_status(
        step(&mut c, &s, &a, pack(&v)).await,
        Code::InvalidArgument,
        "actions[7]: 1.5 is outside [0, 1]",
    );
    v[7] = -0.01;
    assert_status(
        step(&mut c, &s, &a, pack(&v)).await,
        Code::InvalidArgument,
        "actions[7]",
    );

    // Nothing was stored or advanced: the next good step is tick 2.
    let ok = step(&mut c, &s, &a, actions(4)).await.unwrap();
    assert_eq!(ok.tick, 2);

    // Bad masks.
    let mut r = pb::ResetRequest {
        session_id: s.clone(),
        agent_id: a.clone(),
        mask: Bytes::from(vec![1u8, 0]),
        seed: None,
    };
    assert_status(c.reset(r.clone()).await, Code::InvalidArgument, "mask:");
    r.mask = Bytes::from(vec![1u8, 0, 7, 1]);
    assert_status(
        c.reset(r).await,
        Code::InvalidArgument,
        "mask[2]: 7 is not 0 or 1",
    );

    // Bad settings.
    let mut req = create_req(pb::Scenario::FlyToPoint, 1, 0);
    req.settings = settings(&[("dt_min.v_max", "-3")]);
    assert_status(
        c.create_session(req.clone()).await,
        Code::InvalidArgument,
        "dt_min.v_max",
    );
    req.settings = settings(&[("no_such.setting", "1")]);
    assert_status(
        c.create_session(req.clone()).await,
        Code::InvalidArgument,
        "no_such.setting",
    );
    req.settings = settings(&[("control_period", "\"fast\"")]);
    assert_status(
        c.create_session(req).await,
        Code::InvalidArgument,
        "control_period",
    );

    // Unknown or missing enum values.
    let mut req = create_req(pb::Scenario::FlyToPoint, 1, 0);
    req.scenario = 99;
    assert_status(
        c.create_session(req.clone()).await,
        Code::InvalidArgument,
        "scenario",
    );
    req.scenario = 0;
    assert_status(
        c.create_session(req).await,
        Code::InvalidArgument,
        "scenario: is required",
    );
    let mut req = create_req(pb::Scenario::FlyToPoint, 1, 0);
    req.autoreset = 42;
    assert_status(
        c.create_session(req).await,
        Code::InvalidArgument,
        "autoreset",
    );
    let mut req = create_req(pb::Scenario::FlyToPoint, 1, 0);
    req.observation_scaling = 42;
    assert_status(
        c.create_session(req).await,
        Code::InvalidArgument,
        "observation_scaling",
    );
    let mut req = create_req(pb::Scenario::FlyToPoint, 1, 0);
    req.agent_roles = vec![9];
    assert_status(
        c.create_session(req).await,
        Code::InvalidArgument,
        "agent_roles[0]",
    );
    // A role the scenario does not have.
    let mut req = create_req(pb::Scenario::FlyToPoint, 1, 0);
    req.agent_roles = vec![pb::Role::Interceptor as i32];
    assert_status(
        c.create_session(req).await,
        Code::InvalidArgument,
        "interceptor",
    );
    // Zero worlds.
    assert_status(
        c.create_session(create_req(pb::Scenario::FlyToPoint, 0, 0))
            .await,
        Code::InvalidArgument,
        "num_worlds",
    );
    // Joining with an unknown role value, or a pilot-flown role.
    assert_status(
        c.join_session(pb::JoinSessionRequest {
            credential: cred(&s),
            session_id: s.clone(),
            role: 7,
        })
        .await,
        Code::InvalidArgument,
        "role",
    );
    let mut req = create_req(pb::Scenario::Intercept, 1, 0);
    req.agent_roles = vec![pb::Role::Evader as i32];
    let s2 = create(&mut c, req).await;
    assert_status(
        c.join_session(pb::JoinSessionRequest {
            credential: cred(&s2),
            session_id: s2,
            role: pb::Role::Interceptor as i32,
        })
        .await,
        Code::InvalidArgument,
        "role: interceptor is not an agent role",
    );
    // A stream request without a kind is covered in step_stream.rs.
    server.shutdown().await;
}
