//! Under any action sequence in [0, 1], every state, observation, reward and
//! dt_min stays finite (property test).

use proptest::prelude::*;
use uavsim::{Batch, BatchOptions, Scenario, SimConfig};

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

    #[test]
    fn any_actions_keep_everything_finite(
        seed in any::<u64>(),
        scenario in prop_oneof![Just(Scenario::FlyToPoint), Just(Scenario::Evade), Just(Scenario::Intercept)],
        actions in proptest::collection::vec((0.0f64..=1.0, 0.0f64..=1.0, prop_oneof![Just(0.0), Just(1.0), 0.0f64..=1.0]), 1..400),
    ) {
        let mut batch = Batch::new(SimConfig::default(), BatchOptions::new(scenario, 2, seed)).unwrap();
        batch.reset(None, None).unwrap();
        let roles = batch.agent_roles();
        for (a1, a2, a3) in actions {
            let acts: Vec<Vec<f64>> = roles.iter().map(|_| vec![a1, a2, a3, 1.0 - a3]).collect();
            let refs: Vec<&[f64]> = acts.iter().map(|a| a.as_slice()).collect();
            batch.step(&refs).unwrap();
            for r in batch.roles() {
                prop_assert!(batch.observations(*r).iter().all(|v| v.is_finite()));
                prop_assert!(batch.rewards(*r).iter().all(|v| v.is_finite()));
                prop_assert!(batch.dt_min(*r).iter().all(|v| v.is_finite() && *v >= 0.0));
            }
            for i in 0..2 {
                let w = batch.world(i).unwrap();
                prop_assert!(w.uav(uavsim::Role::Evader).is_finite());
            }
        }
    }
}
