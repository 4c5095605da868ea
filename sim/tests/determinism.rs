//! The same seed and actions give bit-identical episodes whatever the batch
//! size, the thread count or parallel stepping.

use uavsim::{Batch, BatchOptions, Role, Scenario, SimConfig};

fn trajectory(scenario: Scenario, n: usize, parallel: bool, steps: usize) -> Vec<Vec<u64>> {
    let mut opts = BatchOptions::new(scenario, n, 77);
    opts.parallel = parallel;
    let mut batch = Batch::new(SimConfig::default(), opts).unwrap();
    batch.reset(None, None).unwrap();
    let roles = batch.agent_roles();
    // Actions depend only on (world, step), not on n.
    let mut rows = vec![Vec::new(); n];
    for t in 0..steps {
        let acts: Vec<Vec<f64>> = roles
            .iter()
            .map(|r| {
                (0..2 * n)
                    .map(|k| {
                        let world = k / 2;
                        0.55 + 0.1
                            * (((world * 31 + t * 7 + k % 2 + r.index() * 3) % 17) as f64 / 17.0)
                    })
                    .collect()
            })
            .collect();
        let refs: Vec<&[f64]> = acts.iter().map(|a| a.as_slice()).collect();
        batch.step(&refs).unwrap();
        for (i, row) in rows.iter_mut().enumerate() {
            for r in batch.roles() {
                row.extend(
                    batch.observations(*r)[i * 13..(i + 1) * 13]
                        .iter()
                        .map(|v| v.to_bits()),
                );
                row.push(batch.rewards(*r)[i].to_bits());
            }
            row.push(batch.outcomes()[i] as u64);
        }
    }
    rows
}

#[test]
fn batch_size_and_threads_do_not_change_episodes() {
    for scenario in [Scenario::FlyToPoint, Scenario::Evade, Scenario::Intercept] {
        let big = trajectory(scenario, 600, true, 60);
        let serial = trajectory(scenario, 600, false, 60);
        let small = trajectory(scenario, 5, false, 60);
        assert_eq!(big, serial, "{scenario:?}: parallel and serial differ");
        assert_eq!(
            &big[..5],
            &small[..],
            "{scenario:?}: batch size changes worlds"
        );
    }
}

#[test]
fn a_dedicated_thread_pool_gives_the_same_bits() {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(3)
        .build()
        .unwrap();
    let a = pool.install(|| trajectory(Scenario::Intercept, 520, true, 40));
    let b = trajectory(Scenario::Intercept, 520, false, 40);
    assert_eq!(a, b);
}

#[test]
fn different_seeds_differ() {
    let a = trajectory(Scenario::FlyToPoint, 3, false, 2);
    let mut opts = BatchOptions::new(Scenario::FlyToPoint, 3, 78);
    opts.parallel = false;
    let mut batch = Batch::new(SimConfig::default(), opts).unwrap();
    batch.reset(None, None).unwrap();
    let obs0 = batch.observations(Role::Evader)[0].to_bits();
    assert_ne!(a[0][0], obs0, "seed 78 reproduced seed 77's start");
}

#[test]
fn reset_with_the_same_seed_replays_the_episode() {
    let mut batch = Batch::new(
        SimConfig::default(),
        BatchOptions::new(Scenario::Evade, 4, 5),
    )
    .unwrap();
    batch.reset(None, Some(99)).unwrap();
    let first = batch.observations(Role::Evader).to_vec();
    batch.step(&[&[0.6; 8]]).unwrap();
    batch.reset(None, None).unwrap();
    assert_ne!(
        batch.observations(Role::Evader),
        &first[..],
        "next episode must differ"
    );
    batch.reset(None, Some(99)).unwrap();
    assert_eq!(batch.observations(Role::Evader), &first[..]);
}

#[test]
fn a_batch_split_with_first_world_index_replays_the_whole() {
    // 7 worlds as one batch, and as batches of 3 + 4 with first_world_index
    // 0 and 3 (what replicas do): identical bits, episodes after autoreset included.
    let cfg = SimConfig {
        time_limit: uavsim::config::TimeLimit {
            factor: 0.0,
            margin: 0.5,
            cap: 10.0,
        },
        ..SimConfig::default()
    };
    let make = |n: usize, first: u64| {
        let mut opts = BatchOptions::new(Scenario::Evade, n, 31);
        opts.first_world_index = first;
        let mut b = Batch::new(cfg.clone(), opts).unwrap();
        b.reset(None, None).unwrap();
        b
    };
    let mut whole = make(7, 0);
    let mut parts = [make(3, 0), make(4, 3)];
    for t in 0..40 {
        let act = |n: usize, first: usize| -> Vec<f64> {
            (0..2 * n)
                .map(|k| 0.56 + 0.05 * (((first + k / 2) * 13 + t + k % 2) % 5) as f64 / 5.0)
                .collect()
        };
        whole.step(&[&act(7, 0)]).unwrap();
        parts[0].step(&[&act(3, 0)]).unwrap();
        parts[1].step(&[&act(4, 3)]).unwrap();
        let joined: Vec<u64> = parts
            .iter()
            .flat_map(|p| {
                p.observations(Role::Evader)
                    .iter()
                    .map(|v| v.to_bits())
                    .collect::<Vec<_>>()
            })
            .collect();
        let want: Vec<u64> = whole
            .observations(Role::Evader)
            .iter()
            .map(|v| v.to_bits())
            .collect();
        assert_eq!(joined, want, "step {t}");
    }
    assert!(
        whole.world(0).unwrap().episode() > 0,
        "the test must cross an autoreset"
    );
}
