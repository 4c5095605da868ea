//! `Agent::world_states` decodes GetWorldStates: one row per world, named,
//! whose evader height and distance to D are what the observations say.

mod common;

use common::TestServer;
use uavsim_client::{Client, Role, Scenario, SessionConfig};

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn states_match_the_observations() {
    let srv = TestServer::start().await;
    let client = Client::connect(&srv.addr).await.unwrap();
    let session = client
        .create_session(
            SessionConfig::new(Scenario::FlyToPoint)
                .num_worlds(3)
                .seed(2)
                .dimensions(3),
        )
        .await
        .unwrap();
    let agent = client.join(session.id(), Role::Evader).await.unwrap();
    agent.reset(None, None).await.unwrap();
    let step = agent.step(&[0.6; 12]).await.unwrap();
    let states = agent.world_states().await.unwrap();
    assert_eq!(states.tick, step.tick);
    for i in 0..3 {
        let v = |name: &str| states.value(i, name).unwrap();
        let obs = step.obs(i);
        assert!((v("evader_h") - obs[0]).abs() < 1e-9);
        let gap = [
            v("target_x") - v("evader_x"),
            v("target_y") - v("evader_y"),
            v("target_h") - v("evader_h"),
        ];
        let dist = gap.iter().map(|g| g * g).sum::<f64>().sqrt();
        assert!(
            (dist - obs[11]).abs() < 1e-9 * dist,
            "{dist} vs {}",
            obs[11]
        );
    }
    assert_eq!(states.value(0, "no_such_value"), None);
    agent.leave().await.unwrap();
    session.close().await.unwrap();
    srv.stop().await;
}
