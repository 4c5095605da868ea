//! A session's whole life: server info, create, get, list, join, reset,
//! step, leave, close.

mod common;

use common::*;
use tonic::Code;
use uavsim_proto::v1 as pb;

#[tokio::test]
async fn session_lifecycle() {
    let server = start().await;
    let mut c = client(&server).await;

    let info = c
        .get_server_info(pb::GetServerInfoRequest {})
        .await
        .unwrap()
        .into_inner();
    assert_eq!(info.protocol_version, "uavsim.v1");
    assert!(info.capabilities.iter().any(|c| c == "step_stream"));
    assert_eq!(info.limits.unwrap().barrier_deadline_ms, 1500);
    assert_eq!(info.scenarios.len(), 3);
    assert!(info.default_config_json.contains("control_period"));

    let mut req = create_req(pb::Scenario::FlyToPoint, 3, 42);
    req.label = "lifecycle".into();
    let created = c.create_session(req).await.unwrap().into_inner();
    remember(&created);
    let s = created.session_id.clone();
    let spec = created.spec.unwrap();
    assert_eq!(spec.num_worlds, 3);
    assert_eq!(spec.observation_size, 13);
    assert_eq!(spec.action_size, 2);
    assert_eq!(spec.control_period, 0.05);
    assert_eq!(spec.autoreset, pb::AutoresetMode::NextStep as i32);
    assert_eq!(spec.roles.len(), 1);
    assert!(spec.roles[0].agent_controlled);
    assert_eq!(spec.roles[0].observation.as_ref().unwrap().names.len(), 13);

    let listed = c.list_sessions(list_req()).await.unwrap().into_inner();
    assert_eq!(listed.sessions.len(), 1);
    assert_eq!(listed.sessions[0].label, "lifecycle");

    let a = join(&mut c, &s, pb::Role::Evader).await;
    let got = c
        .get_session(pb::GetSessionRequest {
            session_id: s.clone(),
        })
        .await
        .unwrap()
        .into_inner();
    assert_eq!(got.joined_roles, vec![pb::Role::Evader as i32]);
    assert_eq!(got.ticks, 0);

    let r = reset(&mut c, &s, &a).await.unwrap();
    assert_eq!(unpack(&r.observations).len(), 3 * 13);
    assert_eq!(unpack(&r.dt_min).len(), 3);
    assert_eq!(r.tick, 1);

    for k in 0..5u64 {
        let st = step(&mut c, &s, &a, actions(3)).await.unwrap();
        assert_eq!(st.tick, 2 + k);
        assert_eq!(unpack(&st.observations).len(), 39);
        assert_eq!(unpack(&st.rewards).len(), 3);
        assert_eq!(st.terminated.len(), 3);
        assert_eq!(st.truncated.len(), 3);
        assert_eq!(st.outcome.len(), 3);
        assert_eq!(st.reset.len(), 3);
        assert!(st.final_observations.is_empty());
        assert_eq!(unpack_u32(&st.episode_steps), vec![k as u32 + 1; 3]);
    }
    let got = c
        .get_session(pb::GetSessionRequest {
            session_id: s.clone(),
        })
        .await
        .unwrap()
        .into_inner();
    assert_eq!(got.ticks, 6);

    c.leave_session(pb::LeaveSessionRequest {
        session_id: s.clone(),
        agent_id: a.clone(),
    })
    .await
    .unwrap();
    assert_status(
        step(&mut c, &s, &a, actions(3)).await,
        Code::NotFound,
        "has not joined",
    );
    // The role is free again.
    let a2 = join(&mut c, &s, pb::Role::Evader).await;
    assert_ne!(a, a2);

    c.close_session(close_req(&s)).await.unwrap();
    assert_status(
        c.get_session(pb::GetSessionRequest {
            session_id: s.clone(),
        })
        .await,
        Code::NotFound,
        "no session",
    );
    let listed = c.list_sessions(list_req()).await.unwrap().into_inner();
    assert!(listed.sessions.is_empty());
    server.shutdown().await;
}
