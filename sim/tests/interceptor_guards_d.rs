//! Under `intercept.objective: guard` the interceptor's reward and target
//! terms are those of a flight to the evader's D with zero required velocity
//! (a guard); its opponent terms and the evader's world are unchanged.

use nalgebra::Vector2;
use uavsim::dynamics::UavState;
use uavsim::intercept::InterceptorObjective;
use uavsim::observation::{observe, Mover};
use uavsim::{dt_min, Outcome, Pilot, Role, Scenario, SimConfig, World, WorldContext};

fn contexts() -> (WorldContext, WorldContext) {
    let paper = SimConfig::default();
    assert_eq!(
        paper.intercept.objective,
        InterceptorObjective::Pursue,
        "the paper's default"
    );
    let guard = paper
        .with_overrides([("intercept.objective", "guard")])
        .expect("a valid setting");
    assert_eq!(guard.intercept.objective, InterceptorObjective::Guard);
    (
        WorldContext::new(paper, Scenario::Intercept),
        WorldContext::new(guard, Scenario::Intercept),
    )
}

#[test]
fn the_guard_flies_to_d_at_rest_and_the_evader_sees_no_difference() {
    let (paper, guard) = contexts();
    let mut a = World::default();
    let mut b = World::default();
    a.reset(&paper, 11, 2, 0);
    b.reset(&guard, 11, 2, 0);
    assert_eq!(a.time_limit(), b.time_limit(), "set by the evader's dt_min");
    let actions = [[0.6, 0.58], [0.57, 0.6]];
    let mut steps = 0;
    for step in 0..300 {
        steps = step;
        let i = *b.uav(Role::Interceptor);
        let e = *b.uav(Role::Evader);
        let d = *b.target();
        // dt_min of a flight from the interceptor's state to D at rest.
        let want = dt_min(
            &Vector2::new(i.x, i.h),
            &Vector2::new(i.vx, i.vy),
            &Vector2::new(d.pos[0], d.pos[1]),
            &Vector2::new(0.0, 0.0),
            &guard.limits(i.h),
        );
        assert!(
            (b.current_dt_min()[1] - want).abs() < 1e-9,
            "step {step}: dt_min {} vs {want}",
            b.current_dt_min()[1]
        );
        let (mut pa, mut pb) = ([0.0; 13], [0.0; 13]);
        a.observe_role(&paper, Role::Interceptor, &mut pa);
        b.observe_role(&guard, Role::Interceptor, &mut pb);
        let at_rest = Mover {
            pos: d.pos,
            vel: [0.0, 0.0],
        };
        let mut terms = [0.0; 13];
        observe(&i, &at_rest, None, &mut terms);
        assert_eq!(pb[5..9], terms[5..9], "target terms: D at rest");
        assert_eq!(pb[6], 0.0, "|v_D| of a guard is 0");
        assert!((pb[9] - (e.x - i.x).hypot(e.h - i.h)).abs() < 1e-9);
        assert_eq!(pb[9..13], pa[9..13], "opponent terms: the evader");
        // The evader's observation, reward and dt_min do not depend on it.
        let (mut ea, mut eb) = ([0.0; 13], [0.0; 13]);
        a.observe_role(&paper, Role::Evader, &mut ea);
        b.observe_role(&guard, Role::Evader, &mut eb);
        assert_eq!(ea, eb);
        let before = b.current_dt_min()[1];
        let ra = a.step(&paper, actions);
        let rb = b.step(&guard, actions);
        assert_eq!(ra.reward[0].to_bits(), rb.reward[0].to_bits());
        assert_eq!(ra.outcome, rb.outcome);
        if rb.outcome.is_done() {
            break;
        }
        // Still running: the reward is the drop in dt_min to D.
        assert!((rb.reward[1] - (before - rb.dt_min[1])).abs() < 1e-9);
    }
    assert!(steps > 100, "the comparison ran {steps} steps");
}

#[test]
fn a_guard_at_rest_on_d_needs_no_time_and_earns_nothing() {
    let (_, guard) = contexts();
    let mut w = World::default();
    w.reset(&guard, 3, 0, 0);
    let d = Mover {
        pos: [0.0, 1500.0],
        vel: [8.0, 0.0],
    };
    let evader = UavState {
        x: -3000.0,
        h: 1500.0,
        ..Default::default()
    };
    let on_d = UavState {
        x: 0.0,
        h: 1500.0,
        ..Default::default()
    };
    w.set_state(&guard, [evader, on_d], d);
    assert!(
        w.current_dt_min()[1].abs() < 1e-9,
        "{}",
        w.current_dt_min()[1]
    );
    // Holding there with the weight's thrust, it drifts by millimetres in a
    // control period, and its dt_min, hence its reward, stays near 0.
    let u = &guard.cfg.uav;
    let a = u.mass * guard.cfg.atmosphere.gravity / 2.0 / u.max_thrust_sea_level;
    let mut held = w.clone();
    let rep = held.step(&guard, [[a, a], [a, a]]);
    assert_eq!(rep.outcome, Outcome::Running);
    assert!(rep.reward[1].abs() < 0.5, "reward {}", rep.reward[1]);
    // The paper's interceptor, in the same state, has a long way to go.
    let (paper, _) = contexts();
    let mut p = World::default();
    p.reset(&paper, 3, 0, 0);
    p.set_state(&paper, [evader, on_d], d);
    assert!(p.current_dt_min()[1] > 30.0, "{}", p.current_dt_min()[1]);
}

#[test]
fn an_interception_still_pays_100_to_the_guard() {
    let (_, guard) = contexts();
    let mut w = World::default();
    w.reset(&guard, 3, 0, 0);
    let d = *w.target();
    let evader = UavState {
        x: 0.0,
        h: 1000.0,
        ..Default::default()
    };
    let interceptor = UavState {
        x: 10.2,
        vx: -10.0,
        ..evader
    };
    w.set_state(&guard, [evader, interceptor], d);
    let before = w.current_dt_min();
    let rep = w.step(&guard, [[0.5, 0.5], [0.5, 0.5]]);
    assert_eq!(rep.outcome, Outcome::Intercepted);
    assert!((rep.reward[1] - (before[1] - rep.dt_min[1] + 100.0)).abs() < 1e-9);
    assert!((rep.reward[0] - (before[0] - rep.dt_min[0] - 100.0)).abs() < 1e-9);
}

#[test]
fn the_servers_pilot_interceptor_guards_d_under_the_setting() {
    // The pilot flying the interceptor from 400 m off D, the evader held far
    // away: under the setting it settles on D, under the paper's it chases.
    let (paper, guard) = contexts();
    let d = Mover {
        pos: [0.0, 1200.0],
        vel: [6.0, 0.0],
    };
    let evader = UavState {
        x: -3500.0,
        h: 1200.0,
        ..Default::default()
    };
    let interceptor = UavState {
        x: 300.0,
        h: 1450.0,
        ..Default::default()
    };
    let fly = |ctx: &WorldContext| {
        let pilot = Pilot::new(&ctx.cfg);
        let mut w = World::default();
        w.reset(ctx, 5, 0, 0);
        w.set_state(ctx, [evader, interceptor], d);
        let mut obs = [0.0; 13];
        for _ in 0..1200 {
            // 60 s; the evader is put back where it was each step.
            w.observe_role(ctx, Role::Interceptor, &mut obs);
            let act = pilot.act_as(Role::Interceptor, &obs);
            let i = *w.uav(Role::Interceptor);
            w.set_state(ctx, [evader, i], d);
            let rep = w.step(ctx, [[0.0, 0.0], act]);
            assert!(
                !matches!(
                    rep.outcome,
                    Outcome::InterceptorOutOfBounds | Outcome::InterceptorSpin
                ),
                "the pilot crashed"
            );
        }
        *w.uav(Role::Interceptor)
    };
    let g = fly(&guard);
    let off_d = (g.x - d.pos[0]).hypot(g.h - d.pos[1]);
    assert!(off_d < 10.0, "the guard ends {off_d:.1} m from D");
    assert!(g.speed() < 2.0, "and nearly at rest: {:.1} m/s", g.speed());
    let p = fly(&paper);
    let to_evader = (p.x - evader.x).hypot(p.h - evader.h);
    let start = (interceptor.x - evader.x).hypot(interceptor.h - evader.h);
    assert!(
        to_evader < start - 1000.0,
        "the paper's pilot chases: {to_evader:.0} m from the evader, {start:.0} at the start"
    );
}
