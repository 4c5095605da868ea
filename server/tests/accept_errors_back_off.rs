//! Out of file descriptors, the accept loop backs off instead of spinning:
//! little CPU, one log line per interval, and the server serves again once
//! descriptors are free.

mod common;

use std::time::{Duration, Instant};

use common::proc::{cpu_time, Running};

#[test]
fn emfile_does_not_spin() {
    // 48 descriptors: the runtime's own, then a few dozen connections.
    let server = Running::start_with_fd_limit(48, "127.0.0.1:0", &["--handshake-timeout", "60"]);
    let mut held = Vec::new();
    for _ in 0..80 {
        match std::net::TcpStream::connect(&server.addr) {
            Ok(s) => held.push(s),
            Err(_) => break,
        }
    }
    assert!(
        held.len() >= 60,
        "the kernel queues connections the server cannot accept"
    );
    std::thread::sleep(Duration::from_millis(500));
    let (cpu0, t0) = (cpu_time(server.pid()), Instant::now());
    std::thread::sleep(Duration::from_secs(3));
    let used = cpu_time(server.pid()) - cpu0;
    let share = used.as_secs_f64() / t0.elapsed().as_secs_f64();
    assert!(
        share < 0.2,
        "the server used {:.0}% of a CPU while out of descriptors",
        share * 100.0
    );
    // Descriptors free again: a new client is served.
    drop(held);
    let mut served = false;
    for _ in 0..50 {
        let ok = std::process::Command::new(common::proc::server_bin())
            .args(["healthcheck", "--address", &server.addr, "--timeout", "1"])
            .status()
            .unwrap()
            .success();
        if ok {
            served = true;
            break;
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    assert!(served, "served again once descriptors are free");
    let log = server.stop();
    let lines = log.matches("accept failed").count();
    assert!(
        (1..=3).contains(&lines),
        "{lines} accept-error lines in ~4 s:\n{log}"
    );
}
