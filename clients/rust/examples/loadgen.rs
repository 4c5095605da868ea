//! A load generator: N concurrent sessions, each stepped as fast as it goes
//! (unary calls or a pipelined StepStream) for a fixed time, then steps/s
//! and step latency percentiles from an HDR histogram.
//!
//! ```text
//! cargo run --release -p uavsim-client --example loadgen -- --sessions 8 --duration 10 --mode stream --depth 4
//! ```

use std::collections::VecDeque;
use std::time::{Duration, Instant};

use clap::{Parser, ValueEnum};
use hdrhistogram::Histogram;
use uavsim_client::{Client, ClientOptions, Role, Scenario, SessionConfig};

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
enum Mode {
    /// One unary Step call at a time per session.
    Unary,
    /// A StepStream per session with `--depth` requests in flight.
    Stream,
    /// One step at a time through the server's same-host step doorbell
    /// (shared results and a Unix socket; Linux, the server's host only).
    Doorbell,
}

/// Steps N concurrent sessions for a fixed time and prints throughput and
/// p50/p99/p99.9 step latency.
#[derive(Parser, Debug)]
#[command(version)]
struct Args {
    /// Server address (host:port or http://host:port).
    #[arg(long, env = "UAVSIM_ADDRESS", default_value = "127.0.0.1:50051")]
    address: String,
    /// Bearer token sent with every call.
    #[arg(long, env = "UAVSIM_TOKEN")]
    token: Option<String>,
    /// Concurrent sessions (one agent each).
    #[arg(long, default_value_t = 4)]
    sessions: usize,
    /// Worlds per session.
    #[arg(long, default_value_t = 1)]
    worlds: u32,
    /// 2 (the planar world) or 3 (the quadrotor world).
    #[arg(long, default_value_t = 2)]
    dimensions: u32,
    /// RK4 substeps per control period (the `substeps` setting; the
    /// server's default when unset).
    #[arg(long)]
    substeps: Option<u32>,
    /// Control periods per step.
    #[arg(long, default_value_t = 1)]
    action_repeat: u32,
    /// Seconds to run (after setup).
    #[arg(long, default_value_t = 10.0)]
    duration: f64,
    /// Unary steps or pipelined streams.
    #[arg(long, value_enum, default_value = "unary")]
    mode: Mode,
    /// Requests in flight per stream (stream mode).
    #[arg(long, default_value_t = 4)]
    depth: usize,
    /// One connection per session instead of one shared HTTP/2 connection.
    #[arg(long)]
    connection_per_session: bool,
    /// The client's tokio runtime: `multi` (one worker per core, what
    /// `#[tokio::main]` gives) or `current` (everything on the main thread).
    #[arg(long, value_enum, default_value = "multi")]
    runtime: RuntimeKind,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
enum RuntimeKind {
    /// tokio's multi-thread scheduler.
    Multi,
    /// tokio's current-thread scheduler: a single stepping loop then pays no
    /// hand-off between the calling task, tonic's buffer worker and the
    /// connection task, which share the one thread.
    Current,
}

struct Stats {
    hist: Histogram<u64>,
    steps: u64,
    errors: u64,
}

impl Stats {
    /// Counts one step that started at `t0`: its latency when it succeeded.
    fn tally<T, E>(&mut self, t0: Instant, r: Result<T, E>) {
        match r {
            Ok(_) => {
                record(&mut self.hist, t0.elapsed());
                self.steps += 1;
            }
            Err(_) => self.errors += 1,
        }
    }
}

fn new_hist() -> Histogram<u64> {
    // 1 us .. 60 s, 3 significant digits.
    Histogram::new_with_bounds(1, 60_000_000, 3).expect("histogram bounds")
}

fn record(hist: &mut Histogram<u64>, d: Duration) {
    hist.saturating_record((d.as_micros() as u64).max(1));
}

/// Start line shared by the tasks: every task sets up its session, then all
/// start stepping at the same instant and stop at `until`.
struct Start {
    ready: tokio::sync::Barrier,
    go: tokio::sync::Barrier,
    until: std::sync::OnceLock<Instant>,
}

async fn run_one(
    client: Client,
    args: &Args,
    index: usize,
    start: &Start,
) -> Result<Stats, uavsim_client::Error> {
    let setup = setup(client, args, index).await;
    start.ready.wait().await;
    start.go.wait().await;
    let (session, agent, actions) = setup?;
    let until = *start.until.get().expect("start time set");
    let stats = drive(&agent, &actions, args, until).await?;
    agent.leave().await?;
    session.close().await?;
    Ok(stats)
}

async fn setup(
    client: Client,
    args: &Args,
    index: usize,
) -> Result<(uavsim_client::Session, uavsim_client::Agent, Vec<f64>), uavsim_client::Error> {
    let mut config = SessionConfig::new(Scenario::FlyToPoint)
        .num_worlds(args.worlds)
        .seed(index as u64)
        .dimensions(args.dimensions)
        .action_repeat(args.action_repeat)
        .label(format!("loadgen-{index}"));
    if let Some(n) = args.substeps {
        config = config.setting("substeps", n.to_string());
    }
    let session = client.create_session(config).await?;
    let agent = session.join(Role::Evader).await?;
    // Roughly hover: episodes go on, the NEXT_STEP autoreset handles ends.
    let actions = vec![0.59; agent.num_worlds() * agent.action_size()];
    agent.reset(None, None).await?;
    Ok((session, agent, actions))
}

async fn drive(
    agent: &uavsim_client::Agent,
    actions: &[f64],
    args: &Args,
    until: Instant,
) -> Result<Stats, uavsim_client::Error> {
    let mut stats = Stats {
        hist: new_hist(),
        steps: 0,
        errors: 0,
    };
    match args.mode {
        Mode::Unary => {
            while Instant::now() < until {
                let t0 = Instant::now();
                stats.tally(t0, agent.step(actions).await);
            }
        }
        Mode::Doorbell => doorbell(agent, actions, until, &mut stats).await?,
        Mode::Stream => {
            let mut stream = agent.stream().await?;
            let mut sent: VecDeque<Instant> = VecDeque::new();
            loop {
                while sent.len() < args.depth.max(1) && Instant::now() < until {
                    stream.send_step(actions).await?;
                    sent.push_back(Instant::now());
                }
                let Some(t0) = sent.pop_front() else { break };
                stats.tally(t0, stream.recv().await?.result);
            }
            stream.finish().await?;
        }
    }
    Ok(stats)
}

#[cfg(target_os = "linux")]
async fn doorbell(
    agent: &uavsim_client::Agent,
    actions: &[f64],
    until: Instant,
    stats: &mut Stats,
) -> Result<(), uavsim_client::Error> {
    let mut bell = uavsim_client::Doorbell::connect(agent).await?;
    while Instant::now() < until {
        let t0 = Instant::now();
        stats.tally(t0, bell.step(actions).await);
    }
    Ok(())
}

#[cfg(not(target_os = "linux"))]
async fn doorbell(
    _: &uavsim_client::Agent,
    _: &[f64],
    _: Instant,
    _: &mut Stats,
) -> Result<(), uavsim_client::Error> {
    Err(tonic::Status::unimplemented("the step doorbell needs Linux").into())
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args = std::sync::Arc::new(Args::parse());
    let mut builder = match args.runtime {
        RuntimeKind::Multi => tokio::runtime::Builder::new_multi_thread(),
        RuntimeKind::Current => tokio::runtime::Builder::new_current_thread(),
    };
    builder.enable_all().build()?.block_on(run(args))
}

async fn run(args: std::sync::Arc<Args>) -> Result<(), Box<dyn std::error::Error>> {
    let opts = ClientOptions {
        bearer_token: args.token.clone(),
        ..ClientOptions::default()
    };
    let shared = Client::connect_with(&args.address, opts.clone()).await?;
    let info = shared.server_info().await?;
    println!(
        "server {} ({}), {} sessions x {} worlds, {:?}{}, {:.1} s",
        info.server_version,
        info.protocol_version,
        args.sessions,
        args.worlds,
        args.mode,
        if args.mode == Mode::Stream {
            format!(" depth {}", args.depth)
        } else {
            String::new()
        },
        args.duration
    );
    let mut clients = Vec::with_capacity(args.sessions);
    for _ in 0..args.sessions {
        clients.push(if args.connection_per_session {
            Client::connect_with(&args.address, opts.clone()).await?
        } else {
            shared.clone()
        });
    }
    // Setup (create/join/reset) is not timed: the clock starts once every
    // task is ready, and all stop at the same instant.
    let start = std::sync::Arc::new(Start {
        ready: tokio::sync::Barrier::new(args.sessions + 1),
        go: tokio::sync::Barrier::new(args.sessions + 1),
        until: std::sync::OnceLock::new(),
    });
    let tasks: Vec<_> = clients
        .into_iter()
        .enumerate()
        .map(|(i, c)| {
            let (args, start) = (args.clone(), start.clone());
            tokio::spawn(async move { run_one(c, &args, i, &start).await })
        })
        .collect();
    start.ready.wait().await;
    let started = Instant::now();
    let _ = start
        .until
        .set(started + Duration::from_secs_f64(args.duration));
    start.go.wait().await;
    let mut hist = new_hist();
    let (mut steps, mut errors) = (0u64, 0u64);
    for t in tasks {
        let s = t.await??;
        hist.add(&s.hist)?;
        steps += s.steps;
        errors += s.errors;
    }
    // Steps over the fixed window (the last in-flight replies land just after it).
    let secs = args.duration;
    println!(
        "steps: {steps} in {secs:.2} s = {:.0} steps/s ({:.0} world-steps/s), errors: {errors}",
        steps as f64 / secs,
        steps as f64 * f64::from(args.worlds) / secs
    );
    let ms = |us: u64| us as f64 / 1000.0;
    println!(
        "latency ms: p50 {:.3}  p99 {:.3}  p99.9 {:.3}  max {:.3}  mean {:.3}",
        ms(hist.value_at_quantile(0.50)),
        ms(hist.value_at_quantile(0.99)),
        ms(hist.value_at_quantile(0.999)),
        ms(hist.max()),
        hist.mean() / 1000.0
    );
    Ok(())
}
