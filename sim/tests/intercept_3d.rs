//! Scenario 3 in 3-D is the 2-D scenario with a dimension more: flown in a
//! vertical plane it gives both roles the 2-D rewards, dt_min and outcome;
//! rotating the scene about the vertical changes nothing; the interceptor
//! spawns near D clear of A; an interception moves the penalty from the
//! evader to the interceptor, each role's rewards telescoping.

use nalgebra::{UnitQuaternion, Vector3};
use uavsim::config::SimConfig;
use uavsim::dynamics::UavState;
use uavsim::observation::Mover;
use uavsim::world3d::{planar, Mover3, Pilot3, Quad3Params, Quad3State, World3, World3Context};
use uavsim::{Outcome, Pilot, Role, Scenario, World, WorldContext, OBS_SIZE};

#[path = "support/rotate3.rs"]
mod rotate3;
use rotate3::rotated;

const OBS3: usize = uavsim::world3d::OBS3_SIZE;

/// Default settings with every time limit at its cap, so that worlds reset
/// from different draws share it.
fn config() -> SimConfig {
    let mut cfg = SimConfig::default();
    cfg.time_limit.margin = cfg.time_limit.cap;
    cfg
}

fn context3(cfg: &SimConfig) -> World3Context {
    World3Context::new(cfg.clone(), Quad3Params::default(), Scenario::Intercept).unwrap()
}

#[test]
fn planar_intercept_matches_the_2d_world() {
    let cfg = config();
    let ctx2 = WorldContext::new(cfg.clone(), Scenario::Intercept);
    let ctx3 = context3(&cfg);
    let pilot = Pilot::new(&cfg);
    let evader = UavState {
        x: -300.0,
        h: 700.0,
        vx: 8.0,
        vy: 2.0,
        beta: 0.1,
        omega: 0.0,
    };
    let interceptor = UavState {
        x: 350.0,
        h: 900.0,
        vx: -5.0,
        vy: 0.0,
        beta: -0.2,
        omega: 0.1,
    };
    let target = Mover {
        pos: [800.0, 1300.0],
        vel: [4.0, -3.0],
    };
    let mut w2 = World::default();
    w2.reset(&ctx2, 1, 0, 0);
    w2.set_state(&ctx2, [evader, interceptor], target);
    let mut w3 = World3::default();
    w3.reset(&ctx3, 1, 0, 0);
    w3.set_states(
        &ctx3,
        [planar::embed(&evader), planar::embed(&interceptor)],
        Mover3 {
            pos: Vector3::new(800.0, 0.0, 1300.0),
            vel: Vector3::new(4.0, 0.0, -3.0),
        },
    );
    let (mut oe, mut oi) = ([0.0; OBS_SIZE], [0.0; OBS_SIZE]);
    let mut steps = 0;
    loop {
        w2.observe_role(&ctx2, Role::Evader, &mut oe);
        w2.observe_role(&ctx2, Role::Interceptor, &mut oi);
        let (ae, ai) = (
            pilot.act_as(Role::Evader, &oe),
            pilot.act_as(Role::Interceptor, &oi),
        );
        let r2 = w2.step(&ctx2, [ae, ai]);
        let r3 = w3.step_roles(
            &ctx3,
            &[
                planar::commands(ae[0], ae[1]),
                planar::commands(ai[0], ai[1]),
            ],
        );
        for role in [0, 1] {
            assert!(
                (r2.reward[role] - r3.reward[role]).abs() < 1e-6,
                "step {steps}, role {role}: reward {} vs {}",
                r2.reward[role],
                r3.reward[role]
            );
            assert!((r2.dt_min[role] - r3.dt_min[role]).abs() < 1e-6);
        }
        assert_eq!(r2.outcome, r3.outcome, "step {steps}");
        steps += 1;
        if r2.outcome.is_done() {
            break;
        }
    }
    // The pursuit ends in an interception, so the penalty's transfer was
    // compared too.
    assert_eq!(w2.outcome(), Outcome::Intercepted, "after {steps} steps");
}

#[test]
fn rotating_the_scene_about_the_vertical_changes_nothing() {
    let cfg = config();
    let ctx = context3(&cfg);
    let pilot = Pilot3::new(&cfg, &ctx.quad);
    let mut base = World3::default();
    base.reset(&ctx, 2, 0, 0);
    let uav = [*base.uav_of(Role::Evader), *base.uav_of(Role::Interceptor)];
    let target = *base.target();
    let r = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), -1.3);
    let (mut a, mut b) = (base.clone(), base);
    a.set_states(&ctx, uav, target);
    b.set_states(
        &ctx,
        [rotated(&uav[0], &r), rotated(&uav[1], &r)],
        Mover3 {
            pos: r * target.pos,
            vel: r * target.vel,
        },
    );
    let mut steps = 0;
    loop {
        let mut act = [[0.0; 4]; 2];
        for role in [Role::Evader, Role::Interceptor] {
            let (mut oa, mut ob) = ([0.0; OBS3], [0.0; OBS3]);
            a.observe_role(&ctx, role, &mut oa);
            b.observe_role(&ctx, role, &mut ob);
            for k in 0..OBS3 {
                assert!(
                    (oa[k] - ob[k]).abs() < 1e-6 * oa[k].abs().max(1.0),
                    "step {steps}, {role:?} obs {k}: {} vs {}",
                    oa[k],
                    ob[k]
                );
            }
            act[role.index()] = pilot.act_as(role, &oa);
        }
        let (ra, rb) = (a.step_roles(&ctx, &act), b.step_roles(&ctx, &act));
        for k in [0, 1] {
            assert!((ra.reward[k] - rb.reward[k]).abs() < 1e-6, "step {steps}");
        }
        assert_eq!(ra.outcome, rb.outcome, "step {steps}");
        steps += 1;
        if ra.outcome.is_done() {
            break;
        }
    }
    assert!(steps > 10, "the episode ended at once: {:?}", a.outcome());
}

#[test]
fn the_interceptor_spawns_near_d_clear_of_a() {
    let cfg = config();
    let ctx = context3(&cfg);
    let (radius, gap) = (cfg.intercept.spawn_radius, 2.0 * cfg.intercept_radius);
    let mut w = World3::default();
    let mut near_d = 0;
    for episode in 0..500 {
        w.reset(&ctx, 7, 0, episode);
        let (a, m, d) = (
            w.uav_of(Role::Evader).pos,
            w.uav_of(Role::Interceptor).pos,
            w.target().pos,
        );
        assert!(ctx.inside(&m), "episode {episode}: {m:?}");
        assert!(
            (m - a).norm() > gap,
            "episode {episode}: on top of the evader"
        );
        if (m - d).norm() <= radius {
            near_d += 1;
        } else {
            // Respawned around A: within the shell the 2-D rule gives.
            assert!((m - a).norm() <= radius + gap, "episode {episode}");
        }
        assert!(w.current_dt_min_roles()[1] > 0.0);
    }
    assert!(near_d > 450, "{near_d} of 500 near D");
}

#[test]
fn an_interception_moves_the_penalty_and_rewards_telescope() {
    let cfg = config();
    let ctx = context3(&cfg);
    let pilot = Pilot3::new(&cfg, &ctx.quad);
    let mut w = World3::default();
    w.reset(&ctx, 3, 0, 0);
    let level = |x: f64, y: f64| Quad3State {
        pos: Vector3::new(x, y, 800.0),
        ..Quad3State::default()
    };
    // The evader hovers 300 m from the interceptor, far from D.
    w.set_states(
        &ctx,
        [level(0.0, 0.0), level(300.0, -50.0)],
        Mover3 {
            pos: Vector3::new(-1500.0, 1500.0, 1500.0),
            vel: Vector3::zeros(),
        },
    );
    let start = w.current_dt_min_roles();
    let hover = planar::commands(0.5837, 0.5837);
    let mut sum = [0.0; 2];
    let mut obs = [0.0; OBS3];
    for _ in 0..2000 {
        w.observe_role(&ctx, Role::Interceptor, &mut obs);
        let rep = w.step_roles(&ctx, &[hover, pilot.act_as(Role::Interceptor, &obs)]);
        sum[0] += rep.reward[0];
        sum[1] += rep.reward[1];
        if rep.outcome.is_done() {
            break;
        }
    }
    assert_eq!(w.outcome(), Outcome::Intercepted, "at t = {}", w.time());
    let end = w.current_dt_min_roles();
    let p = cfg.penalty;
    assert!((sum[0] - (start[0] - end[0] - p)).abs() < 1e-9, "{sum:?}");
    assert!((sum[1] - (start[1] - end[1] + p)).abs() < 1e-9, "{sum:?}");
    // Pursued at up to 34 m/s from 300 m: well within a minute.
    assert!(w.time() < 60.0, "{}", w.time());
}
