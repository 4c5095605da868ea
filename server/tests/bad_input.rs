//! The bad-input suite: every field of every request with invalid values
//! (NaN and infinities, negatives, huge N, unknown enum values, empty,
//! unknown and huge ids, wrong-length arrays, oversized and malformed
//! messages). Each gets its specific status code, the server never panics,
//! and after every rejected request the session still steps, with nothing
//! advanced by the rejected one.

mod common;

use std::time::Duration;

use bytes::Bytes;
use common::raw::{unary, UNARY_METHODS};
use common::*;
use prost::Message;
use tonic::Code;
use uavsim_proto::v1 as pb;

const N: u32 = 3;

/// A ready single-agent session; `alive` steps it and checks the tick.
struct Probe {
    c: Client,
    s: String,
    a: String,
    tick: u64,
}

impl Probe {
    async fn new(c: &Client) -> Probe {
        let mut c = c.clone();
        let (s, a, r) = ready_session(&mut c, N, 11).await;
        Probe {
            c,
            s,
            a,
            tick: r.tick,
        }
    }

    /// Steps once: must succeed as the very next tick (nothing advanced by
    /// whatever was rejected before).
    async fn alive(&mut self, after: &str) {
        let r = step(&mut self.c, &self.s, &self.a, actions(N as usize))
            .await
            .unwrap_or_else(|e| panic!("the session no longer steps after {after}: {e:?}"));
        assert_eq!(
            r.tick,
            self.tick + 1,
            "a rejected request advanced the session ({after})"
        );
        self.tick = r.tick;
    }
}

fn code_of<T: std::fmt::Debug>(r: Result<T, tonic::Status>) -> Code {
    match r {
        Ok(v) => panic!("expected an error, got Ok({v:?})"),
        Err(s) => s.code(),
    }
}

#[tokio::test]
async fn create_session_fields() {
    let server = start().await;
    let mut c = client(&server).await;
    let mut p = Probe::new(&c).await;
    let base = || create_req(pb::Scenario::FlyToPoint, 2, 0);
    let mut cases: Vec<(String, pb::CreateSessionRequest, Code)> = Vec::new();
    let mut add = |what: &str, f: &dyn Fn(&mut pb::CreateSessionRequest), code: Code| {
        let mut r = base();
        f(&mut r);
        cases.push((what.to_string(), r, code));
    };
    use Code::{InvalidArgument as IA, ResourceExhausted as RE};
    // scenario
    add("scenario 0", &|r| r.scenario = 0, IA);
    add("scenario 99", &|r| r.scenario = 99, IA);
    add("scenario -1", &|r| r.scenario = -1, IA);
    add("scenario i32::MIN", &|r| r.scenario = i32::MIN, IA);
    // num_worlds
    add("num_worlds 0", &|r| r.num_worlds = 0, IA);
    add("num_worlds max+1", &|r| r.num_worlds = 65_537, RE);
    add("num_worlds u32::MAX", &|r| r.num_worlds = u32::MAX, RE);
    // autoreset / observation_scaling
    add("autoreset 4", &|r| r.autoreset = 4, IA);
    add("autoreset -1", &|r| r.autoreset = -1, IA);
    add("observation_scaling 3", &|r| r.observation_scaling = 3, IA);
    add(
        "observation_scaling -7",
        &|r| r.observation_scaling = -7,
        IA,
    );
    // agent_roles
    add("agent_roles [0]", &|r| r.agent_roles = vec![0], IA);
    add("agent_roles [9]", &|r| r.agent_roles = vec![9], IA);
    add("agent_roles [-2]", &|r| r.agent_roles = vec![-2], IA);
    add(
        "agent_roles interceptor in fly_to_point",
        &|r| r.agent_roles = vec![pb::Role::Interceptor as i32],
        IA,
    );
    add(
        "agent_roles 10,000 entries",
        &|r| r.agent_roles = vec![pb::Role::Evader as i32; 10_000],
        IA,
    );
    // settings
    for (k, v) in [
        ("no_such.setting", "1"),
        ("", "1"),
        ("dt_min.v_max", "-3"),
        ("dt_min.v_max", "NaN"),
        ("dt_min.v_max", "nan"),
        ("dt_min.v_max", "Infinity"),
        ("dt_min.v_max", "1e999"),
        ("dt_min.v_max", "-1e999"),
        ("dt_min.v_max", "{\"a\": 1}"),
        ("dt_min.v_max", "[1, 2]"),
        ("dt_min.v_max", "null"),
        ("dt_min.v_max", ""),
        ("control_period", "0"),
        ("control_period", "-0.05"),
        ("control_period", "\"fast\""),
        ("control_period", "1e308"),
        ("terminal_bonus.kind", "no_such_kind"),
    ] {
        let (k, v) = (k.to_string(), v.to_string());
        add(
            &format!("settings {k:?}={v:?}"),
            &move |r| r.settings = settings(&[(&k, &v)]),
            IA,
        );
    }
    add(
        "settings 1 MiB value",
        &|r| r.settings = settings(&[("dt_min.v_max", &"9".repeat(1 << 20))]),
        IA,
    );
    add(
        "settings 1,000 entries",
        &|r| {
            r.settings = (0..1000)
                .map(|i| (format!("k{i}"), "1".to_string()))
                .collect()
        },
        IA,
    );
    // label
    add("label 2 KiB", &|r| r.label = "x".repeat(2048), IA);
    // first_world_index: world indices must not overflow.
    add(
        "first_world_index u64::MAX",
        &|r| r.first_world_index = u64::MAX,
        IA,
    );
    add(
        "first_world_index u64::MAX - 1 with 2 worlds",
        &|r| r.first_world_index = u64::MAX - 1,
        IA,
    );

    for (what, req, code) in cases {
        let before = server.registry().len();
        let r = c.create_session(req).await;
        if let Err(s) = &r {
            assert!(
                s.message().len() < 1200,
                "{what}: a {} byte message",
                s.message().len()
            );
        }
        let got = code_of(r);
        assert_eq!(got, code, "{what}");
        assert_eq!(server.registry().len(), before, "{what} created a session");
        p.alive(&what).await;
    }
    // Valid extremes are accepted.
    let mut r = base();
    r.seed = u64::MAX;
    r.first_world_index = u64::MAX - 2;
    r.label = "é".repeat(512); // 1024 bytes of UTF-8
    c.create_session(r).await.unwrap();
    p.alive("a valid extreme create").await;
    server.shutdown().await;
}

#[tokio::test]
async fn ids_of_every_request() {
    let server = start().await;
    let mut c = client(&server).await;
    let mut p = Probe::new(&c).await;
    let huge = "s".repeat(1 << 20);
    let bad_ids: [(&str, Code); 4] = [
        ("", Code::InvalidArgument),
        ("nope", Code::NotFound),
        ("s1-\u{0}\u{7f}\u{fffd}", Code::NotFound),
        (&huge, Code::NotFound),
    ];
    for (id, code) in &bad_ids {
        let id = id.to_string();
        let what = format!("session id of {} bytes", id.len());
        let r = c
            .get_session(pb::GetSessionRequest {
                session_id: id.clone(),
            })
            .await;
        // A huge id is cut in the message, which stays small.
        if let Err(s) = &r {
            assert!(
                s.message().len() < 400,
                "{what}: {} bytes",
                s.message().len()
            );
        }
        assert_eq!(code_of(r), *code, "GetSession {what}");
        assert_eq!(
            code_of(c.close_session(close_req(&id)).await),
            *code,
            "CloseSession {what}"
        );
        assert_eq!(
            code_of(
                c.join_session(pb::JoinSessionRequest {
                    credential: cred(&id),
                    session_id: id.clone(),
                    role: pb::Role::Evader as i32
                })
                .await
            ),
            *code,
            "JoinSession {what}"
        );
        assert_eq!(
            code_of(
                c.leave_session(pb::LeaveSessionRequest {
                    session_id: id.clone(),
                    agent_id: p.a.clone()
                })
                .await
            ),
            *code,
            "LeaveSession {what}"
        );
        assert_eq!(
            code_of(reset(&mut c, &id, &p.a).await),
            *code,
            "Reset {what}"
        );
        assert_eq!(
            code_of(step(&mut c, &id, &p.a, actions(N as usize)).await),
            *code,
            "Step {what}"
        );
        p.alive(&what).await;
    }
    // Agent ids: empty, unknown, another session's, huge.
    let (s2, a2, _) = ready_session(&mut c, 1, 0).await;
    for (agent, code) in [
        (String::new(), Code::InvalidArgument),
        ("a0-unknown".to_string(), Code::NotFound),
        (a2.clone(), Code::NotFound),
        ("a".repeat(1 << 20), Code::NotFound),
    ] {
        let what = format!("agent id of {} bytes", agent.len());
        assert_eq!(
            code_of(reset(&mut c, &p.s, &agent).await),
            code,
            "Reset {what}"
        );
        assert_eq!(
            code_of(step(&mut c, &p.s, &agent, actions(N as usize)).await),
            code,
            "Step {what}"
        );
        assert_eq!(
            code_of(
                c.leave_session(pb::LeaveSessionRequest {
                    session_id: p.s.clone(),
                    agent_id: agent.clone()
                })
                .await
            ),
            code,
            "LeaveSession {what}"
        );
        p.alive(&what).await;
    }
    step(&mut c, &s2, &a2, actions(1)).await.unwrap();
    // Join: missing, unknown, negative role; a taken role.
    for (role, code) in [
        (0, Code::InvalidArgument),
        (3, Code::InvalidArgument),
        (-1, Code::InvalidArgument),
        (i32::MAX, Code::InvalidArgument),
        (pb::Role::Interceptor as i32, Code::InvalidArgument),
        (pb::Role::Evader as i32, Code::AlreadyExists),
    ] {
        let r = c
            .join_session(pb::JoinSessionRequest {
                credential: cred(&p.s),
                session_id: p.s.clone(),
                role,
            })
            .await;
        assert_eq!(code_of(r), code, "join role {role}");
        p.alive(&format!("join role {role}")).await;
    }
    server.shutdown().await;
}

#[tokio::test]
async fn step_actions_and_reset_masks() {
    let mut cfg = config();
    cfg.max_message_bytes = 1 << 20;
    let server = start_with(cfg).await;
    let mut c = client(&server).await;
    let mut p = Probe::new(&c).await;
    let n = N as usize;
    let good = vec![0.5; n * 2];
    let with = |i: usize, v: f64| {
        let mut a = good.clone();
        a[i] = v;
        pack(&a)
    };
    let mut cases: Vec<(String, Bytes, Code)> = vec![
        ("no actions".into(), Bytes::new(), Code::InvalidArgument),
        (
            "1 byte".into(),
            Bytes::from_static(&[0]),
            Code::InvalidArgument,
        ),
        (
            "one value short".into(),
            pack(&good[1..]),
            Code::InvalidArgument,
        ),
        (
            "one value more".into(),
            pack(&[good.clone(), vec![0.5]].concat()),
            Code::InvalidArgument,
        ),
        (
            "one byte more".into(),
            Bytes::from([pack(&good).to_vec(), vec![0]].concat()),
            Code::InvalidArgument,
        ),
        (
            "N x 13 values".into(),
            pack(&vec![0.5; n * 13]),
            Code::InvalidArgument,
        ),
        (
            "over max_message_bytes".into(),
            Bytes::from(vec![0u8; 2 << 20]),
            Code::OutOfRange,
        ),
    ];
    for (i, v) in [
        (0, f64::NAN),
        (1, -f64::NAN),
        (2, f64::INFINITY),
        (3, f64::NEG_INFINITY),
        (4, -1.0),
        (5, -1e-300),
        (0, 1.000_000_1),
        (1, 1e308),
        (2, f64::MAX),
        (3, f64::MIN),
        (5, f64::from_bits(0x7ff0_0000_0000_0001)), // signalling NaN
    ] {
        cases.push((
            format!("actions[{i}] = {v:e}"),
            with(i, v),
            Code::InvalidArgument,
        ));
    }
    for (what, a, code) in cases {
        let got = code_of(step(&mut c, &p.s, &p.a, a).await);
        assert_eq!(got, code, "{what}");
        p.alive(&what).await;
    }
    // Valid edge values: exactly 0 and 1, -0.0, the smallest subnormal.
    for a in [
        pack(&vec![0.0; n * 2]),
        pack(&vec![1.0; n * 2]),
        with(0, -0.0),
        with(1, f64::from_bits(1)),
    ] {
        p.tick = step(&mut c, &p.s, &p.a, a).await.unwrap().tick;
    }
    p.alive("valid edge actions").await;

    // Masks: wrong length, values other than 0/1; seeds are any u64.
    for (mask, code) in [
        (vec![1u8; n - 1], Code::InvalidArgument),
        (vec![1u8; n + 1], Code::InvalidArgument),
        (vec![1u8; 100_000], Code::InvalidArgument),
        (vec![2u8; n], Code::InvalidArgument),
        (vec![0, 1, 255], Code::InvalidArgument),
    ] {
        let what = format!("mask {:?}", &mask[..mask.len().min(4)]);
        let r = c
            .reset(pb::ResetRequest {
                session_id: p.s.clone(),
                agent_id: p.a.clone(),
                mask: mask.into(),
                seed: Some(1),
            })
            .await;
        assert_eq!(code_of(r), code, "{what}");
        p.alive(&what).await;
    }
    let r = c
        .reset(pb::ResetRequest {
            session_id: p.s.clone(),
            agent_id: p.a.clone(),
            mask: vec![0u8; n].into(),
            seed: Some(u64::MAX),
        })
        .await
        .unwrap()
        .into_inner();
    p.tick = r.tick;
    p.alive("an all-zero mask with seed u64::MAX").await;
    server.shutdown().await;
}

#[tokio::test]
async fn stream_requests() {
    let mut cfg = config();
    cfg.max_message_bytes = 1 << 20;
    let server = start_with(cfg).await;
    let c = client(&server).await;
    let mut p = Probe::new(&c).await;
    let n = N as usize;
    let sid = p.s.clone();
    let stepreq = |actions: Bytes, agent: &str| pb::StreamRequest {
        request_id: 0,
        kind: Some(pb::stream_request::Kind::Step(pb::StepRequest {
            session_id: sid.clone(),
            agent_id: agent.to_string(),
            actions,
            shared_results: false,
        })),
    };
    let mut nan = vec![0.5; n * 2];
    nan[1] = f64::NAN;
    let mut reqs = vec![
        (
            pb::StreamRequest {
                request_id: 0,
                kind: None,
            },
            Some(Code::InvalidArgument),
        ),
        (stepreq(pack(&nan), &p.a), Some(Code::InvalidArgument)),
        (stepreq(Bytes::new(), &p.a), Some(Code::InvalidArgument)),
        (stepreq(actions(n), ""), Some(Code::InvalidArgument)),
        (stepreq(actions(n), "a0-nobody"), Some(Code::NotFound)),
        (
            pb::StreamRequest {
                request_id: 0,
                kind: Some(pb::stream_request::Kind::Reset(pb::ResetRequest {
                    session_id: p.s.clone(),
                    agent_id: p.a.clone(),
                    mask: vec![7u8; n].into(),
                    seed: None,
                })),
            },
            Some(Code::InvalidArgument),
        ),
        (stepreq(actions(n), &p.a), None),
    ];
    for (i, (r, _)) in reqs.iter_mut().enumerate() {
        r.request_id = u64::MAX - i as u64;
    }
    let expected: Vec<Option<Code>> = reqs.iter().map(|(_, c)| *c).collect();
    let mut cc = c.clone();
    let mut out = cc
        .step_stream(tokio_stream::iter(reqs.into_iter().map(|(r, _)| r)))
        .await
        .unwrap()
        .into_inner();
    for (i, want) in expected.iter().enumerate() {
        let m = out
            .message()
            .await
            .unwrap()
            .expect("one response per request");
        assert_eq!(m.request_id, u64::MAX - i as u64);
        match (want, m.kind) {
            (Some(code), Some(pb::stream_response::Kind::Error(e))) => {
                assert_eq!(e.code, *code as i32, "request {i}: {}", e.message)
            }
            (None, Some(pb::stream_response::Kind::Step(s))) => p.tick = s.tick,
            (w, k) => panic!("request {i}: wanted {w:?}, got {k:?}"),
        }
    }
    assert!(
        out.message().await.unwrap().is_none(),
        "the stream ends cleanly"
    );
    p.alive("rejected stream requests").await;

    // An oversized stream message ends that stream with OUT_OF_RANGE (it
    // cannot be answered in order); the session and a new stream still work.
    let mut cc = c.clone();
    let big = stepreq(Bytes::from(vec![0u8; 2 << 20]), &p.a);
    let mut out = cc
        .step_stream(tokio_stream::iter(vec![big]))
        .await
        .unwrap()
        .into_inner();
    let e = match out.message().await {
        Ok(Some(m)) => panic!("an answer to an oversized message: {m:?}"),
        Ok(None) => panic!("the stream ended without a status"),
        Err(e) => e,
    };
    assert_eq!(e.code(), Code::OutOfRange, "{e:?}");
    p.alive("an oversized stream message").await;
    server.shutdown().await;
}

#[tokio::test]
async fn malformed_protobuf_and_unknown_methods() {
    let server = start().await;
    let c = client(&server).await;
    let mut p = Probe::new(&c).await;
    let ch = tonic::transport::Channel::from_shared(format!("http://{}", server.local_addr()))
        .unwrap()
        .connect()
        .await
        .unwrap();
    // Bytes that are not a protobuf message of the method's request type:
    // prost refuses them and the server's codec answers INVALID_ARGUMENT
    // (the client's fault; tonic's own mapping would say INTERNAL), before
    // any handler runs.
    let garbage: [&[u8]; 5] = [
        &[0xff, 0xff, 0xff, 0xff],
        &[0x0a, 0x05, b'a'],       // a string field cut short
        &[0x0a, 0x02, 0xc3, 0x28], // invalid UTF-8 in a string field
        &[
            0x10, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0x01,
        ], // varint overflow
        &[0x07],                   // wire type 7
    ];
    for m in UNARY_METHODS {
        for g in garbage {
            let r = unary(&ch, m, g.to_vec()).await;
            // GetServerInfo/ListSessions have no fields: bytes that still
            // parse as unknown fields are ignored.
            match r {
                Ok(_) => {}
                Err(s) => assert_eq!(s.code(), Code::InvalidArgument, "{m} {g:?}: {s:?}"),
            }
        }
        p.alive(m).await;
    }
    // Unknown fields are ignored (forward compatibility): a valid Step with a field 99 appended.
    let mut body = pb::StepRequest {
        session_id: p.s.clone(),
        agent_id: p.a.clone(),
        actions: actions(N as usize),
        shared_results: false,
    }
    .encode_to_vec();
    body.extend_from_slice(&[0x98, 0x06, 0x01]); // field 99, varint 1
    let out = unary(&ch, "/uavsim.v1.Simulator/Step", body).await.unwrap();
    p.tick = pb::StepResponse::decode(&out[..]).unwrap().tick;
    // Unknown methods and services.
    for m in [
        "/uavsim.v1.Simulator/NoSuchMethod",
        "/uavsim.v2.Simulator/Step",
        "/x",
    ] {
        let r = unary(&ch, m, Vec::new()).await;
        assert_eq!(r.unwrap_err().code(), Code::Unimplemented, "{m}");
    }
    p.alive("unknown methods").await;
    // The server is still fully up: many sessions later, no panic happened.
    let info = c
        .clone()
        .get_server_info(pb::GetServerInfoRequest {})
        .await
        .unwrap();
    assert_eq!(info.into_inner().protocol_version, "uavsim.v1");
    tokio::time::sleep(Duration::from_millis(10)).await;
    server.shutdown().await;
}
