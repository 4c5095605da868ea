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
