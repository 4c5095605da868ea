//! A step whose integration blows up (a state component not finite or beyond STATE_LIMIT) returns the state it started from, finite observations, dt_min and rewards, and ends the episode out of bounds for that UAV with the arena penalty.
//!
//! Validated settings never blow up (`settings_bounds_keep_state_finite.rs`);
//! this is the defence behind them, reached here through a state set by
//! hand and through a context built from settings that skip validation.

use uavsim::dynamics::UavState;
use uavsim::observation::Mover;
use uavsim::{Outcome, Role, Scenario, SimConfig, World, WorldContext, OBS_SIZE};

fn all_finite(w: &World, ctx: &WorldContext) -> bool {
    let mut obs = [0.0; OBS_SIZE];
    ctx.scenario.roles().iter().all(|r| {
        w.observe_role(ctx, *r, &mut obs);
        obs.iter().all(|v| v.is_finite())
    }) && w.current_dt_min().iter().all(|v| v.is_finite())
}

/// A UAV in the arena flying so fast that the drag's first RK4 stage
/// overflows: its speed is finite, its square (times the drag) is not.
fn too_fast(x: f64) -> UavState {
    UavState {
        x,
        h: 1000.0,
        vx: 1e150,
        ..UavState::default()
    }
}

fn calm(x: f64) -> UavState {
    UavState {
        x,
        h: 1500.0,
        ..UavState::default()
    }
}

#[test]
fn a_blown_up_evader_is_put_back_and_ends_out_of_bounds() {
    for scenario in [Scenario::FlyToPoint, Scenario::Evade, Scenario::Intercept] {
        let ctx = WorldContext::new(SimConfig::default(), scenario);
        let mut w = World::default();
        w.reset(&ctx, 1, 0, 0);
        let target = *w.target();
        let start = [too_fast(-100.0), calm(2000.0)];
        w.set_state(&ctx, start, target);
        let rep = w.step(&ctx, [[0.5, 0.5], [0.5, 0.5]]);
        assert_eq!(rep.outcome, Outcome::EvaderOutOfBounds, "{scenario}");
        assert!(w.is_done() && rep.outcome.is_terminal());
        assert_eq!(*w.uav(Role::Evader), start[0], "{scenario}: state restored");
        // Same state, same dt_min: the reward is exactly the penalty.
        assert_eq!(rep.reward[0], -ctx.cfg.penalty, "{scenario}");
        assert!(rep.dt_min.iter().all(|v| v.is_finite()));
        assert!(all_finite(&w, &ctx), "{scenario}");
    }
}

#[test]
fn a_blown_up_interceptor_uav_is_put_back_and_ends_out_of_bounds() {
    let ctx = WorldContext::new(SimConfig::default(), Scenario::Intercept);
    let mut w = World::default();
    w.reset(&ctx, 1, 0, 0);
    let target = Mover {
        pos: [3000.0, 500.0],
        vel: [0.0, 0.0],
    };
    let start = [calm(-2000.0), too_fast(1000.0)];
    w.set_state(&ctx, start, target);
    let rep = w.step(&ctx, [[0.5, 0.5], [0.5, 0.5]]);
    assert_eq!(rep.outcome, Outcome::InterceptorOutOfBounds);
    assert_eq!(*w.uav(Role::Interceptor), start[1]);
    assert_eq!(*w.uav(Role::Evader), start[0], "the whole world steps back");
    assert_eq!(rep.reward, [0.0, -ctx.cfg.penalty]);
    assert!(all_finite(&w, &ctx));
}

#[test]
fn an_unvalidated_mass_of_1e_300_ends_finite() {
    // WorldContext::new trusts its caller; the old NaN setting, unvalidated.
    let cfg = SimConfig {
        uav: uavsim::config::UavParams {
            mass: 1e-300,
            ..Default::default()
        },
        ..SimConfig::default()
    };
    assert!(cfg.validate().is_err());
    for scenario in [Scenario::FlyToPoint, Scenario::Evade, Scenario::Intercept] {
        let ctx = WorldContext::new(cfg.clone(), scenario);
        let mut w = World::default();
        w.reset(&ctx, 2, 0, 0);
        let before = *w.uav(Role::Evader);
        let rep = w.step(&ctx, [[0.7, 0.6], [0.7, 0.6]]);
        assert_eq!(rep.outcome, Outcome::EvaderOutOfBounds, "{scenario}");
        assert_eq!(*w.uav(Role::Evader), before);
        assert!(rep.reward.iter().all(|v| v.is_finite()), "{scenario}");
        assert!(all_finite(&w, &ctx), "{scenario}");
    }
}
