//! The examples as separate processes against an in-process server: help
//! texts, the random agent, the remote pilot's success rate, two-process
//! self-play, the load generator, and Rust-vs-Python self-play.

mod common;

use std::io::{BufRead, BufReader};
use std::process::Stdio;
use std::time::Duration;

use common::{check_ok, example, run_ok, wait_timeout, TestServer};
use uavsim_client::{Client, Code, Role, Scenario, SessionConfig};

const LONG: Duration = Duration::from_secs(240);

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn every_example_has_help() {
    for name in ["random_agent", "pilot", "self_play", "loadgen"] {
        let out = run_ok(example(name, &["--help"]), Duration::from_secs(30)).await;
        assert!(
            out.contains("Usage:") && out.contains("--address"),
            "{name} --help:\n{out}"
        );
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn random_agent_runs_unary_and_streamed() {
    let srv = TestServer::start().await;
    for extra in [&[][..], &["--stream"][..]] {
        let mut args = vec![
            "--address",
            &srv.addr,
            "--worlds",
            "4",
            "--steps",
            "50",
            "--scenario",
            "evade",
        ];
        args.extend_from_slice(extra);
        let out = run_ok(example("random_agent", &args), LONG).await;
        assert!(out.contains("50 steps x 4 worlds"), "{out}");
    }
    srv.stop().await;
}

/// Parses `success rate: K/N = R`.
fn success_rate(out: &str) -> (usize, usize, f64) {
    let line = out
        .lines()
        .find(|l| l.starts_with("success rate:"))
        .unwrap_or_else(|| panic!("no success rate:\n{out}"));
    let rest = line.trim_start_matches("success rate:").trim();
    let (frac, rate) = rest.split_once('=').unwrap();
    let (k, n) = frac.trim().split_once('/').unwrap();
    (
        k.parse().unwrap(),
        n.parse().unwrap(),
        rate.trim().parse().unwrap(),
    )
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn pilot_flies_scenario_one_remotely() {
    let srv = TestServer::start().await;
    let out = run_ok(
        example(
            "pilot",
            &["--address", &srv.addr, "--worlds", "16", "--seed", "1"],
        ),
        LONG,
    )
    .await;
    print!("{out}");
    let (k, n, rate) = success_rate(&out);
    assert_eq!(n, 16);
    assert!((rate - k as f64 / n as f64).abs() < 1e-3);
    // The baseline is a yardstick, not a champion: it must reach some targets.
    assert!(k > 0, "the baseline pilot reached no target:\n{out}");
    srv.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn self_play_across_two_processes() {
    let srv = TestServer::start().await;
    let addr = srv.addr.clone();
    let (creator, joiner) = tokio::task::spawn_blocking(move || {
        let mut create = example(
            "self_play",
            &[
                "--create",
                "--address",
                &addr,
                "--worlds",
                "4",
                "--ticks",
                "150",
            ],
        )
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn creator");
        let mut reader = BufReader::new(create.stdout.take().unwrap());
        let mut first = String::new();
        reader.read_line(&mut first).unwrap();
        let ticket = first
            .trim()
            .strip_prefix("join_ticket: ")
            .unwrap_or_else(|| panic!("first line: {first:?}"))
            .to_string();
        let (id, secret) = ticket
            .split_once(':')
            .unwrap_or_else(|| panic!("not a join ticket: {ticket:?}"));
        assert!(!id.is_empty() && !secret.is_empty(), "{ticket:?}");
        // The bare id lets no other process in.
        let bare = example(
            "self_play",
            &["--join", id, "--address", &addr, "--ticks", "150"],
        )
        .output()
        .expect("run joiner with the bare id");
        assert!(!bare.status.success(), "joined with a bare id");
        let why = String::from_utf8_lossy(&bare.stderr);
        assert!(
            why.contains("PermissionDenied") || why.contains("PERMISSION_DENIED"),
            "{why}"
        );
        let join = example(
            "self_play",
            &["--join", &ticket, "--address", &addr, "--ticks", "150"],
        )
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn joiner");
        let joiner = check_ok(wait_timeout(join, LONG));
        // Drain the creator's remaining stdout while it finishes.
        let rest = std::thread::spawn(move || {
            let mut s = String::new();
            std::io::Read::read_to_string(&mut reader, &mut s).unwrap();
            s
        });
        let status = wait_timeout(create, LONG);
        let mut creator = first;
        creator.push_str(&rest.join().unwrap());
        assert!(
            status.status.success(),
            "creator failed:\n{creator}\n{}",
            String::from_utf8_lossy(&status.stderr)
        );
        (creator, joiner)
    })
    .await
    .unwrap();
    print!("{creator}{joiner}");
    assert!(creator.contains("evader: 150 ticks"), "{creator}");
    assert!(joiner.contains("interceptor: 150 ticks"), "{joiner}");
    // The creator closed the session after both left.
    let client = Client::connect(&srv.addr).await.unwrap();
    assert!(client
        .list_sessions()
        .await
        .unwrap()
        .iter()
        .all(|s| s.label != "self_play"));
    srv.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn loadgen_prints_throughput_and_percentiles() {
    let srv = TestServer::start().await;
    for mode in [["--mode", "unary"], ["--mode", "stream"]] {
        let mut args = vec![
            "--address",
            &srv.addr,
            "--sessions",
            "3",
            "--duration",
            "1",
            "--worlds",
            "2",
        ];
        args.extend_from_slice(&mode);
        let out = run_ok(example("loadgen", &args), LONG).await;
        print!("{out}");
        assert!(out.contains("steps/s"), "{out}");
        assert!(
            out.contains("p50") && out.contains("p99 ") && out.contains("p99.9"),
            "{out}"
        );
        assert!(out.contains("errors: 0"), "{out}");
    }
    srv.stop().await;
}

/// The Python interpreter with `import uavsim`: `$UAVSIM_PYTHON`, else the
/// workspace's `.venv`.
fn python() -> Option<std::path::PathBuf> {
    let p = std::env::var_os("UAVSIM_PYTHON")
        .map(Into::into)
        .unwrap_or_else(|| common::workspace_root().join(".venv/bin/python"));
    let ok = std::process::Command::new(&p)
        .args(["-c", "import uavsim, numpy"])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .map(|s| s.success())
        .unwrap_or(false);
    ok.then_some(p)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn rust_interceptor_vs_python_evader() {
    let Some(py) = python() else {
        // The Python client lives in clients/python; its venv is made by its
        // own setup. Without it there is nothing to play against.
        eprintln!("SKIPPED rust_interceptor_vs_python_evader: no Python with `import uavsim` (set UAVSIM_PYTHON)");
        return;
    };
    let srv = TestServer::start().await;
    let client = Client::connect(&srv.addr).await.unwrap();
    let session = client
        .create_session(
            SessionConfig::new(Scenario::Intercept)
                .num_worlds(4)
                .seed(9)
                .label("rust-vs-python"),
        )
        .await
        .unwrap();
    let interceptor = session.join(Role::Interceptor).await.unwrap();
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/py_evader.py");
    let ticks = 120u64;
    let ticket = session.join_ticket().expect("a join ticket");
    let mut cmd = std::process::Command::new(py);
    cmd.args([script, &srv.addr, &ticket, &ticks.to_string()])
        .stdin(Stdio::null());
    let python = tokio::task::spawn_blocking(move || {
        let child = cmd
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("spawn python");
        check_ok(wait_timeout(child, LONG))
    });

    let pilot = uavsim::Pilot::new(&uavsim::SimConfig::default());
    let retry = |e: &uavsim_client::Error| e.code() == Code::DeadlineExceeded;
    let mut obs = loop {
        match interceptor.reset(None, None).await {
            Ok(r) => break r.observations,
            Err(e) if retry(&e) => continue, // Python still starting up.
            Err(e) => panic!("reset: {e}"),
        }
    };
    let n = interceptor.num_worlds();
    let mut actions = vec![0.0; n * 2];
    let mut last_tick = 0;
    for _ in 0..ticks {
        for i in 0..n {
            actions[2 * i..2 * i + 2].copy_from_slice(&pilot.act(&obs[i * 13..(i + 1) * 13]));
        }
        let out = loop {
            match interceptor.step(&actions).await {
                Ok(o) => break o,
                Err(e) if retry(&e) => continue,
                Err(e) => panic!("step: {e}"),
            }
        };
        assert!(out.tick > last_tick);
        last_tick = out.tick;
        obs = out.observations;
    }
    let py_out = python.await.unwrap();
    print!("{py_out}");
    assert!(
        py_out.contains(&format!("python evader: {ticks} ticks")),
        "{py_out}"
    );
    interceptor.leave().await.unwrap();
    session.close().await.unwrap();
    srv.stop().await;
}
