//! A stuck browser costs a session's stepping nothing: with an event stream
//! open that never reads (its socket buffers full), the session still steps
//! to the end, and once the viewer reads again it is handed the latest
//! frame, the ones in between dropped rather than queued.

mod common;

use std::time::Duration;

use common::http::{stuck, Events};
use common::*;
use tokio::io::AsyncReadExt;

#[tokio::test]
async fn stuck_viewer_does_not_slow_or_stall_stepping() {
    let mut cfg = config();
    cfg.viewer_listen = Some("127.0.0.1:0".parse().unwrap());
    let server = start_with(cfg).await;
    let v = server.viewer_addr().unwrap();
    let mut c = client(&server).await;
    // 64 worlds: each frame is several KiB, so the stuck socket fills fast.
    let (s, a, _) = ready_session(&mut c, 64, 5).await;
    let path = format!("/api/sessions/{s}/frames");
    let mut stuck_viewer = stuck(v, &path).await;

    // 6 s of stepping with a frame due every 50 ms: far more than the stuck
    // socket and the server's write queue hold.
    let started = tokio::time::Instant::now();
    let mut steps = 0u64;
    while started.elapsed() < Duration::from_secs(6) || steps < 200 {
        tokio::time::timeout(Duration::from_secs(5), step(&mut c, &s, &a, actions(64)))
            .await
            .expect("a step never waits for the viewer")
            .expect("step");
        steps += 1;
        if steps % 50 == 0 {
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
    }
    let final_tick = steps + 1;
    let frames_due = started.elapsed().as_millis() as usize / 50;
    // A frame is published at most every 50 ms, so the latest is at most
    // that many steps old at this rate (twice, for the timer's slack).
    let steps_per_frame = (steps as f64 * 0.05 / started.elapsed().as_secs_f64()).ceil() as u64;
    let stale = 2 * steps_per_frame.max(25);

    // A second, live viewer gets the latest frame at once, then the next
    // step's.
    let mut live = Events::open(v, &path).await;
    let latest = live.next().await.expect("the latest frame");
    assert!(
        latest["tick"].as_u64().unwrap() + stale >= final_tick,
        "latest frame at tick {}, final tick {final_tick}, at most {stale} behind",
        latest["tick"]
    );
    step(&mut c, &s, &a, actions(64)).await.expect("step");
    let f = live.next().await.expect("a frame");
    assert_eq!(f["tick"].as_u64().unwrap(), final_tick + 1);

    // The stuck viewer got a few frames' worth of bytes, not one per frame
    // published; when it reads on, it reaches the latest tick.
    let mut got = Vec::new();
    let mut buf = vec![0u8; 1 << 16];
    let reached = loop {
        let n = tokio::time::timeout(Duration::from_secs(5), stuck_viewer.read(&mut buf))
            .await
            .expect("the stuck viewer's stream goes on")
            .expect("read");
        assert!(n > 0, "the stream ended");
        got.extend_from_slice(&buf[..n]);
        let text = String::from_utf8_lossy(&got);
        let ticks: Vec<u64> = text
            .split("\"tick\":")
            .skip(1)
            .filter_map(|t| t.split(',').next()?.parse().ok())
            .collect();
        if ticks.last().is_some_and(|&t| t >= final_tick) {
            break ticks;
        }
    };
    eprintln!(
        "{} of {frames_due} frames reached the stuck viewer",
        reached.len()
    );
    assert!(
        reached.len() < frames_due / 2,
        "{} of {frames_due} frames queued for a stuck viewer: {reached:?}",
        reached.len()
    );
    server.shutdown().await;
}
