//! A step-doorbell client as the tests drive it: connect, hello, step
//! frames and answers, and an agent's socket after its hello.
#![cfg(target_os = "linux")]

use std::os::linux::net::SocketAddrExt;
use std::time::{Duration, Instant};

use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::UnixStream;
use uavsim_proto::v1 as pb;

use super::{ready_session, share, Client};

/// What the server answered to one frame.
#[derive(Debug, PartialEq)]
pub enum Answer {
    /// A step's (or the hello's, 0) tick.
    Tick(u64),
    /// A refusal: its gRPC code, reason and message.
    Refused {
        /// The gRPC code as a number.
        code: u8,
        /// The ErrorInfo reason.
        reason: String,
        /// The message.
        message: String,
    },
}

/// A new connection to the doorbell at `address` (`@name`).
pub async fn connect(address: &str) -> UnixStream {
    let name = address.strip_prefix('@').expect("an abstract address");
    let addr = std::os::unix::net::SocketAddr::from_abstract_name(name).unwrap();
    let s = std::os::unix::net::UnixStream::connect_addr(&addr).unwrap();
    s.set_nonblocking(true).unwrap();
    UnixStream::from_std(s).unwrap()
}

/// The hello frame of `agent` in `session` with the region's `token`.
pub fn hello(token: u64, session: &str, agent: &str) -> Vec<u8> {
    let mut f = b"UAVSIMD1".to_vec();
    f.extend_from_slice(&token.to_le_bytes());
    for id in [session, agent] {
        f.extend_from_slice(&(id.len() as u16).to_le_bytes());
        f.extend_from_slice(id.as_bytes());
    }
    f
}

/// A step frame of `actions` with the server's default timeout.
pub fn step_frame(actions: &[u8]) -> Vec<u8> {
    let mut f = vec![1u8];
    f.extend_from_slice(&0u32.to_le_bytes());
    f.extend_from_slice(&(actions.len() as u32).to_le_bytes());
    f.extend_from_slice(actions);
    f
}

/// Reads one answer frame.
pub async fn answer(s: &mut UnixStream) -> Answer {
    let code = s.read_u8().await.expect("an answer");
    if code == 0 {
        return Answer::Tick(s.read_u64_le().await.unwrap());
    }
    let mut reason = vec![0; s.read_u16_le().await.unwrap() as usize];
    s.read_exact(&mut reason).await.unwrap();
    let mut message = vec![0; s.read_u32_le().await.unwrap() as usize];
    s.read_exact(&mut message).await.unwrap();
    Answer::Refused {
        code,
        reason: String::from_utf8(reason).unwrap(),
        message: String::from_utf8(message).unwrap(),
    }
}

/// Sends `frame` and reads its answer.
pub async fn call(s: &mut UnixStream, frame: &[u8]) -> Answer {
    s.write_all(frame).await.unwrap();
    answer(s).await
}

/// Asserts `a` is a refusal with `want_code` and `want_reason`.
#[track_caller]
pub fn assert_refused(a: Answer, want_code: u8, want_reason: &str) {
    match a {
        Answer::Refused { code, reason, .. } => {
            assert_eq!((code, reason.as_str()), (want_code, want_reason))
        }
        other => panic!("expected a refusal, got {other:?}"),
    }
}

/// A ready session of `n` worlds with a region; its doorbell socket after the hello.
pub async fn bound(
    c: &mut Client,
    n: u32,
    seed: u64,
) -> (String, String, pb::ShareStepResultsResponse, UnixStream) {
    let (s, a, _) = ready_session(c, n, seed).await;
    let region = share(c, &s, &a).await;
    assert!(region.doorbell.starts_with('@'), "{:?}", region.doorbell);
    let mut sock = connect(&region.doorbell).await;
    assert_eq!(
        call(&mut sock, &hello(region.token, &s, &a)).await,
        Answer::Tick(0)
    );
    (s, a, region, sock)
}

/// Time until the server closes `s` (EOF or an error), at most `limit`;
/// `None` if it is still open then. Bytes the server sends are skipped.
pub async fn closed_within(s: &mut UnixStream, limit: Duration) -> Option<Duration> {
    let t0 = Instant::now();
    let mut buf = [0u8; 256];
    loop {
        match tokio::time::timeout(limit.saturating_sub(t0.elapsed()), s.read(&mut buf)).await {
            Err(_) => return None,
            Ok(Ok(0)) | Ok(Err(_)) => return Some(t0.elapsed()),
            Ok(Ok(_)) => {}
        }
    }
}
