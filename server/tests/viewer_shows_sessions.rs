//! The web viewer (`--viewer-listen`) serves its page, lists the live
//! sessions with scenario, worlds, roles, ticks and ended episodes (counted
//! as the step replies flag them), streams a session's frames as it steps,
//! and ends the stream with a closing frame when the session closes.

mod common;

use std::time::Duration;

use common::http::{get, request, Events};
use common::*;
use uavsim_proto::v1 as pb;

/// Ticks the test runs: one reset and 121 steps.
const TICKS: u64 = 122;

/// Actions that spin the UAV up: each episode ends (EVADER_SPIN) within a second.
fn spin(n: usize) -> bytes::Bytes {
    pack(&[0.0, 1.0].repeat(n))
}

#[tokio::test]
async fn page_list_frames_and_close() {
    let mut cfg = config();
    cfg.viewer_listen = Some("127.0.0.1:0".parse().unwrap());
    let server = start_with(cfg).await;
    let v = server.viewer_addr().expect("the viewer is bound");

    let page = get(v, "/", &[]).await;
    assert_eq!(page.status, 200);
    assert!(
        page.head.contains("content-type: text/html"),
        "{}",
        page.head
    );
    assert!(page.body.contains("<canvas") && page.body.contains("EventSource"));
    // Read-only: nothing but GET is routed.
    assert_eq!(request(v, "POST", "/api/sessions", &[]).await.status, 405);

    let mut c = client(&server).await;
    let (s, a, _) = ready_session(&mut c, 3, 7).await;
    let mut feed = Events::open(v, &format!("/api/sessions/{s}/frames")).await;
    assert_eq!(feed.status, 200);
    assert!(
        feed.head.contains("content-type: text/event-stream"),
        "{}",
        feed.head
    );

    // Step with spinning actions; count the episodes the replies end.
    let mut ended = 0u64;
    let mut frames = Vec::new();
    for i in 0..120 {
        let r = step(&mut c, &s, &a, spin(3)).await.expect("step");
        ended += r
            .terminated
            .iter()
            .zip(r.truncated.iter())
            .filter(|(&t, &u)| t != 0 || u != 0)
            .count() as u64;
        if i % 40 == 0 {
            // Frames are at most 20 a second: wait one out, then take it.
            tokio::time::sleep(Duration::from_millis(60)).await;
        }
        if i == 0 || i == 80 {
            frames.push(feed.next().await.expect("a frame"));
        }
    }
    assert!(ended >= 3, "spinning ends episodes: {ended}");

    let (f0, f1) = (&frames[0], &frames[1]);
    assert_eq!(f0["num_worlds"], 3);
    assert_eq!(f0["worlds"].as_array().unwrap().len(), 3);
    assert!(f1["tick"].as_u64() > f0["tick"].as_u64(), "{f0} then {f1}");
    let h = |f: &serde_json::Value| f["worlds"][0]["evader"][1].as_f64().unwrap();
    assert!(h(f0).is_finite() && h(f0) > 0.0);
    assert_ne!(
        f0["worlds"][0]["evader"], f1["worlds"][0]["evader"],
        "the world moved"
    );
    assert!(
        f0["worlds"][0]["interceptor"].is_null(),
        "fly_to_point has none"
    );
    assert_eq!(f1["worlds"][0]["target"].as_array().unwrap().len(), 4);

    // One more frame after the last step: its counts are the replies' counts.
    tokio::time::sleep(Duration::from_millis(60)).await;
    let r = step(&mut c, &s, &a, spin(3)).await.expect("step");
    ended += r.terminated.iter().filter(|&&t| t != 0).count() as u64;
    // Older frames may still sit in the socket: read on to the last tick's.
    let last = loop {
        let f = feed.next().await.expect("a frame");
        if f["tick"] == TICKS {
            break f;
        }
    };
    let spun = last["outcomes"]["evader_spin"].as_u64().unwrap_or(0);
    assert!(
        spun >= 1 && spun <= ended,
        "tally {} of {ended}",
        last["outcomes"]
    );
    assert_eq!(last["worlds"][0]["last"], "evader_spin");

    let list = get(v, "/api/sessions", &[]).await;
    assert_eq!(list.status, 200);
    let list: serde_json::Value = serde_json::from_str(&list.body).unwrap();
    let row = list
        .as_array()
        .unwrap()
        .iter()
        .find(|r| r["id"] == s.as_str())
        .expect("the session is listed");
    assert_eq!(row["scenario"], "fly_to_point");
    assert_eq!(row["num_worlds"], 3);
    assert_eq!(row["ticks"], TICKS);
    assert_eq!(row["episodes"].as_u64().unwrap(), ended);
    assert_eq!(
        row["roles"],
        serde_json::json!([{"role": "evader", "agent": true, "joined": true}])
    );

    // Closing the session ends its stream after a closing frame.
    c.close_session(close_req(&s)).await.expect("close");
    loop {
        match feed.next().await {
            Some(f) if f["closed"] == true => break,
            Some(_) => continue,
            None => panic!("the stream ended without a closing frame"),
        }
    }
    assert!(feed.next().await.is_none(), "the stream ends after closing");
    let gone = get(v, &format!("/api/sessions/{s}/frames"), &[]).await;
    assert_eq!(gone.status, 404);
    server.shutdown().await;
}

#[tokio::test]
async fn intercept_frames_carry_the_interceptor() {
    let mut cfg = config();
    cfg.viewer_listen = Some("127.0.0.1:0".parse().unwrap());
    let server = start_with(cfg).await;
    let v = server.viewer_addr().unwrap();
    let mut c = client(&server).await;
    // Evade: the scripted interceptor; the evader is the one agent role.
    let s = create(&mut c, create_req(pb::Scenario::Evade, 2, 3)).await;
    let a = join(&mut c, &s, pb::Role::Evader).await;
    reset(&mut c, &s, &a).await.unwrap();
    let mut feed = Events::open(v, &format!("/api/sessions/{s}/frames")).await;
    step(&mut c, &s, &a, actions(2)).await.unwrap();
    let f = feed.next().await.expect("a frame");
    let m = f["worlds"][1]["interceptor"]
        .as_array()
        .expect("an interceptor");
    assert!(m.iter().all(|x| x.as_f64().unwrap().is_finite()));
    server.shutdown().await;
}
