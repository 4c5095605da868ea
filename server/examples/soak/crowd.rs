//! The soak's clients that share a server unfairly, each cheap or legal, and
//! the honest probes that check what they would have taken from others:
//!
//! - a cost bomb: two 3-D sessions of 32 worlds at 1,000 substeps and an
//!   action repeat of 100, stepped in a loop;
//! - half-sent HTTP requests to the viewer, renewed as the server closes them;
//! - idle doorbell sockets that never say hello, renewed as they close;
//! - a region hog: shares results on every agent it can, then disconnects;
//! - unread viewer event streams, as many as it can open;
//! - a greedy tenant: 500 StepStream sessions of depth 16 (a `loadgen`
//!   process of the `greedy` tenant, when that binary is built).
//!
//! The probes, beside the honest unary clients: an agent stepping through
//! the doorbell, a share of step results and a viewer event stream, each
//! renewed every 2 s. Every failure of a probe counts as an honest error.

use std::net::SocketAddr;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::TcpStream;
use uavsim_client::{Client, ClientOptions, Role, Scenario, SessionConfig};
use uavsim_proto::v1 as pb;

use crate::{connect, pack, ready, HONEST_TOKEN, HOSTILE_TOKEN};

/// The greedy tenant's token (its own tenant: 500 sessions exceed the
/// hostile tenant's session quota).
pub const GREEDY_TOKEN: &str = "soak-greedy-token";

/// Sockets the doorbell parker holds at once.
const PARKED_DOORBELLS: usize = 600;
/// Half-sent requests the viewer gets at once.
const HALF_SENT: usize = 1000;
/// Event streams the stream hog asks for at once.
const UNREAD_STREAMS: usize = 150;

/// A client of the Rust crate for `token`.
async fn typed(addr: SocketAddr, token: &str) -> Option<Client> {
    let opts = ClientOptions {
        bearer_token: Some(token.to_string()),
        ..ClientOptions::default()
    };
    Client::connect_with(addr.to_string(), opts).await.ok()
}

/// Starts every client of this module; they stop at `end`.
pub fn hostile(
    addr: SocketAddr,
    viewer: SocketAddr,
    end: Instant,
    tasks: &mut Vec<tokio::task::JoinHandle<()>>,
) {
    tasks.push(tokio::spawn(cost_bomb(addr, end)));
    tasks.push(tokio::spawn(half_sent(viewer, end)));
    tasks.push(tokio::spawn(park_doorbells(addr, end)));
    tasks.push(tokio::spawn(region_hog(addr, end)));
    tasks.push(tokio::spawn(unread_streams(addr, viewer, end)));
}

async fn cost_bomb(addr: SocketAddr, end: Instant) {
    let bombs = (0..2).map(|k| async move {
        let Some(mut c) = connect(addr, HOSTILE_TOKEN).await else {
            return;
        };
        let mut req = pb::CreateSessionRequest {
            scenario: pb::Scenario::FlyToPoint as i32,
            num_worlds: 32,
            seed: 500 + k,
            dimensions: 3,
            action_repeat: 100,
            ..Default::default()
        };
        req.settings.insert("substeps".into(), "1000".into());
        let Ok(created) = c.create_session(req).await.map(|r| r.into_inner()) else {
            return;
        };
        let Ok(agent) = c
            .join_session(pb::JoinSessionRequest {
                session_id: created.session_id.clone(),
                role: pb::Role::Evader as i32,
                credential: created.owner_token.clone(),
            })
            .await
            .map(|r| r.into_inner().agent_id)
        else {
            return;
        };
        let _ = c
            .reset(pb::ResetRequest {
                session_id: created.session_id.clone(),
                agent_id: agent.clone(),
                ..Default::default()
            })
            .await;
        let actions = pack(&vec![0.5; 32 * 4]);
        while Instant::now() < end {
            let _ = c
                .step(pb::StepRequest {
                    session_id: created.session_id.clone(),
                    agent_id: agent.clone(),
                    actions: actions.clone(),
                    shared_results: false,
                })
                .await;
        }
    });
    futures_join(bombs).await;
}

/// Runs every future of `it` to its end.
async fn futures_join<F: std::future::Future<Output = ()> + Send + 'static>(
    it: impl IntoIterator<Item = F>,
) {
    let handles: Vec<_> = it.into_iter().map(tokio::spawn).collect();
    for h in handles {
        let _ = h.await;
    }
}

/// Holds `HALF_SENT` connections that each send part of a request head.
async fn half_sent(viewer: SocketAddr, end: Instant) {
    let one = move || async move {
        while Instant::now() < end {
            let Ok(mut c) = TcpStream::connect(viewer).await else {
                tokio::time::sleep(Duration::from_millis(50)).await;
                continue;
            };
            let _ = c
                .write_all(b"GET /api/sessions HTTP/1.1\r\nHost: soak\r\nX-Pad: ")
                .await;
            let mut buf = [0u8; 256];
            let left = end.saturating_duration_since(Instant::now());
            let _ = tokio::time::timeout(left, async {
                while !matches!(c.read(&mut buf).await, Ok(0) | Err(_)) {}
            })
            .await;
        }
    };
    futures_join((0..HALF_SENT).map(|_| one())).await;
}

/// The doorbell's address, from a share of a hostile session's results.
async fn doorbell_address(addr: SocketAddr) -> Option<String> {
    let (mut c, s, a, _) = ready(addr, HOSTILE_TOKEN, 1, 77).await?;
    let r = c
        .share_step_results(pb::ShareStepResultsRequest {
            session_id: s,
            agent_id: a,
        })
        .await
        .ok()?
        .into_inner();
    Some(r.doorbell).filter(|d| !d.is_empty())
}

/// Holds `PARKED_DOORBELLS` doorbell sockets that never say hello.
async fn park_doorbells(addr: SocketAddr, end: Instant) {
    let Some(name) = doorbell_address(addr).await else {
        eprintln!("soak: no doorbell to park sockets on");
        return;
    };
    let name: Arc<str> = name.trim_start_matches('@').into();
    let one = move |name: Arc<str>| async move {
        while Instant::now() < end {
            let Some(mut s) = connect_abstract(&name) else {
                tokio::time::sleep(Duration::from_millis(50)).await;
                continue;
            };
            let mut buf = [0u8; 64];
            let left = end.saturating_duration_since(Instant::now());
            let _ = tokio::time::timeout(left, async {
                while !matches!(s.read(&mut buf).await, Ok(0) | Err(_)) {}
            })
            .await;
        }
    };
    futures_join((0..PARKED_DOORBELLS).map(|_| one(Arc::clone(&name)))).await;
}

fn connect_abstract(name: &str) -> Option<tokio::net::UnixStream> {
    use std::os::linux::net::SocketAddrExt;
    let addr = std::os::unix::net::SocketAddr::from_abstract_name(name.as_bytes()).ok()?;
    let s = std::os::unix::net::UnixStream::connect_addr(&addr).ok()?;
    s.set_nonblocking(true).ok()?;
    tokio::net::UnixStream::from_std(s).ok()
}

/// Shares results on as many agents as its tenant may, then vanishes.
async fn region_hog(addr: SocketAddr, end: Instant) {
    while Instant::now() < end {
        let Some(client) = typed(addr, HOSTILE_TOKEN).await else {
            tokio::time::sleep(Duration::from_secs(1)).await;
            continue;
        };
        let mut held = Vec::new();
        for k in 0..40u64 {
            let cfg = SessionConfig::new(Scenario::FlyToPoint).seed(k);
            let Ok(session) = client.create_session(cfg).await else {
                break;
            };
            let Ok(agent) = session.join(Role::Evader).await else {
                break;
            };
            let _ = agent.reset(None, None).await;
            let share = pb::ShareStepResultsRequest {
                session_id: agent.session_id().to_string(),
                agent_id: agent.agent_id().to_string(),
            };
            if client.raw().share_step_results(share).await.is_err() {
                break;
            }
            held.push((session, agent));
        }
        tokio::time::sleep(Duration::from_millis(500)).await;
        // The connection goes with them: no leave, no close.
        drop(held);
        drop(client);
        tokio::time::sleep(Duration::from_millis(500)).await;
    }
}

/// An event stream of `session` for `token`: the answer's status code and
/// the connection (left unread by the hog, dropped by the probe), or what
/// went wrong.
async fn event_stream(
    viewer: SocketAddr,
    session: &str,
    token: &str,
) -> Result<(u16, TcpStream), String> {
    let t0 = Instant::now();
    let mut c = TcpStream::connect(viewer)
        .await
        .map_err(|e| format!("connect: {e}"))?;
    let head = format!(
        "GET /api/sessions/{session}/frames HTTP/1.1\r\nHost: soak\r\nAuthorization: Bearer {token}\r\nAccept: text/event-stream\r\n\r\n"
    );
    c.write_all(head.as_bytes())
        .await
        .map_err(|e| format!("write: {e}"))?;
    let mut buf = [0u8; 12];
    match tokio::time::timeout(Duration::from_secs(5), c.read_exact(&mut buf)).await {
        Err(_) => return Err("no answer within 5 s".into()),
        Ok(Err(e)) => return Err(format!("read after {:?}: {e}", t0.elapsed())),
        Ok(Ok(_)) => {}
    }
    let code = std::str::from_utf8(&buf[9..12])
        .ok()
        .and_then(|c| c.parse().ok())
        .ok_or("not an HTTP status line")?;
    Ok((code, c))
}

/// Opens `UNREAD_STREAMS` event streams of its own session and never reads.
async fn unread_streams(addr: SocketAddr, viewer: SocketAddr, end: Instant) {
    let Some((_c, session, _, _)) = ready(addr, HOSTILE_TOKEN, 16, 78).await else {
        return;
    };
    while Instant::now() < end {
        let mut open = Vec::new();
        for _ in 0..UNREAD_STREAMS {
            if let Ok((200, c)) = event_stream(viewer, &session, HOSTILE_TOKEN).await {
                open.push(c);
            }
        }
        // Held until the server closes them or the phase ends.
        for c in open {
            let left = end.saturating_duration_since(Instant::now());
            let mut byte = [0u8; 1];
            let _ = tokio::time::timeout(left.min(Duration::from_secs(5)), async {
                // Peek for a close without reading the stream's frames.
                let _ = c.peek(&mut byte).await;
            })
            .await;
        }
    }
}

/// Starts the greedy tenant: `loadgen` beside the soak binary, 500 StepStream
/// sessions of depth 16 for `secs`; `None` when it is not built.
pub fn greedy(addr: SocketAddr, secs: u64) -> Option<std::process::Child> {
    let exe = std::env::current_exe().ok()?;
    let loadgen = exe.parent()?.join("loadgen");
    std::process::Command::new(loadgen)
        .args(["--address", &addr.to_string(), "--token", GREEDY_TOKEN])
        .args(["--sessions", "500", "--mode", "stream", "--depth", "16"])
        .args(["--duration", &secs.to_string()])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .ok()
}

/// What the probes saw: attempts and failures of each.
#[derive(Debug, Default)]
pub struct Probes {
    /// Doorbell steps taken, and failed.
    pub doorbell: (AtomicU64, AtomicU64),
    /// Shares of step results asked for, and refused.
    pub shares: (AtomicU64, AtomicU64),
    /// Viewer event streams asked for, and refused.
    pub streams: (AtomicU64, AtomicU64),
}

impl Probes {
    /// Failures of every probe.
    pub fn failures(&self) -> u64 {
        self.doorbell.1.load(Ordering::Relaxed)
            + self.shares.1.load(Ordering::Relaxed)
            + self.streams.1.load(Ordering::Relaxed)
    }

    /// One line of counts.
    pub fn line(&self) -> String {
        let f = |p: &(AtomicU64, AtomicU64)| {
            format!(
                "{} of {} failed",
                p.1.load(Ordering::Relaxed),
                p.0.load(Ordering::Relaxed)
            )
        };
        format!(
            "doorbell steps {}; result shares {}; viewer streams {}",
            f(&self.doorbell),
            f(&self.shares),
            f(&self.streams)
        )
    }
}

/// Runs the honest probes until `end`.
pub async fn probe(addr: SocketAddr, viewer: SocketAddr, end: Instant, p: Arc<Probes>) {
    let count = |pair: &(AtomicU64, AtomicU64), ok: bool| {
        pair.0.fetch_add(1, Ordering::Relaxed);
        if !ok {
            pair.1.fetch_add(1, Ordering::Relaxed);
        }
    };
    while Instant::now() < end {
        let round = Instant::now();
        let Some(client) = typed(addr, HONEST_TOKEN).await else {
            count(&p.shares, false);
            tokio::time::sleep(Duration::from_secs(2)).await;
            continue;
        };
        let session = client
            .create_session(SessionConfig::new(Scenario::FlyToPoint).num_worlds(4))
            .await;
        let Ok(session) = session else {
            count(&p.shares, false);
            continue;
        };
        if let Ok(agent) = session.join(Role::Evader).await {
            let _ = agent.reset(None, None).await;
            match uavsim_client::Doorbell::connect(&agent).await {
                Ok(mut bell) => {
                    count(&p.shares, true);
                    for _ in 0..50 {
                        let ok = bell.step(&[0.6; 8]).await.is_ok();
                        count(&p.doorbell, ok);
                    }
                }
                Err(e) => {
                    eprintln!("soak probe: no doorbell: {e}");
                    count(&p.shares, false);
                }
            }
        }
        let stream = event_stream(viewer, session.id(), HONEST_TOKEN).await;
        let ok = matches!(stream, Ok((200, _)));
        if !ok {
            eprintln!("soak probe: viewer stream {:?}", stream.map(|s| s.0));
        }
        count(&p.streams, ok);
        let _ = session.close().await;
        tokio::time::sleep(Duration::from_secs(2).saturating_sub(round.elapsed())).await;
    }
}
