//! How beatable is the scripted interceptor of scenario 2? Flies seeded
//! evade episodes with three hand-written evaders and prints their outcome
//! rates for the default interceptor and for faster ones:
//!
//! * `pilot`: `uavsim::Pilot`, straight to the target at its cruise speed.
//! * `fast`: the same at `--fast-cruise` m/s (default 32).
//! * `sidestep`: the pilot, plus a break turn at full acceleration across the
//!   interceptor's velocity whenever the time to go falls under `--break-s`.
//!
//! `cargo run --release -p uavsim --example evade_feasibility -- --episodes 300`
//!
//! Why it exists: the interceptor's ranges are ours to choose (the paper gives
//! none). This shows which ones leave the task winnable. Against an
//! interceptor faster than the UAV (36-45 m/s, the first default) no
//! hand-written evader reaches its target in more than 7% of episodes: once it
//! has closed in, no turn shakes it off, and an evader wins only by arriving
//! first. Against the default (15-20 m/s, still far more agile) the pilot
//! reaches 72%.

use std::collections::BTreeMap;

use uavsim::config::Range;
use uavsim::{Outcome, Pilot, Role, Scenario, SimConfig, World, WorldContext, OBS_SIZE};

struct Args {
    episodes: u64,
    seed: u64,
    break_s: f64,
    fast_cruise: f64,
    speeds: Vec<(f64, f64, f64, f64)>,
}

fn parse() -> Args {
    let mut a = Args {
        episodes: 300,
        seed: 1000,
        break_s: 3.0,
        fast_cruise: 32.0,
        speeds: vec![
            (15.0, 20.0, 20.0, 30.0),
            (20.0, 25.0, 20.0, 30.0),
            (25.0, 30.0, 20.0, 30.0),
            (30.0, 36.0, 15.0, 20.0),
            (36.0, 45.0, 20.0, 30.0),
        ],
    };
    let mut it = std::env::args().skip(1);
    while let Some(flag) = it.next() {
        let mut value = || it.next().expect("a value after the flag");
        match flag.as_str() {
            "--episodes" => a.episodes = value().parse().expect("--episodes N"),
            "--seed" => a.seed = value().parse().expect("--seed N"),
            "--fast-cruise" => a.fast_cruise = value().parse().expect("--fast-cruise M/S"),
            "--break-s" => a.break_s = value().parse().expect("--break-s SECONDS"),
            "--interceptor" => {
                // VMIN,VMAX,AMIN,AMAX (replaces the default sweep; repeatable).
                let v: Vec<f64> = value()
                    .split(',')
                    .map(|x| x.parse().expect("four numbers"))
                    .collect();
                assert_eq!(v.len(), 4, "--interceptor VMIN,VMAX,AMIN,AMAX");
                if a.speeds.len() == 5 {
                    a.speeds.clear();
                }
                a.speeds.push((v[0], v[1], v[2], v[3]));
            }
            _ => {
                println!(
                    "usage: evade_feasibility [--episodes N] [--seed N] [--break-s S] [--fast-cruise V] \
                     [--interceptor VMIN,VMAX,AMIN,AMAX]..."
                );
                std::process::exit(if flag == "--help" { 0 } else { 2 });
            }
        }
    }
    a
}

/// The sidestep evader's action, or `None` to leave it to the pilot.
fn sidestep(breaker: &Pilot, obs: &[f64; OBS_SIZE], break_s: f64) -> Option<[f64; 2]> {
    let beta = obs[3];
    let theta_v = obs[2] + beta;
    let (vx, vy) = (obs[4] * theta_v.cos(), obs[4] * theta_v.sin());
    let los = obs[11] + beta;
    let (rx, ry) = (obs[9] * los.cos(), obs[9] * los.sin()); // M - A
    let heading_m = los - obs[12];
    let (mvx, mvy) = (obs[10] * heading_m.cos(), obs[10] * heading_m.sin());
    let closing = -(rx * (mvx - vx) + ry * (mvy - vy)) / obs[9].max(1e-9);
    if closing <= 0.0 || obs[9] / closing >= break_s {
        return None;
    }
    // Across the interceptor's velocity, on the side the UAV already is.
    let (px, py) = (-mvy, mvx);
    let side = if -(rx * px + ry * py) >= 0.0 {
        1.0
    } else {
        -1.0
    };
    let n = px.hypot(py).max(1e-9);
    let (mut dx, mut dy) = (side * px / n * 30.0, side * py / n * 30.0);
    if obs[0] < 150.0 && dy < 0.0 {
        (dx, dy) = (-dx, -dy);
    }
    Some(breaker.track(obs, dx, dy))
}

fn main() {
    let args = parse();
    println!(
        "| interceptor speed (m/s) | a_M (m/s^2) | evader | reached | intercepted | crashed | time-out |"
    );
    println!("|---|---|---|---:|---:|---:|---:|");
    for &(vmin, vmax, amin, amax) in &args.speeds {
        let mut cfg = SimConfig::default();
        cfg.evade.speed = Range::new(vmin, vmax);
        cfg.evade.lateral_accel = Range::new(amin, amax);
        let ctx = WorldContext::new(cfg.clone(), Scenario::Evade);
        let pilot = Pilot::new(&cfg);
        let mut fast = pilot.clone();
        fast.cruise_speed = args.fast_cruise;
        let mut breaker = pilot.clone();
        breaker.max_accel = 12.0;
        breaker.velocity_gain = 3.0;
        for evader in ["pilot", "fast", "sidestep"] {
            let mut counts: BTreeMap<&str, u64> = BTreeMap::new();
            let mut obs = [0.0; OBS_SIZE];
            for ep in 0..args.episodes {
                let mut w = World::default();
                w.reset(&ctx, args.seed, ep, 0);
                let outcome = loop {
                    w.observe_role(&ctx, Role::Evader, &mut obs);
                    let a = match evader {
                        "sidestep" => sidestep(&breaker, &obs, args.break_s),
                        _ => None,
                    }
                    .unwrap_or_else(|| match evader {
                        "fast" => fast.act(&obs),
                        _ => pilot.act(&obs),
                    });
                    let rep = w.step(&ctx, [a, [0.0, 0.0]]);
                    if rep.outcome.is_done() {
                        break rep.outcome;
                    }
                };
                let key = match outcome {
                    Outcome::Reached => "reached",
                    Outcome::Intercepted => "intercepted",
                    Outcome::TimeLimit => "timeout",
                    _ => "crashed",
                };
                *counts.entry(key).or_default() += 1;
            }
            let rate = |k| counts.get(k).copied().unwrap_or(0) as f64 / args.episodes as f64;
            println!(
                "| {vmin}-{vmax} | {amin}-{amax} | {evader} | {:.2} | {:.2} | {:.2} | {:.2} |",
                rate("reached"),
                rate("intercepted"),
                rate("crashed"),
                rate("timeout")
            );
        }
    }
}
