//! A uniformly random agent: creates a session, resets it and steps it with
//! random actions, printing episode statistics.
//!
//! ```text
//! cargo run --release -p uavsim-client --example random_agent -- --address 127.0.0.1:50051 --worlds 8
//! ```

use std::collections::BTreeMap;

use clap::{Parser, ValueEnum};
use rand::{Rng, SeedableRng};
use uavsim_client::{Client, ClientOptions, OutcomeExt, Role, Scenario, SessionConfig};

#[derive(Clone, Copy, Debug, ValueEnum)]
enum ScenarioArg {
    /// Scenario 1: fly to a point.
    FlyToPoint,
    /// Scenario 2: fly to the point, evading a scripted interceptor.
    Evade,
    /// Scenario 3: the interceptor is a second UAV (flown here by the server's pilot).
    Intercept,
}

/// Steps a session with uniformly random actions in [0, 1] and prints
/// episode statistics.
#[derive(Parser, Debug)]
#[command(version)]
struct Args {
    /// Server address (host:port or http://host:port).
    #[arg(long, env = "UAVSIM_ADDRESS", default_value = "127.0.0.1:50051")]
    address: String,
    /// Bearer token sent with every call.
    #[arg(long, env = "UAVSIM_TOKEN")]
    token: Option<String>,
    /// Scenario to fly.
    #[arg(long, value_enum, default_value = "fly-to-point")]
    scenario: ScenarioArg,
    /// Number of worlds in the session.
    #[arg(long, default_value_t = 8)]
    worlds: u32,
    /// Steps to take.
    #[arg(long, default_value_t = 500)]
    steps: u64,
    /// Seed of the session and of the random actions.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Step over the pipelined StepStream instead of unary calls.
    #[arg(long)]
    stream: bool,
}

#[tokio::main]
async fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args = Args::parse();
    let opts = ClientOptions {
        bearer_token: args.token.clone(),
        ..ClientOptions::default()
    };
    let client = Client::connect_with(&args.address, opts).await?;
    let scenario = match args.scenario {
        ScenarioArg::FlyToPoint => Scenario::FlyToPoint,
        ScenarioArg::Evade => Scenario::Evade,
        ScenarioArg::Intercept => Scenario::Intercept,
    };
    let session = client
        .create_session(
            SessionConfig::new(scenario)
                .num_worlds(args.worlds)
                .seed(args.seed)
                .agent_roles([Role::Evader])
                .label("random_agent"),
        )
        .await?;
    println!(
        "session {} ({} worlds, {:?})",
        session.id(),
        session.num_worlds(),
        scenario
    );
    let agent = session.join(Role::Evader).await?;
    let n = agent.num_worlds();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(args.seed);
    let mut actions = vec![0.0; n * agent.action_size()];
    let mut returns = vec![0.0; n];
    let mut finished: Vec<f64> = Vec::new();
    let mut outcomes: BTreeMap<String, u64> = BTreeMap::new();
    let mut stream = if args.stream {
        Some(agent.stream().await?)
    } else {
        None
    };
    match &mut stream {
        Some(s) => s.reset(None, None).await?,
        None => agent.reset(None, None).await?,
    };
    let started = std::time::Instant::now();
    for _ in 0..args.steps {
        actions.iter_mut().for_each(|a| *a = rng.random::<f64>());
        let out = match &mut stream {
            Some(s) => s.step(&actions).await?,
            None => agent.step(&actions).await?,
        };
        for (i, ret) in returns.iter_mut().enumerate() {
            if out.was_reset(i) {
                continue; // NEXT_STEP autoreset: this step started a new episode.
            }
            *ret += out.rewards[i];
            if out.outcome[i].is_done() {
                finished.push(*ret);
                *ret = 0.0;
                *outcomes.entry(format!("{:?}", out.outcome[i])).or_default() += 1;
            }
        }
    }
    let secs = started.elapsed().as_secs_f64();
    if let Some(s) = stream {
        s.finish().await?;
    }
    let mean = if finished.is_empty() {
        f64::NAN
    } else {
        finished.iter().sum::<f64>() / finished.len() as f64
    };
    println!(
        "{} steps x {} worlds in {:.2} s ({:.0} steps/s); {} episodes ended, mean return {:.2}",
        args.steps,
        n,
        secs,
        args.steps as f64 / secs,
        finished.len(),
        mean
    );
    for (k, v) in &outcomes {
        println!("  {k}: {v}");
    }
    agent.leave().await?;
    session.close().await?;
    Ok(())
}
