//! The three autoreset modes over the wire, each checked against a local
//! `uavsim::Batch` with the same options: NEXT_STEP resets on the step after
//! the end, SAME_STEP resets at once and reports the final observation
//! aside, DISABLED refuses to step an ended world until it is reset.

mod common;

use bytes::Bytes;
use common::*;
use tonic::Code;
use uavsim::{AutoresetMode, Batch, BatchOptions, Role, Scenario, SimConfig};
use uavsim_proto::v1 as pb;

const N: usize = 2;
const SEED: u64 = 11;
const CAP: &str = "0.15"; // three control periods

async fn setup(
    mode: pb::AutoresetMode,
    local_mode: AutoresetMode,
) -> (uavsim_server::Server, Client, String, String, Batch) {
    let server = start().await;
    let mut c = client(&server).await;
    let mut req = create_req(pb::Scenario::FlyToPoint, N as u32, SEED);
    req.autoreset = mode as i32;
    req.settings = settings(&[("time_limit.cap", CAP)]);
    let s = create(&mut c, req).await;
    let a = join(&mut c, &s, pb::Role::Evader).await;
    let r = reset(&mut c, &s, &a).await.unwrap();
    let cfg = SimConfig::default()
        .with_overrides([("time_limit.cap", CAP)])
        .unwrap();
    let mut opts = BatchOptions::new(Scenario::FlyToPoint, N, SEED);
    opts.autoreset = local_mode;
    let mut local = Batch::new(cfg, opts).unwrap();
    local.reset(None, None).unwrap();
    assert_eq!(unpack(&r.observations), local.observations(Role::Evader));
    (server, c, s, a, local)
}

fn check(r: &pb::StepResponse, local: &Batch) {
    assert_eq!(unpack(&r.observations), local.observations(Role::Evader));
    assert_eq!(unpack(&r.rewards), local.rewards(Role::Evader));
    assert_eq!(unpack(&r.dt_min), local.dt_min(Role::Evader));
    let flags = |v: &[bool]| v.iter().map(|&b| b as u8).collect::<Vec<u8>>();
    assert_eq!(r.terminated.to_vec(), flags(local.terminated()));
    assert_eq!(r.truncated.to_vec(), flags(local.truncated()));
    assert_eq!(r.reset.to_vec(), flags(local.reset_flags()));
    let outcomes: Vec<u8> = local.outcomes().iter().map(|&o| o as u8).collect();
    assert_eq!(r.outcome.to_vec(), outcomes);
    assert_eq!(unpack_u32(&r.episode_steps), local.episode_steps());
}

#[tokio::test]
async fn next_step() {
    let (server, mut c, s, a, mut local) =
        setup(pb::AutoresetMode::NextStep, AutoresetMode::NextStep).await;
    let act = vec![0.6; N * 2];
    for k in 1..=3 {
        let r = step(&mut c, &s, &a, pack(&act)).await.unwrap();
        local.step(&[&act]).unwrap();
        check(&r, &local);
        assert!(r.final_observations.is_empty());
        if k == 3 {
            assert_eq!(r.truncated.to_vec(), vec![1, 1]);
            assert_eq!(r.outcome.to_vec(), vec![pb::Outcome::TimeLimit as u8; N]);
            assert_eq!(r.reset.to_vec(), vec![0, 0]);
        }
    }
    // The step after the end resets instead of stepping.
    let r = step(&mut c, &s, &a, pack(&act)).await.unwrap();
    local.step(&[&act]).unwrap();
    check(&r, &local);
    assert_eq!(r.reset.to_vec(), vec![1, 1]);
    assert_eq!(unpack(&r.rewards), vec![0.0; N]);
    assert_eq!(unpack_u32(&r.episode_steps), vec![0; N]);
    assert_eq!(r.truncated.to_vec(), vec![0, 0]);
    server.shutdown().await;
}

#[tokio::test]
async fn same_step() {
    let (server, mut c, s, a, mut local) =
        setup(pb::AutoresetMode::SameStep, AutoresetMode::SameStep).await;
    let act = vec![0.6; N * 2];
    for k in 1..=3 {
        let r = step(&mut c, &s, &a, pack(&act)).await.unwrap();
        local.step(&[&act]).unwrap();
        check(&r, &local);
        let fin = unpack(&r.final_observations);
        assert_eq!(fin.len(), N * 13);
        assert_eq!(fin, local.final_observations(Role::Evader));
        assert_eq!(unpack(&r.final_dt_min), local.final_dt_min(Role::Evader));
        if k < 3 {
            assert!(fin.iter().all(|&v| v == 0.0));
        } else {
            // The end and the fresh start in one reply.
            assert_eq!(r.truncated.to_vec(), vec![1, 1]);
            assert_eq!(r.reset.to_vec(), vec![1, 1]);
            assert!(fin.iter().any(|&v| v != 0.0));
            assert_ne!(unpack(&r.observations), fin);
            assert_eq!(unpack_u32(&r.episode_steps), vec![0; N]);
        }
    }
    // The next step is an ordinary first step of the new episode.
    let r = step(&mut c, &s, &a, pack(&act)).await.unwrap();
    local.step(&[&act]).unwrap();
    check(&r, &local);
    assert_eq!(unpack_u32(&r.episode_steps), vec![1; N]);
    server.shutdown().await;
}

#[tokio::test]
async fn disabled() {
    let (server, mut c, s, a, mut local) =
        setup(pb::AutoresetMode::Disabled, AutoresetMode::Disabled).await;
    let act = vec![0.6; N * 2];
    for _ in 1..=3 {
        let r = step(&mut c, &s, &a, pack(&act)).await.unwrap();
        local.step(&[&act]).unwrap();
        check(&r, &local);
    }
    assert_status(
        step(&mut c, &s, &a, pack(&act)).await,
        Code::FailedPrecondition,
        "autoreset is disabled",
    );
    // Reset only world 0: world 1 still blocks stepping.
    let r = c
        .reset(pb::ResetRequest {
            session_id: s.clone(),
            agent_id: a.clone(),
            mask: Bytes::from(vec![1u8, 0]),
            seed: None,
        })
        .await
        .unwrap()
        .into_inner();
    local.reset(Some(&[true, false]), None).unwrap();
    assert_eq!(unpack(&r.observations), local.observations(Role::Evader));
    assert_status(
        step(&mut c, &s, &a, pack(&act)).await,
        Code::FailedPrecondition,
        "world 1",
    );
    reset(&mut c, &s, &a).await.unwrap();
    local.reset(None, None).unwrap();
    let r = step(&mut c, &s, &a, pack(&act)).await.unwrap();
    local.step(&[&act]).unwrap();
    check(&r, &local);
    server.shutdown().await;
}
