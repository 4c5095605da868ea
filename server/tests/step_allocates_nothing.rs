//! A warm single-agent step allocates nothing in the server's own code: the
//! edge checks the actions' length, the session decodes them into a reused
//! buffer, steps inline and builds the reply's arrays from one reclaimed
//! buffer (`Session::step_single`).
//!
//! Allocations are counted per thread by a wrapping global allocator, so the
//! figure covers exactly the calls made on the test's thread.

use std::sync::Arc;
use std::time::Duration;

use uavsim::{AutoresetMode, Batch, BatchOptions, Role, Scenario, SimConfig, ACTION_SIZE};
use uavsim_proto::v1 as pb;
use uavsim_server::edge::Actions;
use uavsim_server::metrics::Metrics;
use uavsim_server::session::{Session, SessionOptions, TickKind};

#[path = "../../sim/tests/support/counting_alloc.rs"]
mod counting_alloc;
use counting_alloc::allocations;

fn session(scenario: Scenario, n: usize, autoreset: AutoresetMode) -> Arc<Session> {
    let mut opts = BatchOptions::new(scenario, n, 11);
    opts.autoreset = autoreset;
    let batch = Batch::new(SimConfig::default(), opts).unwrap();
    Arc::new(Session::with_metrics(
        batch,
        String::new(),
        SessionOptions {
            barrier_deadline: Duration::from_secs(5),
            inline_max_cost: uavsim_server::config::DEFAULT_INLINE_MAX_COST,
        },
        Some(Arc::new(Metrics::new())),
    ))
}

/// One step as the service drives the hot path: the edge's length check,
/// then the session (`None`: it wants the general path).
fn step(s: &Session, agent: &str, bytes: &[u8]) -> Option<pb::StepResponse> {
    let actions = Actions::checked(bytes, s.num_worlds(), s.action_size())
        .expect("actions of the right length");
    s.step_single(agent, actions).map(|r| {
        r.and_then(|reply| reply.into_step())
            .expect("step succeeds")
    })
}

/// Steps `steps` times through the hot path; returns the allocations made by
/// the steps after the first `warm` (and the last reply, dropped before the
/// next step as tonic drops it once encoded).
fn allocations_while_stepping(
    s: &Session,
    agent: &str,
    n: usize,
    warm: usize,
    steps: usize,
) -> u64 {
    // Alternating actions keep the UAVs moving and ending episodes (autoresets).
    let bytes: Vec<Vec<u8>> = [0.3, 0.9]
        .iter()
        .map(|&a: &f64| {
            (0..n * ACTION_SIZE)
                .flat_map(|i| if i % 2 == 0 { a } else { 1.0 - a }.to_le_bytes())
                .collect()
        })
        .collect();
    let mut before = 0;
    let mut dones = 0u64;
    for k in 0..steps {
        if k == warm {
            before = allocations();
        }
        let reply = step(s, agent, &bytes[(k / 7) % 2])
            .expect("a single-agent inline session takes the fast path");
        dones += reply.terminated.iter().filter(|&&b| b == 1).count() as u64;
        assert_eq!(
            reply.tick,
            k as u64 + 2,
            "tick counts the reset and every step"
        );
        drop(reply);
    }
    let spent = allocations() - before;
    assert!(
        dones > 0,
        "the run must include episode ends and autoresets"
    );
    spent
}

#[tokio::test(flavor = "current_thread")]
async fn warm_single_agent_steps_allocate_nothing() {
    for (scenario, autoreset) in [
        (Scenario::FlyToPoint, AutoresetMode::NextStep),
        (Scenario::Evade, AutoresetMode::SameStep),
        (Scenario::FlyToPoint, AutoresetMode::Disabled),
    ] {
        let n = 16;
        let s = session(scenario, n, autoreset);
        let (agent, _left) = s.join(Role::Evader, s.ownership().owner_token()).unwrap();
        let reset = TickKind::Reset {
            mask: None,
            seed: None,
        };
        s.submit(&agent, reset, Vec::new()).await.unwrap();
        if autoreset == AutoresetMode::Disabled {
            // Without autoreset a finished world refuses to step: stay short of episode ends
            // by checking only that 50 steps allocate nothing, then stop.
            let bytes: Vec<u8> = (0..n * ACTION_SIZE)
                .flat_map(|_| 0.59f64.to_le_bytes())
                .collect();
            for _ in 0..5 {
                drop(step(&s, &agent, &bytes).unwrap());
            }
            let before = allocations();
            for _ in 0..50 {
                drop(step(&s, &agent, &bytes).unwrap());
            }
            assert_eq!(allocations() - before, 0, "{scenario:?} {autoreset:?}");
            continue;
        }
        let spent = allocations_while_stepping(&s, &agent, n, 5, 3_000);
        assert_eq!(
            spent, 0,
            "{scenario:?} {autoreset:?}: {spent} allocations in 2,995 warm steps"
        );
    }
}

#[tokio::test(flavor = "current_thread")]
async fn a_reply_kept_alive_costs_a_fresh_buffer_not_a_wrong_reply() {
    let n = 4;
    let s = session(Scenario::FlyToPoint, n, AutoresetMode::NextStep);
    let (agent, _left) = s.join(Role::Evader, s.ownership().owner_token()).unwrap();
    let reset = TickKind::Reset {
        mask: None,
        seed: None,
    };
    s.submit(&agent, reset, Vec::new()).await.unwrap();
    let bytes: Vec<u8> = (0..n * ACTION_SIZE)
        .flat_map(|_| 0.7f64.to_le_bytes())
        .collect();
    // A whole reply held across the next steps.
    let first = step(&s, &agent, &bytes).unwrap();
    let copy = first.clone();
    let copied_bytes = (first.observations.to_vec(), first.rewards.to_vec());
    // Only one field of another reply held (the rest dropped at once).
    let kept_rewards = step(&s, &agent, &bytes).unwrap().rewards;
    let kept_copy = kept_rewards.to_vec();
    for _ in 0..20 {
        drop(step(&s, &agent, &bytes).unwrap());
    }
    assert_eq!(first, copy);
    assert_eq!(first.observations.to_vec(), copied_bytes.0);
    assert_eq!(first.rewards.to_vec(), copied_bytes.1);
    assert_eq!(kept_rewards.to_vec(), kept_copy);
    let last = step(&s, &agent, &bytes).unwrap();
    assert_ne!(
        first.observations, last.observations,
        "the UAVs moved between steps"
    );
}

#[tokio::test(flavor = "current_thread")]
async fn two_agent_and_large_sessions_take_the_barrier_path() {
    let s = session(Scenario::Intercept, 2, AutoresetMode::NextStep);
    let (agent, _left) = s.join(Role::Evader, s.ownership().owner_token()).unwrap();
    assert!(step(&s, &agent, &[0u8; 2 * ACTION_SIZE * 8]).is_none());
    // The fewest worlds whose step is over the inline budget.
    let per_world = uavsim::TickCost::step(Scenario::FlyToPoint, 2, 1, 2, 1).units();
    let n = (uavsim_server::config::DEFAULT_INLINE_MAX_COST / per_world + 1) as usize;
    let big = session(Scenario::FlyToPoint, n, AutoresetMode::NextStep);
    let (agent, _left) = big
        .join(Role::Evader, big.ownership().owner_token())
        .unwrap();
    assert!(step(&big, &agent, &vec![0u8; n * ACTION_SIZE * 8]).is_none());
}
