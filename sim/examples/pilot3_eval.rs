//! The 3-D baseline pilot on the episodes a server session of that seed
//! runs (world i, episode 0 of `seed`), as `uavsim.evaluate` flies a policy:
//! its outcome counts and success rate as one JSON line. In intercept the
//! pilot flies both quadrotors.
//! `cargo run --release -p uavsim --example pilot3_eval -- [seed] [episodes] [scenario]`
//! (defaults 1000, 500, fly_to_point).

use std::collections::BTreeMap;

use uavsim::world3d::{Pilot3, Quad3Params, World3, World3Context, OBS3_SIZE};
use uavsim::{Outcome, Role, Scenario, SimConfig};

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let seed: u64 = args
        .first()
        .map_or(1000, |s| s.parse().expect("seed: an integer"));
    let episodes: u64 = args
        .get(1)
        .map_or(500, |s| s.parse().expect("episodes: an integer"));
    let scenario = match args.get(2).map_or("fly_to_point", String::as_str) {
        "evade" => Scenario::Evade,
        "intercept" => Scenario::Intercept,
        _ => Scenario::FlyToPoint,
    };
    let cfg = SimConfig::default();
    let quad = Quad3Params::matching(&cfg.uav);
    let pilot = Pilot3::new(&cfg, &quad);
    let ctx = World3Context::new(cfg, quad, scenario).expect("valid settings");
    let mut tally: BTreeMap<String, u64> = BTreeMap::new();
    let (mut obs, mut seen) = ([0.0; OBS3_SIZE], [0.0; OBS3_SIZE]);
    let mut reached = 0;
    for i in 0..episodes {
        let mut w = World3::default();
        w.reset(&ctx, seed, i, 0);
        let outcome = loop {
            w.observe_role(&ctx, Role::Evader, &mut obs);
            w.observe_role(&ctx, Role::Interceptor, &mut seen);
            let actions = [
                pilot.act_as(Role::Evader, &obs),
                pilot.act_as(Role::Interceptor, &seen),
            ];
            let rep = w.step_roles(&ctx, &actions);
            if rep.outcome.is_done() {
                break rep.outcome;
            }
        };
        reached += u64::from(outcome == Outcome::Reached);
        *tally.entry(format!("{outcome:?}")).or_default() += 1;
    }
    let counts: Vec<String> = tally.iter().map(|(k, v)| format!("\"{k}\":{v}")).collect();
    println!(
        "{{\"scenario\":\"{scenario}\",\"seed\":{seed},\"episodes\":{episodes},\"success_rate\":{},\"outcomes\":{{{}}}}}",
        reached as f64 / episodes as f64,
        counts.join(",")
    );
}
