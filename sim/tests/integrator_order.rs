//! The integrator is 4th order: halving the sub-step divides the error of a
//! piloted 75 s flight by about 16, and the default (2 sub-steps) stays within
//! 1 micrometre of a 32-sub-step reference.

use uavsim::{Pilot, Role, Scenario, SimConfig, World, WorldContext};

fn fly(substeps: u32, episode: u64) -> (f64, f64) {
    let cfg = SimConfig {
        substeps,
        ..SimConfig::default()
    };
    let pilot = Pilot::new(&cfg);
    let ctx = WorldContext::new(cfg, Scenario::FlyToPoint);
    let mut w = World::default();
    w.reset(&ctx, 5, 0, episode);
    let mut obs = [0.0; 13];
    for _ in 0..1500 {
        w.observe_role(&ctx, Role::Evader, &mut obs);
        let a = pilot.act(&obs);
        if w.step(&ctx, [a, [0.0; 2]]).outcome.is_done() {
            break;
        }
    }
    let u = w.uav(Role::Evader);
    (u.x, u.h)
}

#[test]
fn fourth_order_convergence_and_default_accuracy() {
    for episode in 0..3 {
        let reference = fly(32, episode);
        let err = |s: u32| {
            let (x, h) = fly(s, episode);
            (x - reference.0).hypot(h - reference.1)
        };
        let (e1, e2, e4) = (err(1), err(2), err(4));
        assert!(e2 < 1e-6, "episode {episode}: default error {e2} m");
        let order = (e1 / e2).log2();
        assert!(
            order > 3.5 && order < 4.5,
            "episode {episode}: observed order {order} ({e1}, {e2}, {e4})"
        );
        assert!(e4 < e2);
    }
}
