//! The step doorbell: Steps for a client on the server's own host, without
//! HTTP/2.
//!
//! A 1-world Step over gRPC spends most of its 150-250 us in HTTP/2 framing
//! and the hand-offs between the connection's tasks; a Unix-socket round trip
//! takes tens. An agent with a shared step-results region ([`crate::shared`])
//! connects to the address its `ShareStepResultsResponse.doorbell` names,
//! says who it is (with the region's token), then sends each step's actions
//! as one frame. The server runs it as a Step RPC with `shared_results`
//! (the same checks, errors and metrics: [`SimulatorService::step_inner`])
//! and answers with the tick; the arrays are in the region. The frames are
//! documented beside that proto field.
//!
//! Only processes of the server's own user (or root) may connect, the same
//! people who can open the region through `/proc`. A connection owes its
//! hello within [`HELLO_TIMEOUT`] and shares [`PENDING_MAX`] places with
//! the others that owe theirs (a new one closes the longest-waiting); a
//! hello'd socket takes one of [`MAX_CONNECTIONS`] slots and one of its
//! agent's [`DoorbellLimits::sockets_per_agent`], is closed after
//! [`DoorbellLimits::idle_timeout`] without a frame, and when its agent
//! leaves, disconnects or its session closes. Refusals are counted and
//! logged once per interval ([`crate::log_every`]).

mod slots;

use std::sync::Arc;
use std::time::Duration;

use bytes::Bytes;
use futures_util::FutureExt;
use prometheus_client::metrics::counter::Counter;
use tokio::io::{AsyncBufReadExt, AsyncRead, AsyncReadExt, AsyncWrite, AsyncWriteExt, BufReader};
use tokio::net::{UnixListener, UnixStream};
use tokio_util::sync::CancellationToken;
use uavsim_proto::v1 as pb;

use crate::error::{Error, Reason, Result};
use crate::log_every::LogEvery;
use crate::registry::Registry;
use crate::service::SimulatorService;

/// What a hello frame starts with.
pub const MAGIC: &[u8; 8] = b"UAVSIMD1";
/// The frame kind of a step.
pub const KIND_STEP: u8 = 1;
/// Hello'd doorbell sockets open at most; a hello beyond it is refused.
pub const MAX_CONNECTIONS: usize = 2 * crate::shared::MAX_REGIONS;
/// Connections owing their hello at most; a new one beyond it closes the
/// longest-waiting (an honest client says hello as it connects).
pub const PENDING_MAX: usize = 64;
/// A connection must say hello within this long (or the idle timeout, if shorter).
pub const HELLO_TIMEOUT: Duration = Duration::from_secs(5);
/// Longest id a hello may carry.
const MAX_ID_BYTES: usize = 1024;

/// The limits a doorbell serves under.
#[derive(Clone, Copy, Debug)]
pub struct DoorbellLimits {
    /// Largest actions frame, as `max_message_bytes` for a Step RPC.
    pub max_message_bytes: usize,
    /// Longest time one step may take (the server's request timeout).
    pub request_timeout: Duration,
    /// An answer left unread this long closes its socket (the server's
    /// reader timeout), so that a client sending frames without reading
    /// cannot hold a task forever.
    pub reader_timeout: Duration,
    /// A socket that sends no frame this long is closed.
    pub idle_timeout: Duration,
    /// Hello'd sockets one agent holds at most.
    pub sockets_per_agent: usize,
}

/// Binds a fresh Linux abstract Unix socket; returns it and its address as
/// the protocol names it (`@name`).
#[cfg(target_os = "linux")]
pub fn bind() -> std::io::Result<(UnixListener, String)> {
    use std::os::linux::net::SocketAddrExt;
    let name = crate::ids::new_secret(&format!("uavsim-doorbell-{}-", std::process::id()));
    let addr = std::os::unix::net::SocketAddr::from_abstract_name(name.as_bytes())?;
    let std_listener = std::os::unix::net::UnixListener::bind_addr(&addr)?;
    std_listener.set_nonblocking(true)?;
    Ok((UnixListener::from_std(std_listener)?, format!("@{name}")))
}

/// No doorbell off Linux: its region cannot be shared there either.
#[cfg(not(target_os = "linux"))]
pub fn bind() -> std::io::Result<(UnixListener, String)> {
    Err(std::io::Error::new(
        std::io::ErrorKind::Unsupported,
        "the step doorbell needs Linux",
    ))
}

/// Refusals the doorbell logs, each at most once per interval.
struct Logs {
    accept: LogEvery,
    stranger: LogEvery,
    evicted: LogEvery,
    hello: LogEvery,
}

/// Accepts doorbell connections until `shutdown`, each served on its own
/// task; `refused` counts the connections turned away or closed for a cap.
pub async fn serve(
    listener: UnixListener,
    svc: SimulatorService,
    registry: Arc<Registry>,
    limits: DoorbellLimits,
    refused: Counter,
    shutdown: CancellationToken,
) {
    let slots = slots::Slots::new(PENDING_MAX, MAX_CONNECTIONS, limits.sockets_per_agent);
    let logs = Arc::new(Logs {
        accept: LogEvery::new("doorbell accept failed"),
        stranger: LogEvery::new("doorbell: turned a process of another user away"),
        evicted: LogEvery::new("doorbell: closed a connection that owed its hello"),
        hello: LogEvery::new("doorbell: refused a hello"),
    });
    let own_uid = own_uid();
    loop {
        let stream = tokio::select! {
            _ = shutdown.cancelled() => return,
            r = listener.accept() => match r {
                Ok((stream, _)) => stream,
                Err(e) => {
                    logs.accept.hit(&e);
                    tokio::time::sleep(Duration::from_millis(50)).await;
                    continue;
                }
            },
        };
        // Strangers are turned away before they take any place.
        let allowed = stream
            .peer_cred()
            .is_ok_and(|c| c.uid() == own_uid || c.uid() == 0);
        if !allowed {
            refused.inc();
            logs.stranger.hit("it may not step this user's sessions");
            continue;
        }
        let (pending, evicted) = slots.pending(has_bytes(&stream));
        if evicted {
            refused.inc();
            logs.evicted.hit(format_args!(
                "{PENDING_MAX} connections owe their hello; the longest-waiting made room"
            ));
        }
        let conn = Connection {
            svc: svc.clone(),
            registry: Arc::clone(&registry),
            limits,
            slots: Arc::clone(&slots),
            logs: Arc::clone(&logs),
            refused: refused.clone(),
        };
        let shutdown = shutdown.clone();
        tokio::spawn(conn.run(stream, pending, shutdown));
        // Lets the new connection read its first bytes (and so count as
        // speaking) before a burst of later connects looks for a victim.
        tokio::task::yield_now().await;
    }
}

/// True when `stream` has bytes waiting (its client spoke as it connected,
/// as an honest one sends its hello); looked at without reading them.
fn has_bytes(stream: &UnixStream) -> bool {
    #[cfg(target_os = "linux")]
    {
        use rustix::net::{recv, RecvFlags};
        let mut byte = [0u8; 1];
        recv(stream, &mut byte, RecvFlags::PEEK | RecvFlags::DONTWAIT).is_ok_and(|(n, _)| n > 0)
    }
    #[cfg(not(target_os = "linux"))]
    {
        let _ = stream;
        false
    }
}

fn own_uid() -> u32 {
    #[cfg(target_os = "linux")]
    {
        rustix::process::geteuid().as_raw()
    }
    #[cfg(not(target_os = "linux"))]
    {
        u32::MAX
    }
}

/// One client's doorbell connection.
struct Connection {
    svc: SimulatorService,
    registry: Arc<Registry>,
    limits: DoorbellLimits,
    slots: Arc<slots::Slots>,
    logs: Arc<Logs>,
    refused: Counter,
}

/// What a step frame turned out to be.
enum Frame {
    /// A step's actions and its timeout.
    Step(Bytes, Duration),
    /// A frame read whole but refused (the socket stays open).
    Refused(Error),
    /// The client went away.
    End,
}

/// The agent a hello bound the connection to.
struct Bound {
    session_id: String,
    agent_id: String,
    /// Bytes of one step's actions in its session.
    action_bytes: usize,
    /// Fired when the agent leaves, disconnects or its session closes.
    left: CancellationToken,
}

impl Connection {
    async fn run(
        self,
        stream: UnixStream,
        pending: slots::PendingSlot,
        shutdown: CancellationToken,
    ) {
        let (rd, mut wr) = stream.into_split();
        let mut rd = BufReader::with_capacity(64 * 1024, rd);
        let hello_within = HELLO_TIMEOUT.min(self.limits.idle_timeout);
        let hello = tokio::select! {
            _ = shutdown.cancelled() => return,
            _ = pending.evicted.cancelled() => return,
            r = tokio::time::timeout(hello_within, async {
                // Its first bytes make it evicted last (see `slots`).
                if rd.fill_buf().await.is_ok_and(|b| !b.is_empty()) {
                    pending.spoke();
                }
                self.hello(&mut rd).await
            }) => r,
        };
        let bound = match hello {
            Ok(Ok(Some(b))) => b,
            Ok(Ok(None)) | Err(_) => return,
            Ok(Err(e)) => {
                let _ = write_answer(&mut wr, &Err(e), self.limits.reader_timeout).await;
                return;
            }
        };
        drop(pending);
        let _slot = match self.slots.bind(&bound.session_id, &bound.agent_id) {
            Ok(s) => s,
            Err(e) => {
                self.refused.inc();
                self.logs.hello.hit(e.message());
                let _ = write_answer(&mut wr, &Err(e), self.limits.reader_timeout).await;
                return;
            }
        };
        if write_answer(&mut wr, &Ok(0), self.limits.reader_timeout)
            .await
            .is_err()
        {
            return;
        }
        loop {
            let frame = tokio::select! {
                _ = shutdown.cancelled() => return,
                _ = bound.left.cancelled() => return,
                r = tokio::time::timeout(
                    self.limits.idle_timeout,
                    self.read_step(&mut rd, bound.action_bytes),
                ) => match r {
                    Ok(r) => r,
                    Err(_) => return,
                },
            };
            let (answer, keep_open) = match frame {
                Ok(Frame::End) => return,
                Ok(Frame::Step(actions, timeout)) => {
                    (self.step(&bound, actions, timeout).await, true)
                }
                Ok(Frame::Refused(e)) => (Err(e), true),
                Err(e) => (Err(e), false),
            };
            if write_answer(&mut wr, &answer, self.limits.reader_timeout)
                .await
                .is_err()
                || !keep_open
            {
                return;
            }
        }
    }

    /// Reads and checks the hello; `None` when the client went away.
    async fn hello(&self, rd: &mut (impl AsyncRead + Unpin)) -> Result<Option<Bound>> {
        let mut head = [0u8; 16];
        if rd.read_exact(&mut head).await.is_err() {
            return Ok(None);
        }
        if &head[..8] != MAGIC {
            return Err(Error::invalid(
                "hello",
                "a doorbell connection starts with \"UAVSIMD1\"",
            ));
        }
        let token = u64::from_le_bytes(head[8..].try_into().expect("8 bytes"));
        let (Some(session_id), Some(agent_id)) = (read_id(rd).await?, read_id(rd).await?) else {
            return Ok(None);
        };
        let session = self.registry.get(&session_id)?;
        session.check_agent(&agent_id)?;
        if !session.shared().has_token(&agent_id, token) {
            return Err(Error::refused(
                Reason::NotShared,
                "the doorbell needs this agent's current ShareStepResults token",
            ));
        }
        // The agent may have left since the check: then it is as unknown.
        let Some(left) = session.agent_left(&agent_id) else {
            return session.check_agent(&agent_id).map(|()| None);
        };
        Ok(Some(Bound {
            action_bytes: session.num_worlds() * session.action_size() * 8,
            session_id,
            agent_id,
            left,
        }))
    }

    /// Reads one step frame. A frame longer than the session's actions is
    /// read past without a buffer and refused; an unreadable one (unknown
    /// kind, over the message limit) is an error that closes the socket.
    async fn read_step(
        &self,
        rd: &mut (impl AsyncRead + Unpin),
        action_bytes: usize,
    ) -> Result<Frame> {
        let mut head = [0u8; 9];
        if rd.read_exact(&mut head).await.is_err() {
            return Ok(Frame::End);
        }
        if head[0] != KIND_STEP {
            return Err(Error::invalid(
                "kind",
                format!("unknown doorbell frame kind {}", head[0]),
            ));
        }
        let timeout_ms = u32::from_le_bytes(head[1..5].try_into().expect("4 bytes"));
        let len = u32::from_le_bytes(head[5..9].try_into().expect("4 bytes")) as usize;
        if len > self.limits.max_message_bytes {
            return Err(Error::refused(
                Reason::ServerLimit,
                format!(
                    "a {len}-byte step frame is over the {}-byte limit",
                    self.limits.max_message_bytes
                ),
            ));
        }
        if len > action_bytes {
            let skipped =
                tokio::io::copy(&mut (&mut *rd).take(len as u64), &mut tokio::io::sink()).await;
            if skipped.ok() != Some(len as u64) {
                return Ok(Frame::End);
            }
            return Ok(Frame::Refused(Error::refused(
                Reason::InvalidAction,
                format!("{len} bytes of actions; the session takes {action_bytes}"),
            )));
        }
        let mut actions = vec![0u8; len];
        if rd.read_exact(&mut actions).await.is_err() {
            return Ok(Frame::End);
        }
        let timeout = match timeout_ms {
            0 => self.limits.request_timeout,
            ms => Duration::from_millis(ms.into()).min(self.limits.request_timeout),
        };
        Ok(Frame::Step(Bytes::from(actions), timeout))
    }

    /// Runs one step as a Step RPC with `shared_results`; returns its tick.
    async fn step(&self, bound: &Bound, actions: Bytes, timeout: Duration) -> Result<u64> {
        let req = pb::StepRequest {
            session_id: bound.session_id.clone(),
            agent_id: bound.agent_id.clone(),
            actions,
            shared_results: true,
        };
        // A panic becomes INTERNAL, as the admission layer makes it for an RPC.
        let step = std::panic::AssertUnwindSafe(self.svc.step_inner(req, None)).catch_unwind();
        match tokio::time::timeout(timeout, step).await {
            Ok(Ok(r)) => r.map(|(reply, _)| reply.tick),
            Ok(Err(_)) => Err(Error::refused(Reason::Internal, "the step panicked")),
            Err(_) => Err(Error::refused(
                Reason::CallDeadline,
                format!("the step took longer than its {timeout:?}"),
            )),
        }
    }
}

/// Reads a `u16 n + bytes` id; `None` when the client went away.
async fn read_id(rd: &mut (impl AsyncRead + Unpin)) -> Result<Option<String>> {
    let mut n = [0u8; 2];
    if rd.read_exact(&mut n).await.is_err() {
        return Ok(None);
    }
    let n = u16::from_le_bytes(n) as usize;
    if n > MAX_ID_BYTES {
        return Err(Error::invalid("hello", format!("an id of {n} bytes")));
    }
    let mut id = vec![0u8; n];
    if rd.read_exact(&mut id).await.is_err() {
        return Ok(None);
    }
    String::from_utf8(id)
        .map(Some)
        .map_err(|_| Error::invalid("hello", "ids are UTF-8"))
}

/// Writes an answer frame: status 0 and the tick, or the error; an error
/// when the client has not taken it within `within`.
async fn write_answer(
    wr: &mut (impl AsyncWrite + Unpin),
    answer: &Result<u64>,
    within: Duration,
) -> std::io::Result<()> {
    let mut out = Vec::with_capacity(16);
    match answer {
        Ok(tick) => {
            out.push(0);
            out.extend_from_slice(&tick.to_le_bytes());
        }
        Err(e) => {
            let (reason, message) = (e.reason().as_str(), e.message());
            out.push(e.code() as i32 as u8);
            out.extend_from_slice(&(reason.len() as u16).to_le_bytes());
            out.extend_from_slice(reason.as_bytes());
            out.extend_from_slice(&(message.len() as u32).to_le_bytes());
            out.extend_from_slice(message.as_bytes());
        }
    }
    match tokio::time::timeout(within, wr.write_all(&out)).await {
        Ok(r) => r,
        Err(_) => Err(std::io::ErrorKind::TimedOut.into()),
    }
}
