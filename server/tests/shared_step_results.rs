//! ShareStepResults: a Step with `shared_results` writes exactly the bytes
//! the network reply would carry into the agent's sealed region (read here
//! through its `/proc` path), and its reply carries only the tick; without a
//! region it is FAILED_PRECONDITION with nothing stepped; an unknown agent
//! gets NOT_FOUND.

mod common;

use common::region::{arrays, read_region};
use common::*;
use tonic::Code;
use uavsim_proto::v1 as pb;

fn share_req(s: &str, a: &str) -> pb::ShareStepResultsRequest {
    pb::ShareStepResultsRequest {
        session_id: s.to_string(),
        agent_id: a.to_string(),
    }
}

fn shared_step(s: &str, a: &str, actions: bytes::Bytes) -> pb::StepRequest {
    pb::StepRequest {
        session_id: s.to_string(),
        agent_id: a.to_string(),
        actions,
        shared_results: true,
    }
}

#[tokio::test]
async fn shared_results_equal_the_network_reply() {
    let server = start().await;
    let mut c = client(&server).await;
    // Two sessions of the same seed: one answers over the network, one in shared memory.
    let (s_net, a_net, _) = ready_session(&mut c, 300, 21).await;
    let (s_shm, a_shm, _) = ready_session(&mut c, 300, 21).await;
    let region = c
        .share_step_results(share_req(&s_shm, &a_shm))
        .await
        .expect("a region on Linux")
        .into_inner();
    assert!(region.path.starts_with("/proc/"), "{}", region.path);
    for k in 0..60 {
        let acts = pack(&vec![if k % 3 == 0 { 0.9 } else { 0.4 }; 600]);
        let net = step(&mut c, &s_net, &a_net, acts.clone()).await.unwrap();
        let shm = c
            .step(shared_step(&s_shm, &a_shm, acts))
            .await
            .unwrap()
            .into_inner();
        assert!(shm.shared_results && !net.shared_results);
        assert!(shm.observations.is_empty() && shm.rewards.is_empty());
        assert_eq!(shm.tick, net.tick);
        assert_eq!(
            read_region(&region.path, region.token, shm.tick),
            arrays(&net),
            "step {k}"
        );
    }
    server.shutdown().await;
}

#[tokio::test]
async fn shared_step_without_a_region_is_refused_and_steps_nothing() {
    let server = start().await;
    let mut c = client(&server).await;
    let (s, a, _) = ready_session(&mut c, 4, 3).await;
    assert_status(
        c.step(shared_step(&s, &a, actions(4))).await,
        Code::FailedPrecondition,
        "ShareStepResults",
    );
    // Nothing advanced: the next step is the first.
    let r = step(&mut c, &s, &a, actions(4)).await.unwrap();
    assert_eq!(r.episode_steps, pack_u32(&[1, 1, 1, 1]));
    server.shutdown().await;
}

#[tokio::test]
async fn unknown_agent_gets_not_found() {
    let server = start().await;
    let mut c = client(&server).await;
    let (s, _, _) = ready_session(&mut c, 2, 3).await;
    assert_status(
        c.share_step_results(share_req(&s, "nobody")).await,
        Code::NotFound,
        "nobody",
    );
    server.shutdown().await;
}

fn pack_u32(v: &[u32]) -> bytes::Bytes {
    v.iter()
        .flat_map(|x| x.to_le_bytes())
        .collect::<Vec<u8>>()
        .into()
}
