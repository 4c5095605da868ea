//! The binary reads `--tenants-file` strictly: a token is a whole field (a
//! `#` inside it is part of it), and a bad line, the reserved name `admin`,
//! or a name or token given twice refuses the file (exit 2, naming the line).

mod common;

use std::path::PathBuf;
use std::process::Command;

use common::proc::{server_bin, Running};
use common::*;
use tonic::transport::Channel;
use tonic::Code;
use uavsim_proto::v1 as pb;
use uavsim_proto::v1::simulator_client::SimulatorClient;

/// Writes `text` to a file of its own under the temp dir.
fn tenants_file(name: &str, text: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("uavsim-tenants-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

/// Runs the binary with `args` until it exits (bounded: a refused file
/// stops it before it listens); its exit code and stderr.
fn refused_with(args: &[&str]) -> (Option<i32>, String) {
    let mut child = Command::new(server_bin())
        .args(["--listen", "127.0.0.1:0"])
        .args(args)
        .env_remove("UAVSIM_TOKEN")
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let t0 = std::time::Instant::now();
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        if t0.elapsed() > std::time::Duration::from_secs(10) {
            let _ = child.kill();
            panic!("the server started with a bad tenants file {args:?}");
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
    };
    let mut err = String::new();
    std::io::Read::read_to_string(&mut child.stderr.take().unwrap(), &mut err).unwrap();
    (status.code(), err)
}

#[test]
fn a_bad_file_exits_naming_its_line() {
    let cases = [
        (
            "reserved",
            "alice a-tok\nadmin root-tok\n",
            "line 2",
            "reserved",
        ),
        (
            "dup-name",
            "alice a-tok\n# a comment\nalice b-tok\n",
            "line 3",
            "line 1",
        ),
        (
            "dup-token",
            "alice a-tok\n\nbob a-tok\n",
            "line 3",
            "same token",
        ),
        (
            "trailing",
            "alice a-tok # the lab\n",
            "line 1",
            "start of a line",
        ),
    ];
    for (name, text, line, why) in cases {
        let p = tenants_file(name, text);
        let (rc, err) = refused_with(&["--tenants-file", p.to_str().unwrap()]);
        assert_eq!(rc, Some(2), "{name}: {err}");
        assert!(err.contains(line) && err.contains(why), "{name}: {err}");
        assert!(
            !err.contains("a-tok"),
            "{name}: a token in the message: {err}"
        );
    }
    // A tenants-file token equal to --admin-token is refused too.
    let p = tenants_file("admin-clash", "alice a-tok\nbob root-tok\n");
    let (rc, err) = refused_with(&[
        "--tenants-file",
        p.to_str().unwrap(),
        "--admin-token",
        "root-tok",
    ]);
    assert_eq!(rc, Some(2), "{err}");
    assert!(
        err.contains("line 2") && err.contains("--admin-token"),
        "{err}"
    );
}

async fn list_as(
    addr: &str,
    token: &'static str,
) -> Result<pb::ListSessionsResponse, tonic::Status> {
    let ch = Channel::from_shared(format!("http://{addr}"))
        .unwrap()
        .connect()
        .await
        .unwrap();
    let mut c = SimulatorClient::with_interceptor(ch, move |mut r: tonic::Request<()>| {
        let v = format!("Bearer {token}").parse().unwrap();
        r.metadata_mut().insert("authorization", v);
        Ok(r)
    });
    c.list_sessions(list_req()).await.map(|r| r.into_inner())
}

#[tokio::test]
async fn a_hash_inside_a_token_is_part_of_it() {
    let p = tenants_file(
        "hash",
        "# tenants of the lab\n  # indented comment\ncarol x#longsecret max_sessions=2\n",
    );
    let server = Running::start("127.0.0.1:0", &["--tenants-file", p.to_str().unwrap()]);
    list_as(&server.addr, "x#longsecret").await.unwrap();
    assert_status(
        list_as(&server.addr, "x").await,
        Code::Unauthenticated,
        "invalid bearer token",
    );
    server.stop();
}
