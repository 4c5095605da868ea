//! A connect loop on the step doorbell cannot flood the log: its refusals
//! (connections closed for want of room, hellos beyond an agent's share)
//! are all counted, but logged at most once per interval each.
#![cfg(target_os = "linux")]

mod common;

use std::io::Write;
use std::sync::{Arc, Mutex};
use std::time::Duration;

use common::doorbell::*;
use common::*;
use tokio::net::UnixStream;
use uavsim_server::ServerConfig;

/// Sockets held without a hello: more than the old 512-socket pool.
const HELD: usize = 600;
/// Connections opened and closed at once after them.
const LOOP: usize = 1000;
/// Hellos beyond the agent's share.
const GREEDY: usize = 200;

/// The log, as the test's subscriber writes it.
#[derive(Clone, Default)]
struct Log(Arc<Mutex<Vec<u8>>>);

impl Write for Log {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.0.lock().unwrap().extend_from_slice(buf);
        Ok(buf.len())
    }
    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_connect_loop_logs_a_bounded_number_of_lines() {
    let log = Log::default();
    let writer = log.clone();
    tracing::subscriber::set_global_default(
        tracing_subscriber::fmt()
            .with_ansi(false)
            .with_max_level(tracing::Level::WARN)
            .with_writer(move || writer.clone())
            .finish(),
    )
    .unwrap();
    let server = start_with(ServerConfig {
        doorbell_sockets_per_agent: 1,
        ..config()
    })
    .await;
    let mut c = client(&server).await;
    let (s, a, region, _sock) = bound(&mut c, 1, 1).await;

    let mut held: Vec<UnixStream> = Vec::with_capacity(HELD);
    for _ in 0..HELD {
        held.push(connect(&region.doorbell).await);
    }
    for _ in 0..LOOP {
        drop(connect(&region.doorbell).await);
    }
    for _ in 0..GREEDY {
        let mut more = connect(&region.doorbell).await;
        assert_refused(
            call(&mut more, &hello(region.token, &s, &a)).await,
            8,
            "SERVER_LIMIT",
        );
    }
    tokio::time::sleep(Duration::from_millis(200)).await;

    // Every refusal is counted: the held sockets beyond the 64 places of
    // those owing a hello closed older ones, each greedy hello was refused
    // (the loop's connections mostly ended before anyone needed their place)...
    let scrape = server.metrics().render(server.registry().as_ref());
    let refused: f64 = scrape
        .lines()
        .find_map(|l| l.strip_prefix("uavsim_connections_refused_total{listener=\"doorbell\"} "))
        .expect("the doorbell's refused-connections counter")
        .parse()
        .unwrap();
    assert!(
        refused >= (HELD - 64 + GREEDY) as f64,
        "{refused} refusals counted"
    );
    // ...but the log holds a line or two per kind, not one per refusal.
    let text = String::from_utf8(log.0.lock().unwrap().clone()).unwrap();
    let warns: Vec<&str> = text.lines().filter(|l| l.contains("WARN")).collect();
    assert!(
        warns.iter().any(|l| l.contains("doorbell")),
        "the refusals are logged: {text}"
    );
    assert!(warns.len() <= 4, "{} WARN lines:\n{text}", warns.len());
    drop(held);
    server.shutdown().await;
}
