//! Where an episode starts: the evader's start and target, a UAV's initial
//! motion, and an opponent's spawn point, all drawn from the episode's
//! generator so that (seed, world, episode) fixes them.

use std::f64::consts::PI;

use nalgebra::Vector2;
use rand::Rng;
use rand_chacha::ChaCha8Rng;

use crate::config::{Range, SimConfig, Spawn};
use crate::dynamics::UavState;

/// Draws of (start, target) pairs before [`draw_start_and_target`] falls
/// back; validation makes each draw succeed with probability about 1/4 or
/// better, so the fallback is never reached in practice.
pub const MAX_SPAWN_DRAWS: u32 = 1000;

/// Start A and target D drawn uniformly from the spawn box more than
/// 2 `l_stop` apart, so that no episode starts won.
///
/// At most `max_draws` pairs are drawn (at least one). Should all fall too
/// close, D becomes the corner of the box farthest from the last A: that
/// corner lies at least half the box's diagonal from A, which validation
/// keeps above 2 `l_stop`. The result depends on the generator's state
/// only, so an episode stays reproducible either way.
pub fn draw_start_and_target(
    rng: &mut ChaCha8Rng,
    spawn: &Spawn,
    l_stop: f64,
    max_draws: u32,
) -> (Vector2<f64>, Vector2<f64>) {
    let mut a = vec2(spawn.x.min, spawn.h.min);
    for _ in 0..max_draws.max(1) {
        a = vec2(draw(rng, &spawn.x), draw(rng, &spawn.h));
        let d = vec2(draw(rng, &spawn.x), draw(rng, &spawn.h));
        if (a - d).norm() > 2.0 * l_stop {
            return (a, d);
        }
    }
    let far = |v: f64, r: &Range| if v - r.min >= r.max - v { r.min } else { r.max };
    (a, vec2(far(a.x, &spawn.x), far(a.y, &spawn.h)))
}

/// A uniform draw from `r` (its lower end when it is a single point).
#[inline]
pub(crate) fn draw(rng: &mut ChaCha8Rng, r: &Range) -> f64 {
    if r.max > r.min {
        rng.random_range(r.min..=r.max)
    } else {
        r.min
    }
}

/// A UAV at `at` with a random initial velocity, inclination and spin.
pub(crate) fn spawn_uav(rng: &mut ChaCha8Rng, cfg: &SimConfig, at: Vector2<f64>) -> UavState {
    let sp = &cfg.spawn;
    let angle = rng.random_range(-PI..=PI);
    let speed = draw(rng, &sp.speed);
    UavState {
        x: at.x,
        h: at.y,
        vx: speed * angle.cos(),
        vy: speed * angle.sin(),
        beta: draw(rng, &sp.beta_deg).to_radians(),
        omega: draw(rng, &sp.omega),
    }
}

/// A point uniform in the annulus [r_min, r_max] around `centre` (a point
/// of the arena), inside the arena (rejection; after 64 misses, the point
/// r_min, at least 1 m, from the centre towards the arena's middle).
///
/// Validation keeps r_min within half the arena's smaller extent, so that
/// fallback lies inside. No point of the arena is farther than its diagonal
/// from the centre, so capping r_max at twice that changes neither the
/// distribution nor any draw below the cap, and keeps huge radii (dt_min
/// near its cap times a fast interceptor) finite.
pub(crate) fn spawn_near(
    rng: &mut ChaCha8Rng,
    cfg: &SimConfig,
    centre: Vector2<f64>,
    r_min: f64,
    r_max: f64,
) -> Vector2<f64> {
    let ar = &cfg.arena;
    let inside =
        |p: &Vector2<f64>| p.x >= ar.x.min && p.x <= ar.x.max && p.y >= ar.h.min && p.y <= ar.h.max;
    let r_max = r_max.min(2.0 * ar.x.width().hypot(ar.h.width()));
    let lo = (r_min / r_max).powi(2);
    for _ in 0..64 {
        let u: f64 = rng.random_range(lo..=1.0);
        let r = r_max * u.sqrt();
        let th = rng.random_range(-PI..=PI);
        let p = centre + vec2(r * th.cos(), r * th.sin());
        if inside(&p) {
            return p;
        }
    }
    let mid = vec2(0.5 * (ar.x.min + ar.x.max), 0.5 * (ar.h.min + ar.h.max));
    let dir = mid - centre;
    let dir = if dir.norm() > 0.0 {
        dir / dir.norm()
    } else {
        vec2(0.0, 1.0)
    };
    let half_extent = 0.5 * ar.x.width().min(ar.h.width());
    let p = centre + dir * r_min.max(1.0).min(half_extent);
    // Inside in exact arithmetic; the clamp only absorbs rounding.
    vec2(p.x.clamp(ar.x.min, ar.x.max), p.y.clamp(ar.h.min, ar.h.max))
}

fn vec2(x: f64, y: f64) -> Vector2<f64> {
    Vector2::new(x, y)
}
