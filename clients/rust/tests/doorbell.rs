//! `Doorbell` steps an agent of a server on this host exactly as
//! `Agent::step` does over gRPC (results equal to the bit), and the server's
//! refusals arrive as the same statuses and reasons, losing nothing.
#![cfg(target_os = "linux")]

mod common;

use common::TestServer;
use uavsim_client::{Client, Code, Doorbell, Role, Scenario, SessionConfig};

async fn agent(client: &Client, seed: u64) -> uavsim_client::Agent {
    let config = SessionConfig::new(Scenario::Evade).num_worlds(6).seed(seed);
    let session = client.create_session(config).await.unwrap();
    let agent = session.join(Role::Evader).await.unwrap();
    agent.reset(None, None).await.unwrap();
    agent
}

#[tokio::test]
async fn doorbell_steps_equal_grpc_steps() {
    let server = TestServer::start().await;
    let client = Client::connect(&server.addr).await.unwrap();
    let (net, same_host) = (agent(&client, 3).await, agent(&client, 3).await);
    let mut bell = Doorbell::connect(&same_host).await.unwrap();
    for k in 0..80 {
        let actions: Vec<f64> = (0..12).map(|i| ((k * 7 + i) % 10) as f64 / 10.0).collect();
        let want = net.step(&actions).await.unwrap();
        assert_eq!(bell.step(&actions).await.unwrap(), want, "step {k}");
    }
    server.stop().await;
}

#[tokio::test]
async fn refusals_keep_their_status_and_lose_nothing() {
    let server = TestServer::start().await;
    let client = Client::connect(&server.addr).await.unwrap();
    let agent = agent(&client, 1).await;
    let mut bell = Doorbell::connect(&agent).await.unwrap();
    let err = bell.step(&[0.5; 11]).await.unwrap_err();
    assert_eq!(err.code(), Code::InvalidArgument);
    assert_eq!(err.reason().as_deref(), Some("INVALID_ACTION"));
    let err = bell.step(&[f64::INFINITY; 12]).await.unwrap_err();
    assert_eq!(err.reason().as_deref(), Some("INVALID_ACTION"));
    let out = bell.step(&[0.5; 12]).await.unwrap();
    assert_eq!(
        out.episode_steps,
        vec![1; 6],
        "the refused steps advanced nothing"
    );
    server.stop().await;
}
