//! The sim crate's baseline [`uavsim::Pilot`] flying scenario 1 (fly to a
//! point) remotely over N worlds: one episode per world, then the success
//! rate.
//!
//! ```text
//! cargo run --release -p uavsim-client --example pilot -- --address 127.0.0.1:50051 --worlds 64
//! ```

use std::collections::BTreeMap;

use clap::Parser;
use uavsim_client::{
    Client, ClientOptions, ObservationScaling, Outcome, OutcomeExt, Role, Scenario, SessionConfig,
};

/// Flies the baseline pilot over N worlds of scenario 1, one episode each,
/// and prints the success rate (episodes that reached their target).
#[derive(Parser, Debug)]
#[command(version)]
struct Args {
    /// Server address (host:port or http://host:port).
    #[arg(long, env = "UAVSIM_ADDRESS", default_value = "127.0.0.1:50051")]
    address: String,
    /// Bearer token sent with every call.
    #[arg(long, env = "UAVSIM_TOKEN")]
    token: Option<String>,
    /// Number of worlds (one episode each).
    #[arg(long, default_value_t = 64)]
    worlds: u32,
    /// Session seed.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Give up after this many steps (episodes are truncated by the server's
    /// time limit long before the default).
    #[arg(long, default_value_t = 100_000)]
    max_steps: u64,
    /// Step over the StepStream instead of unary calls.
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
    let session = client
        .create_session(
            SessionConfig::new(Scenario::FlyToPoint)
                .num_worlds(args.worlds)
                .seed(args.seed)
                .scaling(ObservationScaling::Raw)
                .label("pilot"),
        )
        .await?;
    // Fly with the session's own settings when the server's JSON parses as
    // the sim crate's config (it should), the defaults otherwise.
    let cfg: uavsim::SimConfig =
        serde_json::from_str(&session.spec().config_json).unwrap_or_else(|e| {
            eprintln!(
                "warning: session config_json did not parse ({e}); using SimConfig::default()"
            );
            uavsim::SimConfig::default()
        });
    let pilot = uavsim::Pilot::new(&cfg);
    let agent = session.join(Role::Evader).await?;
    let (n, obs_size) = (agent.num_worlds(), agent.observation_size());
    assert_eq!(obs_size, uavsim::OBS_SIZE, "observation width");
    let mut stream = if args.stream {
        Some(agent.stream().await?)
    } else {
        None
    };
    let mut obs = match &mut stream {
        Some(s) => s.reset(None, None).await?.observations,
        None => agent.reset(None, None).await?.observations,
    };
    let started = std::time::Instant::now();
    let mut actions = vec![0.0; n * 2];
    let mut result: Vec<Option<(Outcome, u32)>> = vec![None; n];
    let mut steps = 0u64;
    let mut remaining = n;
    while remaining > 0 && steps < args.max_steps {
        for i in 0..n {
            let a = pilot.act(&obs[i * obs_size..(i + 1) * obs_size]);
            actions[2 * i..2 * i + 2].copy_from_slice(&a);
        }
        let out = match &mut stream {
            Some(s) => s.step(&actions).await?,
            None => agent.step(&actions).await?,
        };
        steps += 1;
        for (i, r) in result.iter_mut().enumerate() {
            if r.is_none() && out.outcome[i].is_done() {
                let len = out.episode_steps.get(i).copied().unwrap_or(steps as u32);
                *r = Some((out.outcome[i], len));
                remaining -= 1;
            }
        }
        obs = out.observations;
    }
    let secs = started.elapsed().as_secs_f64();
    if let Some(s) = stream {
        s.finish().await?;
    }
    let mut counts: BTreeMap<String, usize> = BTreeMap::new();
    for r in &result {
        let k = r.map_or("Unfinished".to_string(), |(o, _)| format!("{o:?}"));
        *counts.entry(k).or_default() += 1;
    }
    let reached: Vec<u32> = result
        .iter()
        .flatten()
        .filter(|(o, _)| *o == Outcome::Reached)
        .map(|r| r.1)
        .collect();
    let rate = reached.len() as f64 / n as f64;
    println!(
        "{steps} steps x {n} worlds in {secs:.2} s ({:.0} steps/s, {:.0} world-steps/s)",
        steps as f64 / secs,
        steps as f64 * n as f64 / secs
    );
    for (k, v) in &counts {
        println!("  {k}: {v}");
    }
    if !reached.is_empty() {
        let mean = reached.iter().map(|&s| s as f64).sum::<f64>() / reached.len() as f64;
        println!(
            "mean steps to reach: {mean:.0} ({:.1} s simulated)",
            mean * session.spec().control_period
        );
    }
    println!("success rate: {}/{} = {:.3}", reached.len(), n, rate);
    agent.leave().await?;
    session.close().await?;
    Ok(())
}
