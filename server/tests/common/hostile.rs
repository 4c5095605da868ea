//! A hostile client: raw HTTP/2 with a zero flow-control window, so that
//! the server can send response headers but never a byte of any reply.

use std::net::SocketAddr;

use bytes::{BufMut, Bytes, BytesMut};
use prost::Message;
use tokio::net::TcpStream;

/// One connection that reads nothing.
pub struct ZeroWindow {
    send: h2::client::SendRequest<Bytes>,
    /// Streams kept open (dropping one would reset it, freeing the server).
    held: Vec<(h2::RecvStream, h2::SendStream<Bytes>)>,
    conn: tokio::task::JoinHandle<Result<(), h2::Error>>,
}

/// What the server said to one call: its gRPC status when it answered with
/// headers only, or `None` while the reply waits for the window.
pub type Answer = Option<i32>;

/// `msg` as one gRPC message frame.
pub fn frame(msg: &impl Message) -> Bytes {
    let body = msg.encode_to_vec();
    let mut b = BytesMut::with_capacity(body.len() + 5);
    b.put_u8(0);
    b.put_u32(body.len() as u32);
    b.put_slice(&body);
    b.freeze()
}

impl ZeroWindow {
    /// Connects with a zero initial stream window.
    pub async fn connect(addr: SocketAddr) -> Self {
        let tcp = TcpStream::connect(addr).await.unwrap();
        let (send, conn) = h2::client::Builder::new()
            .initial_window_size(0)
            .handshake(tcp)
            .await
            .unwrap();
        let conn = tokio::spawn(conn);
        Self {
            send,
            held: Vec::new(),
            conn,
        }
    }

    /// Opens `path` (e.g. "/uavsim.v1.Simulator/ListSessions") and sends
    /// `frames`; ends the request body when `end`.
    pub async fn open(&mut self, path: &str, frames: &[Bytes], end: bool) -> Answer {
        self.open_with(path, frames, end, &[]).await
    }

    /// Like [`ZeroWindow::open`], with extra request headers.
    pub async fn open_with(
        &mut self,
        path: &str,
        frames: &[Bytes],
        end: bool,
        headers: &[(&str, &str)],
    ) -> Answer {
        let mut req = http::Request::post(format!("http://localhost{path}"))
            .header("content-type", "application/grpc")
            .header("te", "trailers");
        for (k, v) in headers {
            req = req.header(*k, *v);
        }
        let req = req.body(()).unwrap();
        let mut send = self.send.clone().ready().await.unwrap();
        let (resp, mut body) = send.send_request(req, false).unwrap();
        for (i, f) in frames.iter().enumerate() {
            body.send_data(f.clone(), end && i + 1 == frames.len())
                .unwrap();
        }
        let resp = resp.await.unwrap();
        let status = resp
            .headers()
            .get("grpc-status")
            .and_then(|v| v.to_str().ok())
            .and_then(|v| v.parse().ok());
        self.held.push((resp.into_body(), body));
        status
    }

    /// Sends more frames on the `i`-th stream opened.
    pub fn send_more(&mut self, i: usize, frames: &[Bytes]) {
        for f in frames {
            self.held[i].1.send_data(f.clone(), false).unwrap();
        }
    }

    /// True once the server has closed the connection.
    pub fn is_closed(&self) -> bool {
        self.conn.is_finished()
    }
}
