//! [`Doorbell`]: stepping an agent of a server on this host without gRPC.
//!
//! The server writes the step's arrays into a sealed memory region of this
//! agent's (`ShareStepResults`, opened read-only through `/proc`) and takes
//! each step's actions on a Unix socket, its step doorbell, answering with
//! the tick: no HTTP/2 round trip, no reply to decode from protobuf. The
//! frames are those of `ShareStepResultsResponse.doorbell` in the proto.
//! A step is checked and refused exactly as a Step RPC is.

use std::collections::HashMap;
use std::fs::File;
use std::os::linux::net::SocketAddrExt;
use std::os::unix::fs::FileExt;

use bytes::Bytes;
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::UnixStream;
use tonic::Code;
use tonic_types::{ErrorDetails, StatusExt};
use uavsim_proto::v1 as pb;

use crate::error::{Error, Result, REASON_DOMAIN};
use crate::output::StepOutput;
use crate::session::Agent;

/// Arrays of a step reply in the region, in field order.
const ARRAYS: usize = 10;
/// Bytes before the arrays: token, tick, (offset, length) per array.
const HEADER: usize = 16 + 16 * ARRAYS;

/// An agent's same-host stepping: its region and its doorbell socket.
/// One step at a time (`&mut self`); resets and streams stay on the
/// agent's gRPC connection.
#[derive(Debug)]
pub struct Doorbell {
    agent: Agent,
    region: File,
    size: usize,
    sock: UnixStream,
    frame: Vec<u8>,
    read: Vec<u8>,
}

fn unavailable(what: impl std::fmt::Display) -> Error {
    Error::from(tonic::Status::unavailable(format!("step doorbell: {what}")))
}

impl Doorbell {
    /// Asks the server for `agent`'s region, opens it and says hello on the
    /// doorbell. UNAVAILABLE when the server is not reachable that way
    /// (another host, PID or network namespace, a server without one).
    pub async fn connect(agent: &Agent) -> Result<Doorbell> {
        let share = agent
            .client()
            .raw()
            .share_step_results(pb::ShareStepResultsRequest {
                session_id: agent.session_id().to_string(),
                agent_id: agent.agent_id().to_string(),
            })
            .await?
            .into_inner();
        let region =
            File::open(&share.path).map_err(|e| unavailable(format!("{}: {e}", share.path)))?;
        let size = share.size as usize;
        let mut token = [0u8; 8];
        region
            .read_exact_at(&mut token, 0)
            .map_err(|e| unavailable(format!("reading the region: {e}")))?;
        if u64::from_le_bytes(token) != share.token || size < HEADER {
            return Err(unavailable("the region is not this server's (token)"));
        }
        let name = share.doorbell.strip_prefix('@').ok_or_else(|| {
            unavailable(format!(
                "no abstract doorbell address: {:?}",
                share.doorbell
            ))
        })?;
        let addr = std::os::unix::net::SocketAddr::from_abstract_name(name)
            .map_err(|e| unavailable(format!("address: {e}")))?;
        let std_sock = std::os::unix::net::UnixStream::connect_addr(&addr)
            .and_then(|s| s.set_nonblocking(true).map(|()| s))
            .map_err(|e| unavailable(format!("connect: {e}")))?;
        let sock = UnixStream::from_std(std_sock).map_err(unavailable)?;
        let mut bell = Doorbell {
            agent: agent.clone(),
            region,
            size,
            sock,
            frame: Vec::new(),
            read: vec![0; size],
        };
        let mut hello = b"UAVSIMD1".to_vec();
        hello.extend_from_slice(&share.token.to_le_bytes());
        for id in [agent.session_id(), agent.agent_id()] {
            hello.extend_from_slice(&(id.len() as u16).to_le_bytes());
            hello.extend_from_slice(id.as_bytes());
        }
        bell.exchange(&hello).await?;
        Ok(bell)
    }

    /// The agent this doorbell steps.
    pub fn agent(&self) -> &Agent {
        &self.agent
    }

    /// Steps all N worlds with `actions` (N x 2, row-major), as
    /// [`Agent::step`] does over gRPC.
    pub async fn step(&mut self, actions: &[f64]) -> Result<StepOutput> {
        let mut frame = std::mem::take(&mut self.frame);
        frame.clear();
        frame.push(1);
        frame.extend_from_slice(&0u32.to_le_bytes());
        frame.extend_from_slice(&((actions.len() * 8) as u32).to_le_bytes());
        for a in actions {
            frame.extend_from_slice(&a.to_le_bytes());
        }
        let answer = self.exchange(&frame).await;
        self.frame = frame;
        let tick = answer?;
        let reply = self.results(tick)?;
        StepOutput::decode(
            reply,
            self.agent.num_worlds(),
            self.agent.observation_size(),
        )
    }

    /// The region's arrays of the step that completed `tick`, as a reply.
    fn results(&mut self, tick: u64) -> Result<pb::StepResponse> {
        self.region
            .read_exact_at(&mut self.read, 0)
            .map_err(|e| unavailable(format!("reading the region: {e}")))?;
        let r = &self.read;
        let u64_at = |i: usize| u64::from_le_bytes(r[i..i + 8].try_into().expect("8 bytes"));
        if u64_at(8) != tick {
            return Err(unavailable(format!(
                "the region holds tick {}, not {tick}",
                u64_at(8)
            )));
        }
        let mut arrays: [Bytes; ARRAYS] = Default::default();
        for (k, a) in arrays.iter_mut().enumerate() {
            let (off, len) = (u64_at(16 + 16 * k) as usize, u64_at(24 + 16 * k) as usize);
            if off.checked_add(len).is_none_or(|end| end > self.size) {
                return Err(unavailable("an array runs past the region"));
            }
            *a = Bytes::copy_from_slice(&r[off..off + len]);
        }
        let [observations, rewards, terminated, truncated, dt_min, outcome, final_observations, final_dt_min, reset, episode_steps] =
            arrays;
        Ok(pb::StepResponse {
            observations,
            rewards,
            terminated,
            truncated,
            dt_min,
            outcome,
            final_observations,
            final_dt_min,
            reset,
            tick,
            episode_steps,
            shared_results: false,
        })
    }

    /// Sends one frame and reads its answer: the tick, or the server's
    /// refusal as the status a Step RPC would carry.
    async fn exchange(&mut self, frame: &[u8]) -> Result<u64> {
        let io = |e: std::io::Error| unavailable(e);
        self.sock.write_all(frame).await.map_err(io)?;
        let code = self.sock.read_u8().await.map_err(io)?;
        if code == 0 {
            return self.sock.read_u64_le().await.map_err(io);
        }
        let mut reason = vec![0; self.sock.read_u16_le().await.map_err(io)? as usize];
        self.sock.read_exact(&mut reason).await.map_err(io)?;
        let mut message = vec![0; self.sock.read_u32_le().await.map_err(io)? as usize];
        self.sock.read_exact(&mut message).await.map_err(io)?;
        let details = ErrorDetails::with_error_info(
            String::from_utf8_lossy(&reason),
            REASON_DOMAIN,
            HashMap::new(),
        );
        let status = tonic::Status::with_error_details(
            Code::from(i32::from(code)),
            String::from_utf8_lossy(&message),
            details,
        );
        Err(Error::from(status))
    }
}
