//! Cross-process self-play on scenario 3 (intercept). Run it twice:
//!
//! ```text
//! # terminal 1: creates the session, prints its join ticket, plays the evader
//! cargo run --release -p uavsim-client --example self_play -- --create
//! # terminal 2: joins that session as the interceptor
//! cargo run --release -p uavsim-client --example self_play -- --join <JOIN_TICKET>
//! ```
//!
//! The join ticket (`<session_id>:<join_secret>`) is what lets the second
//! process in: the server refuses a join by bare session id from any client
//! but the creator, and the ticket cannot close the session.
//!
//! Both sides fly the sim crate's baseline pilot: the evader towards its
//! target point, the interceptor towards its own target, which the server
//! defines as the evader's current position. Both step the same number of
//! ticks; each tick completes once both processes have sent their actions.

use std::collections::BTreeMap;
use std::time::{Duration, Instant};

use clap::Parser;
use uavsim_client::{
    Agent, Client, ClientOptions, Error, ObservationScaling, OutcomeExt, Role, Scenario, Session,
    SessionConfig, StepOutput,
};

/// Two-process self-play on the intercept scenario: `--create` makes the
/// session and plays the evader, `--join TICKET` plays the interceptor.
#[derive(Parser, Debug)]
#[command(version)]
#[command(group(clap::ArgGroup::new("side").required(true).args(["create", "join"])))]
struct Args {
    /// Server address (host:port or http://host:port).
    #[arg(long, env = "UAVSIM_ADDRESS", default_value = "127.0.0.1:50051")]
    address: String,
    /// Bearer token sent with every call.
    #[arg(long, env = "UAVSIM_TOKEN")]
    token: Option<String>,
    /// Create an intercept session, print its join ticket and play the
    /// evader.
    #[arg(long)]
    create: bool,
    /// Join the session of this join ticket (`<session_id>:<join_secret>`,
    /// printed by `--create`) as the interceptor.
    #[arg(long, value_name = "JOIN_TICKET")]
    join: Option<String>,
    /// Number of worlds (with --create).
    #[arg(long, default_value_t = 8)]
    worlds: u32,
    /// Session seed (with --create).
    #[arg(long, default_value_t = 3)]
    seed: u64,
    /// Ticks to step (both sides must use the same number).
    #[arg(long, default_value_t = 400)]
    ticks: u64,
    /// Seconds to wait for the partner to join (with --create) and to leave.
    #[arg(long, default_value_t = 60)]
    wait_secs: u64,
}

/// Retries a tick while the partner is late (DEADLINE_EXCEEDED: nothing
/// advanced), up to `deadline`.
async fn with_retry<T, F, Fut>(deadline: Instant, mut f: F) -> Result<T, Error>
where
    F: FnMut() -> Fut,
    Fut: std::future::Future<Output = Result<T, Error>>,
{
    loop {
        match f().await {
            Err(e) if e.is_retryable_tick_timeout() && Instant::now() < deadline => continue,
            other => return other,
        }
    }
}

async fn wait_for(
    session: &Session,
    timeout: Duration,
    what: &str,
    cond: impl Fn(&[Role]) -> bool,
) -> Result<(), Error> {
    let end = Instant::now() + timeout;
    loop {
        let info = session.info().await?;
        if cond(&info.joined_roles) {
            return Ok(());
        }
        if Instant::now() > end {
            return Err(Error::InvalidArgument(format!(
                "timed out waiting for {what}"
            )));
        }
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
}

async fn play(agent: &Agent, ticks: u64, wait: Duration) -> Result<BTreeMap<String, u64>, Error> {
    let cfg: uavsim::SimConfig =
        serde_json::from_str(&agent.spec().config_json).unwrap_or_default();
    let pilot = uavsim::Pilot::new(&cfg);
    let (n, w) = (agent.num_worlds(), agent.observation_size());
    let mut obs = with_retry(Instant::now() + wait, || agent.reset(None, None))
        .await?
        .observations;
    let mut actions = vec![0.0; n * 2];
    let mut outcomes = BTreeMap::new();
    for _ in 0..ticks {
        for i in 0..n {
            actions[2 * i..2 * i + 2].copy_from_slice(&pilot.act(&obs[i * w..(i + 1) * w]));
        }
        let out: StepOutput = with_retry(Instant::now() + wait, || agent.step(&actions)).await?;
        for (i, o) in out.outcome.iter().enumerate() {
            if o.is_done() && !out.was_reset(i) {
                *outcomes.entry(format!("{o:?}")).or_insert(0u64) += 1;
            }
        }
        obs = out.observations;
    }
    Ok(outcomes)
}

fn print_summary(role: &str, ticks: u64, outcomes: &BTreeMap<String, u64>, secs: f64) {
    let episodes: u64 = outcomes.values().sum();
    println!("{role}: {ticks} ticks in {secs:.2} s, {episodes} episodes ended");
    for (k, v) in outcomes {
        println!("  {k}: {v}");
    }
}

#[tokio::main]
async fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args = Args::parse();
    let opts = ClientOptions {
        bearer_token: args.token.clone(),
        ..ClientOptions::default()
    };
    let client = Client::connect_with(&args.address, opts).await?;
    let wait = Duration::from_secs(args.wait_secs);
    let started = Instant::now();
    if let Some(ticket) = &args.join {
        let session = client.open_session(ticket).await?;
        let agent = session.join(Role::Interceptor).await?;
        println!("joined session {} as interceptor", session.id());
        let outcomes = play(&agent, args.ticks, wait).await?;
        print_summary(
            "interceptor",
            args.ticks,
            &outcomes,
            started.elapsed().as_secs_f64(),
        );
        agent.leave().await?;
    } else {
        let session = client
            .create_session(
                SessionConfig::new(Scenario::Intercept)
                    .num_worlds(args.worlds)
                    .seed(args.seed)
                    .scaling(ObservationScaling::Raw)
                    .agent_roles([Role::Evader, Role::Interceptor])
                    .label("self_play"),
            )
            .await?;
        // The first line is the join ticket, for scripts:
        // `--join $(head -1 | cut -d' ' -f2)`.
        let ticket = session
            .join_ticket()
            .ok_or("the server returned no join secret (an older server?)")?;
        println!("join_ticket: {ticket}");
        println!("session_id: {}", session.id());
        let agent = session.join(Role::Evader).await?;
        wait_for(&session, wait, "the interceptor to join", |r| {
            r.contains(&Role::Interceptor)
        })
        .await?;
        let outcomes = play(&agent, args.ticks, wait).await?;
        print_summary(
            "evader",
            args.ticks,
            &outcomes,
            started.elapsed().as_secs_f64(),
        );
        agent.leave().await?;
        // Let the partner collect its last tick and leave before closing.
        let _ = wait_for(&session, wait, "the interceptor to leave", |r| r.is_empty()).await;
        session.close().await?;
    }
    Ok(())
}
