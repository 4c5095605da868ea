//! Every refusal carries a machine-readable reason (google.rpc.ErrorInfo,
//! domain uavsim.v1) in its status details, and StepStream's in-band errors
//! carry the same: clients branch on it, never on timing or message text.

mod common;

use std::time::Duration;

use common::*;
use tokio_stream::StreamExt;
use tonic::Code;
use tonic_types::StatusExt;
use uavsim_proto::v1 as pb;

#[track_caller]
fn reason<T: std::fmt::Debug>(r: Result<T, tonic::Status>, code: Code, want: &str) {
    let s = r.expect_err("a refusal");
    assert_eq!(s.code(), code, "{s:?}");
    let info = s.get_error_details();
    let info = info.error_info().expect("an ErrorInfo");
    assert_eq!(
        (info.domain.as_str(), info.reason.as_str()),
        ("uavsim.v1", want),
        "{s:?}"
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn refusals_name_their_reason() {
    let mut cfg = config();
    cfg.barrier_deadline = Duration::from_millis(300);
    let server = start_with(cfg).await;
    let mut c = client(&server).await;

    let mut bad = create_req(pb::Scenario::FlyToPoint, 1, 1);
    bad.settings = settings(&[("l_stop", "5000")]);
    reason(
        c.create_session(bad).await,
        Code::InvalidArgument,
        "INVALID_SETTING",
    );
    reason(
        c.get_session(pb::GetSessionRequest {
            session_id: "s-none".into(),
        })
        .await,
        Code::NotFound,
        "SESSION_NOT_FOUND",
    );

    let s = create(&mut c, create_req(pb::Scenario::FlyToPoint, 2, 1)).await;
    let a = join(&mut c, &s, pb::Role::Evader).await;
    reason(
        step(&mut c, &s, &a, actions(2)).await,
        Code::FailedPrecondition,
        "NEEDS_RESET",
    );
    reason(
        step(&mut c, &s, "a-none", actions(2)).await,
        Code::NotFound,
        "AGENT_NOT_FOUND",
    );
    reset(&mut c, &s, &a).await.unwrap();
    reason(
        step(&mut c, &s, &a, pack(&[0.5, 2.0, 0.5, 0.5])).await,
        Code::InvalidArgument,
        "INVALID_ACTION",
    );
    reason(
        c.join_session(pb::JoinSessionRequest {
            session_id: s.clone(),
            role: pb::Role::Evader as i32,
            credential: cred(&s),
        })
        .await,
        Code::AlreadyExists,
        "ROLE_TAKEN",
    );
    reason(
        c.close_session(pb::CloseSessionRequest {
            session_id: s.clone(),
            owner_token: "x".into(),
        })
        .await,
        Code::PermissionDenied,
        "BAD_CREDENTIAL",
    );

    // The barrier, and a partner that left.
    let (t, mut ce, e, mut ci, i) = two_agents(&server, 1, 2, |_| {}).await;
    reason(
        reset(&mut ce, &t, &e).await,
        Code::DeadlineExceeded,
        "BARRIER_TIMEOUT",
    );
    ci.leave_session(pb::LeaveSessionRequest {
        session_id: t.clone(),
        agent_id: i,
    })
    .await
    .unwrap();
    reason(reset(&mut ce, &t, &e).await, Code::Aborted, "PARTNER_LEFT");

    // The call's own deadline, seen by the server (grpc-timeout). A raw
    // HTTP/2 client sends the header without a timer of its own, so the
    // server's answer is what comes back.
    let (u, _cu, ue, _cu2, _ui) = two_agents(&server, 1, 3, |_| {}).await;
    let mut raw = common::hostile::ZeroWindow::connect(server.local_addr()).await;
    let req = common::hostile::frame(&pb::ResetRequest {
        session_id: u.clone(),
        agent_id: ue.clone(),
        ..Default::default()
    });
    let t0 = std::time::Instant::now();
    let got = raw
        .open_with(
            "/uavsim.v1.Simulator/Reset",
            &[req],
            true,
            &[("grpc-timeout", "100m")],
        )
        .await;
    assert_eq!(got, Some(Code::DeadlineExceeded as i32));
    assert!(
        t0.elapsed() < Duration::from_millis(290),
        "before the barrier deadline"
    );

    // In band on a stream.
    let (tx, rx) = tokio::sync::mpsc::channel(1);
    let mut out = c
        .step_stream(tokio_stream::wrappers::ReceiverStream::new(rx))
        .await
        .unwrap()
        .into_inner();
    tx.send(pb::StreamRequest {
        request_id: 9,
        kind: Some(pb::stream_request::Kind::Step(pb::StepRequest {
            session_id: s.clone(),
            agent_id: a.clone(),
            actions: pack(&[f64::NAN; 4]),
            shared_results: false,
        })),
    })
    .await
    .unwrap();
    match out.next().await.unwrap().unwrap().kind {
        Some(pb::stream_response::Kind::Error(e)) => {
            assert_eq!(
                (e.code, e.reason.as_str()),
                (Code::InvalidArgument as i32, "INVALID_ACTION")
            )
        }
        other => panic!("{other:?}"),
    }
    server.shutdown().await;
}
