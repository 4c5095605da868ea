//! A plain HTTP/1.0 client for the web viewer's tests: one request per
//! connection, so the server ends a streamed body by closing (no chunked
//! decoding needed), and server-sent events read line by line.

use std::net::SocketAddr;
use std::time::Duration;

use tokio::io::{AsyncBufReadExt, AsyncReadExt, AsyncWriteExt, BufReader};
use tokio::net::{TcpSocket, TcpStream};

/// Writes a GET of `path` with extra header lines `headers` ("Name: value").
async fn send(stream: &mut TcpStream, method: &str, path: &str, headers: &[&str]) {
    let mut req = format!("{method} {path} HTTP/1.0\r\nHost: viewer\r\n");
    for h in headers {
        req.push_str(h);
        req.push_str("\r\n");
    }
    req.push_str("\r\n");
    stream
        .write_all(req.as_bytes())
        .await
        .expect("send request");
}

/// A whole response: status, head (lower-cased) and body.
pub struct Response {
    /// The status code.
    pub status: u16,
    /// The head's lines, lower-cased.
    pub head: String,
    /// The body.
    pub body: String,
}

/// `method path` with `headers`, read to the end (10 s at most).
pub async fn request(addr: SocketAddr, method: &str, path: &str, headers: &[&str]) -> Response {
    let mut s = TcpStream::connect(addr).await.expect("connect");
    send(&mut s, method, path, headers).await;
    let mut raw = Vec::new();
    tokio::time::timeout(Duration::from_secs(10), s.read_to_end(&mut raw))
        .await
        .expect("a whole response within 10 s")
        .expect("read");
    let text = String::from_utf8_lossy(&raw).into_owned();
    let (head, body) = text.split_once("\r\n\r\n").expect("a response head");
    Response {
        status: status_of(head),
        head: head.to_ascii_lowercase(),
        body: body.to_string(),
    }
}

/// GET `path` with `headers`.
pub async fn get(addr: SocketAddr, path: &str, headers: &[&str]) -> Response {
    request(addr, "GET", path, headers).await
}

fn status_of(head: &str) -> u16 {
    head.split_whitespace()
        .nth(1)
        .and_then(|c| c.parse().ok())
        .expect("a status line")
}

/// An open event stream.
pub struct Events {
    reader: BufReader<TcpStream>,
    /// The response's status.
    pub status: u16,
    /// The head's lines, lower-cased.
    pub head: String,
}

impl Events {
    /// Opens `path` as an event stream (the head is read here).
    pub async fn open(addr: SocketAddr, path: &str) -> Events {
        let mut s = TcpStream::connect(addr).await.expect("connect");
        send(&mut s, "GET", path, &["Accept: text/event-stream"]).await;
        let mut reader = BufReader::new(s);
        let mut head = String::new();
        loop {
            let mut line = String::new();
            let n = reader.read_line(&mut line).await.expect("read head");
            if n == 0 || line == "\r\n" {
                break;
            }
            head.push_str(&line);
        }
        Events {
            reader,
            status: status_of(&head),
            head: head.to_ascii_lowercase(),
        }
    }

    /// The next event's data parsed as JSON (keep-alive comments skipped),
    /// or `None` when the stream ended; 10 s at most.
    pub async fn next(&mut self) -> Option<serde_json::Value> {
        let read = async {
            loop {
                let mut line = String::new();
                if self.reader.read_line(&mut line).await.ok()? == 0 {
                    return None;
                }
                if let Some(data) = line.strip_prefix("data:") {
                    return Some(serde_json::from_str(data.trim()).expect("JSON event data"));
                }
            }
        };
        tokio::time::timeout(Duration::from_secs(10), read)
            .await
            .expect("an event or the end within 10 s")
    }
}

/// Opens `path` as an event stream on a socket with a tiny receive buffer
/// and never reads it: a stuck browser.
pub async fn stuck(addr: SocketAddr, path: &str) -> TcpStream {
    let socket = TcpSocket::new_v4().expect("socket");
    socket.set_recv_buffer_size(2048).expect("SO_RCVBUF");
    let mut s = socket.connect(addr).await.expect("connect");
    send(&mut s, "GET", path, &["Accept: text/event-stream"]).await;
    s
}
