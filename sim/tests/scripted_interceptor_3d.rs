//! The 3-D scripted interceptor flies the 2-D one's paths in the x-z plane
//! (lead pursuit and proportional navigation, against the same target
//! motion), never turns faster than a_M / |v_M| nor changes its speed, and
//! leaves the plane to chase a UAV that is off it.

use nalgebra::Vector3;
use uavsim::config::Guidance;
use uavsim::dynamics::UavState;
use uavsim::interceptor::ScriptedInterceptor;
use uavsim::world3d::{planar, Quad3State, ScriptedInterceptor3};

fn pair(guidance: Guidance) -> (ScriptedInterceptor, ScriptedInterceptor3) {
    let heading: f64 = 2.4;
    let two = ScriptedInterceptor {
        x: 600.0,
        h: 300.0,
        heading,
        speed: 18.0,
        lateral_accel: 25.0,
        lead: 0.6,
        dead_zone: 2f64.to_radians(),
        guidance,
        pn_gain: 3.0,
    };
    let three = ScriptedInterceptor3 {
        pos: Vector3::new(600.0, 0.0, 300.0),
        heading: Vector3::new(heading.cos(), 0.0, heading.sin()),
        speed: 18.0,
        lateral_accel: 25.0,
        lead: 0.6,
        dead_zone: 2f64.to_radians(),
        guidance,
        pn_gain: 3.0,
    };
    (two, three)
}

/// The target's planar state at time t: a slow climbing turn.
fn target(t: f64) -> UavState {
    UavState {
        x: 8.0 * t + 40.0 * (0.2 * t).sin(),
        h: 500.0 + 2.0 * t,
        vx: 8.0 + 8.0 * (0.2 * t).cos(),
        vy: 2.0,
        ..Default::default()
    }
}

#[test]
fn planar_paths_match_the_2d_interceptor() {
    for guidance in [Guidance::LeadPursuit, Guidance::ProportionalNavigation] {
        let (mut two, mut three) = pair(guidance);
        let dt = 0.025;
        for k in 0..1600 {
            let u2 = target(k as f64 * dt);
            let u3: Quad3State = planar::embed(&u2);
            let rate = two.turn_rate(&u2);
            let (rate3, towards) = three.turn(&u3);
            two.advance(rate, dt);
            three.advance(rate3, &towards, dt);
            let gap = (three.pos - Vector3::new(two.x, 0.0, two.h)).norm();
            assert!(gap < 1e-6, "{guidance:?} at {k}: {gap} m apart");
            assert!(three.pos.y.abs() < 1e-9 && three.heading.y.abs() < 1e-12);
        }
    }
}

#[test]
fn turns_within_its_limit_at_constant_speed() {
    for guidance in [Guidance::LeadPursuit, Guidance::ProportionalNavigation] {
        let (_, mut m) = pair(guidance);
        let dt = 0.025;
        let mut u = Quad3State {
            pos: Vector3::new(-200.0, 300.0, 900.0),
            vel: Vector3::new(0.0, -15.0, 3.0),
            ..Default::default()
        };
        let mut turned = 0.0;
        // 150 s: it overtakes the UAV and comes round again.
        for _ in 0..6000 {
            u.pos += u.vel * dt;
            let (h0, p0) = (m.heading, m.pos);
            let (rate, towards) = m.turn(&u);
            m.advance(rate, &towards, dt);
            let angle = h0.dot(&m.heading).clamp(-1.0, 1.0).acos();
            assert!(
                angle <= m.max_turn_rate() * dt * (1.0 + 1e-9) + 1e-12,
                "turned {angle} rad in {dt} s"
            );
            assert!((m.heading.norm() - 1.0).abs() < 1e-12);
            // The chord of an arc is at most its length, speed x dt.
            assert!((m.pos - p0).norm() <= m.speed * dt * (1.0 + 1e-12));
            turned += angle;
        }
        assert!(turned > 1.0, "{guidance:?} never turned");
    }
}

#[test]
fn leaves_the_plane_to_chase_a_uav_off_it() {
    let (_, mut m) = pair(Guidance::LeadPursuit);
    let u = Quad3State {
        pos: Vector3::new(400.0, 250.0, 300.0),
        ..Default::default()
    };
    for _ in 0..400 {
        let (rate, towards) = m.turn(&u);
        m.advance(rate, &towards, 0.025);
    }
    assert!(m.pos.y > 50.0, "still near the plane: {:?}", m.pos);
}
