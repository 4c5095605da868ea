//! Settings the world cannot sample from, or that would make its numbers
//! overflow, are refused by CreateSession with INVALID_ARGUMENT naming the
//! setting; nothing hangs or panics, and the server stays healthy.

mod common;

use std::time::Duration;

use common::*;
use tonic::Code;
use uavsim_proto::v1 as pb;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn impossible_settings_get_invalid_argument() {
    let server = start().await;
    let mut c = client(&server).await;
    let cases: [(&[(&str, &str)], &str); 5] = [
        // Start and target could never be drawn 2 l_stop apart (Reset looped forever).
        (&[("l_stop", "5000")], "l_stop"),
        (
            &[
                ("spawn.x", r#"{"min":0,"max":0}"#),
                ("spawn.h", r#"{"min":0,"max":0}"#),
            ],
            "spawn",
        ),
        // A range whose width overflows (a panic in the sampler).
        (&[("spawn.x", r#"{"min":-1e308,"max":1e308}"#)], "spawn.x"),
        (&[("arena.x", r#"{"min":-1e308,"max":1e308}"#)], "arena.x"),
        // A mass that makes the state overflow (NaN observations).
        (&[("uav.mass", "1e-300")], "uav.mass"),
    ];
    for (pairs, field) in cases {
        for scenario in [
            pb::Scenario::FlyToPoint,
            pb::Scenario::Evade,
            pb::Scenario::Intercept,
        ] {
            let mut req = create_req(scenario, 1, 1);
            req.settings = settings(pairs);
            let r = tokio::time::timeout(Duration::from_secs(5), c.create_session(req))
                .await
                .expect("answered");
            assert_status(r, Code::InvalidArgument, field);
        }
    }
    // Nothing was created, and the server goes on.
    let (s, a, _) = ready_session(&mut c, 1, 2).await;
    step(&mut c, &s, &a, actions(1)).await.unwrap();
    assert_eq!(server.registry().len(), 1);
    server.shutdown().await;
}
