//! The binary's operations surface: `uavsim-server healthcheck` (exit 0 only
//! when SERVING, plain and TLS), `--token`/`--token-file`, TLS flags from
//! files, `--metrics-listen` scraped after some steps, and JSON logs.

mod common;

use std::io::{Read, Write};
use std::path::PathBuf;
use std::process::Command;
use std::time::{Duration, Instant};

use bytes::Bytes;
use common::certs::pki;
use common::proc::Running;
use tonic::Code;
use uavsim_proto::v1 as pb;
use uavsim_proto::v1::simulator_client::SimulatorClient;

const BIN: &str = env!("CARGO_BIN_EXE_uavsim-server");

/// A temporary directory removed on drop.
struct TempDir(PathBuf);
impl TempDir {
    fn new(tag: &str) -> Self {
        let p = std::env::temp_dir().join(format!(
            "uavsim-{tag}-{}-{:?}",
            std::process::id(),
            Instant::now()
        ));
        std::fs::create_dir_all(&p).unwrap();
        Self(p)
    }
    fn write(&self, name: &str, text: &str) -> String {
        let p = self.0.join(name);
        std::fs::write(&p, text).unwrap();
        p.to_string_lossy().into_owned()
    }
}
impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

fn healthcheck(args: &[&str]) -> (i32, String) {
    let out = Command::new(BIN)
        .arg("healthcheck")
        .args(args)
        .output()
        .unwrap();
    (
        out.status.code().unwrap_or(-1),
        format!(
            "{}{}",
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        ),
    )
}

#[test]
fn healthcheck_subcommand_plain_token_and_tls() {
    // Nothing listening: exit 1, quickly.
    let free = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let dead = free.local_addr().unwrap().to_string();
    drop(free);
    let t0 = Instant::now();
    let (rc, out) = healthcheck(&["--address", &dead, "--timeout", "2"]);
    assert_eq!(rc, 1, "{out}");
    assert!(t0.elapsed() < Duration::from_secs(5));

    // A server with a token: health stays open, so the probe needs none.
    let srv = Running::start("127.0.0.1:0", &["--token", "abc123"]);
    let (rc, out) = healthcheck(&["--address", &srv.addr]);
    assert_eq!(rc, 0, "{out}");
    assert!(out.contains("SERVING"), "{out}");
    let (rc, out) = healthcheck(&["--address", &srv.addr, "--service", "uavsim.v1.Simulator"]);
    assert_eq!(rc, 0, "{out}");
    let (rc, out) = healthcheck(&["--address", &srv.addr, "--service", "no.such.Service"]);
    assert_eq!(rc, 1, "{out}");
    srv.stop();

    // TLS from files: the probe needs the CA.
    let p = pki();
    let dir = TempDir::new("hc");
    let cert = dir.write("server.pem", &p.server_cert_pem);
    let key = dir.write("server.key", &p.server_key_pem);
    let ca = dir.write("ca.pem", &p.ca_pem);
    let srv = Running::start("127.0.0.1:0", &["--tls-cert", &cert, "--tls-key", &key]);
    let (rc, out) = healthcheck(&[
        "--address",
        &srv.addr,
        "--ca-cert",
        &ca,
        "--domain",
        "localhost",
    ]);
    assert_eq!(rc, 0, "{out}");
    let (rc, out) = healthcheck(&["--address", &srv.addr]);
    assert_eq!(rc, 1, "plain text to a TLS port: {out}");
    srv.stop();

    // Mutual TLS: the probe presents a client certificate.
    let ccert = dir.write("client.pem", &p.client_cert_pem);
    let ckey = dir.write("client.key", &p.client_key_pem);
    let srv = Running::start(
        "127.0.0.1:0",
        &[
            "--tls-cert",
            &cert,
            "--tls-key",
            &key,
            "--tls-client-ca",
            &ca,
        ],
    );
    let (rc, out) = healthcheck(&[
        "--address",
        &srv.addr,
        "--ca-cert",
        &ca,
        "--domain",
        "localhost",
        "--client-cert",
        &ccert,
        "--client-key",
        &ckey,
    ]);
    assert_eq!(rc, 0, "{out}");
    let (rc, out) = healthcheck(&[
        "--address",
        &srv.addr,
        "--ca-cert",
        &ca,
        "--domain",
        "localhost",
    ]);
    assert_eq!(rc, 1, "no client certificate: {out}");
    srv.stop();
}

#[test]
fn access_flags_are_validated() {
    let dir = TempDir::new("flags");
    let run = |args: &[&str]| {
        let out = Command::new(BIN)
            .args(["--listen", "127.0.0.1:0"])
            .args(args)
            .env_remove("UAVSIM_TOKEN")
            .output()
            .unwrap();
        (
            out.status.code(),
            String::from_utf8_lossy(&out.stderr).into_owned(),
        )
    };
    let key = dir.write("k.pem", "not a key");
    let cert = dir.write("c.pem", "not a certificate");
    // --tls-cert without --tls-key, an empty token, both token flags: usage errors.
    assert_eq!(run(&["--tls-cert", &cert]).0, Some(2));
    let (rc, err) = run(&["--token", " "]);
    assert_eq!(rc, Some(2), "{err}");
    assert!(err.contains("empty"), "{err}");
    let tf = dir.write("token", "abc\n");
    assert_eq!(run(&["--token", "x", "--token-file", &tf]).0, Some(2));
    let (rc, err) = run(&["--token-file", "/nonexistent/token"]);
    assert_eq!(rc, Some(2), "{err}");
    // Unusable PEM: refused at start-up, not at the first connection.
    let (rc, err) = run(&["--tls-cert", &cert, "--tls-key", &key]);
    assert_eq!(rc, Some(1), "{err}");
    assert!(err.contains("TLS"), "{err}");
}

/// GET `url` over a raw TCP connection; returns (status line, body).
fn http_get(url: &str) -> (String, String) {
    let (head, body) = http(url, "GET", "");
    (head.lines().next().unwrap().to_string(), body)
}

/// One HTTP/1.1 request with `extra` header lines; the response's head and body.
fn http(url: &str, method: &str, extra: &str) -> (String, String) {
    let rest = url.strip_prefix("http://").unwrap();
    let (host, path) = rest.split_once('/').unwrap();
    let mut s = std::net::TcpStream::connect(host).unwrap();
    write!(
        s,
        "{method} /{path} HTTP/1.1\r\nHost: {host}\r\n{extra}Connection: close\r\n\r\n"
    )
    .unwrap();
    let mut resp = String::new();
    s.read_to_string(&mut resp).unwrap();
    let (head, body) = resp.split_once("\r\n\r\n").unwrap();
    (head.to_string(), body.to_string())
}

/// The value of the sample `name` (exact name with labels) in a scrape.
fn sample(body: &str, name: &str) -> f64 {
    body.lines()
        .find_map(|l| {
            l.strip_prefix(name)
                .and_then(|r| r.strip_prefix(' '))
                .map(|v| v.trim().parse::<f64>().unwrap())
        })
        .unwrap_or_else(|| panic!("no sample {name} in\n{body}"))
}

#[tokio::test]
async fn metrics_endpoint_after_steps_and_json_logs() {
    let dir = TempDir::new("tok");
    let token_file = dir.write("t", "tok-from-file\n");
    let srv = Running::start(
        "127.0.0.1:0",
        &[
            "--metrics-listen",
            "127.0.0.1:0",
            "--log-format",
            "json",
            "--token-file",
            &token_file,
        ],
    );
    let url = srv.metrics.clone().unwrap();
    let channel = tonic::transport::Endpoint::from_shared(format!("http://{}", srv.addr))
        .unwrap()
        .connect()
        .await
        .unwrap();
    let mut c = SimulatorClient::with_interceptor(channel, |mut r: tonic::Request<()>| {
        r.metadata_mut()
            .insert("authorization", "Bearer tok-from-file".parse().unwrap());
        Ok(r)
    });
    let created = c
        .create_session(common::create_req(pb::Scenario::FlyToPoint, 4, 1))
        .await
        .unwrap()
        .into_inner();
    common::remember(&created);
    let s = created.session_id;
    let a = c
        .join_session(pb::JoinSessionRequest {
            credential: common::cred(&s),
            session_id: s.clone(),
            role: pb::Role::Evader as i32,
        })
        .await
        .unwrap()
        .into_inner()
        .agent_id;
    c.reset(pb::ResetRequest {
        session_id: s.clone(),
        agent_id: a.clone(),
        mask: Bytes::new(),
        seed: None,
    })
    .await
    .unwrap();
    for _ in 0..10 {
        c.step(pb::StepRequest {
            session_id: s.clone(),
            agent_id: a.clone(),
            actions: common::actions(4),
            shared_results: false,
        })
        .await
        .unwrap();
    }
    // One bad step, one unknown session, one request without the token.
    let bad = c
        .step(pb::StepRequest {
            session_id: s.clone(),
            agent_id: a.clone(),
            actions: Bytes::from_static(&[0; 3]),
            shared_results: false,
        })
        .await
        .unwrap_err();
    assert_eq!(bad.code(), Code::InvalidArgument);
    let nf = c
        .get_session(pb::GetSessionRequest {
            session_id: "nope".into(),
        })
        .await
        .unwrap_err();
    assert_eq!(nf.code(), Code::NotFound);
    let mut anon = SimulatorClient::connect(format!("http://{}", srv.addr))
        .await
        .unwrap();
    assert_eq!(
        anon.list_sessions(common::list_req())
            .await
            .unwrap_err()
            .code(),
        Code::Unauthenticated
    );

    let (status, body) = http_get(&url);
    assert_eq!(status, "HTTP/1.1 200 OK");
    assert_eq!(sample(&body, "uavsim_sessions"), 1.0);
    assert_eq!(sample(&body, "uavsim_worlds"), 4.0);
    assert_eq!(sample(&body, "uavsim_sessions_created_total"), 1.0);
    assert_eq!(
        sample(&body, "uavsim_steps_total"),
        40.0,
        "10 steps of 4 worlds"
    );
    assert_eq!(sample(&body, "uavsim_ticks_total{kind=\"step\"}"), 10.0);
    assert_eq!(sample(&body, "uavsim_ticks_total{kind=\"reset\"}"), 1.0);
    assert_eq!(sample(&body, "uavsim_step_duration_seconds_count"), 10.0);
    assert!(sample(&body, "uavsim_step_duration_seconds_sum") > 0.0);
    assert_eq!(
        sample(&body, "uavsim_step_duration_seconds_bucket{le=\"+Inf\"}"),
        10.0
    );
    for code in ["INVALID_ARGUMENT", "NOT_FOUND", "UNAUTHENTICATED"] {
        assert_eq!(
            sample(&body, &format!("uavsim_errors_total{{code=\"{code}\"}}")),
            1.0,
            "{code}"
        );
    }
    // No Accept header: the Prometheus text format 0.0.4, counters typed by
    // the names of their samples.
    assert!(!body.contains("# EOF"), "{body}");
    assert!(
        body.contains("# TYPE uavsim_steps_total counter\n"),
        "{body}"
    );
    assert!(body.contains("# TYPE uavsim_sessions gauge\n"), "{body}");
    // Prometheus asks for OpenMetrics and gets it.
    let (head, open) = http(
        &url,
        "GET",
        "Accept: application/openmetrics-text;version=1.0.0,text/plain;q=0.5\r\n",
    );
    assert!(head.contains("application/openmetrics-text"), "{head}");
    assert!(
        open.trim_end().ends_with("# EOF"),
        "OpenMetrics ends with # EOF"
    );
    assert!(open.contains("# TYPE uavsim_steps counter\n"), "{open}");
    assert_eq!(sample(&open, "uavsim_steps_total"), 40.0);
    // HEAD: the headers of the GET, no body.
    let (head, none) = http(&url, "HEAD", "");
    assert!(head.starts_with("HTTP/1.1 200 OK"), "{head}");
    assert!(head.contains("text/plain; version=0.0.4"), "{head}");
    assert!(none.is_empty(), "{none}");
    assert_eq!(
        http(&url, "POST", "").0.lines().next().unwrap(),
        "HTTP/1.1 405 Method Not Allowed"
    );
    assert_eq!(
        http_get(&url.replace("/metrics", "/other")).0,
        "HTTP/1.1 404 Not Found"
    );

    drop((c, anon));
    let err = srv.stop();
    // Every log line is one JSON object.
    let mut n = 0;
    for line in err.lines().filter(|l| !l.trim().is_empty()) {
        let v: serde_json::Value =
            serde_json::from_str(line).unwrap_or_else(|e| panic!("not JSON ({e}): {line}"));
        assert!(
            v.get("level").is_some() && v.get("fields").is_some(),
            "{line}"
        );
        n += 1;
    }
    assert!(n >= 3, "{err}");
    assert!(err.contains("session created"), "{err}");
    assert!(!err.contains("tok-from-file"), "the token is never logged");
}
