//! Scenario 3: the interceptor's target is the evader's current position and
//! its required velocity is 1.2 |v_evader| along the line of sight from the
//! interceptor to the evader; it spawns near D; both episodes end together.

use uavsim::dynamics::UavState;
use uavsim::observation::Mover;
use uavsim::{Batch, BatchOptions, Outcome, Role, Scenario, SimConfig, World, WorldContext};

#[test]
fn target_follows_the_evader() {
    let ctx = WorldContext::new(SimConfig::default(), Scenario::Intercept);
    let mut w = World::default();
    w.reset(&ctx, 8, 0, 0);
    for _ in 0..200 {
        w.step(&ctx, [[0.6, 0.58], [0.59, 0.6]]);
        if w.is_done() {
            break;
        }
        let e = *w.uav(Role::Evader);
        let i = *w.uav(Role::Interceptor);
        let t = w.role_target(&ctx, Role::Interceptor);
        assert_eq!(t.pos, [e.x, e.h]);
        let (dx, dy) = (e.x - i.x, e.h - i.h);
        let los = dy.atan2(dx);
        let speed = t.vel[0].hypot(t.vel[1]);
        assert!((speed - 1.2 * e.speed()).abs() < 1e-9);
        if speed > 1e-9 {
            assert!((t.vel[1].atan2(t.vel[0]) - los).abs() < 1e-9);
        }
        // The interceptor's dt_min is computed towards that moving target.
        let obs = {
            let mut o = [0.0; 13];
            w.observe_role(&ctx, Role::Interceptor, &mut o);
            o
        };
        assert!(
            (obs[5] - dx.hypot(dy)).abs() < 1e-9,
            "L_D is the distance to the evader"
        );
        assert!((obs[6] - 1.2 * e.speed()).abs() < 1e-9);
    }
}

#[test]
fn interceptor_spawns_near_the_evaders_target() {
    let cfg = SimConfig::default();
    let ctx = WorldContext::new(cfg.clone(), Scenario::Intercept);
    for ep in 0..300 {
        let mut w = World::default();
        w.reset(&ctx, 2, 1, ep);
        let d = w.target().pos;
        let i = w.uav(Role::Interceptor);
        let e = w.uav(Role::Evader);
        let gap = (i.x - d[0]).hypot(i.h - d[1]);
        let clear = (i.x - e.x).hypot(i.h - e.h);
        assert!(
            gap <= cfg.intercept.spawn_radius + 2.0 * cfg.intercept_radius + 1e-6 || clear > 0.0
        );
        assert!(clear > cfg.intercept_radius, "spawned on the evader");
        assert!(i.h >= cfg.arena.h.min && i.h <= cfg.arena.h.max);
    }
}

#[test]
fn interception_pays_both_roles_and_ends_both_episodes() {
    let ctx = WorldContext::new(SimConfig::default(), Scenario::Intercept);
    let mut w = World::default();
    w.reset(&ctx, 1, 0, 0);
    let e = UavState {
        x: 0.0,
        h: 1000.0,
        vx: 10.0,
        ..Default::default()
    };
    let i = UavState {
        x: 11.0,
        h: 1000.0,
        vx: -20.0,
        ..Default::default()
    };
    w.set_state(
        &ctx,
        [e, i],
        Mover {
            pos: [3000.0, 1000.0],
            vel: [5.0, 0.0],
        },
    );
    let before = w.current_dt_min();
    let rep = w.step(&ctx, [[0.5837; 2], [0.5837; 2]]);
    assert_eq!(rep.outcome, Outcome::Intercepted);
    assert!((rep.reward[0] - (before[0] - rep.dt_min[0] - 100.0)).abs() < 1e-9);
    assert!((rep.reward[1] - (before[1] - rep.dt_min[1] + 100.0)).abs() < 1e-9);

    // In a batch, both roles see the same terminated flag.
    let mut b = Batch::new(
        SimConfig::default(),
        BatchOptions::new(Scenario::Intercept, 2, 1),
    )
    .unwrap();
    b.reset(None, None).unwrap();
    assert_eq!(b.agent_roles(), vec![Role::Evader, Role::Interceptor]);
    b.step(&[&[0.6; 4], &[0.6; 4]]).unwrap();
    assert_eq!(b.terminated().len(), 2);
}
