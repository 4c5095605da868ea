//! Once a partner has left or disconnected, a tick cannot complete: the
//! survivor's next step or reset is ABORTED at once instead of waiting out
//! the barrier deadline, and works again when an agent rejoins the role.

mod common;

use std::time::{Duration, Instant};

use common::*;
use tonic::Code;
use uavsim_proto::v1 as pb;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn survivor_of_an_idle_disconnect_is_told_at_once() {
    let mut cfg = config();
    cfg.barrier_deadline = Duration::from_secs(10);
    let server = start_with(cfg).await;
    let (s, mut ce, e, mut ci, i) = two_agents(&server, 2, 1, |_| {}).await;
    let (a, b) = tokio::join!(reset(&mut ce, &s, &e), reset(&mut ci, &s, &i));
    a.unwrap();
    b.unwrap();
    // The interceptor's process dies while nobody waits.
    drop(ci);
    let t0 = Instant::now();
    loop {
        let info = ce
            .get_session(pb::GetSessionRequest {
                session_id: s.clone(),
            })
            .await
            .unwrap()
            .into_inner();
        if info.joined_roles == vec![pb::Role::Evader as i32] {
            break;
        }
        assert!(t0.elapsed() < Duration::from_secs(5), "disconnect not seen");
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    let t0 = Instant::now();
    assert_status(
        step(&mut ce, &s, &e, actions(2)).await,
        Code::Aborted,
        "partner interceptor left or disconnected",
    );
    assert!(t0.elapsed() < Duration::from_secs(1), "{:?}", t0.elapsed());
    // A new interceptor joins: ticks complete again.
    let mut ci2 = client(&server).await;
    let i2 = join(&mut ci2, &s, pb::Role::Interceptor).await;
    let (a, b) = tokio::join!(
        step(&mut ce, &s, &e, actions(2)),
        step(&mut ci2, &s, &i2, actions(2))
    );
    a.unwrap();
    b.unwrap();
    server.shutdown().await;
}
