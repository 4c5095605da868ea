//! Test support: an in-process server on a free port, and helpers to run the
//! crate's example binaries as separate processes.
#![allow(dead_code)]

use std::path::PathBuf;
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

use uavsim_server::{Server, ServerConfig};

/// A server started inside the test on 127.0.0.1:0.
pub struct TestServer {
    server: Option<Server>,
    /// `127.0.0.1:PORT`.
    pub addr: String,
}

impl TestServer {
    /// Starts a server with the default config.
    pub async fn start() -> Self {
        Self::start_with(|_| {}).await
    }

    /// Starts a server after `tweak` has adjusted its config.
    pub async fn start_with(tweak: impl FnOnce(&mut ServerConfig)) -> Self {
        let mut cfg = ServerConfig {
            listen: "127.0.0.1:0".parse().unwrap(),
            ..ServerConfig::default()
        };
        tweak(&mut cfg);
        let server = Server::start(cfg).await.expect("start in-process server");
        let addr = server.local_addr().to_string();
        Self {
            server: Some(server),
            addr,
        }
    }

    /// Shuts the server down gracefully.
    pub async fn stop(mut self) {
        if let Some(s) = self.server.take() {
            s.shutdown().await;
        }
    }
}

/// `target/<profile>` of the running test binary (`.../deps/..`).
pub fn target_profile_dir() -> PathBuf {
    let exe = std::env::current_exe().expect("current_exe");
    exe.parent()
        .and_then(|deps| deps.parent())
        .expect("target dir")
        .to_path_buf()
}

/// Brings the example binaries up to date, once per test process: `cargo
/// test` builds examples only when no target is selected (`--test examples`
/// alone would run stale or missing ones). Uses the `cargo` that runs the
/// tests (`$CARGO`), the same target dir, profile and `tls` feature; skipped
/// when `$CARGO` is unset or `UAVSIM_CLIENT_NO_EXAMPLE_BUILD` is set.
fn build_examples() {
    static BUILT: std::sync::OnceLock<()> = std::sync::OnceLock::new();
    BUILT.get_or_init(|| {
        let Some(cargo) = std::env::var_os("CARGO") else {
            return;
        };
        if std::env::var_os("UAVSIM_CLIENT_NO_EXAMPLE_BUILD").is_some() {
            return;
        }
        let profile_dir = target_profile_dir();
        let mut cmd = Command::new(cargo);
        cmd.args(["build", "-p", "uavsim-client", "--examples", "--target-dir"])
            .arg(profile_dir.parent().unwrap());
        if profile_dir.file_name().is_some_and(|n| n == "release") {
            cmd.arg("--release");
        }
        if cfg!(feature = "tls") {
            cmd.args(["--features", "tls"]);
        }
        let out = cmd
            .stdin(Stdio::null())
            .output()
            .expect("run cargo build --examples");
        assert!(
            out.status.success(),
            "building the examples failed:\n{}",
            String::from_utf8_lossy(&out.stderr)
        );
    });
}

/// The path of example `name`, built first (see [`build_examples`]).
pub fn example_bin(name: &str) -> PathBuf {
    build_examples();
    let p = target_profile_dir()
        .join("examples")
        .join(format!("{name}{}", std::env::consts::EXE_SUFFIX));
    assert!(
        p.exists(),
        "example binary {} is missing: build it first (`cargo build -p uavsim-client --examples`)",
        p.display()
    );
    p
}

/// A command for example `name` with `args`.
pub fn example(name: &str, args: &[&str]) -> Command {
    let mut c = Command::new(example_bin(name));
    c.args(args).stdin(Stdio::null());
    c
}

/// Waits for `child` at most `timeout`, killing it when it overruns.
pub fn wait_timeout(mut child: Child, timeout: Duration) -> Output {
    let end = Instant::now() + timeout;
    loop {
        match child.try_wait().expect("try_wait") {
            Some(_) => return child.wait_with_output().expect("wait_with_output"),
            None if Instant::now() > end => {
                let _ = child.kill();
                let out = child.wait_with_output().expect("wait_with_output");
                panic!(
                    "process overran {timeout:?}\nstdout:\n{}\nstderr:\n{}",
                    String::from_utf8_lossy(&out.stdout),
                    String::from_utf8_lossy(&out.stderr)
                );
            }
            None => std::thread::sleep(Duration::from_millis(20)),
        }
    }
}

/// Runs `cmd` to completion (blocking thread), asserting success, and returns
/// its stdout.
pub async fn run_ok(mut cmd: Command, timeout: Duration) -> String {
    let out = tokio::task::spawn_blocking(move || {
        let child = cmd
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("spawn example");
        wait_timeout(child, timeout)
    })
    .await
    .unwrap();
    check_ok(out)
}

/// Asserts `out` succeeded and returns its stdout.
pub fn check_ok(out: Output) -> String {
    let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        out.status.success(),
        "exit {:?}\nstdout:\n{stdout}\nstderr:\n{stderr}",
        out.status
    );
    stdout
}

/// The workspace root (`clients/rust/../..`).
pub fn workspace_root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .canonicalize()
        .unwrap()
}
