//! `uavsim-server`: serves the uavsim.v1 Simulator over gRPC.
//!
//! Every flag has an environment-variable twin (`UAVSIM_*`). At start-up the
//! server prints `uavsim-server listening on <addr>` on stdout (plain,
//! flushed) and logs the same line (then `uavsim-server metrics on
//! http://<addr>/metrics` when `--metrics-listen` is set, and `uavsim-server
//! viewer on http://<addr>/` when `--viewer-listen` is set); SIGTERM or SIGINT
//! shut it down gracefully.
//!
//! `uavsim-server healthcheck [--address 127.0.0.1:50051]` asks a running
//! server's gRPC health service and exits 0 when it is SERVING, 1 otherwise
//! (the container image's HEALTHCHECK).

use std::io::Write;
use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::time::Duration;

use clap::{Args as ClapArgs, Parser, Subcommand, ValueEnum};
use tracing_subscriber::EnvFilter;
use uavsim_server::{auth, BearerToken, Server, ServerConfig, TenantToken, TlsConfig};

mod healthcheck;

/// Log output format.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
enum LogFormat {
    /// Human-readable lines.
    Text,
    /// One JSON object per line.
    Json,
}

/// The uavsim gRPC server. Without a subcommand it serves.
#[derive(Debug, Parser)]
#[command(name = "uavsim-server", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
    #[command(flatten)]
    serve: Args,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Asks a running server's gRPC health service (grpc.health.v1); exits 0
    /// when it reports SERVING, 1 otherwise (not serving, unreachable, timed out).
    Healthcheck(healthcheck::HealthArgs),
}

/// The server's flags.
#[derive(Debug, ClapArgs)]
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
    /// Ticks of at most this many work units run inline on the async
    /// workers; dearer ones on the fair tick pool. A step costs worlds x
    /// action_repeat x UAVs x (substeps x 1 + 4) units in 2-D, (substeps x 4
    /// + 6) in 3-D; one unit is about 50 ns of one core.
    #[arg(long, env = "UAVSIM_INLINE_MAX_COST", default_value_t = uavsim_server::config::DEFAULT_INLINE_MAX_COST)]
    inline_max_cost: u64,
    /// Work units one step of a session may cost at most; CreateSession
    /// over it gets RESOURCE_EXHAUSTED naming the product.
    #[arg(long, env = "UAVSIM_MAX_TICK_COST", default_value_t = uavsim_server::config::DEFAULT_MAX_TICK_COST)]
    max_tick_cost: u64,
    /// Nice steps (0 to 19) by which the tick pool's threads run below the
    /// rest of the server.
    #[arg(long, env = "UAVSIM_TICK_POOL_NICE", default_value_t = 10, value_parser = clap::value_parser!(i32).range(0..=19))]
    tick_pool_nice: i32,
    /// Async worker threads (0: tokio's default, one per CPU unless
    /// TOKIO_WORKER_THREADS says otherwise). Large batches step on
    /// rayon's pool (RAYON_NUM_THREADS, one per CPU) whatever this is.
    #[arg(long, env = "UAVSIM_WORKER_THREADS", default_value_t = 0)]
    worker_threads: usize,
    /// RPCs in flight at most; beyond it requests get RESOURCE_EXHAUSTED.
    #[arg(long, env = "UAVSIM_MAX_CONCURRENT_RPCS", default_value_t = 8192)]
    max_concurrent_rpcs: usize,
    /// Worlds over all live sessions at most.
    #[arg(long, env = "UAVSIM_MAX_TOTAL_WORLDS", default_value_t = 1 << 20)]
    max_total_worlds: usize,
    /// RPCs in flight at most on one connection; beyond it requests get RESOURCE_EXHAUSTED.
    #[arg(long, env = "UAVSIM_MAX_RPCS_PER_CONNECTION", default_value_t = 1024)]
    max_rpcs_per_connection: usize,
    /// HTTP/2 streams open at most on one connection (clients wait beyond it).
    #[arg(
        long,
        env = "UAVSIM_MAX_STREAMS_PER_CONNECTION",
        default_value_t = 2048
    )]
    max_streams_per_connection: u32,
    /// Require `authorization: Bearer <TOKEN>` on every RPC but health.
    #[arg(
        long,
        env = "UAVSIM_TOKEN",
        hide_env_values = true,
        conflicts_with = "token_file"
    )]
    token: Option<String>,
    /// Read the bearer token from this file (surrounding whitespace trimmed).
    #[arg(long, env = "UAVSIM_TOKEN_FILE")]
    token_file: Option<PathBuf>,
    /// A token that lists and closes every tenant's sessions.
    #[arg(long, env = "UAVSIM_ADMIN_TOKEN", hide_env_values = true)]
    admin_token: Option<String>,
    /// More tokens, one tenant a line: `NAME TOKEN [max_sessions=N]
    /// [max_worlds=N] [max_cost=N] [admin]`; a line starting with `#` is a comment, a `#`
    /// elsewhere is part of its field. A bad line, the name `admin`, or a
    /// name or token given twice refuses the file. Each tenant sees and
    /// reaches only its own sessions.
    #[arg(long, env = "UAVSIM_TENANTS_FILE")]
    tenants_file: Option<PathBuf>,
    /// Sessions at most for the unnamed tenant (--token, or every caller of
    /// an open server).
    #[arg(long, env = "UAVSIM_QUOTA_SESSIONS")]
    quota_sessions: Option<usize>,
    /// Worlds at most over the unnamed tenant's sessions.
    #[arg(long, env = "UAVSIM_QUOTA_WORLDS")]
    quota_worlds: Option<usize>,
    /// Work units per step at most over the unnamed tenant's sessions.
    #[arg(long, env = "UAVSIM_QUOTA_COST")]
    quota_cost: Option<u64>,
    /// Live connections at most; more are accepted and closed at once.
    #[arg(long, env = "UAVSIM_MAX_CONNECTIONS", default_value_t = 4096)]
    max_connections: usize,
    /// Seconds a new connection has to send the HTTP/2 preface.
    #[arg(long, env = "UAVSIM_HANDSHAKE_TIMEOUT", default_value_t = 10.0)]
    handshake_timeout: f64,
    /// Seconds a connection's ready replies may go unread before it is closed.
    #[arg(long, env = "UAVSIM_READER_TIMEOUT", default_value_t = 30.0)]
    reader_timeout: f64,
    /// Seconds between HTTP/2 keepalive PINGs to each client.
    #[arg(long, env = "UAVSIM_KEEPALIVE_INTERVAL", default_value_t = 10.0)]
    keepalive_interval: f64,
    /// Seconds a PING may go unanswered before the connection is closed.
    #[arg(long, env = "UAVSIM_KEEPALIVE_TIMEOUT", default_value_t = 20.0)]
    keepalive_timeout: f64,
    /// Unread reply bytes held at most per connection (beyond: RESOURCE_EXHAUSTED).
    #[arg(long, env = "UAVSIM_REPLY_BUDGET_PER_CONNECTION", default_value_t = 256 << 20)]
    reply_budget_per_connection: usize,
    /// Unread reply bytes held at most over all connections.
    #[arg(long, env = "UAVSIM_REPLY_BUDGET_TOTAL", default_value_t = 2 << 30)]
    reply_budget_total: usize,
    /// Serve TLS with this certificate chain (PEM); needs --tls-key.
    #[arg(long, env = "UAVSIM_TLS_CERT", requires = "tls_key")]
    tls_cert: Option<PathBuf>,
    /// The TLS private key (PEM).
    #[arg(long, env = "UAVSIM_TLS_KEY", requires = "tls_cert")]
    tls_key: Option<PathBuf>,
    /// Require client certificates signed by this CA (PEM): mutual TLS. Needs --tls-cert.
    #[arg(long, env = "UAVSIM_TLS_CLIENT_CA", requires = "tls_cert")]
    tls_client_ca: Option<PathBuf>,
    /// Serve Prometheus metrics on http://ADDR/metrics (off by default).
    #[arg(long, env = "UAVSIM_METRICS_LISTEN")]
    metrics_listen: Option<SocketAddr>,
    /// Serve the live web viewer of the sessions on http://ADDR/ (off by
    /// default; read-only, and it asks for --token like every RPC).
    #[arg(long, env = "UAVSIM_VIEWER_LISTEN")]
    viewer_listen: Option<SocketAddr>,
    /// Shared step-results regions one tenant may hold at once (each is a
    /// file descriptor; the server holds 256 at most over all tenants).
    #[arg(long, env = "UAVSIM_MAX_REGIONS_PER_TENANT", default_value_t = 64)]
    max_regions_per_tenant: usize,
    /// Serve no step doorbell: same-host clients then step over gRPC even
    /// with shared step results (the doorbell is a Linux abstract socket,
    /// open to processes of this user).
    #[arg(long, env = "UAVSIM_NO_DOORBELL")]
    no_doorbell: bool,
    /// Connections open at most on each of the viewer's and the metrics'
    /// listeners; more are closed at once.
    #[arg(long, env = "UAVSIM_HTTP_MAX_CONNECTIONS", default_value_t = 256)]
    http_max_connections: usize,
    /// Seconds a viewer or metrics connection has to send a whole request
    /// head (also the wait for its next request when kept alive).
    #[arg(long, env = "UAVSIM_HTTP_HEADER_TIMEOUT", default_value_t = 10.0)]
    http_header_timeout: f64,
    /// Seconds a viewer or metrics connection may move no bytes either way
    /// before it is closed (an event stream whose browser stopped reading;
    /// a quiet stream gets a keep-alive comment well within it).
    #[arg(long, env = "UAVSIM_HTTP_IDLE_TIMEOUT", default_value_t = 60.0)]
    http_idle_timeout: f64,
    /// Viewer event streams one tenant holds at most (of 32); beyond it 429.
    #[arg(long, env = "UAVSIM_VIEWER_STREAMS_PER_TENANT", default_value_t = 8)]
    viewer_streams_per_tenant: usize,
    /// Seconds a doorbell socket may send no frame before it is closed.
    #[arg(long, env = "UAVSIM_DOORBELL_IDLE_TIMEOUT", default_value_t = 600.0)]
    doorbell_idle_timeout: f64,
    /// Doorbell sockets one agent holds at most; a hello beyond it is refused.
    #[arg(long, env = "UAVSIM_DOORBELL_SOCKETS_PER_AGENT", default_value_t = 4)]
    doorbell_sockets_per_agent: usize,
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

fn positive_seconds(name: &str, s: f64) -> Result<Duration, String> {
    match seconds(name, s)? {
        d if d.is_zero() => Err(format!("--{name}: must be more than 0 s")),
        d => Ok(d),
    }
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

/// The tenants file, parsed strictly ([`auth::parse_tenants_file`]):
/// `others` are the `--token` and `--admin-token` it must not repeat.
fn tenants(args: &Args, others: &[&BearerToken]) -> Result<Vec<TenantToken>, String> {
    let Some(p) = &args.tenants_file else {
        return Ok(Vec::new());
    };
    let text = String::from_utf8(read("tenants-file", p)?)
        .map_err(|_| format!("--tenants-file {}: not UTF-8", p.display()))?;
    auth::parse_tenants_file(&text, others)
        .map_err(|e| format!("--tenants-file {} {e}", p.display()))
}

fn read(flag: &str, path: &Path) -> Result<Vec<u8>, String> {
    std::fs::read(path).map_err(|e| format!("--{flag} {}: {e}", path.display()))
}

fn token(args: &Args) -> Result<Option<BearerToken>, String> {
    let text = match (&args.token, &args.token_file) {
        (Some(t), _) => t.clone(),
        (None, Some(p)) => String::from_utf8(read("token-file", p)?)
            .map_err(|_| format!("--token-file {}: not UTF-8", p.display()))?,
        (None, None) => return Ok(None),
    };
    BearerToken::new(&text)
        .map(Some)
        .map_err(|e| format!("--token: {e}"))
}

fn tls(args: &Args) -> Result<Option<TlsConfig>, String> {
    let (Some(cert), Some(key)) = (&args.tls_cert, &args.tls_key) else {
        return Ok(None);
    };
    Ok(Some(TlsConfig {
        cert_pem: read("tls-cert", cert)?,
        key_pem: read("tls-key", key)?,
        client_ca_pem: match &args.tls_client_ca {
            Some(p) => Some(read("tls-client-ca", p)?),
            None => None,
        },
    }))
}

fn main() -> std::process::ExitCode {
    let cli = Cli::parse();
    // The health check (run every few seconds by container runtimes) makes
    // one call: a one-thread runtime spares it a worker thread per core.
    let mut runtime = if matches!(cli.command, Some(Command::Healthcheck(_))) {
        tokio::runtime::Builder::new_current_thread()
    } else {
        let mut rt = tokio::runtime::Builder::new_multi_thread();
        if cli.serve.worker_threads > 0 {
            rt.worker_threads(cli.serve.worker_threads);
        }
        rt
    };
    runtime.enable_all();
    match runtime.build() {
        Ok(rt) => rt.block_on(run(cli)),
        Err(e) => {
            eprintln!("uavsim-server: cannot start the async runtime: {e}");
            std::process::ExitCode::FAILURE
        }
    }
}

async fn run(cli: Cli) -> std::process::ExitCode {
    if let Some(Command::Healthcheck(h)) = cli.command {
        return healthcheck::run(h).await;
    }
    let args = cli.serve;
    init_tracing(&args);
    let config = (|| -> Result<ServerConfig, String> {
        let token = token(&args)?;
        let admin_token = args
            .admin_token
            .as_deref()
            .map(BearerToken::new)
            .transpose()
            .map_err(|e| format!("--admin-token: {e}"))?;
        if token.is_some() && token == admin_token {
            return Err("--admin-token: is the same as --token".into());
        }
        let others: Vec<&BearerToken> = token.iter().chain(&admin_token).collect();
        let tenants = tenants(&args, &others)?;
        Ok(ServerConfig {
            listen: args.listen,
            max_sessions: args.max_sessions,
            max_worlds_per_session: args.max_worlds,
            session_idle_ttl: seconds("session-ttl", args.session_ttl)?,
            barrier_deadline: seconds("barrier-deadline", args.barrier_deadline)?,
            max_message_bytes: args.max_message_bytes,
            shutdown_grace: seconds("shutdown-grace", args.shutdown_grace)?,
            inline_max_cost: args.inline_max_cost,
            max_tick_cost: args.max_tick_cost,
            tick_pool_nice: args.tick_pool_nice,
            max_concurrent_rpcs: args.max_concurrent_rpcs.max(1),
            max_total_worlds: args.max_total_worlds,
            max_concurrent_rpcs_per_connection: args.max_rpcs_per_connection.max(1),
            max_streams_per_connection: args.max_streams_per_connection.max(1),
            token,
            admin_token,
            tenants,
            default_quota: (args.quota_sessions, args.quota_worlds),
            default_quota_cost: args.quota_cost,
            max_connections: args.max_connections.max(1),
            handshake_timeout: seconds("handshake-timeout", args.handshake_timeout)?,
            reader_timeout: seconds("reader-timeout", args.reader_timeout)?,
            keepalive_interval: positive_seconds("keepalive-interval", args.keepalive_interval)?,
            keepalive_timeout: positive_seconds("keepalive-timeout", args.keepalive_timeout)?,
            reply_budget_per_connection: args.reply_budget_per_connection,
            reply_budget_total: args.reply_budget_total,
            tls: tls(&args)?,
            metrics_listen: args.metrics_listen,
            viewer_listen: args.viewer_listen,
            doorbell: !args.no_doorbell,
            http_max_connections: args.http_max_connections.max(1),
            http_header_timeout: positive_seconds("http-header-timeout", args.http_header_timeout)?,
            http_idle_timeout: positive_seconds("http-idle-timeout", args.http_idle_timeout)?,
            viewer_streams_per_tenant: args.viewer_streams_per_tenant.max(1),
            doorbell_idle_timeout: positive_seconds(
                "doorbell-idle-timeout",
                args.doorbell_idle_timeout,
            )?,
            doorbell_sockets_per_agent: args.doorbell_sockets_per_agent.max(1),
            max_regions_per_tenant: args.max_regions_per_tenant,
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
            tracing::error!("cannot start on {}: {e}", config.listen);
            eprintln!("uavsim-server: cannot start on {}: {e}", config.listen);
            return std::process::ExitCode::FAILURE;
        }
    };
    let addr = server.local_addr();
    tracing::info!(
        max_sessions = config.max_sessions,
        max_worlds = config.max_worlds_per_session,
        barrier_deadline_ms = config.barrier_deadline.as_millis() as u64,
        token = config.token.is_some(),
        tenants = config.tenants.len(),
        admin_token = config.admin_token.is_some(),
        tls = config.tls.is_some(),
        mutual_tls = config
            .tls
            .as_ref()
            .is_some_and(|t| t.client_ca_pem.is_some()),
        "uavsim-server listening on {addr}"
    );
    {
        let mut out = std::io::stdout().lock();
        let _ = writeln!(out, "uavsim-server listening on {addr}");
        if let Some(m) = server.metrics_addr() {
            tracing::info!("uavsim-server metrics on http://{m}/metrics");
            let _ = writeln!(out, "uavsim-server metrics on http://{m}/metrics");
        }
        if let Some(v) = server.viewer_addr() {
            tracing::info!("uavsim-server viewer on http://{v}/");
            let _ = writeln!(out, "uavsim-server viewer on http://{v}/");
        }
        let _ = out.flush();
    }
    signal.await;
    server.shutdown().await;
    std::process::ExitCode::SUCCESS
}
