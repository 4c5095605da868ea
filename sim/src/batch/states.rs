//! Where everything is: each world's bodies in world coordinates, for plots
//! and tools. The observations carry no heading, so a 3-D flight's bearing
//! cannot be rebuilt from them; these values are the simulation's own.

use nalgebra::Vector3;

use super::Batch;
use crate::types::Role;
use crate::world3d::planar;

/// Values per world in [`Batch::world_states`].
pub const WORLD_STATE_SIZE: usize = 23;

/// Names of the values of [`Batch::world_states`], in order: the episode's
/// time, the evader's position, velocity and attitude (a unit quaternion
/// w, x, y, z taking body vectors to world vectors), the opponent's
/// position and velocity (zeros without one), D's position and v_D. The
/// world is (x, y, H); a 2-D world is its x-H plane (y = 0), its
/// inclination beta the rotation by -beta about y.
pub const WORLD_STATE_NAMES: [&str; WORLD_STATE_SIZE] = [
    "t",
    "evader_x",
    "evader_y",
    "evader_h",
    "evader_vx",
    "evader_vy",
    "evader_vh",
    "evader_qw",
    "evader_qx",
    "evader_qy",
    "evader_qz",
    "opponent_x",
    "opponent_y",
    "opponent_h",
    "opponent_vx",
    "opponent_vy",
    "opponent_vh",
    "target_x",
    "target_y",
    "target_h",
    "target_vx",
    "target_vy",
    "target_vh",
];

fn plane(v: [f64; 2]) -> Vector3<f64> {
    Vector3::new(v[0], 0.0, v[1])
}

impl Batch {
    /// Writes [`WORLD_STATE_SIZE`] values per world into `out` (cleared
    /// first), world after world, as [`WORLD_STATE_NAMES`] lists them.
    pub fn world_states(&self, out: &mut Vec<f64>) {
        out.clear();
        out.reserve(self.num_worlds() * WORLD_STATE_SIZE);
        let two_uavs = self.roles().contains(&Role::Interceptor);
        for i in 0..self.num_worlds() {
            let (t, evader, opponent, target) = if let Some(w) = self.world3(i) {
                let e = *w.uav();
                let opponent = match (w.scripted(), two_uavs) {
                    (Some(m), _) => Some((m.pos, m.velocity())),
                    (None, true) => {
                        let m = w.uav_of(Role::Interceptor);
                        Some((m.pos, m.vel))
                    }
                    _ => None,
                };
                (w.time(), e, opponent, (w.target().pos, w.target().vel))
            } else if let Some(w) = self.world(i) {
                let e = planar::embed(w.uav(Role::Evader));
                let opponent = match (w.scripted(), two_uavs) {
                    (Some(m), _) => Some((plane([m.x, m.h]), plane(m.velocity()))),
                    (None, true) => {
                        let m = planar::embed(w.uav(Role::Interceptor));
                        Some((m.pos, m.vel))
                    }
                    _ => None,
                };
                let d = w.target();
                (w.time(), e, opponent, (plane(d.pos), plane(d.vel)))
            } else {
                continue;
            };
            let q = evader.attitude.quaternion();
            let (mp, mv) = opponent.unwrap_or_default();
            out.push(t);
            out.extend_from_slice(evader.pos.as_slice());
            out.extend_from_slice(evader.vel.as_slice());
            out.extend_from_slice(&[q.w, q.i, q.j, q.k]);
            out.extend_from_slice(mp.as_slice());
            out.extend_from_slice(mv.as_slice());
            out.extend_from_slice(target.0.as_slice());
            out.extend_from_slice(target.1.as_slice());
        }
    }
}
