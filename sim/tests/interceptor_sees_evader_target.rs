//! Under `intercept.objective: defend` the interceptor's target terms
//! describe the evader's target D and v_D (its opponent terms still the
//! evader), while its reward stays the dt_min reward towards the evader; off,
//! the paper's observation is unchanged.

use uavsim::intercept::InterceptorObjective;
use uavsim::observation::observe;
use uavsim::{Role, Scenario, SimConfig, World, WorldContext};

fn contexts() -> (WorldContext, WorldContext) {
    let paper = SimConfig::default();
    assert_eq!(
        paper.intercept.objective,
        InterceptorObjective::Pursue,
        "the paper's by default"
    );
    let mut seeing = paper.clone();
    seeing.intercept.objective = InterceptorObjective::Defend;
    (
        WorldContext::new(paper, Scenario::Intercept),
        WorldContext::new(seeing, Scenario::Intercept),
    )
}

#[test]
fn interceptor_target_terms_describe_d_and_the_reward_does_not_change() {
    let (paper, seeing) = contexts();
    let mut a = World::default();
    let mut b = World::default();
    a.reset(&paper, 5, 3, 0);
    b.reset(&seeing, 5, 3, 0);
    let actions = [[0.6, 0.58], [0.59, 0.6]];
    for step in 0..400 {
        let (mut pa, mut pb) = ([0.0; 13], [0.0; 13]);
        a.observe_role(&paper, Role::Interceptor, &mut pa);
        b.observe_role(&seeing, Role::Interceptor, &mut pb);
        let i = *b.uav(Role::Interceptor);
        let e = *b.uav(Role::Evader);
        let d = b.target();
        // Target terms: distance, speed, line-of-sight angle and required
        // velocity angle of D as seen from the interceptor.
        let l_d = (d.pos[0] - i.x).hypot(d.pos[1] - i.h);
        assert!(
            (pb[5] - l_d).abs() < 1e-9,
            "step {step}: L_D is the distance to D"
        );
        assert!(
            (pb[6] - d.vel[0].hypot(d.vel[1])).abs() < 1e-12,
            "|v_D| is the evader's"
        );
        let mut want = [0.0; 13];
        observe(&i, d, None, &mut want);
        assert_eq!(
            pb[5..9],
            want[5..9],
            "the evader's target seen from the interceptor"
        );
        // Opponent terms: the evader, in both settings.
        assert!((pb[9] - (e.x - i.x).hypot(e.h - i.h)).abs() < 1e-9);
        assert_eq!(pb[9..13], pa[9..13]);
        // Own state and the paper's target terms (the evader) are unchanged.
        assert_eq!(pb[..5], pa[..5]);
        assert!((pa[5] - pa[9]).abs() < 1e-9, "the paper's L_D repeats L_M");
        let ra = a.step(&paper, actions);
        let rb = b.step(&seeing, actions);
        assert_eq!(
            ra.reward[1].to_bits(),
            rb.reward[1].to_bits(),
            "step {step}"
        );
        assert_eq!(ra.dt_min, rb.dt_min);
        assert_eq!(ra.outcome, rb.outcome);
        if ra.outcome.is_done() {
            break;
        }
    }
    // The evader's observation is the same under both settings.
    let (mut ea, mut eb) = ([0.0; 13], [0.0; 13]);
    a.observe_role(&paper, Role::Evader, &mut ea);
    b.observe_role(&seeing, Role::Evader, &mut eb);
    assert_eq!(ea, eb);
}

#[test]
fn the_setting_does_not_touch_other_scenarios() {
    let mut cfg = SimConfig::default();
    cfg.intercept.objective = InterceptorObjective::Defend;
    for scenario in [Scenario::FlyToPoint, Scenario::Evade] {
        let on = WorldContext::new(cfg.clone(), scenario);
        let off = WorldContext::new(SimConfig::default(), scenario);
        let (mut a, mut b) = (World::default(), World::default());
        a.reset(&on, 1, 0, 0);
        b.reset(&off, 1, 0, 0);
        let (mut oa, mut ob) = ([0.0; 13], [0.0; 13]);
        a.observe_role(&on, Role::Evader, &mut oa);
        b.observe_role(&off, Role::Evader, &mut ob);
        assert_eq!(oa, ob);
    }
}
