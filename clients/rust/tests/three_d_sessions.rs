//! The typed client's `SessionConfig::dimensions(3)` opens a 3-D session:
//! its spec says 3 dimensions, 27 observations and 4 actions, the agent
//! steps it with 4 commands per world, and 2 per world are refused as
//! INVALID_ARGUMENT.

mod common;

use common::TestServer;
use uavsim_client::{Client, Code, Role, Scenario, SessionConfig};

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_3d_session_takes_four_commands_per_world() {
    let srv = TestServer::start().await;
    let client = Client::connect(&srv.addr).await.unwrap();
    let session = client
        .create_session(
            SessionConfig::new(Scenario::FlyToPoint)
                .num_worlds(2)
                .seed(6)
                .dimensions(3),
        )
        .await
        .unwrap();
    let spec = session.spec();
    assert_eq!(
        (spec.dimensions, spec.observation_size, spec.action_size),
        (3, 27, 4)
    );
    let agent = client.join(session.id(), Role::Evader).await.unwrap();
    let reset = agent.reset(None, None).await.unwrap();
    assert_eq!(reset.observations.len(), 2 * 27);
    let step = agent.step(&[0.6; 8]).await.unwrap();
    assert_eq!(step.observations.len(), 2 * 27);
    assert!(step.rewards.iter().all(|r| r.is_finite()));
    let e = agent.step(&[0.6; 4]).await.unwrap_err();
    assert_eq!(e.code(), Code::InvalidArgument, "{e}");
    agent.leave().await.unwrap();
    session.close().await.unwrap();
    srv.stop().await;
}
