//! The three autoreset modes: next-step resets on the step after an end,
//! same-step resets at once and reports the final observation aside,
//! disabled refuses to step an ended world until it is reset.

use uavsim::{AutoresetMode, Batch, BatchOptions, Role, Scenario, SimConfig, SimError};

/// A batch whose episodes all end by time limit after 3 steps.
fn short_batch(mode: AutoresetMode) -> Batch {
    let mut cfg = SimConfig::default();
    cfg.time_limit.factor = 0.0;
    cfg.time_limit.margin = 0.15;
    let mut opts = BatchOptions::new(Scenario::FlyToPoint, 3, 21);
    opts.autoreset = mode;
    let mut b = Batch::new(cfg, opts).unwrap();
    b.reset(None, None).unwrap();
    b
}

const HOVER: [f64; 6] = [0.5837; 6];

#[test]
fn next_step_resets_on_the_following_step() {
    let mut b = short_batch(AutoresetMode::NextStep);
    for _ in 0..2 {
        b.step(&[&HOVER]).unwrap();
        assert!(b.truncated().iter().all(|t| !*t));
    }
    b.step(&[&HOVER]).unwrap();
    assert!(b.truncated().iter().all(|t| *t));
    let last = b.observations(Role::Evader).to_vec();
    b.step(&[&HOVER]).unwrap();
    assert!(b.reset_flags().iter().all(|r| *r));
    assert!(b.rewards(Role::Evader).iter().all(|r| *r == 0.0));
    assert!(b.truncated().iter().all(|t| !*t) && b.terminated().iter().all(|t| !*t));
    assert_ne!(b.observations(Role::Evader), &last[..]);
    assert!(b.episode_steps().iter().all(|s| *s == 0));
    assert_eq!(b.world(0).unwrap().episode(), 1);
}

#[test]
fn same_step_reports_the_final_observation() {
    let mut b = short_batch(AutoresetMode::SameStep);
    b.step(&[&HOVER]).unwrap();
    b.step(&[&HOVER]).unwrap();
    assert!(b.final_observations(Role::Evader).iter().all(|v| *v == 0.0));
    // What the third step would show, computed on a twin without autoreset.
    let mut twin = short_batch(AutoresetMode::Disabled);
    for _ in 0..3 {
        twin.step(&[&HOVER]).unwrap();
    }
    b.step(&[&HOVER]).unwrap();
    assert!(b.truncated().iter().all(|t| *t));
    assert!(b.reset_flags().iter().all(|r| *r));
    assert_eq!(
        b.final_observations(Role::Evader),
        twin.observations(Role::Evader)
    );
    assert_eq!(b.final_dt_min(Role::Evader), twin.dt_min(Role::Evader));
    assert_eq!(b.rewards(Role::Evader), twin.rewards(Role::Evader));
    assert_ne!(
        b.observations(Role::Evader),
        twin.observations(Role::Evader)
    );
    assert_eq!(b.world(0).unwrap().episode(), 1);
    // The next step is an ordinary step of the new episode.
    b.step(&[&HOVER]).unwrap();
    assert!(b.reset_flags().iter().all(|r| !*r));
    assert!(b.episode_steps().iter().all(|s| *s == 1));
}

#[test]
fn disabled_refuses_ended_worlds_until_reset() {
    let mut b = short_batch(AutoresetMode::Disabled);
    for _ in 0..3 {
        b.step(&[&HOVER]).unwrap();
    }
    let before = b.observations(Role::Evader).to_vec();
    let err = b.step(&[&HOVER]).unwrap_err();
    assert!(
        matches!(err, SimError::NeedsReset { world: 0, .. }),
        "{err}"
    );
    // Nothing changed.
    assert_eq!(b.observations(Role::Evader), &before[..]);
    b.reset(Some(&[true, true, true]), None).unwrap();
    b.step(&[&HOVER]).unwrap();
}

#[test]
fn step_before_reset_and_bad_actions_are_refused_without_change() {
    let mut b = Batch::new(
        SimConfig::default(),
        BatchOptions::new(Scenario::Intercept, 2, 1),
    )
    .unwrap();
    assert!(matches!(
        b.step(&[&[0.5; 4], &[0.5; 4]]),
        Err(SimError::NeedsReset { .. })
    ));
    b.reset(None, None).unwrap();
    let obs = b.observations(Role::Evader).to_vec();
    assert!(matches!(
        b.step(&[&[0.5; 4]]),
        Err(SimError::WrongRoleCount {
            expected: 2,
            got: 1
        })
    ));
    assert!(matches!(
        b.step(&[&[0.5; 3], &[0.5; 4]]),
        Err(SimError::WrongLength {
            expected: 4,
            got: 3,
            ..
        })
    ));
    assert!(matches!(
        b.step(&[&[0.5, f64::NAN, 0.5, 0.5], &[0.5; 4]]),
        Err(SimError::NonFiniteAction { index: 1, .. })
    ));
    assert!(matches!(
        b.step(&[&[0.5; 4], &[0.5, 0.5, 1.5, 0.5]]),
        Err(SimError::ActionOutOfRange { index: 2, .. })
    ));
    assert!(matches!(
        b.step(&[&[0.5; 4], &[-0.0001, 0.5, 0.5, 0.5]]),
        Err(SimError::ActionOutOfRange { .. })
    ));
    assert_eq!(b.observations(Role::Evader), &obs[..]);
    assert!(b.world(0).unwrap().steps() == 0);
}

#[test]
fn partial_reset_touches_only_the_mask() {
    let mut b = Batch::new(
        SimConfig::default(),
        BatchOptions::new(Scenario::FlyToPoint, 3, 4),
    )
    .unwrap();
    b.reset(None, None).unwrap();
    b.step(&[&HOVER]).unwrap();
    let before = b.observations(Role::Evader).to_vec();
    b.reset(Some(&[false, true, false]), None).unwrap();
    let after = b.observations(Role::Evader);
    assert_eq!(&after[..13], &before[..13]);
    assert_ne!(&after[13..26], &before[13..26]);
    assert_eq!(&after[26..], &before[26..]);
    assert_eq!(b.world(1).unwrap().episode(), 1);
    assert_eq!(b.world(0).unwrap().episode(), 0);
    assert!(matches!(
        b.reset(Some(&[true]), None),
        Err(SimError::WrongLength { field: "mask", .. })
    ));
}
