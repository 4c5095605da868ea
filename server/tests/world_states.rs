//! GetWorldStates gives an agent each world's bodies in world coordinates,
//! bit-identical to the sim's batch after the same ticks, in 2-D and 3-D;
//! an unknown session or agent is NOT_FOUND, a missing agent id
//! INVALID_ARGUMENT, and reading changes nothing.

mod common;

use common::*;
use tonic::Code;
use uavsim::{Batch, BatchOptions, Scenario, SimConfig, WORLD_STATE_NAMES, WORLD_STATE_SIZE};
use uavsim_proto::v1 as pb;

fn states_req(session: &str, agent: &str) -> pb::GetWorldStatesRequest {
    pb::GetWorldStatesRequest {
        session_id: session.to_string(),
        agent_id: agent.to_string(),
    }
}

async fn agree_with_the_sim(dimensions: u32) {
    let server = start().await;
    let mut c = client(&server).await;
    let mut req = create_req(pb::Scenario::Evade, 3, 8);
    req.dimensions = dimensions;
    let s = create(&mut c, req).await;
    let a = join(&mut c, &s, pb::Role::Evader).await;
    reset(&mut c, &s, &a).await.unwrap();
    let mut opts = BatchOptions::new(Scenario::Evade, 3, 8);
    opts.dimensions = dimensions;
    let mut local = Batch::new(SimConfig::default(), opts).unwrap();
    local.reset(None, None).unwrap();
    let width = if dimensions == 3 { 4 } else { 2 };
    let act: Vec<f64> = (0..3 * width)
        .map(|k| 0.56 + 0.01 * (k % 4) as f64)
        .collect();
    let mut want = Vec::new();
    for tick in 2..12u64 {
        step(&mut c, &s, &a, pack(&act)).await.unwrap();
        local.step(&[&act]).unwrap();
        let got = c
            .get_world_states(states_req(&s, &a))
            .await
            .unwrap()
            .into_inner();
        local.world_states(&mut want);
        assert_eq!(got.tick, tick);
        assert_eq!(got.names, WORLD_STATE_NAMES);
        assert_eq!(unpack(&got.states), want);
        assert_eq!(want.len(), 3 * WORLD_STATE_SIZE);
    }
    // Reading twice changes nothing: the next step still matches.
    c.get_world_states(states_req(&s, &a)).await.unwrap();
    let r = step(&mut c, &s, &a, pack(&act)).await.unwrap();
    local.step(&[&act]).unwrap();
    assert_eq!(
        unpack(&r.observations),
        local.observations(uavsim::Role::Evader)
    );
    server.shutdown().await;
}

#[tokio::test]
async fn states_agree_with_the_sim_in_2d() {
    agree_with_the_sim(2).await;
}

#[tokio::test]
async fn states_agree_with_the_sim_in_3d() {
    agree_with_the_sim(3).await;
}

#[tokio::test]
async fn strangers_get_nothing() {
    let server = start().await;
    let mut c = client(&server).await;
    let (s, a, _) = ready_session(&mut c, 1, 2).await;
    assert_status(
        c.get_world_states(states_req("no-such-session", &a)).await,
        Code::NotFound,
        "no-such-session",
    );
    assert_status(
        c.get_world_states(states_req(&s, "someone-else")).await,
        Code::NotFound,
        "has not joined",
    );
    assert_status(
        c.get_world_states(states_req(&s, "")).await,
        Code::InvalidArgument,
        "agent_id",
    );
    server.shutdown().await;
}
