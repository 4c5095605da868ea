//! The scripted interceptor flies at constant speed, never turns faster than
//! a_M / |v_M|, holds its heading inside the dead zone, turns towards the
//! lead point outside it, and spawns within R = 0.9 dt_min(s0) |v_M|.

use std::f64::consts::PI;
use uavsim::config::Guidance;
use uavsim::dynamics::UavState;
use uavsim::interceptor::ScriptedInterceptor;
use uavsim::observation::wrap_angle;
use uavsim::{Scenario, SimConfig, World, WorldContext};

fn interceptor(heading: f64, guidance: Guidance) -> ScriptedInterceptor {
    ScriptedInterceptor {
        x: 0.0,
        h: 1000.0,
        heading,
        speed: 40.0,
        lateral_accel: 24.0,
        lead: 0.5,
        dead_zone: 4f64.to_radians(),
        guidance,
        pn_gain: 3.0,
    }
}

#[test]
fn constant_speed_and_turn_rate_limit() {
    let uav = UavState {
        x: -2000.0,
        h: 1500.0,
        vx: 10.0,
        vy: 3.0,
        ..Default::default()
    };
    for guidance in [Guidance::LeadPursuit, Guidance::ProportionalNavigation] {
        let mut m = interceptor(0.0, guidance);
        let max_rate = 24.0 / 40.0;
        for _ in 0..400 {
            let (x0, h0, th0) = (m.x, m.h, m.heading);
            let rate = m.turn_rate(&uav);
            assert!(rate.abs() <= max_rate + 1e-12);
            m.advance(rate, 0.0125);
            let dist = (m.x - x0).hypot(m.h - h0);
            // Chord of an arc: at most the arc length 0.5 m, barely less.
            assert!((dist - 0.5).abs() < 1e-4, "moved {dist}");
            assert!(wrap_angle(m.heading - th0).abs() <= max_rate * 0.0125 + 1e-12);
            let v = m.velocity();
            assert!((v[0].hypot(v[1]) - 40.0).abs() < 1e-9);
        }
    }
}

#[test]
fn dead_zone_holds_the_heading() {
    // Target 1 degree off the nose (inside eps/2 = 2 degrees): no turn.
    let m = interceptor(0.0, Guidance::LeadPursuit);
    let at = |deg: f64| UavState {
        x: 1000.0 * deg.to_radians().cos(),
        h: 1000.0 + 1000.0 * deg.to_radians().sin(),
        ..Default::default()
    };
    assert_eq!(m.turn_rate(&at(1.0)), 0.0);
    assert_eq!(m.turn_rate(&at(-1.9)), 0.0);
    // Outside it: full rate, towards the target (counter-clockwise for +).
    assert!((m.turn_rate(&at(3.0)) - 0.6).abs() < 1e-12);
    assert!((m.turn_rate(&at(-30.0)) + 0.6).abs() < 1e-12);
    assert!((m.turn_rate(&at(170.0)) - 0.6).abs() < 1e-12);
}

#[test]
fn lead_point_leads_the_target() {
    // Target straight ahead, crossing upwards fast: lead pursuit turns up,
    // pure pursuit (lambda = 0) does not.
    let uav = UavState {
        x: 1000.0,
        h: 1000.0,
        vx: 0.0,
        vy: 30.0,
        ..Default::default()
    };
    let mut m = interceptor(0.0, Guidance::LeadPursuit);
    assert!(m.turn_rate(&uav) > 0.0);
    m.lead = 0.0;
    assert_eq!(m.turn_rate(&uav), 0.0);
}

#[test]
fn pursuit_closes_on_a_slow_target() {
    for guidance in [Guidance::LeadPursuit, Guidance::ProportionalNavigation] {
        let mut m = interceptor(PI, guidance);
        let mut uav = UavState {
            x: 1500.0,
            h: 1300.0,
            vx: 8.0,
            vy: 0.0,
            ..Default::default()
        };
        let mut closest = f64::MAX;
        for _ in 0..8000 {
            let rate = m.turn_rate(&uav);
            m.advance(rate, 0.0125);
            uav.x += uav.vx * 0.0125;
            closest = closest.min((uav.x - m.x).hypot(uav.h - m.h));
        }
        assert!(
            closest < 10.0,
            "{guidance:?} never got within 10 m (closest {closest})"
        );
    }
}

#[test]
fn spawns_within_the_papers_radius() {
    let cfg = SimConfig::default();
    let ctx = WorldContext::new(cfg.clone(), Scenario::Evade);
    for ep in 0..300 {
        let mut w = World::default();
        w.reset(&ctx, 4, 0, ep);
        let m = w.scripted().unwrap();
        let e = w.uav(uavsim::Role::Evader);
        let r = (cfg.evade.spawn_factor * w.current_dt_min()[0] * m.speed)
            .max(2.0 * cfg.evade.min_spawn_distance);
        let d = (m.x - e.x).hypot(m.h - e.h);
        assert!(d <= r + 1e-6, "spawned {d} m away, radius {r}");
        assert!(d >= cfg.evade.min_spawn_distance - 1e-6);
        assert!(m.speed >= cfg.evade.speed.min && m.speed <= cfg.evade.speed.max);
        assert!(
            m.lateral_accel >= cfg.evade.lateral_accel.min
                && m.lateral_accel <= cfg.evade.lateral_accel.max
        );
        // More manoeuvrable than the UAV: more lateral acceleration than the
        // UAV's whole thrust gives, and a turn rate of at least 1 rad/s in
        // every direction, where the UAV at its 25 m/s cruise gets
        // 0.28-1.06 rad/s depending on how gravity helps its thrust.
        assert!(m.lateral_accel > cfg.dt_min.a_max);
        assert!(
            m.lateral_accel / m.speed >= 1.0,
            "turn rate {}",
            m.lateral_accel / m.speed
        );
    }
}
