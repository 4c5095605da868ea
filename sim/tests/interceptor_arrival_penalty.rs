//! Under the `defend` and `guard` objectives the interceptor loses
//! `intercept.arrival_penalty` on the step the evader reaches D (and only
//! then); the paper's `pursue` has no such penalty and refuses one, and the
//! evader's reward never changes.

use uavsim::dynamics::UavState;
use uavsim::intercept::InterceptorObjective;
use uavsim::observation::Mover;
use uavsim::{Outcome, Role, Scenario, SimConfig, World, WorldContext};

/// A world of `cfg` with the evader 10.3 m short of D and flying at it at
/// 10 m/s, so it arrives within the first control period (0.05 s), and the
/// interceptor far away.
fn about_to_arrive(cfg: SimConfig, scenario: Scenario) -> (WorldContext, World) {
    let ctx = WorldContext::new(cfg, scenario);
    let mut w = World::default();
    w.reset(&ctx, 7, 0, 0);
    let target = Mover {
        pos: [100.0, 1000.0],
        vel: [10.0, 0.0],
    };
    let evader = UavState {
        x: 89.7,
        h: 1000.0,
        vx: 10.0,
        ..Default::default()
    };
    let interceptor = UavState {
        x: 2000.0,
        h: 1500.0,
        ..Default::default()
    };
    w.set_state(&ctx, [evader, interceptor], target);
    (ctx, w)
}

fn hover(cfg: &SimConfig) -> f64 {
    // Thrust of both rotors equal to the weight: no vertical acceleration
    // to speak of in one control period, so the evader arrives.
    let u = &cfg.uav;
    (u.mass * cfg.atmosphere.gravity / 2.0 / u.max_thrust_sea_level).clamp(0.0, 1.0)
}

#[test]
fn the_interceptor_pays_the_penalty_when_the_evader_arrives() {
    let paper = SimConfig::default();
    assert_eq!(paper.intercept.arrival_penalty, 0.0, "the paper's default");
    let mut guarded = paper.clone();
    guarded.intercept.objective = InterceptorObjective::Defend;
    guarded.intercept.arrival_penalty = 100.0;
    let a = hover(&paper);
    let actions = [[a, a], [a, a]];

    let (ctx_p, mut wp) = about_to_arrive(paper, Scenario::Intercept);
    let (ctx_g, mut wg) = about_to_arrive(guarded, Scenario::Intercept);
    let before = wg.current_dt_min();
    let rp = wp.step(&ctx_p, actions);
    let rg = wg.step(&ctx_g, actions);
    assert_eq!(rp.outcome, Outcome::Reached);
    assert_eq!(rg.outcome, Outcome::Reached);
    // The interceptor's reward: its dt_min difference, less the penalty.
    let plain = before[1] - rg.dt_min[1];
    assert!(
        (rg.reward[1] - (plain - 100.0)).abs() < 1e-9,
        "reward {} with dt_min change {plain}",
        rg.reward[1]
    );
    assert!(
        (rp.reward[1] - plain).abs() < 1e-9,
        "no penalty by default: {}",
        rp.reward[1]
    );
    assert_eq!(rp.reward[0].to_bits(), rg.reward[0].to_bits());
}

#[test]
fn no_penalty_on_any_other_outcome_or_in_other_scenarios() {
    let mut cfg = SimConfig::default();
    cfg.intercept.objective = InterceptorObjective::Defend;
    cfg.intercept.arrival_penalty = 100.0;
    let a = hover(&cfg);
    let actions = [[a, a], [a, a]];

    // Evade: the interceptor is scripted and has no reward.
    let (ctx, mut w) = about_to_arrive(cfg.clone(), Scenario::Evade);
    let rep = w.step(&ctx, actions);
    assert_eq!(rep.outcome, Outcome::Reached);
    assert_eq!(rep.reward[1], 0.0);

    // Intercept: each other ending, forced, pays the interceptor the same
    // with and without the penalty.
    let interceptor_reward = |cfg: &SimConfig, case: &str| {
        let (ctx, mut w) = about_to_arrive(cfg.clone(), Scenario::Intercept);
        let e = *w.uav(Role::Evader);
        let d = *w.target();
        let far = UavState {
            x: -2000.0,
            h: 1000.0,
            ..Default::default()
        };
        let (evader, interceptor, want) = match case {
            // 10.2 m apart and closing at 10 m/s: caught within the period.
            "intercepted" => (
                far,
                UavState {
                    x: far.x + 10.2,
                    vx: -10.0,
                    ..far
                },
                Outcome::Intercepted,
            ),
            // The interceptor leaves the arena on the step the evader arrives:
            // the crash is the outcome (crashes rank above arrival).
            "crash" => (
                e,
                UavState {
                    x: 4999.9,
                    h: 1000.0,
                    vx: 30.0,
                    ..Default::default()
                },
                Outcome::InterceptorOutOfBounds,
            ),
            _ => (far, *w.uav(Role::Interceptor), Outcome::TimeLimit),
        };
        w.set_state(&ctx, [evader, interceptor], d);
        let rep = loop {
            let rep = w.step(&ctx, actions);
            if rep.outcome.is_done() {
                break rep;
            }
        };
        assert_eq!(rep.outcome, want, "{case}");
        rep.reward
    };
    let mut short = cfg.clone();
    short.time_limit.cap = 0.5;
    let mut short_paper = SimConfig::default();
    short_paper.time_limit.cap = 0.5;
    for (case, with, without) in [
        ("intercepted", &cfg, &SimConfig::default()),
        ("crash", &cfg, &SimConfig::default()),
        ("time limit", &short, &short_paper),
    ] {
        let (rw, rp) = (
            interceptor_reward(with, case),
            interceptor_reward(without, case),
        );
        assert_eq!(rw[0].to_bits(), rp[0].to_bits(), "{case}: evader");
        assert_eq!(rw[1].to_bits(), rp[1].to_bits(), "{case}: interceptor");
    }
}

#[test]
fn a_negative_or_non_finite_penalty_is_refused() {
    let cfg = SimConfig::default();
    for bad in ["-1", "1e400", "\"x\""] {
        assert!(
            cfg.with_overrides([
                ("intercept.objective", "defend"),
                ("intercept.arrival_penalty", bad)
            ])
            .is_err(),
            "{bad} accepted"
        );
    }
    // Either order of the two settings gives the same task.
    for pair in [
        [
            ("intercept.objective", "guard"),
            ("intercept.arrival_penalty", "100"),
        ],
        [
            ("intercept.arrival_penalty", "100"),
            ("intercept.objective", "guard"),
        ],
    ] {
        let ok = cfg.with_overrides(pair).unwrap();
        assert_eq!(ok.intercept.arrival_penalty, 100.0);
        assert_eq!(ok.intercept.objective, InterceptorObjective::Guard);
    }
}

#[test]
fn the_papers_pursuit_refuses_a_penalty() {
    let err = SimConfig::default()
        .with_overrides([("intercept.arrival_penalty", "100")])
        .unwrap_err();
    assert_eq!(err.field, "intercept.arrival_penalty", "{err}");
    assert!(err.to_string().contains("pursue"), "{err}");
    // Zero is the paper's value and stays accepted.
    let paper = SimConfig::default()
        .with_overrides([("intercept.arrival_penalty", "0")])
        .unwrap();
    assert_eq!(paper, SimConfig::default());
}
