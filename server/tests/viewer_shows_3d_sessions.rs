//! The web viewer draws a 3-D evade session in its x-H plane: each world's
//! evader at the quadrotor's (x, H), its scripted interceptor, and the
//! target, moving as the session steps.

mod common;

use std::time::Duration;

use common::http::Events;
use common::*;
use uavsim_proto::v1 as pb;

#[tokio::test]
async fn a_3d_evade_session_is_drawn_in_its_x_h_plane() {
    let mut cfg = config();
    cfg.viewer_listen = Some("127.0.0.1:0".parse().unwrap());
    let server = start_with(cfg).await;
    let v = server.viewer_addr().expect("the viewer is bound");
    let mut c = client(&server).await;
    let mut req = create_req(pb::Scenario::Evade, 2, 5);
    req.dimensions = 3;
    let s = create(&mut c, req).await;
    let a = join(&mut c, &s, pb::Role::Evader).await;
    let r = reset(&mut c, &s, &a).await.unwrap();
    let height = unpack(&r.observations)[0];
    let mut feed = Events::open(v, &format!("/api/sessions/{s}/frames")).await;
    assert_eq!(feed.status, 200);
    let hover = pack(&[0.59; 8]);
    step(&mut c, &s, &a, hover.clone()).await.unwrap();
    let first = feed.next().await.expect("a frame");
    for _ in 0..30 {
        step(&mut c, &s, &a, hover.clone()).await.unwrap();
    }
    tokio::time::sleep(Duration::from_millis(60)).await;
    step(&mut c, &s, &a, hover).await.unwrap();
    let later = feed.next().await.expect("a later frame");
    let w0 = &first["worlds"][0];
    // The evader's H is the quadrotor's height (the observation's H), near its start.
    let h = w0["evader"][1].as_f64().unwrap();
    assert!(
        (h - height).abs() < 5.0,
        "drawn at H {h}, observed {height}"
    );
    assert!(
        w0["interceptor"].is_array(),
        "evade shows its interceptor: {w0}"
    );
    assert!(w0["target"][1].as_f64().unwrap().is_finite());
    assert_ne!(
        first["worlds"][0]["interceptor"], later["worlds"][0]["interceptor"],
        "the interceptor moved"
    );
    server.shutdown().await;
}
