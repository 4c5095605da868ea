//! Determinism: the same seed and actions give identical replies from two
//! independent server instances (including a reset with a new seed).

mod common;

use common::*;
use uavsim_proto::v1 as pb;

async fn trajectory(scenario: pb::Scenario, n: u32, seed: u64) -> Vec<Vec<u8>> {
    let server = start().await;
    let mut c = client(&server).await;
    let s = create(&mut c, create_req(scenario, n, seed)).await;
    let a = join(&mut c, &s, pb::Role::Evader).await;
    let mut out = Vec::new();
    let r = reset(&mut c, &s, &a).await.unwrap();
    out.push(prost::Message::encode_to_vec(&r));
    for k in 0..60usize {
        let act: Vec<f64> = (0..n as usize * 2)
            .map(|j| 0.5 + 0.1 * (((j * 7 + k * 3) % 9) as f64 / 9.0))
            .collect();
        let r = step(&mut c, &s, &a, pack(&act)).await.unwrap();
        out.push(prost::Message::encode_to_vec(&r));
        if k == 30 {
            let r = c
                .reset(pb::ResetRequest {
                    session_id: s.clone(),
                    agent_id: a.clone(),
                    mask: Default::default(),
                    seed: Some(seed + 1),
                })
                .await
                .unwrap()
                .into_inner();
            out.push(prost::Message::encode_to_vec(&r));
        }
    }
    server.shutdown().await;
    out
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn same_seed_and_actions_give_identical_replies() {
    for scenario in [pb::Scenario::FlyToPoint, pb::Scenario::Evade] {
        let (a, b) = tokio::join!(trajectory(scenario, 5, 1234), trajectory(scenario, 5, 1234));
        assert_eq!(a.len(), b.len());
        assert!(a == b, "{scenario:?}: replies differ between two servers");
        let c = trajectory(scenario, 5, 1235).await;
        assert!(a != c, "a different seed gives a different run");
    }
}
