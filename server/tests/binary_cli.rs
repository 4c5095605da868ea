//! The `uavsim-server` binary: flags and their env-var twins, the
//! `uavsim-server listening on <addr>` line on stdout, JSON logs, and a
//! clean exit on SIGTERM.

mod common;

use std::io::{BufRead, BufReader, Read};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use uavsim_proto::v1 as pb;
use uavsim_proto::v1::simulator_client::SimulatorClient;

#[tokio::test]
async fn binary_starts_reports_its_address_and_stops_on_sigterm() {
    let mut child = Command::new(env!("CARGO_BIN_EXE_uavsim-server"))
        .args([
            "--listen",
            "127.0.0.1:0",
            "--barrier-deadline",
            "0.5",
            "--log-format",
            "json",
        ])
        .env("UAVSIM_MAX_SESSIONS", "3")
        .env("UAVSIM_MAX_WORLDS", "10")
        // One async worker: serving and the graceful stop must not need two.
        .env("UAVSIM_WORKER_THREADS", "1")
        .env_remove("RUST_LOG")
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn the server");
    let mut stdout = BufReader::new(child.stdout.take().unwrap());
    let mut line = String::new();
    stdout.read_line(&mut line).unwrap();
    let addr = line
        .trim()
        .strip_prefix("uavsim-server listening on ")
        .unwrap_or_else(|| panic!("unexpected first line {line:?}"))
        .to_string();

    let mut c = SimulatorClient::connect(format!("http://{addr}"))
        .await
        .unwrap();
    let info = c
        .get_server_info(pb::GetServerInfoRequest {})
        .await
        .unwrap()
        .into_inner();
    let limits = info.limits.unwrap();
    assert_eq!(limits.max_sessions, 3);
    assert_eq!(limits.max_worlds_per_session, 10);
    assert_eq!(limits.barrier_deadline_ms, 500);
    drop(c);

    let status = Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(status.success());
    let t0 = Instant::now();
    let exit = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        assert!(
            t0.elapsed() < Duration::from_secs(10),
            "server did not exit on SIGTERM"
        );
        tokio::time::sleep(Duration::from_millis(20)).await;
    };
    assert!(exit.success(), "{exit:?}");
    let mut err = String::new();
    child
        .stderr
        .take()
        .unwrap()
        .read_to_string(&mut err)
        .unwrap();
    let first = err
        .lines()
        .find(|l| l.contains("listening on"))
        .expect("a log line with the address");
    assert!(first.starts_with('{'), "JSON log: {first}");
    assert!(first.contains(&addr));
    assert!(err.contains("SIGTERM"), "{err}");
}

#[test]
fn bad_flags_are_refused() {
    let out = Command::new(env!("CARGO_BIN_EXE_uavsim-server"))
        .args(["--listen", "not-an-address"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let out = Command::new(env!("CARGO_BIN_EXE_uavsim-server"))
        .args(["--listen", "127.0.0.1:0", "--session-ttl", "-1"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
}
