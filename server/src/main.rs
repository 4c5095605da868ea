//! `uavsim-server`: serves the uavsim.v1 Simulator over gRPC.
//!
//! Every flag has an environment-variable twin (`UAVSIM_*`). At start-up the
//! server prints `uavsim-server listening on <addr>` on stdout (plain,
//! flushed) and logs the same line; SIGTERM or SIGINT shut it down gracefully.

use std::io::Write;
use std::net::SocketAddr;
use std::time::Duration;

use clap::{Parser, ValueEnum};
use tracing_subscriber::EnvFilter;
use uavsim_server::{Server, ServerConfig};

/// Log output format.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
enum LogFormat {
    /// Human-readable lines.
    Text,
    /// One JSON object per line.
    Json,
}

/// The uavsim gRPC server.
#[derive(Debug, Parser)]
#[command(name = "uavsim-server", version, about)]
struct Args {
    /// Address to listen on (port 0 picks a free port).
    #[arg(long, env = "UAVSIM_LISTEN", default_value = "127.0.0.1:50051")]
    listen: SocketAddr,
    /// Live sessions at most.
    #[arg(long, env = "UAVSIM_MAX_SESSIONS", default_value_t = 4096)]
    max_sessions: usize,
    /// Worlds per session at most.
    #[arg(long, env = "UAVSIM_MAX_WORLDS", default_value_t = 65_536)]
    max_worlds: usize,
    /// Seconds a session may stay idle before the server closes it.
    #[arg(long, env = "UAVSIM_SESSION_TTL", default_value_t = 600.0)]
    session_ttl: f64,
    /// Seconds an agent waits for its partner in a two-agent tick.
    #[arg(long, env = "UAVSIM_BARRIER_DEADLINE", default_value_t = 10.0)]
    barrier_deadline: f64,
    /// Largest request or response message in bytes.
    #[arg(long, env = "UAVSIM_MAX_MESSAGE_BYTES", default_value_t = 64 * 1024 * 1024)]
    max_message_bytes: usize,
    /// Seconds shutdown waits for RPCs and streams to drain.
    #[arg(long, env = "UAVSIM_SHUTDOWN_GRACE", default_value_t = 5.0)]
    shutdown_grace: f64,
    /// Batches of at most this many worlds step inline; larger ones on the blocking pool.
    #[arg(long, env = "UAVSIM_INLINE_STEP_MAX_WORLDS", default_value_t = 64)]
    inline_step_max_worlds: usize,
    /// RPCs in flight at most; beyond it requests get RESOURCE_EXHAUSTED.
    #[arg(long, env = "UAVSIM_MAX_CONCURRENT_RPCS", default_value_t = 8192)]
    max_concurrent_rpcs: usize,
    /// Log format.
    #[arg(long, env = "UAVSIM_LOG_FORMAT", value_enum, default_value_t = LogFormat::Text)]
    log_format: LogFormat,
    /// Log filter (tracing-subscriber EnvFilter syntax), e.g. `info` or
    /// `uavsim_server=debug`. RUST_LOG is used when this is unset.
    #[arg(long, env = "UAVSIM_LOG")]
    log: Option<String>,
}

fn seconds(name: &str, s: f64) -> Result<Duration, String> {
    Duration::try_from_secs_f64(s).map_err(|e| format!("--{name}: {e}"))
}

fn init_tracing(args: &Args) {
    let filter = match &args.log {
        Some(f) => EnvFilter::new(f),
        None => EnvFilter::try_from_default_env().unwrap_or_else(|_| EnvFilter::new("info")),
    };
    let builder = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()));
    match args.log_format {
        LogFormat::Text => builder.init(),
        LogFormat::Json => builder.json().init(),
    }
}

/// Installs the SIGTERM and SIGINT handlers now (before the address is
/// announced, so a signal sent right after it is never lost) and returns a
/// future that completes on the first of them.
fn shutdown_signal() -> impl std::future::Future<Output = ()> {
    #[cfg(unix)]
    {
        use tokio::signal::unix::{signal, SignalKind};
        let mut term = signal(SignalKind::terminate()).expect("install SIGTERM handler");
        let mut int = signal(SignalKind::interrupt()).expect("install SIGINT handler");
        async move {
            tokio::select! {
                _ = int.recv() => tracing::info!("received SIGINT"),
                _ = term.recv() => tracing::info!("received SIGTERM"),
            }
        }
    }
    #[cfg(not(unix))]
    {
        async {
            let _ = tokio::signal::ctrl_c().await;
            tracing::info!("received Ctrl-C");
        }
    }
}

#[tokio::main]
async fn main() -> std::process::ExitCode {
    let args = Args::parse();
    init_tracing(&args);
    let config = (|| -> Result<ServerConfig, String> {
        Ok(ServerConfig {
            listen: args.listen,
            max_sessions: args.max_sessions,
            max_worlds_per_session: args.max_worlds,
            session_idle_ttl: seconds("session-ttl", args.session_ttl)?,
            barrier_deadline: seconds("barrier-deadline", args.barrier_deadline)?,
            max_message_bytes: args.max_message_bytes,
            shutdown_grace: seconds("shutdown-grace", args.shutdown_grace)?,
            inline_step_max_worlds: args.inline_step_max_worlds,
            max_concurrent_rpcs: args.max_concurrent_rpcs.max(1),
            ..ServerConfig::default()
        })
    })();
    let config = match config {
        Ok(c) => c,
        Err(e) => {
            eprintln!("uavsim-server: {e}");
            return std::process::ExitCode::from(2);
        }
    };
    let signal = shutdown_signal();
    let server = match Server::start(config.clone()).await {
        Ok(s) => s,
        Err(e) => {
            tracing::error!("cannot listen on {}: {e}", config.listen);
            eprintln!("uavsim-server: cannot listen on {}: {e}", config.listen);
            return std::process::ExitCode::FAILURE;
        }
    };
    let addr = server.local_addr();
    tracing::info!(
        max_sessions = config.max_sessions,
        max_worlds = config.max_worlds_per_session,
        barrier_deadline_ms = config.barrier_deadline.as_millis() as u64,
        "uavsim-server listening on {addr}"
    );
    {
        let mut out = std::io::stdout().lock();
        let _ = writeln!(out, "uavsim-server listening on {addr}");
        let _ = out.flush();
    }
    signal.await;
    server.shutdown().await;
    std::process::ExitCode::SUCCESS
}
