//! Under the loosest spawn geometry validation accepts, every reset returns promptly, reproducibly, with its start more than 2 l_stop from its target, through the bounded draws or their fallback.

use std::time::Instant;

use uavsim::spawn::{draw_start_and_target, MAX_SPAWN_DRAWS};
use uavsim::world::episode_rng;
use uavsim::{Role, Scenario, SimConfig, World, WorldContext};

/// Spawn boxes (x, h) with l_stop just below a quarter of their diagonal.
fn loosest() -> Vec<SimConfig> {
    [
        ((-4000.0, 4000.0), (0.0, 2500.0)),
        // A segment: a uniform pair is far enough apart only 1 time in 4.
        ((-4000.0, 4000.0), (1000.0, 1000.0)),
        ((0.0, 1.0), (500.0, 501.0)),
    ]
    .into_iter()
    .map(|((x0, x1), (h0, h1))| {
        let quarter_diag = 0.25 * f64::hypot(x1 - x0, h1 - h0);
        let spawn_x = format!(r#"{{"min": {x0}, "max": {x1}}}"#);
        let spawn_h = format!(r#"{{"min": {h0}, "max": {h1}}}"#);
        let at = |l: f64| {
            let l = l.to_string();
            SimConfig::default().with_overrides([
                ("spawn.x", spawn_x.as_str()),
                ("spawn.h", spawn_h.as_str()),
                ("l_stop", l.as_str()),
            ])
        };
        assert!(at(quarter_diag * (1.0 + 1e-6)).is_err(), "just too loose");
        at(quarter_diag * (1.0 - 1e-6)).expect("loosest accepted")
    })
    .collect()
}

fn far_enough(cfg: &SimConfig, a: [f64; 2], d: [f64; 2]) -> bool {
    (a[0] - d[0]).hypot(a[1] - d[1]) > 2.0 * cfg.l_stop
}

#[test]
fn thousands_of_resets_are_quick_and_far_enough() {
    let started = Instant::now();
    for cfg in loosest() {
        for scenario in [Scenario::FlyToPoint, Scenario::Evade, Scenario::Intercept] {
            let ctx = WorldContext::new(cfg.clone(), scenario);
            let mut w = World::default();
            for episode in 0..3000 {
                w.reset(&ctx, 17, episode % 5, episode);
                let e = w.uav(Role::Evader);
                assert!(
                    far_enough(&cfg, [e.x, e.h], w.target().pos),
                    "{scenario} episode {episode}"
                );
            }
        }
    }
    // About 30,000 resets; each draws four numbers a few times.
    let secs = started.elapsed().as_secs_f64();
    assert!(secs < 20.0, "resets took {secs} s");
}

#[test]
fn resets_are_reproducible() {
    for cfg in loosest() {
        let ctx = WorldContext::new(cfg, Scenario::Intercept);
        let (mut w1, mut w2) = (World::default(), World::default());
        for episode in 0..200 {
            w1.reset(&ctx, 3, 1, episode);
            w2.reset(&ctx, 3, 1, episode);
            for role in [Role::Evader, Role::Interceptor] {
                assert_eq!(w1.uav(role), w2.uav(role));
            }
            assert_eq!(w1.target(), w2.target());
        }
    }
}

#[test]
fn the_fallback_is_far_enough_and_deterministic() {
    let mut fallbacks = 0;
    for cfg in loosest() {
        let sp = &cfg.spawn;
        for episode in 0..2000 {
            // One draw only (0 means 1): it is too close about 3 times in 4,
            // and then D is the box corner farthest from A.
            let draws = (episode % 2) as u32;
            let (a, d) =
                draw_start_and_target(&mut episode_rng(9, 0, episode), sp, cfg.l_stop, draws);
            let again =
                draw_start_and_target(&mut episode_rng(9, 0, episode), sp, cfg.l_stop, draws);
            assert_eq!((a, d), again);
            assert!(
                far_enough(&cfg, [a.x, a.y], [d.x, d.y]),
                "episode {episode}"
            );
            for (v, r) in [(a.x, sp.x), (a.y, sp.h), (d.x, sp.x), (d.y, sp.h)] {
                assert!(v >= r.min && v <= r.max);
            }
            // A drawn x never lands exactly on an end: a corner is the fallback.
            if [sp.x.min, sp.x.max].contains(&d.x) && [sp.h.min, sp.h.max].contains(&d.y) {
                fallbacks += 1;
            }
            // With the full budget (as in a reset) the pair is far enough too.
            let (a, d) = draw_start_and_target(
                &mut episode_rng(9, 0, episode),
                sp,
                cfg.l_stop,
                MAX_SPAWN_DRAWS,
            );
            assert!(far_enough(&cfg, [a.x, a.y], [d.x, d.y]));
        }
    }
    assert!(fallbacks > 500, "fallback reached only {fallbacks} times");
}
