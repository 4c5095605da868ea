//! A 3-D episode is a function of (seed, world index, episode index) and the
//! actions: replaying gives bit-identical states and rewards, and another
//! seed or index gives another episode.

use uavsim::world3d::{Pilot3, Quad3Params, World3, World3Context, OBS3_SIZE};
use uavsim::{Scenario, SimConfig};

fn trace(ctx: &World3Context, pilot: &Pilot3, seed: u64, index: u64) -> Vec<[f64; 14]> {
    let mut w = World3::default();
    w.reset(ctx, seed, index, 3);
    let mut obs = [0.0; OBS3_SIZE];
    let mut out = Vec::new();
    for _ in 0..400 {
        w.observe(&mut obs);
        let rep = w.step(ctx, &pilot.act(&obs));
        let s = w.uav().to_array();
        let mut row = [0.0; 14];
        row[..13].copy_from_slice(&s);
        row[13] = rep.reward;
        out.push(row);
        if rep.outcome.is_done() {
            break;
        }
    }
    out
}

#[test]
fn same_seed_same_episode_bit_for_bit() {
    let cfg = SimConfig::default();
    let quad = Quad3Params::default();
    let pilot = Pilot3::new(&cfg, &quad);
    let ctx = World3Context::new(cfg, quad, Scenario::FlyToPoint).unwrap();
    let a = trace(&ctx, &pilot, 9, 4);
    let b = trace(&ctx, &pilot, 9, 4);
    assert_eq!(a.len(), b.len());
    for (x, y) in a.iter().zip(&b) {
        assert!(x.iter().zip(y).all(|(p, q)| p.to_bits() == q.to_bits()));
    }
    assert_ne!(
        trace(&ctx, &pilot, 10, 4)[0],
        a[0],
        "another seed starts elsewhere"
    );
    assert_ne!(
        trace(&ctx, &pilot, 9, 5)[0],
        a[0],
        "another world index starts elsewhere"
    );
}
