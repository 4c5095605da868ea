//! Settings under which a world cannot sample its start (it would loop forever or panic in a draw) are refused up front, with a ConfigError naming the setting that makes it impossible.
//!
//! Before validation knew the spawn geometry, `l_stop = 5000` or a zero-size
//! spawn box made `World::reset` loop forever, and ranges of +-1e308 made it
//! panic (the width overflows to infinity). Should validation accept such a
//! case again, the test resets it on a thread with a deadline and says
//! whether the reset hung, panicked or came back, so it cannot wedge CI.

use std::sync::mpsc;
use std::thread;
use std::time::Duration;

use uavsim::{ConfigError, Scenario, SimConfig, World, WorldContext};

/// What resetting `cfg` in every scenario does, within a deadline.
fn try_reset(cfg: SimConfig) -> &'static str {
    let (tx, rx) = mpsc::channel();
    thread::spawn(move || {
        for scenario in [Scenario::FlyToPoint, Scenario::Evade, Scenario::Intercept] {
            let ctx = WorldContext::new(cfg.clone(), scenario);
            let mut w = World::default();
            for episode in 0..100 {
                w.reset(&ctx, 1, 0, episode);
            }
        }
        let _ = tx.send(());
    });
    match rx.recv_timeout(Duration::from_secs(5)) {
        Ok(()) => "every reset returned",
        Err(mpsc::RecvTimeoutError::Disconnected) => "a reset panicked",
        Err(mpsc::RecvTimeoutError::Timeout) => "a reset hung (still running after 5 s)",
    }
}

/// The error refusing `settings`; panics, saying what a reset does, if accepted.
fn refused(settings: &[(&str, &str)]) -> ConfigError {
    match SimConfig::default().with_overrides(settings.iter().copied()) {
        Err(e) => e,
        Ok(cfg) => panic!("{settings:?} accepted; then {}", try_reset(cfg)),
    }
}

fn assert_names(e: &ConfigError, field: &str, also: &[&str]) {
    assert_eq!(e.field, field, "{e}");
    let text = e.to_string();
    for name in also {
        assert!(text.contains(name), "{text:?} does not name {name}");
    }
}

#[test]
fn l_stop_too_large_for_the_spawn_box() {
    let e = refused(&[("l_stop", "5000")]);
    assert_names(&e, "l_stop", &["spawn.x", "spawn.h"]);
}

#[test]
fn zero_size_spawn_box() {
    let e = refused(&[
        ("spawn.x", r#"{"min": 0, "max": 0}"#),
        ("spawn.h", r#"{"min": 0, "max": 0}"#),
    ]);
    assert_names(&e, "l_stop", &["spawn.x", "spawn.h"]);
    // A box too small for the default l_stop (half its diagonal 7 m < 20 m).
    let e = refused(&[
        ("spawn.x", r#"{"min": 0, "max": 10}"#),
        ("spawn.h", r#"{"min": 100, "max": 110}"#),
    ]);
    assert_names(&e, "l_stop", &["spawn.x", "spawn.h"]);
}

#[test]
fn ranges_whose_width_overflows() {
    let huge = r#"{"min": -1e308, "max": 1e308}"#;
    let e = refused(&[("arena.x", huge), ("spawn.x", huge)]);
    assert_names(&e, "arena.x.min", &[]);
    let e = refused(&[
        ("arena.h", huge),
        ("spawn.h", huge),
        ("atmosphere.lapse_rate", "0"),
    ]);
    assert_names(&e, "arena.h.min", &[]);
    for path in [
        "spawn.beta_deg",
        "spawn.omega",
        "spawn.speed",
        "spawn.target_speed",
        "evade.speed",
        "evade.lateral_accel",
        "evade.dead_zone_deg",
    ] {
        let e = refused(&[(path, huge)]);
        assert!(e.field.starts_with(path), "{path}: {e}");
    }
}

#[test]
fn opponent_spawn_distances_beyond_the_arena() {
    // The scripted interceptor's least distance exceeds half the arena's
    // 3000 m height: its fallback spawn point would lie outside.
    let e = refused(&[("evade.min_spawn_distance", "2000")]);
    assert_names(&e, "evade.min_spawn_distance", &["arena"]);
    let e = refused(&[
        ("arena.h", r#"{"min": 0, "max": 300}"#),
        ("spawn.h", r#"{"min": 0, "max": 300}"#),
    ]);
    assert_names(&e, "evade.min_spawn_distance", &["arena"]);
    // The interceptor UAV's least distance, 2 intercept_radius.
    let e = refused(&[
        ("evade.min_spawn_distance", "1000"),
        ("intercept_radius", "800"),
    ]);
    assert_names(&e, "intercept_radius", &["arena"]);
}

#[test]
fn the_defaults_and_a_reachable_variant_still_reset() {
    assert_eq!(try_reset(SimConfig::default()), "every reset returned");
    let cfg = SimConfig::default()
        .with_overrides([("l_stop", "2000"), ("evade.min_spawn_distance", "1500")])
        .unwrap();
    assert_eq!(try_reset(cfg), "every reset returned");
}
