//! Leaving the arena or spinning past 20 rad/s terminates the episode with
//! -100 added to that step's reward; the time limit truncates without penalty.

use uavsim::dynamics::UavState;
use uavsim::observation::Mover;
use uavsim::{Outcome, Role, Scenario, SimConfig, World, WorldContext};

fn world(scenario: Scenario, uav: UavState) -> (WorldContext, World) {
    let ctx = WorldContext::new(SimConfig::default(), scenario);
    let mut w = World::default();
    w.reset(&ctx, 1, 0, 0);
    let target = Mover {
        pos: [1000.0, 1000.0],
        vel: [5.0, 0.0],
    };
    w.set_state(
        &ctx,
        [
            uav,
            UavState {
                x: 3000.0,
                h: 2000.0,
                ..Default::default()
            },
        ],
        target,
    );
    (ctx, w)
}

#[test]
fn falling_through_the_ground_costs_100() {
    let (ctx, mut w) = world(
        Scenario::FlyToPoint,
        UavState {
            x: 0.0,
            h: 0.5,
            vy: -20.0,
            ..Default::default()
        },
    );
    let before = w.current_dt_min()[0];
    let rep = w.step(&ctx, [[0.0, 0.0], [0.0, 0.0]]);
    assert_eq!(rep.outcome, Outcome::EvaderOutOfBounds);
    assert!(rep.outcome.is_terminal() && w.is_done());
    let plain = before - rep.dt_min[0];
    assert!(
        (rep.reward[0] - (plain - 100.0)).abs() < 1e-9,
        "reward {}",
        rep.reward[0]
    );
}

#[test]
fn every_side_of_the_arena_ends_the_episode() {
    for (x, h, vx, vy) in [
        (4999.9, 1000.0, 30.0, 0.0),
        (-4999.9, 1000.0, -30.0, 0.0),
        (0.0, 2999.9, 0.0, 30.0),
    ] {
        let (ctx, mut w) = world(
            Scenario::FlyToPoint,
            UavState {
                x,
                h,
                vx,
                vy,
                ..Default::default()
            },
        );
        let rep = w.step(&ctx, [[0.6, 0.6], [0.0, 0.0]]);
        assert_eq!(rep.outcome, Outcome::EvaderOutOfBounds, "at ({x}, {h})");
    }
}

#[test]
fn spinning_past_the_limit_costs_100() {
    let (ctx, mut w) = world(
        Scenario::FlyToPoint,
        UavState {
            x: 0.0,
            h: 1500.0,
            omega: 19.9,
            ..Default::default()
        },
    );
    let before = w.current_dt_min()[0];
    let rep = w.step(&ctx, [[0.0, 1.0], [0.0, 0.0]]);
    assert!(w.uav(Role::Evader).omega > 20.0);
    assert_eq!(rep.outcome, Outcome::EvaderSpin);
    assert!((rep.reward[0] - (before - rep.dt_min[0] - 100.0)).abs() < 1e-9);
}

#[test]
fn spinning_just_below_the_limit_goes_on() {
    let (ctx, mut w) = world(
        Scenario::FlyToPoint,
        UavState {
            x: 0.0,
            h: 1500.0,
            omega: 19.0,
            ..Default::default()
        },
    );
    let rep = w.step(&ctx, [[0.5, 0.5], [0.0, 0.0]]);
    assert_eq!(rep.outcome, Outcome::Running);
}

#[test]
fn interceptor_crash_is_charged_to_the_interceptor() {
    let ctx = WorldContext::new(SimConfig::default(), Scenario::Intercept);
    let mut w = World::default();
    w.reset(&ctx, 1, 0, 0);
    let e = UavState {
        x: 0.0,
        h: 1000.0,
        ..Default::default()
    };
    let i = UavState {
        x: 2000.0,
        h: 0.2,
        vy: -10.0,
        ..Default::default()
    };
    w.set_state(
        &ctx,
        [e, i],
        Mover {
            pos: [500.0, 500.0],
            vel: [0.0, 0.0],
        },
    );
    let before = w.current_dt_min();
    let rep = w.step(&ctx, [[0.5837, 0.5837], [0.0, 0.0]]);
    assert_eq!(rep.outcome, Outcome::InterceptorOutOfBounds);
    assert!((rep.reward[1] - (before[1] - rep.dt_min[1] - 100.0)).abs() < 1e-9);
    assert!((rep.reward[0] - (before[0] - rep.dt_min[0])).abs() < 1e-9);
}

#[test]
fn time_limit_truncates_without_penalty() {
    let mut cfg = SimConfig::default();
    cfg.time_limit.factor = 0.0;
    cfg.time_limit.margin = 1.0;
    let ctx = WorldContext::new(cfg, Scenario::FlyToPoint);
    let mut w = World::default();
    w.reset(&ctx, 3, 0, 0);
    assert!((w.time_limit() - 1.0).abs() < 1e-12);
    let mut last = None;
    for k in 0..20 {
        let before = w.current_dt_min()[0];
        let rep = w.step(&ctx, [[0.58, 0.58], [0.0, 0.0]]);
        assert!((rep.reward[0] - (before - rep.dt_min[0])).abs() < 1e-12);
        if k < 19 {
            assert_eq!(rep.outcome, Outcome::Running, "step {k}");
        }
        last = Some(rep.outcome);
    }
    assert_eq!(last, Some(Outcome::TimeLimit));
    assert!(!Outcome::TimeLimit.is_terminal() && Outcome::TimeLimit.is_done());
}

#[test]
fn time_limit_scales_with_the_initial_dt_min() {
    let cfg = SimConfig::default();
    let ctx = WorldContext::new(cfg.clone(), Scenario::FlyToPoint);
    for ep in 0..50 {
        let mut w = World::default();
        w.reset(&ctx, 9, 0, ep);
        let want = (cfg.time_limit.factor * w.current_dt_min()[0] + cfg.time_limit.margin)
            .min(cfg.time_limit.cap);
        assert!((w.time_limit() - want).abs() < 1e-9);
    }
}

#[test]
fn reaching_the_target_pays_the_guarded_paper_bonus() {
    // Arrive at 5 m/s along v_D = (5, 0): |v_D + v_n| = 10, 2 L_stop / 10 = 2 s.
    let ctx = WorldContext::new(SimConfig::default(), Scenario::FlyToPoint);
    let mut w = World::default();
    w.reset(&ctx, 1, 0, 0);
    let uav = UavState {
        x: 990.5,
        h: 1000.0,
        vx: 5.0,
        ..Default::default()
    };
    w.set_state(
        &ctx,
        [uav, UavState::default()],
        Mover {
            pos: [1000.0, 1000.0],
            vel: [5.0, 0.0],
        },
    );
    let before = w.current_dt_min()[0];
    let hover = 0.5837;
    let rep = w.step(&ctx, [[hover, hover], [0.0, 0.0]]);
    assert_eq!(rep.outcome, Outcome::Reached);
    let e = w.uav(Role::Evader);
    let mean = (5.0 + e.vx).hypot(e.vy);
    let ratio = ((20.0 / mean) / rep.dt_min[0]).min(3.0);
    let want = before - rep.dt_min[0] + 100.0 * ratio;
    assert!(
        (rep.reward[0] - want).abs() < 1e-9,
        "reward {} want {want}",
        rep.reward[0]
    );
}

#[test]
fn arriving_against_v_d_is_capped() {
    // v_n = -v_D makes the paper's ratio singular: the floor and cap hold it at 300.
    let ctx = WorldContext::new(SimConfig::default(), Scenario::FlyToPoint);
    let mut w = World::default();
    w.reset(&ctx, 1, 0, 0);
    let uav = UavState {
        x: 1000.0,
        h: 1000.0 - 0.0,
        vx: -5.0,
        ..Default::default()
    };
    w.set_state(
        &ctx,
        [uav, UavState::default()],
        Mover {
            pos: [1000.0, 1000.0],
            vel: [5.0, 0.0],
        },
    );
    let bonus = w.terminal_bonus(&ctx, 0.5);
    assert!((bonus - 300.0).abs() < 1e-9, "bonus {bonus}");
}
