//! The server binary as a child process (fault and soak tests), and its RSS.

use std::io::{BufRead, BufReader, Read};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

/// The binary under test: `UAVSIM_SERVER_BIN` (e.g. a release build) or
/// cargo's debug build of this package.
pub fn server_bin() -> String {
    std::env::var("UAVSIM_SERVER_BIN")
        .unwrap_or_else(|_| env!("CARGO_BIN_EXE_uavsim-server").into())
}

/// A running server binary.
pub struct Running {
    pub child: Child,
    /// `127.0.0.1:PORT`.
    pub addr: String,
    /// The metrics URL the binary printed, when started with `--metrics-listen`.
    pub metrics: Option<String>,
    stderr: Option<std::thread::JoinHandle<String>>,
}

impl Running {
    /// Starts the binary listening on `listen` (e.g. "127.0.0.1:0") with `args`.
    pub fn start(listen: &str, args: &[&str]) -> Running {
        Self::spawn(Command::new(server_bin()), listen, args)
    }

    /// Like [`Running::start`], with at most `nofile` open file descriptors
    /// (`ulimit -n`, then exec: the pid is the server's).
    pub fn start_with_fd_limit(nofile: u32, listen: &str, args: &[&str]) -> Running {
        let mut sh = Command::new("sh");
        sh.args([
            "-c",
            &format!("ulimit -n {nofile} && exec \"$0\" \"$@\""),
            &server_bin(),
        ]);
        Self::spawn(sh, listen, args)
    }

    fn spawn(mut command: Command, listen: &str, args: &[&str]) -> Running {
        let mut child = command
            .args(["--listen", listen])
            .args(args)
            .env_remove("RUST_LOG")
            .env_remove("UAVSIM_TOKEN")
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("spawn the server");
        let mut out = BufReader::new(child.stdout.take().unwrap());
        let mut line = String::new();
        out.read_line(&mut line).unwrap();
        let addr = line
            .trim()
            .strip_prefix("uavsim-server listening on ")
            .unwrap_or_else(|| panic!("unexpected first line {line:?}"))
            .to_string();
        let metrics = args.contains(&"--metrics-listen").then(|| {
            let mut l = String::new();
            out.read_line(&mut l).unwrap();
            l.trim()
                .strip_prefix("uavsim-server metrics on ")
                .unwrap_or_else(|| panic!("unexpected second line {l:?}"))
                .to_string()
        });
        // Drain stderr so that the server never blocks on a full pipe.
        let mut err = child.stderr.take().unwrap();
        let stderr = std::thread::spawn(move || {
            let mut s = String::new();
            let _ = err.read_to_string(&mut s);
            s
        });
        Running {
            child,
            addr,
            metrics,
            stderr: Some(stderr),
        }
    }

    /// The process id.
    pub fn pid(&self) -> u32 {
        self.child.id()
    }

    /// Resident set size now, KiB.
    pub fn rss_kib(&self) -> u64 {
        rss_kib(self.pid())
    }

    /// Sends `signal` ("TERM", "KILL", ...).
    pub fn signal(&self, signal: &str) {
        let ok = Command::new("kill")
            .args([&format!("-{signal}"), &self.pid().to_string()])
            .status()
            .unwrap();
        assert!(ok.success());
    }

    /// Waits at most `limit` for the exit; (status, time taken).
    pub fn wait_exit(&mut self, limit: Duration) -> (ExitStatus, Duration) {
        let t0 = Instant::now();
        loop {
            if let Some(s) = self.child.try_wait().unwrap() {
                return (s, t0.elapsed());
            }
            assert!(t0.elapsed() < limit, "still running after {limit:?}");
            std::thread::sleep(Duration::from_millis(10));
        }
    }

    /// SIGTERM, a clean exit within 10 s, and its stderr.
    pub fn stop(mut self) -> String {
        self.signal("TERM");
        let (status, _) = self.wait_exit(Duration::from_secs(10));
        assert!(status.success(), "{status:?}");
        self.stderr()
    }

    /// Its stderr so far (after it exited).
    pub fn stderr(&mut self) -> String {
        self.stderr
            .take()
            .map(|h| h.join().unwrap_or_default())
            .unwrap_or_default()
    }
}

impl Drop for Running {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// VmRSS of `pid`, KiB (from /proc/PID/status).
pub fn rss_kib(pid: u32) -> u64 {
    let s = std::fs::read_to_string(format!("/proc/{pid}/status")).unwrap();
    s.lines()
        .find_map(|l| l.strip_prefix("VmRSS:"))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
        .expect("VmRSS in /proc/PID/status")
}

/// CPU time `pid` has used so far, user and system (from /proc/PID/stat).
pub fn cpu_time(pid: u32) -> Duration {
    let s = std::fs::read_to_string(format!("/proc/{pid}/stat")).unwrap();
    // Fields after the command name, which is in parentheses.
    let rest = &s[s.rfind(')').unwrap() + 2..];
    let f: Vec<u64> = rest
        .split_whitespace()
        .skip(11)
        .take(2)
        .map(|v| v.parse().unwrap())
        .collect();
    // Clock ticks of 1/100 s (USER_HZ on Linux).
    Duration::from_millis((f[0] + f[1]) * 10)
}

/// A free TCP port on 127.0.0.1 (free when this returns).
pub fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}
