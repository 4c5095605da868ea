//! Step rewards telescope: over an episode they sum to dt_min(s0) -
//! dt_min(sn) plus the terminal adjustment (bonus or -100), for every role.

use uavsim::{
    AutoresetMode, Batch, BatchOptions, Outcome, Pilot, Role, Scenario, SimConfig, OBS_SIZE,
};

fn run(scenario: Scenario, seed: u64, steps: usize, random: bool) -> Vec<Outcome> {
    let mut outcomes = Vec::new();
    let cfg = SimConfig::default();
    let pilot = Pilot::new(&cfg);
    let n = 8;
    let mut opts = BatchOptions::new(scenario, n, seed);
    opts.autoreset = AutoresetMode::Disabled;
    let mut batch = Batch::new(cfg.clone(), opts).unwrap();
    batch.reset(None, None).unwrap();
    let roles = batch.roles();
    let start: Vec<Vec<f64>> = roles.iter().map(|r| batch.dt_min(*r).to_vec()).collect();
    let mut sum = vec![vec![0.0; n]; roles.len()];
    let mut ended = vec![false; n];
    let mut state = seed;
    for _ in 0..steps {
        if ended.iter().all(|e| *e) {
            break;
        }
        let mut acts: Vec<Vec<f64>> = Vec::new();
        for r in roles {
            let obs = batch.observations(*r);
            let mut a = vec![0.0; 2 * n];
            for i in 0..n {
                let p = pilot.act_as(*r, &obs[i * OBS_SIZE..(i + 1) * OBS_SIZE]);
                for k in 0..2 {
                    a[2 * i + k] = if random {
                        // xorshift: uniform actions in [0, 1], which spin
                        // the UAV or drop it out of the arena.
                        state ^= state << 13;
                        state ^= state >> 7;
                        state ^= state << 17;
                        (state % 1001) as f64 / 1000.0
                    } else {
                        p[k]
                    };
                }
            }
            acts.push(a);
        }
        // Keep stepping running worlds; ended worlds are reset and ignored.
        if ended.iter().any(|e| *e) {
            batch.reset(Some(&ended), None).unwrap();
        }
        let refs: Vec<&[f64]> = acts.iter().map(|a| a.as_slice()).collect();
        batch.step(&refs).unwrap();
        for i in 0..n {
            if ended[i] {
                continue;
            }
            for (k, r) in roles.iter().enumerate() {
                sum[k][i] += batch.rewards(*r)[i];
            }
            let o = batch.outcomes()[i];
            if o.is_done() {
                ended[i] = true;
                outcomes.push(o);
                let w = batch.world(i).unwrap();
                for (k, r) in roles.iter().enumerate() {
                    let end = batch.dt_min(*r)[i];
                    let mut adjust = 0.0;
                    match (o, r) {
                        (Outcome::Reached, Role::Evader) => {
                            adjust = w.terminal_bonus(batch.context().unwrap(), end);
                            assert!(adjust > 0.0);
                        }
                        (Outcome::Intercepted, Role::Evader) => adjust = -100.0,
                        (Outcome::Intercepted, Role::Interceptor) => adjust = 100.0,
                        (Outcome::EvaderOutOfBounds | Outcome::EvaderSpin, Role::Evader) => {
                            adjust = -100.0
                        }
                        (
                            Outcome::InterceptorOutOfBounds | Outcome::InterceptorSpin,
                            Role::Interceptor,
                        ) => adjust = -100.0,
                        _ => {}
                    }
                    let want = start[k][i] - end + adjust;
                    let got = sum[k][i];
                    assert!(
                        (got - want).abs() <= 1e-9 * (1.0 + start[k][i].abs()),
                        "{scenario:?} world {i} role {r}: sum {got} vs {want} ({o:?})"
                    );
                }
            }
        }
    }
    // Worlds still running telescope without any adjustment.
    for i in 0..n {
        if !ended[i] {
            for (k, r) in roles.iter().enumerate() {
                let want = start[k][i] - batch.dt_min(*r)[i];
                assert!((sum[k][i] - want).abs() <= 1e-9 * (1.0 + start[k][i].abs()));
            }
        }
    }
    outcomes
}

#[test]
fn fly_to_point_rewards_telescope() {
    let o = run(Scenario::FlyToPoint, 11, 20_000, false);
    assert!(
        o.iter().filter(|o| **o == Outcome::Reached).count() >= 6,
        "{o:?}"
    );
}

#[test]
fn noisy_flight_rewards_telescope() {
    // Uniform random actions: the episodes end by spin or leaving the
    // arena, and run() checks the -100 adjustment.
    let o = run(Scenario::FlyToPoint, 12, 3_000, true);
    assert!(
        o.iter()
            .any(|o| matches!(o, Outcome::EvaderSpin | Outcome::EvaderOutOfBounds)),
        "{o:?}"
    );
}

#[test]
fn evade_rewards_telescope() {
    let o = run(Scenario::Evade, 13, 6_000, false);
    assert!(o.contains(&Outcome::Intercepted), "{o:?}");
}

#[test]
fn intercept_rewards_telescope_for_both_roles() {
    // Both UAVs flown by the pilot: the interceptor chases the evader.
    let o = run(Scenario::Intercept, 14, 6_000, false);
    assert!(
        o.contains(&Outcome::Intercepted),
        "the pursuing pilot never intercepted: {o:?}"
    );
    println!("{o:?}");
}
