//! The fuzzing harness shared by the cargo-fuzz targets in `fuzz/` and the
//! stable random-input test `tests/fuzz_inputs.rs`: arbitrary bytes are
//! decoded as every request type, then drive a session through the real
//! service (edge validation, the tick barrier, stepping), no network.
//!
//! Input layout: byte 0 is the length `k` of a `CreateSessionRequest`
//! encoding that follows; the rest is a sequence of length-delimited
//! `StreamRequest`s. Bit 0 of a request's `request_id` swaps in the real
//! session id, bit 1 the real agent id (so that the fuzzer reaches the
//! stepping code without guessing ids); in a two-agent session both agents
//! send it together. Invariants checked: no panic, and no INTERNAL or
//! UNKNOWN status (either would be a server bug).

use std::sync::Arc;
use std::time::Duration;

use prost::Message;
use tokio_util::sync::CancellationToken;
use tonic::{Code, Request};
use uavsim_proto::v1 as pb;
use uavsim_proto::v1::simulator_server::Simulator;

use crate::registry::{Registry, RegistryLimits};
use crate::service::SimulatorService;
use crate::session::SessionOptions;

/// Requests of one input acted on at most.
pub const MAX_REQUESTS: usize = 64;

/// Decodes `data` as every request type (nothing may panic).
pub fn decode_all(data: &[u8]) {
    let _ = pb::GetServerInfoRequest::decode(data);
    let _ = pb::CreateSessionRequest::decode(data);
    let _ = pb::GetSessionRequest::decode(data);
    let _ = pb::ListSessionsRequest::decode(data);
    let _ = pb::CloseSessionRequest::decode(data);
    let _ = pb::JoinSessionRequest::decode(data);
    let _ = pb::LeaveSessionRequest::decode(data);
    let _ = pb::ResetRequest::decode(data);
    let _ = pb::StepRequest::decode(data);
    let _ = pb::StreamRequest::decode(data);
    let _ = pb::GetWorldStatesRequest::decode(data);
}

fn check<T>(what: &str, r: &Result<T, tonic::Status>) {
    if let Err(s) = r {
        assert!(
            !matches!(s.code(), Code::Internal | Code::Unknown),
            "{what}: a server bug status {s:?}"
        );
    }
}

/// Runs one input (see the module docs); panics on a broken invariant.
pub fn run(data: &[u8]) {
    decode_all(data);
    thread_local! {
        static RT: tokio::runtime::Runtime = tokio::runtime::Builder::new_current_thread()
            .enable_time()
            .build()
            .expect("a runtime");
    }
    RT.with(|rt| rt.block_on(run_async(data)));
}

async fn run_async(data: &[u8]) {
    let limits = RegistryLimits {
        max_sessions: 4,
        max_worlds_per_session: 16,
        max_total_worlds: 32,
        max_message_bytes: 1 << 20,
        max_tick_cost: crate::config::DEFAULT_MAX_TICK_COST,
        session: SessionOptions {
            barrier_deadline: Duration::from_millis(5),
            inline_max_cost: crate::config::DEFAULT_INLINE_MAX_COST,
        },
    };
    let registry = Arc::new(Registry::with_metrics(limits, None));
    let svc = SimulatorService::new(registry, pb::Limits::default(), CancellationToken::new());
    let (head, mut rest) = match data.split_first() {
        Some((&k, rest)) => rest.split_at((k as usize).min(rest.len())),
        None => (&[][..], &[][..]),
    };
    let create = pb::CreateSessionRequest::decode(head).unwrap_or(pb::CreateSessionRequest {
        scenario: pb::Scenario::FlyToPoint as i32,
        num_worlds: 2,
        ..Default::default()
    });
    let r = svc.create_session(Request::new(create)).await;
    check("CreateSession", &r);
    let Ok(created) = r else { return };
    let created = created.into_inner();
    let (sid, credential) = (created.session_id, created.join_secret);
    let spec = svc
        .get_session(Request::new(pb::GetSessionRequest {
            session_id: sid.clone(),
        }))
        .await
        .expect("the session just created")
        .into_inner()
        .spec
        .expect("a spec");
    let mut agents = Vec::new();
    for role in spec.roles.iter().filter(|r| r.agent_controlled) {
        let j = svc
            .join_session(Request::new(pb::JoinSessionRequest {
                session_id: sid.clone(),
                role: role.role,
                credential: credential.clone(),
            }))
            .await
            .expect("joining a free agent role");
        agents.push(j.into_inner().agent_id);
    }
    for _ in 0..MAX_REQUESTS {
        if rest.is_empty() {
            break;
        }
        let Ok(req) = pb::StreamRequest::decode_length_delimited(&mut rest) else {
            break;
        };
        let real_session = req.request_id & 1 == 1;
        let real_agent = req.request_id & 2 == 2;
        let sends = agents.iter().map(|agent| {
            let svc = svc.clone();
            let mut req = req.clone();
            let (sid, agent) = (sid.clone(), agent.clone());
            async move {
                match req.kind.take() {
                    Some(pb::stream_request::Kind::Step(mut s)) => {
                        if real_session {
                            s.session_id = sid;
                        }
                        if real_agent {
                            s.agent_id = agent;
                        }
                        let r = svc.step(Request::new(s)).await;
                        check("Step", &r);
                    }
                    Some(pb::stream_request::Kind::Reset(mut s)) => {
                        if real_session {
                            s.session_id = sid;
                        }
                        if real_agent {
                            s.agent_id = agent;
                        }
                        let r = svc.reset(Request::new(s)).await;
                        check("Reset", &r);
                    }
                    None => {}
                }
            }
        });
        let all: Vec<_> = sends.collect();
        join_all(all).await;
    }
    // The session still answers, its states too.
    for agent in &agents {
        let r = svc
            .get_world_states(Request::new(pb::GetWorldStatesRequest {
                session_id: sid.clone(),
                agent_id: agent.clone(),
            }))
            .await;
        check("GetWorldStates", &r);
    }
    let info = svc
        .get_session(Request::new(pb::GetSessionRequest { session_id: sid }))
        .await;
    check("GetSession", &info);
}

/// Polls every future to completion concurrently (two agents at most).
async fn join_all<F: std::future::Future<Output = ()>>(futs: Vec<F>) {
    let mut it = futs.into_iter();
    match (it.next(), it.next()) {
        (Some(a), Some(b)) => {
            tokio::join!(a, b);
        }
        (Some(a), None) => a.await,
        _ => {}
    }
}
