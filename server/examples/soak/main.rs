//! Soak benchmark: honest clients step beside hostile ones, and what the
//! honest ones see is compared with a run without the hostile ones.
//!
//! ```text
//! cargo build --release -p uavsim-server -p uavsim-client --bins --examples
//! target/release/examples/soak --baseline-s 60 --hostile-s 240
//! ```
//!
//! It starts the release server binary (`--server PATH`, default
//! `target/release/uavsim-server`) on loopback, with its viewer, and three
//! tenants: `honest`, `hostile` (quota 64 sessions, 200k worlds) and
//! `greedy` (600 sessions). The honest clients (4
//! connections, a 16-world fly_to_point session each) step unary in a loop
//! and record each call's latency. The hostile ones, all at once:
//! - zero-window readers: connections that request ListSessions pages and
//!   big Resets and never read a byte (reconnecting when closed);
//! - unread StepStreams of 1,024 worlds, flooded with requests;
//! - 200 silent TCP connections, renewed as the server closes them;
//! - garbage request bytes to every method, and settings that cannot work;
//! - a session hog that creates sessions until its quota refuses it;
//! - the clients of `crowd.rs`: a cost bomb, half-sent viewer requests,
//!   parked doorbell sockets, a region hog, unread viewer streams and a
//!   greedy tenant of 500 StepStreams (a `loadgen` process).
//!
//! Beside the hostile clients the honest ones also probe the doorbell, the
//! shared results and the viewer (`crowd::probe`); each failure is an error.
//!
//! It prints, and writes to `bench/results/soak.{json,md}`, the honest
//! clients' p50/p99/max latency, calls and errors in both phases, the
//! server's peak RSS, and the load average at the start.

use std::net::SocketAddr;
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use bytes::{BufMut, Bytes, BytesMut};
use hdrhistogram::Histogram;
use prost::Message;
use tokio::io::AsyncReadExt;
use tonic::metadata::MetadataValue;
use tonic::transport::Channel;
use uavsim_proto::v1 as pb;
use uavsim_proto::v1::simulator_client::SimulatorClient;

mod crowd;

const HONEST_TOKEN: &str = "soak-honest-token";
const HOSTILE_TOKEN: &str = "soak-hostile-token";
const HONEST_CLIENTS: usize = 4;
const HONEST_WORLDS: u32 = 16;

struct Args {
    server: String,
    baseline: Duration,
    hostile: Duration,
    out: String,
}

fn args() -> Args {
    let mut a = Args {
        server: "target/release/uavsim-server".into(),
        baseline: Duration::from_secs(120),
        hostile: Duration::from_secs(600),
        out: "bench/results/soak".into(),
    };
    let v: Vec<String> = std::env::args().skip(1).collect();
    let mut i = 0;
    while i + 1 < v.len() {
        let secs = || Duration::from_secs_f64(v[i + 1].parse().expect("seconds"));
        match v[i].as_str() {
            "--server" => a.server = v[i + 1].clone(),
            "--baseline-s" => a.baseline = secs(),
            "--hostile-s" => a.hostile = secs(),
            "--out" => a.out = v[i + 1].clone(),
            other => panic!("unknown flag {other}"),
        }
        i += 2;
    }
    a
}

/// The server under test.
struct ServerProc {
    child: Child,
    addr: SocketAddr,
    viewer: SocketAddr,
    peak_rss_kib: Arc<AtomicU64>,
    stop: Arc<AtomicBool>,
}

fn rss_kib(pid: u32) -> u64 {
    std::fs::read_to_string(format!("/proc/{pid}/status"))
        .ok()
        .and_then(|s| {
            s.lines()
                .find_map(|l| l.strip_prefix("VmRSS:"))
                .and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
        })
        .unwrap_or(0)
}

impl ServerProc {
    fn start(bin: &str) -> Self {
        let tenants =
            std::env::temp_dir().join(format!("uavsim-soak-{}.tenants", std::process::id()));
        std::fs::write(
            &tenants,
            format!(
                "honest {HONEST_TOKEN}\nhostile {HOSTILE_TOKEN} max_sessions=64 max_worlds=200000\ngreedy {} max_sessions=600\n",
                crowd::GREEDY_TOKEN
            ),
        )
        .unwrap();
        let mut child = Command::new(bin)
            .args(["--listen", "127.0.0.1:0", "--tenants-file"])
            .arg(&tenants)
            .args(["--log", "warn", "--reader-timeout", "10"])
            .args(["--viewer-listen", "127.0.0.1:0", "--max-sessions", "2048"])
            .stdout(Stdio::piped())
            .stderr(Stdio::null())
            .spawn()
            .unwrap_or_else(|e| panic!("start {bin}: {e} (build it with cargo build --release)"));
        let mut out = std::io::BufReader::new(child.stdout.take().unwrap());
        let mut line = || {
            let mut line = String::new();
            std::io::BufRead::read_line(&mut out, &mut line).unwrap();
            line.trim().to_string()
        };
        let addr = line()
            .strip_prefix("uavsim-server listening on ")
            .expect("the listening line")
            .parse()
            .unwrap();
        let viewer = line()
            .strip_prefix("uavsim-server viewer on http://")
            .and_then(|v| v.strip_suffix('/'))
            .expect("the viewer line")
            .parse()
            .unwrap();
        let peak = Arc::new(AtomicU64::new(0));
        let stop = Arc::new(AtomicBool::new(false));
        let (pid, p, s) = (child.id(), Arc::clone(&peak), Arc::clone(&stop));
        std::thread::spawn(move || {
            while !s.load(Ordering::Relaxed) {
                p.fetch_max(rss_kib(pid), Ordering::Relaxed);
                std::thread::sleep(Duration::from_millis(100));
            }
        });
        Self {
            child,
            addr,
            viewer,
            peak_rss_kib: peak,
            stop,
        }
    }
}

impl Drop for ServerProc {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// Adds a tenant's bearer token to every request.
type AuthFn =
    Box<dyn FnMut(tonic::Request<()>) -> Result<tonic::Request<()>, tonic::Status> + Send>;
type Authed = SimulatorClient<tonic::service::interceptor::InterceptedService<Channel, AuthFn>>;

async fn connect(addr: SocketAddr, token: &'static str) -> Option<Authed> {
    let ch = Channel::from_shared(format!("http://{addr}"))
        .ok()?
        .connect_timeout(Duration::from_secs(2))
        .timeout(Duration::from_secs(10))
        .connect()
        .await
        .ok()?;
    let auth: AuthFn = Box::new(move |mut r| {
        let v: MetadataValue<_> = format!("Bearer {token}").parse().unwrap();
        r.metadata_mut().insert("authorization", v);
        Ok(r)
    });
    Some(
        SimulatorClient::with_interceptor(ch, auth)
            .max_decoding_message_size(usize::MAX)
            .max_encoding_message_size(usize::MAX),
    )
}

fn pack(v: &[f64]) -> Bytes {
    v.iter()
        .flat_map(|x| x.to_le_bytes())
        .collect::<Vec<u8>>()
        .into()
}

/// A session joined and reset: (client, session id, agent id, owner token).
async fn ready(
    addr: SocketAddr,
    token: &'static str,
    worlds: u32,
    seed: u64,
) -> Option<(Authed, String, String, String)> {
    let mut c = connect(addr, token).await?;
    let created = c
        .create_session(pb::CreateSessionRequest {
            scenario: pb::Scenario::FlyToPoint as i32,
            num_worlds: worlds,
            seed,
            ..Default::default()
        })
        .await
        .ok()?
        .into_inner();
    let agent = c
        .join_session(pb::JoinSessionRequest {
            session_id: created.session_id.clone(),
            role: pb::Role::Evader as i32,
            credential: created.owner_token.clone(),
        })
        .await
        .ok()?
        .into_inner()
        .agent_id;
    c.reset(pb::ResetRequest {
        session_id: created.session_id.clone(),
        agent_id: agent.clone(),
        ..Default::default()
    })
    .await
    .ok()?;
    Some((c, created.session_id, agent, created.owner_token))
}

/// What the honest clients saw in one phase.
#[derive(Debug)]
struct Phase {
    calls: u64,
    errors: u64,
    p50_us: u64,
    p99_us: u64,
    max_us: u64,
}

async fn honest_phase(addr: SocketAddr, length: Duration, seed: u64) -> Phase {
    let hist = Arc::new(Mutex::new(Histogram::<u64>::new(3).unwrap()));
    let errors = Arc::new(AtomicU64::new(0));
    let mut tasks = Vec::new();
    for k in 0..HONEST_CLIENTS {
        let (hist, errors) = (Arc::clone(&hist), Arc::clone(&errors));
        tasks.push(tokio::spawn(async move {
            let Some((mut c, s, a, owner)) =
                ready(addr, HONEST_TOKEN, HONEST_WORLDS, seed + k as u64).await
            else {
                errors.fetch_add(1, Ordering::Relaxed);
                return;
            };
            let actions = pack(&vec![0.6; HONEST_WORLDS as usize * 2]);
            let end = Instant::now() + length;
            let mut local = Histogram::<u64>::new(3).unwrap();
            while Instant::now() < end {
                let t0 = Instant::now();
                let r = c
                    .step(pb::StepRequest {
                        session_id: s.clone(),
                        agent_id: a.clone(),
                        actions: actions.clone(),
                        shared_results: false,
                    })
                    .await;
                if r.is_err() {
                    errors.fetch_add(1, Ordering::Relaxed);
                    eprintln!("honest step failed: {r:?}");
                }
                local.record(t0.elapsed().as_micros() as u64).unwrap();
                // About 200 steps/s per client: latency, not saturation, is measured.
                tokio::time::sleep(Duration::from_millis(5)).await;
            }
            let _ = c
                .close_session(pb::CloseSessionRequest {
                    session_id: s,
                    owner_token: owner,
                })
                .await;
            hist.lock().unwrap().add(&local).unwrap();
        }));
    }
    for t in tasks {
        let _ = t.await;
    }
    let h = hist.lock().unwrap();
    Phase {
        calls: h.len(),
        errors: errors.load(Ordering::Relaxed),
        p50_us: h.value_at_quantile(0.5),
        p99_us: h.value_at_quantile(0.99),
        max_us: h.max(),
    }
}

fn frame(msg: &impl Message) -> Bytes {
    let body = msg.encode_to_vec();
    let mut b = BytesMut::with_capacity(body.len() + 5);
    b.put_u8(0);
    b.put_u32(body.len() as u32);
    b.put_slice(&body);
    b.freeze()
}

/// One zero-window connection: sends `requests` on it and never reads;
/// returns when the server closes it (or at `end`).
async fn unread_connection(
    addr: SocketAddr,
    requests: Vec<(&'static str, Bytes, bool)>,
    end: Instant,
) {
    let Ok(tcp) = tokio::net::TcpStream::connect(addr).await else {
        return;
    };
    let Ok((send, conn)) = h2::client::Builder::new()
        .initial_window_size(0)
        .handshake::<_, Bytes>(tcp)
        .await
    else {
        return;
    };
    let conn = tokio::spawn(conn);
    let mut held = Vec::new();
    for (path, body, end_stream) in requests {
        let Ok(mut s) = send.clone().ready().await else {
            break;
        };
        let req = http::Request::post(format!("http://localhost{path}"))
            .header("content-type", "application/grpc")
            .header("te", "trailers")
            .header("authorization", format!("Bearer {HOSTILE_TOKEN}"))
            .body(())
            .unwrap();
        let Ok((resp, mut tx)) = s.send_request(req, false) else {
            break;
        };
        let _ = tx.send_data(body, end_stream);
        held.push((resp, tx));
    }
    let _ = tokio::time::timeout(end.saturating_duration_since(Instant::now()), conn).await;
}

async fn hostile(addr: SocketAddr, viewer: SocketAddr, end: Instant, stats: Arc<AtomicU64>) {
    let mut tasks = Vec::new();
    crowd::hostile(addr, viewer, end, &mut tasks);
    // A big session of the hostile tenant to reset and stream on.
    let big = ready(addr, HOSTILE_TOKEN, 4096, 99).await;
    let (big_s, big_a) = big
        .as_ref()
        .map(|(_, s, a, _)| (s.clone(), a.clone()))
        .unwrap_or_default();
    // Zero-window readers, 8 at a time, reconnecting as the server closes them.
    for k in 0..8 {
        let (s, a, stats) = (big_s.clone(), big_a.clone(), Arc::clone(&stats));
        tasks.push(tokio::spawn(async move {
            while Instant::now() < end {
                let mut reqs = Vec::new();
                for _ in 0..4 {
                    reqs.push((
                        "/uavsim.v1.Simulator/ListSessions",
                        frame(&pb::ListSessionsRequest {
                            page_size: 1000,
                            page_token: String::new(),
                        }),
                        true,
                    ));
                }
                if k % 2 == 0 {
                    reqs.push((
                        "/uavsim.v1.Simulator/StepStream",
                        Bytes::from(
                            (0..64u64)
                                .flat_map(|id| {
                                    frame(&pb::StreamRequest {
                                        request_id: id,
                                        kind: Some(pb::stream_request::Kind::Reset(
                                            pb::ResetRequest {
                                                session_id: s.clone(),
                                                agent_id: a.clone(),
                                                ..Default::default()
                                            },
                                        )),
                                    })
                                    .to_vec()
                                })
                                .collect::<Vec<u8>>(),
                        ),
                        false,
                    ));
                }
                unread_connection(addr, reqs, end).await;
                stats.fetch_add(1, Ordering::Relaxed);
                tokio::time::sleep(Duration::from_millis(100)).await;
            }
        }));
    }
    // Silent TCP connections, renewed as the handshake timeout closes them.
    for _ in 0..4 {
        tasks.push(tokio::spawn(async move {
            while Instant::now() < end {
                let mut conns = Vec::new();
                for _ in 0..50 {
                    if let Ok(c) = tokio::net::TcpStream::connect(addr).await {
                        conns.push(c);
                    }
                }
                for mut c in conns {
                    let mut buf = [0u8; 64];
                    let left = end.saturating_duration_since(Instant::now());
                    let _ = tokio::time::timeout(left, async {
                        while !matches!(c.read(&mut buf).await, Ok(0) | Err(_)) {}
                    })
                    .await;
                }
            }
        }));
    }
    // Garbage bytes and impossible settings.
    tasks.push(tokio::spawn(async move {
        let Some(mut c) = connect(addr, HOSTILE_TOKEN).await else {
            return;
        };
        let mut n = 0u64;
        while Instant::now() < end {
            let mut req = pb::CreateSessionRequest {
                scenario: 1 + (n % 3) as i32,
                num_worlds: 1,
                ..Default::default()
            };
            let bad = [
                ("l_stop", "5000"),
                ("uav.mass", "1e-300"),
                ("spawn.x", r#"{"min":-1e308,"max":1e308}"#),
            ][(n % 3) as usize];
            req.settings.insert(bad.0.into(), bad.1.into());
            let _ = c.create_session(req).await;
            let ch = Channel::from_shared(format!("http://{addr}"))
                .unwrap()
                .connect()
                .await;
            if let Ok(ch) = ch {
                let mut g = tonic::client::Grpc::new(ch);
                if g.ready().await.is_ok() {
                    let junk: Vec<u8> = (0..64).map(|i| (i * 37 + n) as u8).collect();
                    let _ = g
                        .unary(
                            tonic::Request::new(junk),
                            http::uri::PathAndQuery::from_static("/uavsim.v1.Simulator/Step"),
                            RawCodec,
                        )
                        .await;
                }
            }
            n += 1;
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
    }));
    // A session hog: creates until its quota refuses, closes, repeats.
    tasks.push(tokio::spawn(async move {
        let Some(mut c) = connect(addr, HOSTILE_TOKEN).await else {
            return;
        };
        while Instant::now() < end {
            let mut mine = Vec::new();
            loop {
                let r = c
                    .create_session(pb::CreateSessionRequest {
                        scenario: pb::Scenario::FlyToPoint as i32,
                        num_worlds: 1024,
                        ..Default::default()
                    })
                    .await;
                match r {
                    Ok(r) => mine.push(r.into_inner()),
                    Err(_) => break,
                }
            }
            tokio::time::sleep(Duration::from_secs(2)).await;
            for m in mine {
                let _ = c
                    .close_session(pb::CloseSessionRequest {
                        session_id: m.session_id,
                        owner_token: m.owner_token,
                    })
                    .await;
            }
        }
    }));
    for t in tasks {
        let _ = t.await;
    }
    drop(big);
}

/// Bytes in, bytes out (the garbage client).
#[derive(Clone, Copy, Default)]
struct RawCodec;
struct RawEnc;
struct RawDec;
impl tonic::codec::Codec for RawCodec {
    type Encode = Vec<u8>;
    type Decode = Vec<u8>;
    type Encoder = RawEnc;
    type Decoder = RawDec;
    fn encoder(&mut self) -> RawEnc {
        RawEnc
    }
    fn decoder(&mut self) -> RawDec {
        RawDec
    }
}
impl tonic::codec::Encoder for RawEnc {
    type Item = Vec<u8>;
    type Error = tonic::Status;
    fn encode(
        &mut self,
        item: Vec<u8>,
        dst: &mut tonic::codec::EncodeBuf<'_>,
    ) -> Result<(), tonic::Status> {
        dst.put_slice(&item);
        Ok(())
    }
}
impl tonic::codec::Decoder for RawDec {
    type Item = Vec<u8>;
    type Error = tonic::Status;
    fn decode(
        &mut self,
        src: &mut tonic::codec::DecodeBuf<'_>,
    ) -> Result<Option<Vec<u8>>, tonic::Status> {
        use bytes::Buf;
        Ok(Some(src.copy_to_bytes(src.remaining()).to_vec()))
    }
}

fn loadavg() -> String {
    std::fs::read_to_string("/proc/loadavg")
        .map(|s| s.split_whitespace().take(3).collect::<Vec<_>>().join(" "))
        .unwrap_or_default()
}

#[tokio::main]
async fn main() {
    let a = args();
    let load = loadavg();
    let server = ServerProc::start(&a.server);
    let addr = server.addr;
    eprintln!(
        "soak: server on {addr}; baseline {:?}, hostile {:?}; load {load}",
        a.baseline, a.hostile
    );
    let base = honest_phase(addr, a.baseline, 1).await;
    let base_rss = server.peak_rss_kib.load(Ordering::Relaxed);
    eprintln!("baseline: {base:?}, peak RSS {base_rss} KiB");
    let end = Instant::now() + a.hostile;
    let reconnects = Arc::new(AtomicU64::new(0));
    let attack = tokio::spawn(hostile(addr, server.viewer, end, Arc::clone(&reconnects)));
    let greedy = crowd::greedy(addr, a.hostile.as_secs());
    if greedy.is_none() {
        eprintln!("soak: no loadgen beside this binary: no greedy tenant");
    }
    // The hostile clients get a head start to fill what they can.
    tokio::time::sleep(Duration::from_secs(5).min(a.hostile / 4)).await;
    let probes = Arc::new(crowd::Probes::default());
    let probing = tokio::spawn(crowd::probe(addr, server.viewer, end, Arc::clone(&probes)));
    let mut under = honest_phase(addr, end.saturating_duration_since(Instant::now()), 100).await;
    let _ = probing.await;
    under.errors += probes.failures();
    let _ = attack.await;
    let greedy_line = greedy
        .and_then(|g| g.wait_with_output().ok())
        .map(|o| {
            String::from_utf8_lossy(&o.stdout)
                .lines()
                .filter(|l| l.starts_with("steps:") || l.starts_with("latency"))
                .collect::<Vec<_>>()
                .join("; ")
        })
        .unwrap_or_else(|| "not run".into());
    eprintln!("probes: {}; greedy tenant: {greedy_line}", probes.line());
    let peak = server.peak_rss_kib.load(Ordering::Relaxed);
    let ratio = under.p99_us as f64 / base.p99_us.max(1) as f64;
    eprintln!("under attack: {under:?}, peak RSS {peak} KiB, p99 ratio {ratio:.2}");
    let json = format!(
        "{{\n  \"load_average_at_start\": \"{load}\",\n  \"honest_clients\": {HONEST_CLIENTS},\n  \"honest_worlds\": {HONEST_WORLDS},\n  \"baseline\": {{\"seconds\": {}, \"calls\": {}, \"errors\": {}, \"p50_us\": {}, \"p99_us\": {}, \"max_us\": {}, \"peak_rss_kib\": {base_rss}}},\n  \"hostile\": {{\"seconds\": {}, \"calls\": {}, \"errors\": {}, \"p50_us\": {}, \"p99_us\": {}, \"max_us\": {}, \"peak_rss_kib\": {peak}, \"zero_window_connections_closed\": {}}},\n  \"probes\": \"{}\",\n  \"greedy_tenant\": \"{greedy_line}\",\n  \"p99_ratio\": {ratio:.3}\n}}\n",
        a.baseline.as_secs(), base.calls, base.errors, base.p50_us, base.p99_us, base.max_us,
        a.hostile.as_secs(), under.calls, under.errors, under.p50_us, under.p99_us, under.max_us,
        reconnects.load(Ordering::Relaxed), probes.line(),
    );
    let md = format!(
        "# Soak: honest clients beside hostile ones\n\n`target/release/examples/soak --baseline-s {} --hostile-s {}` (load average at start: {load}).\n\n| phase | seconds | honest calls | errors | p50 us | p99 us | max us | server peak RSS |\n| --- | --- | --- | --- | --- | --- | --- | --- |\n| honest only | {} | {} | {} | {} | {} | {} | {} MiB |\n| beside hostile clients | {} | {} | {} | {} | {} | {} | {} MiB |\n\np99 ratio (hostile / baseline): {ratio:.2}. Zero-window connections opened and closed by the server: {}. Honest probes (counted in the errors above): {}. Greedy tenant: {greedy_line}.\n",
        a.baseline.as_secs(), a.hostile.as_secs(),
        a.baseline.as_secs(), base.calls, base.errors, base.p50_us, base.p99_us, base.max_us, base_rss / 1024,
        a.hostile.as_secs(), under.calls, under.errors, under.p50_us, under.p99_us, under.max_us, peak / 1024,
        reconnects.load(Ordering::Relaxed), probes.line(),
    );
    println!("{md}");
    if let Some(dir) = std::path::Path::new(&a.out).parent() {
        let _ = std::fs::create_dir_all(dir);
    }
    std::fs::write(format!("{}.json", a.out), json).unwrap();
    std::fs::write(format!("{}.md", a.out), md).unwrap();
}
