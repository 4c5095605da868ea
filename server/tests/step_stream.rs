//! StepStream: pipelined requests each get exactly one response, in order,
//! with their request id; a bad request mid-stream gets a StreamError and
//! the stream stays open; results match unary stepping.

mod common;

use bytes::Bytes;
use common::*;
use tokio_stream::StreamExt;
use uavsim_proto::v1 as pb;
use uavsim_proto::v1::stream_request::Kind as In;
use uavsim_proto::v1::stream_response::Kind as Out;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn pipelined_stream_survives_bad_requests() {
    let server = start().await;
    let mut c = client(&server).await;
    let s = create(&mut c, create_req(pb::Scenario::FlyToPoint, 2, 8)).await;
    let a = join(&mut c, &s, pb::Role::Evader).await;

    let step_req = |id: u64, actions: Bytes| pb::StreamRequest {
        request_id: id,
        kind: Some(In::Step(pb::StepRequest {
            session_id: s.clone(),
            agent_id: a.clone(),
            actions,
            shared_results: false,
        })),
    };
    let mut reqs = vec![
        // Stepping before the reset is refused, the stream goes on.
        step_req(1, actions(2)),
        pb::StreamRequest {
            request_id: 2,
            kind: Some(In::Reset(pb::ResetRequest {
                session_id: s.clone(),
                agent_id: a.clone(),
                mask: Bytes::new(),
                seed: None,
            })),
        },
    ];
    for id in 3..=12 {
        reqs.push(step_req(id, actions(2)));
    }
    reqs.insert(6, step_req(100, pack(&[0.5, 0.5, 2.0, 0.5]))); // out of range
    reqs.insert(8, step_req(101, pack(&[0.5]))); // wrong length
    reqs.insert(
        9,
        pb::StreamRequest {
            request_id: 102,
            kind: None,
        },
    );
    reqs.insert(
        10,
        pb::StreamRequest {
            request_id: 103,
            kind: Some(In::Step(pb::StepRequest {
                session_id: "s-missing".into(),
                agent_id: a.clone(),
                actions: actions(2),
                shared_results: false,
            })),
        },
    );
    let ids: Vec<u64> = reqs.iter().map(|r| r.request_id).collect();

    // Everything is sent up front (pipelined).
    let resp = c
        .step_stream(tokio_stream::iter(reqs))
        .await
        .unwrap()
        .into_inner();
    let got: Vec<pb::StreamResponse> = resp.map(|r| r.expect("stream item")).collect().await;
    assert_eq!(got.iter().map(|r| r.request_id).collect::<Vec<_>>(), ids);

    let err = |r: &pb::StreamResponse| match &r.kind {
        Some(Out::Error(e)) => (e.code, e.message.clone()),
        other => panic!("expected an error, got {other:?}"),
    };
    let by_id = |id: u64| got.iter().find(|r| r.request_id == id).unwrap();
    assert_eq!(err(by_id(1)).0, tonic::Code::FailedPrecondition as i32);
    assert!(matches!(by_id(2).kind, Some(Out::Reset(_))));
    let (code, msg) = err(by_id(100));
    assert_eq!(code, tonic::Code::InvalidArgument as i32);
    assert!(msg.contains("actions[2]"), "{msg}");
    let (code, msg) = err(by_id(101));
    assert_eq!(code, tonic::Code::InvalidArgument as i32);
    assert!(msg.starts_with("actions:"), "{msg}");
    let (code, msg) = err(by_id(102));
    assert_eq!(code, tonic::Code::InvalidArgument as i32);
    assert!(msg.starts_with("kind:"), "{msg}");
    assert_eq!(err(by_id(103)).0, tonic::Code::NotFound as i32);

    // The good steps advanced ticks 2..=11 in order, and match unary stepping.
    let steps: Vec<&pb::StepResponse> = got
        .iter()
        .filter_map(|r| match &r.kind {
            Some(Out::Step(s)) => Some(s),
            _ => None,
        })
        .collect();
    assert_eq!(steps.len(), 10);
    assert_eq!(
        steps.iter().map(|s| s.tick).collect::<Vec<_>>(),
        (2..=11).collect::<Vec<_>>()
    );

    let (s2, a2, _) = ready_session(&mut c, 2, 8).await;
    for want in &steps {
        let r = step(&mut c, &s2, &a2, actions(2)).await.unwrap();
        assert_eq!(r.observations, want.observations);
        assert_eq!(r.rewards, want.rewards);
    }
    server.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn interactive_stream_stays_open() {
    let server = start().await;
    let mut c = client(&server).await;
    let (s, a, _) = ready_session(&mut c, 1, 2).await;
    let (tx, rx) = tokio::sync::mpsc::channel(4);
    let mut resp = c
        .step_stream(tokio_stream::wrappers::ReceiverStream::new(rx))
        .await
        .unwrap()
        .into_inner();
    for id in 0..20u64 {
        let actions = if id % 3 == 1 {
            pack(&[f64::NAN, 0.5])
        } else {
            actions(1)
        };
        tx.send(pb::StreamRequest {
            request_id: id,
            kind: Some(In::Step(pb::StepRequest {
                session_id: s.clone(),
                agent_id: a.clone(),
                actions,
                shared_results: false,
            })),
        })
        .await
        .unwrap();
        let r = resp.next().await.unwrap().unwrap();
        assert_eq!(r.request_id, id);
        match r.kind {
            Some(Out::Error(e)) => {
                assert_eq!(id % 3, 1);
                assert!(
                    e.message.contains("actions[0]: NaN is not finite"),
                    "{}",
                    e.message
                );
            }
            Some(Out::Step(_)) => assert_ne!(id % 3, 1),
            other => panic!("{other:?}"),
        }
    }
    drop(tx);
    assert!(
        resp.next().await.is_none(),
        "the stream ends when the client stops sending"
    );
    server.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn two_agents_on_streams_tick_together() {
    let server = start().await;
    let (s, mut ce, e, mut ci, i) = two_agents(&server, 2, 4, |_| {}).await;
    let reqs = |agent: String| {
        let s = s.clone();
        let mut v = vec![pb::StreamRequest {
            request_id: 0,
            kind: Some(In::Reset(pb::ResetRequest {
                session_id: s.clone(),
                agent_id: agent.clone(),
                mask: Bytes::new(),
                seed: Some(99),
            })),
        }];
        for id in 1..=25 {
            v.push(pb::StreamRequest {
                request_id: id,
                kind: Some(In::Step(pb::StepRequest {
                    session_id: s.clone(),
                    agent_id: agent.clone(),
                    actions: actions(2),
                    shared_results: false,
                })),
            });
        }
        tokio_stream::iter(v)
    };
    let (re, ri) = tokio::join!(
        ce.step_stream(reqs(e.clone())),
        ci.step_stream(reqs(i.clone()))
    );
    let collect = |s: tonic::Streaming<pb::StreamResponse>| async move {
        s.map(|r| r.unwrap()).collect::<Vec<_>>().await
    };
    let (re, ri) = tokio::join!(
        collect(re.unwrap().into_inner()),
        collect(ri.unwrap().into_inner())
    );
    assert_eq!(re.len(), 26);
    assert_eq!(ri.len(), 26);
    for (a, b) in re.iter().zip(&ri) {
        assert_eq!(a.request_id, b.request_id);
        match (&a.kind, &b.kind) {
            (Some(Out::Reset(x)), Some(Out::Reset(y))) => assert_eq!(x.tick, y.tick),
            (Some(Out::Step(x)), Some(Out::Step(y))) => {
                assert_eq!(x.tick, y.tick);
                assert_eq!(x.outcome, y.outcome);
                assert_ne!(x.observations, y.observations);
            }
            other => panic!("{other:?}"),
        }
    }
    server.shutdown().await;
}
