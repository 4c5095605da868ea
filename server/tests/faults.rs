//! Faults: a client process SIGKILLed mid-episode (its partner gets ABORTED,
//! the session is reaped after the TTL), a server restart (UNAVAILABLE, then
//! the same channel reconnects), clients that never read their streams
//! (server RSS stays bounded, measured from /proc), and SIGTERM under load
//! (drains within the grace period, no call or stream hangs).

mod common;

use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use bytes::Bytes;
use common::proc::{free_port, Running};
use common::*;
use tonic::transport::{Channel, Endpoint};
use tonic::Code;
use uavsim_proto::v1 as pb;
use uavsim_proto::v1::simulator_client::SimulatorClient;

async fn connect(addr: &str) -> Client {
    let ch = Endpoint::from_shared(format!("http://{addr}"))
        .unwrap()
        .connect_timeout(Duration::from_secs(2))
        .connect()
        .await
        .unwrap();
    SimulatorClient::new(ch)
}

/// The code the typed client gives a failed call: tonic reports a broken
/// connection as INTERNAL, CANCELLED or UNKNOWN by the moment it broke, and
/// `uavsim_client::Error` maps all of them to UNAVAILABLE.
fn connection_code(status: tonic::Status) -> Code {
    uavsim_client::Error::from(status).code()
}

fn lazy(addr: &str) -> Client {
    let ch: Channel = Endpoint::from_shared(format!("http://{addr}"))
        .unwrap()
        .connect_timeout(Duration::from_secs(1))
        .timeout(Duration::from_secs(5))
        .connect_lazy();
    SimulatorClient::new(ch)
}

/// The child half of `killed_client_aborts_partner_and_session_is_reaped`:
/// run by the parent as a separate process (this test binary again); joins
/// the interceptor role, resets and steps `UAVSIM_FAULT_TICKS` ticks with the
/// parent, prints READY and waits to be killed.
#[tokio::test]
#[ignore = "a child process of killed_client_aborts_partner_and_session_is_reaped"]
async fn child_interceptor() {
    let (Ok(addr), Ok(session)) = (
        std::env::var("UAVSIM_FAULT_ADDR"),
        std::env::var("UAVSIM_FAULT_SESSION"),
    ) else {
        return; // run by hand: nothing to do
    };
    let ticks: u64 = std::env::var("UAVSIM_FAULT_TICKS")
        .unwrap()
        .parse()
        .unwrap();
    let mut c = connect(&addr).await;
    // The parent created the session: its join secret arrives with the id.
    let secret = std::env::var("UAVSIM_FAULT_SECRET").unwrap();
    let a = c
        .join_session(pb::JoinSessionRequest {
            session_id: session.clone(),
            role: pb::Role::Interceptor as i32,
            credential: secret,
        })
        .await
        .expect("join with the join secret")
        .into_inner()
        .agent_id;
    reset(&mut c, &session, &a).await.unwrap();
    for _ in 0..ticks {
        step(&mut c, &session, &a, actions(2)).await.unwrap();
    }
    println!("READY");
    tokio::time::sleep(Duration::from_secs(60)).await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn killed_client_aborts_partner_and_session_is_reaped() {
    let mut cfg = config();
    cfg.session_idle_ttl = Duration::from_millis(1000);
    cfg.barrier_deadline = Duration::from_secs(10);
    let server = start_with(cfg).await;
    let mut c = client(&server).await;
    let created = c
        .create_session(create_req(pb::Scenario::Intercept, 2, 9))
        .await
        .unwrap()
        .into_inner();
    remember(&created);
    let s = created.session_id.clone();
    let e = join(&mut c, &s, pb::Role::Evader).await;
    const TICKS: u64 = 5;
    let mut child = Command::new(std::env::current_exe().unwrap())
        .args([
            "--exact",
            "child_interceptor",
            "--ignored",
            "--nocapture",
            "--test-threads",
            "1",
        ])
        .env("UAVSIM_FAULT_ADDR", server.local_addr().to_string())
        .env("UAVSIM_FAULT_SESSION", &s)
        .env("UAVSIM_FAULT_SECRET", &created.join_secret)
        .env("UAVSIM_FAULT_TICKS", TICKS.to_string())
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    // Play the episode together with the child.
    tokio::time::sleep(Duration::from_millis(100)).await;
    let joined_by = Instant::now() + Duration::from_secs(60);
    let r = loop {
        // The child may not have joined yet: retry the reset until it has
        // (bounded, so that a child that failed cannot hang the suite).
        match reset(&mut c, &s, &e).await {
            Err(st) if st.code() == Code::DeadlineExceeded && Instant::now() < joined_by => {
                continue
            }
            r => break r,
        }
    };
    r.unwrap();
    for _ in 0..TICKS {
        step(&mut c, &s, &e, actions(2)).await.unwrap();
    }
    let stdout = child.stdout.take().unwrap();
    let ready = tokio::task::spawn_blocking(move || {
        // The test harness prints its own lines first.
        BufReader::new(stdout)
            .lines()
            .map_while(Result::ok)
            .find(|l| l.contains("READY"))
            .unwrap_or_default()
    })
    .await
    .unwrap();
    assert!(ready.contains("READY"), "{ready:?}");
    // Mid-episode: the evader waits in tick TICKS + 2 when the child is SIGKILLed.
    let mut ce = c.clone();
    let (s2, e2) = (s.clone(), e.clone());
    let t_last = Instant::now(); // the session's last request
    let waiting = tokio::spawn(async move { step(&mut ce, &s2, &e2, actions(2)).await });
    tokio::time::sleep(Duration::from_millis(200)).await;
    let t_kill = Instant::now();
    child.kill().unwrap(); // SIGKILL
    child.wait().unwrap();
    let r = tokio::time::timeout(Duration::from_secs(5), waiting)
        .await
        .expect("the partner is not left hanging")
        .unwrap();
    let aborted_after = t_kill.elapsed();
    assert_status(r, Code::Aborted, "disconnected");
    // Nothing advanced: the session is at tick TICKS + 1 (the reset and TICKS steps).
    let info = c
        .get_session(pb::GetSessionRequest {
            session_id: s.clone(),
        })
        .await
        .unwrap()
        .into_inner();
    assert_eq!(info.ticks, TICKS + 1);
    assert_eq!(info.joined_roles, vec![pb::Role::Evader as i32]);
    // Left alone, the session is reaped after the TTL (1 s; reaper every 250 ms).
    let t_idle = Instant::now();
    loop {
        match c
            .get_session(pb::GetSessionRequest {
                session_id: s.clone(),
            })
            .await
        {
            Ok(_) => {
                assert!(t_idle.elapsed() < Duration::from_secs(5), "never reaped");
                tokio::time::sleep(Duration::from_millis(20)).await;
            }
            Err(st) => {
                assert_eq!(st.code(), Code::NotFound);
                break;
            }
        }
    }
    let reaped_after = t_idle.elapsed();
    let since_last = t_last.elapsed();
    // Reaped only once idle for longer than the TTL (the reaper runs every 250 ms).
    assert!(since_last >= Duration::from_millis(1000), "{since_last:?}");
    assert!(since_last < Duration::from_millis(2500), "{since_last:?}");
    assert_eq!(server.metrics().sessions_reaped.get(), 1);
    println!(
        "FIGURE killed_client: partner ABORTED {:.0} ms after SIGKILL; session reaped {:.0} ms after the abort, {:.0} ms after its last request (TTL 1000 ms)",
        aborted_after.as_secs_f64() * 1e3,
        reaped_after.as_secs_f64() * 1e3,
        since_last.as_secs_f64() * 1e3
    );
    server.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn server_restart_unavailable_then_reconnect() {
    let port = free_port();
    let listen = format!("127.0.0.1:{port}");
    let mut srv = Running::start(&listen, &[]);
    let mut c = lazy(&srv.addr);
    let (s, a, _) = ready_session(&mut c, 2, 1).await;
    step(&mut c, &s, &a, actions(2)).await.unwrap();

    // The server dies (SIGKILL: no goodbye).
    srv.signal("KILL");
    srv.wait_exit(Duration::from_secs(5));
    let t0 = Instant::now();
    // The first call may find the dead connection (tonic: CANCELLED or
    // UNKNOWN "transport error"), the next the refused reconnect (UNAVAILABLE);
    // the typed client reports both as UNAVAILABLE.
    let e = uavsim_client::Error::from(step(&mut c, &s, &a, actions(2)).await.unwrap_err());
    assert_eq!(e.code(), Code::Unavailable, "{e}");
    let e = c
        .get_server_info(pb::GetServerInfoRequest {})
        .await
        .unwrap_err();
    let e = uavsim_client::Error::from(e);
    assert_eq!(e.code(), Code::Unavailable, "{e}");
    assert!(
        t0.elapsed() < Duration::from_secs(5),
        "UNAVAILABLE promptly"
    );

    // A new server on the same port: the same channel reconnects by itself.
    let _srv2 = Running::start(&listen, &[]);
    let t1 = Instant::now();
    let info = loop {
        match c.get_server_info(pb::GetServerInfoRequest {}).await {
            Ok(i) => break i.into_inner(),
            Err(e) => {
                assert_eq!(e.code(), Code::Unavailable, "{e:?}");
                assert!(t1.elapsed() < Duration::from_secs(10), "never reconnected");
                tokio::time::sleep(Duration::from_millis(50)).await;
            }
        }
    };
    assert_eq!(info.protocol_version, "uavsim.v1");
    let reconnect = t1.elapsed();
    // Sessions lived in the old process: the old id is gone, a new one works.
    assert_status(
        step(&mut c, &s, &a, actions(2)).await,
        Code::NotFound,
        "no session",
    );
    let (s, a, _) = ready_session(&mut c, 2, 1).await;
    step(&mut c, &s, &a, actions(2)).await.unwrap();
    println!(
        "FIGURE restart: reconnected {:.0} ms after the new server started",
        reconnect.as_secs_f64() * 1e3
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn clients_that_never_read_their_streams_keep_memory_bounded() {
    let mut srv = Running::start("127.0.0.1:0", &[]);
    let mut c = connect(&srv.addr).await;
    const STREAMS: usize = 16;
    const WORLDS: u32 = 256; // a step reply is ~60 KiB
    let mut sessions = Vec::new();
    for i in 0..STREAMS {
        let (s, a, _) = ready_session(&mut c, WORLDS, i as u64).await;
        sessions.push((s, a));
    }
    let rss0 = srv.rss_kib();
    let sent = Arc::new(AtomicU64::new(0));
    let mut keep = Vec::new();
    for (s, a) in &sessions {
        let (tx, rx) = tokio::sync::mpsc::channel::<pb::StreamRequest>(1);
        let mut cc = connect(&srv.addr).await; // a connection each
        let out = cc
            .step_stream(tokio_stream::wrappers::ReceiverStream::new(rx))
            .await
            .unwrap();
        let req = pb::StepRequest {
            session_id: s.clone(),
            agent_id: a.clone(),
            actions: actions(WORLDS as usize),
            shared_results: false,
        };
        let sent = sent.clone();
        let feeder = tokio::spawn(async move {
            for i in 0..100_000u64 {
                let r = pb::StreamRequest {
                    request_id: i,
                    kind: Some(pb::stream_request::Kind::Step(req.clone())),
                };
                if tx.send(r).await.is_err() {
                    break;
                }
                sent.fetch_add(1, Ordering::Relaxed);
            }
        });
        keep.push((cc, out, feeder)); // the response stream is never read
    }
    let mut peak = rss0;
    let t0 = Instant::now();
    let mut last_sent = 0;
    let mut samples = Vec::new();
    while t0.elapsed() < Duration::from_secs(4) {
        tokio::time::sleep(Duration::from_millis(250)).await;
        let r = srv.rss_kib();
        peak = peak.max(r);
        last_sent = sent.load(Ordering::Relaxed);
        samples.push((r, last_sent));
    }
    // Back-pressure: the senders are stuck after a bounded number of requests...
    let before = last_sent;
    tokio::time::sleep(Duration::from_millis(500)).await;
    let after = sent.load(Ordering::Relaxed);
    assert_eq!(
        before, after,
        "requests still flow into a stream nobody reads"
    );
    let per_stream = after as f64 / STREAMS as f64;
    // (Most of these sit in the client's own HTTP/2 send buffer.)
    assert!(
        per_stream < 1000.0,
        "{per_stream} requests accepted per unread stream"
    );
    // ...and the server holds a bounded amount: 16 queued replies per stream
    // plus HTTP/2 windows, far from the 100,000 requests offered.
    let grown_mib = (peak.saturating_sub(rss0)) as f64 / 1024.0;
    assert!(grown_mib < 200.0, "server RSS grew {grown_mib:.1} MiB");
    // Other clients are still served promptly meanwhile.
    let t = Instant::now();
    let (s, a, _) = ready_session(&mut c, 1, 0).await;
    step(&mut c, &s, &a, actions(1)).await.unwrap();
    assert!(t.elapsed() < Duration::from_secs(2));
    // Dropping the readers frees it all: the sessions step again.
    drop(keep);
    tokio::time::sleep(Duration::from_millis(300)).await;
    for (s, a) in &sessions {
        step(&mut c, s, a, actions(WORLDS as usize)).await.unwrap();
    }
    let rss_end = srv.rss_kib();
    println!(
        "FIGURE unread_streams: {STREAMS} unread streams x {WORLDS} worlds: {per_stream:.0} requests accepted per stream before back-pressure; server RSS {:.1} MiB -> peak {:.1} MiB (+{grown_mib:.1}), {:.1} MiB after they closed",
        rss0 as f64 / 1024.0,
        peak as f64 / 1024.0,
        rss_end as f64 / 1024.0
    );
    srv.signal("TERM");
    assert!(srv.wait_exit(Duration::from_secs(10)).0.success());
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn sigterm_under_load_drains_within_grace() {
    let mut srv = Running::start("127.0.0.1:0", &["--shutdown-grace", "2"]);
    let addr = srv.addr.clone();
    let steps = Arc::new(AtomicU64::new(0));
    let mut tasks = Vec::new();
    // 8 unary loops and 8 streams, each on its own session.
    for i in 0..16u64 {
        let (addr, steps) = (addr.clone(), steps.clone());
        tasks.push(tokio::spawn(async move {
            let mut c = connect(&addr).await;
            let (s, a, _) = ready_session(&mut c, 4, i).await;
            let req = pb::StepRequest {
                session_id: s,
                agent_id: a,
                actions: actions(4),
                shared_results: false,
            };
            if i % 2 == 0 {
                loop {
                    match c.step(req.clone()).await {
                        Ok(_) => steps.fetch_add(1, Ordering::Relaxed),
                        Err(e) => {
                            eprintln!("unary ended: {e:?}");
                            // A request in flight as the server's graceful
                            // GOAWAY arrives is reported by tonic as INTERNAL;
                            // the typed client reports it as UNAVAILABLE.
                            return connection_code(e);
                        }
                    };
                }
            } else {
                let (tx, rx) = tokio::sync::mpsc::channel(8);
                let mut out = c
                    .step_stream(tokio_stream::wrappers::ReceiverStream::new(rx))
                    .await
                    .unwrap()
                    .into_inner();
                let feeder = tokio::spawn(async move {
                    for id in 0.. {
                        let r = pb::StreamRequest {
                            request_id: id,
                            kind: Some(pb::stream_request::Kind::Step(req.clone())),
                        };
                        if tx.send(r).await.is_err() {
                            break;
                        }
                    }
                });
                let code = loop {
                    match out.message().await {
                        Ok(Some(_)) => {
                            steps.fetch_add(1, Ordering::Relaxed);
                        }
                        Ok(None) => break Code::Ok,
                        Err(e) => {
                            eprintln!("stream ended: {e:?}");
                            break connection_code(e);
                        }
                    }
                };
                feeder.abort();
                code
            }
        }));
    }
    // Let the load run.
    let t = Instant::now();
    while steps.load(Ordering::Relaxed) < 2000 {
        assert!(t.elapsed() < Duration::from_secs(30), "load did not start");
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    let before = steps.load(Ordering::Relaxed);
    srv.signal("TERM");
    let t0 = Instant::now();
    let (status, took) = tokio::task::block_in_place(|| srv.wait_exit(Duration::from_secs(10)));
    assert!(status.success(), "{status:?}");
    assert!(
        took < Duration::from_millis(3000),
        "exit took {took:?} with a 2 s grace"
    );
    // Every client loop and stream ended (none hangs), with an orderly status.
    let mut codes = Vec::new();
    for task in tasks {
        let code = tokio::time::timeout(Duration::from_secs(5), task)
            .await
            .expect("a client hangs after the server exited")
            .unwrap();
        codes.push(code);
    }
    let ended = t0.elapsed();
    for c in &codes {
        assert!(
            matches!(c, Code::Unavailable | Code::Ok | Code::Cancelled),
            "{codes:?}"
        );
    }
    let err = srv.stderr();
    assert!(err.contains("received SIGTERM"), "{err}");
    println!(
        "FIGURE sigterm: {before} steps under load, then exit {:.0} ms after SIGTERM (grace 2000 ms), all 16 clients ended within {:.0} ms; codes {codes:?}",
        took.as_secs_f64() * 1e3,
        ended.as_secs_f64() * 1e3
    );
    let _ = Bytes::new();
}
