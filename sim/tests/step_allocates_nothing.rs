//! `World::step` and a warm `Batch::step` (autoresets included, every
//! scenario and autoreset mode) make no heap allocation.
//!
//! Allocations are counted per thread by a wrapping global allocator, and the
//! batch is stepped serially so that all its work runs on the test's thread.

use uavsim::{
    AutoresetMode, Batch, BatchOptions, Scenario, SimConfig, World, WorldContext, ACTION_SIZE,
};

#[path = "support/counting_alloc.rs"]
mod counting_alloc;
use counting_alloc::allocations;

#[test]
fn world_step_and_reset_allocate_nothing() {
    for scenario in [Scenario::FlyToPoint, Scenario::Evade, Scenario::Intercept] {
        let ctx = WorldContext::new(SimConfig::default(), scenario);
        let mut w = World::default();
        w.reset(&ctx, 5, 0, 0);
        let before = allocations();
        let mut episodes = 0;
        for k in 0..20_000u64 {
            let a = if (k / 9) % 2 == 0 { 0.35 } else { 0.85 };
            let rep = w.step(&ctx, [[a, 1.0 - a], [a, a]]);
            if rep.outcome.is_done() {
                episodes += 1;
                w.reset(&ctx, 5, 0, episodes);
            }
        }
        assert!(episodes > 0, "{scenario}: the run must end episodes");
        assert_eq!(allocations() - before, 0, "{scenario}");
    }
}

#[test]
fn warm_batch_step_allocates_nothing() {
    for scenario in [Scenario::FlyToPoint, Scenario::Evade, Scenario::Intercept] {
        for autoreset in [AutoresetMode::NextStep, AutoresetMode::SameStep] {
            let n = 32;
            let mut opts = BatchOptions::new(scenario, n, 9);
            opts.autoreset = autoreset;
            opts.parallel = false;
            let mut batch = Batch::new(SimConfig::default(), opts).unwrap();
            batch.reset(None, None).unwrap();
            let roles = batch.agent_roles().len();
            let acts = [vec![0.35; n * ACTION_SIZE], vec![0.85; n * ACTION_SIZE]];
            let step = |batch: &mut Batch, k: usize| {
                let a = acts[(k / 9) % 2].as_slice();
                let arrays = [a, a];
                batch.step(&arrays[..roles]).unwrap();
            };
            for k in 0..5 {
                step(&mut batch, k);
            }
            let before = allocations();
            let mut done = 0;
            for k in 5..3_000 {
                step(&mut batch, k);
                done += batch.terminated().iter().filter(|&&t| t).count();
            }
            assert!(
                done > 0,
                "{scenario} {autoreset:?}: the run must end episodes"
            );
            assert_eq!(allocations() - before, 0, "{scenario} {autoreset:?}");
        }
    }
}
