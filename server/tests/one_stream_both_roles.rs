//! One StepStream may carry both roles of a two-agent session: the evader's
//! and the interceptor's requests of a tick run together (served one by one,
//! the first would wait at the barrier for the second, queued behind it, until
//! the barrier deadline), the responses still come in request order, and the
//! episode is the one two separate agents step.

mod common;

use std::time::Duration;

use bytes::Bytes;
use common::*;
use tokio_stream::StreamExt;
use uavsim_proto::v1 as pb;
use uavsim_proto::v1::stream_request::Kind as In;
use uavsim_proto::v1::stream_response::Kind as Out;
use uavsim_server::ServerConfig;

const WORLDS: u32 = 3;
const SEED: u64 = 21;
const TICKS: u64 = 30;

/// Different actions per role and tick, so that a swapped or repeated
/// request would change the episode.
fn actions_of(role: usize, tick: u64, worlds: u32) -> Bytes {
    let a = 0.55 + 0.01 * role as f64 + 0.002 * (tick % 7) as f64;
    pack(&[a, 0.58].repeat(worlds as usize))
}

fn reset_req(id: u64, session: &str, agent: &str) -> pb::StreamRequest {
    pb::StreamRequest {
        request_id: id,
        kind: Some(In::Reset(pb::ResetRequest {
            session_id: session.to_string(),
            agent_id: agent.to_string(),
            mask: Bytes::new(),
            seed: None,
        })),
    }
}

fn step_req(id: u64, session: &str, agent: &str, actions: Bytes) -> pb::StreamRequest {
    pb::StreamRequest {
        request_id: id,
        kind: Some(In::Step(pb::StepRequest {
            session_id: session.to_string(),
            agent_id: agent.to_string(),
            actions,
            shared_results: false,
        })),
    }
}

/// A test server that steps every session on the tick path, never inline:
/// each step then finishes after its first poll, as a large batch's does.
async fn tick_path_server() -> uavsim_server::Server {
    start_with(ServerConfig {
        inline_max_cost: 0,
        ..config()
    })
    .await
}

/// Sends `reqs` on one StepStream and collects every response; fails if
/// they take longer than 20 s.
async fn answers(c: &mut Client, reqs: Vec<pb::StreamRequest>) -> Vec<pb::StreamResponse> {
    tokio::time::timeout(Duration::from_secs(20), async {
        let resp = c.step_stream(tokio_stream::iter(reqs)).await.unwrap();
        resp.into_inner()
            .map(|r| r.unwrap())
            .collect::<Vec<_>>()
            .await
    })
    .await
    .expect("the stream answers every request")
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn one_stream_steps_both_roles_in_order() {
    let server = start().await;

    // Reference: two agents on their own connections, stepped by unary calls.
    let (s, mut ce, e, mut ci, i) = two_agents(&server, WORLDS, SEED, |_| {}).await;
    let (re, ri) = tokio::join!(reset(&mut ce, &s, &e), reset(&mut ci, &s, &i));
    let mut want = vec![(re.unwrap().observations, ri.unwrap().observations)];
    for t in 1..=TICKS {
        let (se, si) = tokio::join!(
            step(&mut ce, &s, &e, actions_of(0, t, WORLDS)),
            step(&mut ci, &s, &i, actions_of(1, t, WORLDS))
        );
        want.push((se.unwrap().observations, si.unwrap().observations));
    }

    // Both roles joined on one connection and stepped over one stream.
    let mut c = client(&server).await;
    let s = create(&mut c, create_req(pb::Scenario::Intercept, WORLDS, SEED)).await;
    let e = join(&mut c, &s, pb::Role::Evader).await;
    let i = join(&mut c, &s, pb::Role::Interceptor).await;
    let mut reqs = vec![reset_req(0, &s, &e), reset_req(1, &s, &i)];
    for t in 1..=TICKS {
        reqs.push(step_req(2 * t, &s, &e, actions_of(0, t, WORLDS)));
        reqs.push(step_req(2 * t + 1, &s, &i, actions_of(1, t, WORLDS)));
    }
    let total = reqs.len();
    // The barrier deadline is 1.5 s: served one by one, the first tick alone
    // would take that long and end in DEADLINE_EXCEEDED.
    let got = answers(&mut c, reqs).await;
    assert_eq!(got.len(), total);
    for (k, r) in got.iter().enumerate() {
        assert_eq!(r.request_id, k as u64, "responses in request order");
    }
    for (t, pair) in got.chunks(2).enumerate() {
        let (oe, oi) = match (&pair[0].kind, &pair[1].kind) {
            (Some(Out::Reset(x)), Some(Out::Reset(y))) if t == 0 => {
                (x.observations.clone(), y.observations.clone())
            }
            (Some(Out::Step(x)), Some(Out::Step(y))) if t > 0 => {
                assert_eq!(x.tick, y.tick, "both roles' responses are of one tick");
                (x.observations.clone(), y.observations.clone())
            }
            other => panic!("tick {t}: {other:?}"),
        };
        assert_ne!(oe, oi, "each role gets its own view");
        assert_eq!(
            (oe, oi),
            want[t],
            "tick {t}: the same episode as two agents"
        );
    }
    server.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn one_agent_sending_twice_is_still_served_in_order() {
    // Pipelined steps of one agent do not run together: each sees the state
    // the one before it left (a single-agent session, stepped 40 times). The
    // steps go through the tick path, not the inline one, which would finish
    // each step in its first poll and so hide a second one started early (it
    // would get FAILED_PRECONDITION "already took part in tick ...").
    let server = tick_path_server().await;
    let mut c = client(&server).await;
    let (s, a, _) = ready_session(&mut c, 2, 5).await;
    let mut want = Vec::new();
    let (s2, a2, _) = ready_session(&mut c, 2, 5).await;
    for t in 1..=40 {
        want.push(step(&mut c, &s2, &a2, actions_of(0, t, 2)).await.unwrap());
    }
    let reqs: Vec<_> = (1..=40)
        .map(|t| step_req(t, &s, &a, actions_of(0, t, 2)))
        .collect();
    let got = answers(&mut c, reqs).await;
    assert_eq!(got.len(), 40);
    for (k, (r, w)) in got.iter().zip(&want).enumerate() {
        assert_eq!(r.request_id, k as u64 + 1);
        match &r.kind {
            Some(Out::Step(x)) => {
                assert_eq!(x.observations, w.observations, "step {}", k + 1);
                assert_eq!(x.tick, w.tick);
            }
            other => panic!("{other:?}"),
        }
    }
    server.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_finished_request_does_not_hold_up_the_partner() {
    // The evader's step waits at the barrier; two steps of another session's
    // single agent come next (the first done at once, the second waiting only
    // for it), then the interceptor's step, which must still be read. On the
    // tick path (no inline steps) the first of the two finishes after the
    // second has been read, so the second is held until then.
    let server = tick_path_server().await;
    let mut c = client(&server).await;
    let (p, pa, _) = ready_session(&mut c, 2, 9).await;
    let s = create(&mut c, create_req(pb::Scenario::Intercept, WORLDS, SEED)).await;
    let e = join(&mut c, &s, pb::Role::Evader).await;
    let i = join(&mut c, &s, pb::Role::Interceptor).await;
    let reqs = vec![
        reset_req(0, &s, &e),
        reset_req(1, &s, &i),
        step_req(2, &s, &e, actions_of(0, 1, WORLDS)),
        step_req(3, &p, &pa, actions_of(0, 1, 2)),
        step_req(4, &p, &pa, actions_of(0, 2, 2)),
        step_req(5, &s, &i, actions_of(1, 1, WORLDS)),
    ];
    let got = answers(&mut c, reqs).await;
    let ids: Vec<u64> = got.iter().map(|r| r.request_id).collect();
    assert_eq!(ids, [0, 1, 2, 3, 4, 5]);
    for r in &got {
        assert!(
            matches!(r.kind, Some(Out::Reset(_)) | Some(Out::Step(_))),
            "request {}: {:?}",
            r.request_id,
            r.kind
        );
    }
    match (&got[2].kind, &got[5].kind) {
        (Some(Out::Step(x)), Some(Out::Step(y))) => assert_eq!(x.tick, y.tick),
        other => panic!("{other:?}"),
    }
    server.shutdown().await;
}
