//! The paper's spawn rules in 3-D: A and D in the spawn box, every direction
//! that 2-D draws on the circle drawn on the sphere, and a point in a shell
//! around a centre (the interceptors' spawn).

use std::f64::consts::PI;

use nalgebra::{Unit, UnitQuaternion, Vector3};
use rand::Rng;
use rand_chacha::ChaCha8Rng;

use crate::config::{Range, Spawn};
use crate::spawn::{draw, MAX_SPAWN_DRAWS};
use crate::world3d::dynamics::Quad3State;
use crate::world3d::world::World3Context;

/// A unit vector uniform on the sphere.
pub fn on_sphere(rng: &mut ChaCha8Rng) -> Vector3<f64> {
    let z: f64 = rng.random_range(-1.0..=1.0);
    let phi = rng.random_range(-PI..=PI);
    let r = (1.0 - z * z).max(0.0).sqrt();
    Vector3::new(r * phi.cos(), r * phi.sin(), z)
}

/// A and D uniform in the spawn box (x and y over `spawn.x`, H over
/// `spawn.h`) more than 2 `l_stop` apart; after [`MAX_SPAWN_DRAWS`] misses,
/// D at the box corner farthest from A (at least half the box's diagonal
/// away: validation keeps that above 2 `l_stop` in 2-D, and the 3-D diagonal
/// is longer).
pub fn draw_start_and_target(
    rng: &mut ChaCha8Rng,
    sp: &Spawn,
    l_stop: f64,
) -> (Vector3<f64>, Vector3<f64>) {
    let point =
        |rng: &mut ChaCha8Rng| Vector3::new(draw(rng, &sp.x), draw(rng, &sp.x), draw(rng, &sp.h));
    let (mut a, mut d) = (point(rng), point(rng));
    let mut draws = 1;
    while (a - d).norm() <= 2.0 * l_stop && draws < MAX_SPAWN_DRAWS {
        (a, d) = (point(rng), point(rng));
        draws += 1;
    }
    if (a - d).norm() <= 2.0 * l_stop {
        let far = |v: f64, r: &Range| if v - r.min >= r.max - v { r.min } else { r.max };
        d = Vector3::new(far(a.x, &sp.x), far(a.y, &sp.x), far(a.z, &sp.h));
    }
    (a, d)
}

/// A quadrotor at `pos`: its velocity uniform on the sphere at a speed from
/// `spawn.speed`, tilted by `spawn.beta_deg` about a random horizontal
/// axis, its heading uniform, each body rate from `spawn.omega`.
pub fn spawn_quad(rng: &mut ChaCha8Rng, sp: &Spawn, pos: Vector3<f64>) -> Quad3State {
    let vel = on_sphere(rng) * draw(rng, &sp.speed);
    let tilt_axis = rng.random_range(-PI..=PI);
    let tilt = draw(rng, &sp.beta_deg).to_radians();
    let heading = rng.random_range(-PI..=PI);
    let axis = Unit::new_unchecked(Vector3::new(tilt_axis.cos(), tilt_axis.sin(), 0.0));
    let attitude = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), heading)
        * UnitQuaternion::from_axis_angle(&axis, tilt);
    let rates = Vector3::from_fn(|_, _| draw(rng, &sp.omega));
    Quad3State {
        pos,
        vel,
        attitude,
        rates,
    }
}

/// A point uniform in the shell [r_min, r_max] around `centre`, inside the
/// arena (rejection; after 64 misses, r_min, at least 1 m, from the centre
/// towards the arena's middle): the 2-D spawn rule of the interceptors in 3-D.
pub fn spawn_near(
    rng: &mut ChaCha8Rng,
    ctx: &World3Context,
    centre: Vector3<f64>,
    r_min: f64,
    r_max: f64,
) -> Vector3<f64> {
    let ar = &ctx.cfg.arena;
    let diag = (2.0 * ar.x.width() * ar.x.width() + ar.h.width() * ar.h.width()).sqrt();
    let r_max = r_max.min(2.0 * diag).max(r_min);
    let (lo, hi) = (r_min.powi(3), r_max.powi(3));
    for _ in 0..64 {
        let u: f64 = rng.random_range(0.0..=1.0);
        let r = (lo + u * (hi - lo)).cbrt();
        let p = centre + on_sphere(rng) * r;
        if ctx.inside(&p) {
            return p;
        }
    }
    let mid = Vector3::new(
        0.5 * (ar.x.min + ar.x.max),
        0.5 * (ar.x.min + ar.x.max),
        0.5 * (ar.h.min + ar.h.max),
    );
    let dir = (mid - centre).try_normalize(0.0).unwrap_or_else(Vector3::z);
    let half = 0.5 * ar.x.width().min(ar.h.width());
    let p = centre + dir * r_min.max(1.0).min(half);
    Vector3::new(
        p.x.clamp(ar.x.min, ar.x.max),
        p.y.clamp(ar.x.min, ar.x.max),
        p.z.clamp(ar.h.min, ar.h.max),
    )
}
