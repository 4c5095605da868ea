//! `Batch::world_states` says where the bodies are, in agreement with what
//! each world's observations measure: the height, the speed, the distances
//! to D and to the opponent, |v_D| and |v_M|; the attitude is a unit
//! quaternion; a 2-D world lies in the y = 0 plane; in every scenario and
//! both dimensions, through steps and episode ends.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use uavsim::{Batch, BatchOptions, Role, Scenario, SimConfig, WORLD_STATE_NAMES, WORLD_STATE_SIZE};

fn index(name: &str) -> usize {
    WORLD_STATE_NAMES.iter().position(|n| *n == name).unwrap()
}

fn norm(v: &[f64]) -> f64 {
    v.iter().map(|x| x * x).sum::<f64>().sqrt()
}

fn check(scenario: Scenario, dimensions: u32) {
    let n = 8;
    let mut o = BatchOptions::new(scenario, n, 4);
    o.dimensions = dimensions;
    let mut b = Batch::new(SimConfig::default(), o).unwrap();
    b.reset(None, None).unwrap();
    let names = b.observation_spec().names.clone();
    let obs_at = |name: &str| names.iter().position(|n| *n == name).unwrap();
    let (h, speed, l_d, v_d, l_m, v_m) = (
        obs_at("H"),
        obs_at("speed"),
        obs_at("L_D"),
        obs_at("v_D"),
        obs_at("L_M"),
        obs_at("v_M"),
    );
    let k = b.observation_size();
    let roles = b.agent_roles();
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let mut states = Vec::new();
    for step in 0..200 {
        b.world_states(&mut states);
        assert_eq!(states.len(), n * WORLD_STATE_SIZE);
        for (i, s) in states.chunks(WORLD_STATE_SIZE).enumerate() {
            let o = &b.observations(Role::Evader)[i * k..(i + 1) * k];
            let at = |name: &str| index(name);
            let e = &s[at("evader_x")..at("evader_x") + 3];
            let ev = &s[at("evader_vx")..at("evader_vx") + 3];
            let q = &s[at("evader_qw")..at("evader_qw") + 4];
            let m = &s[at("opponent_x")..at("opponent_x") + 3];
            let mv = &s[at("opponent_vx")..at("opponent_vx") + 3];
            let d = &s[at("target_x")..at("target_x") + 3];
            let dv = &s[at("target_vx")..at("target_vx") + 3];
            let close = |a: f64, b: f64| (a - b).abs() < 1e-9 * a.abs().max(1.0);
            let gap = |p: &[f64]| norm(&[e[0] - p[0], e[1] - p[1], e[2] - p[2]]);
            let what = format!("{scenario} {dimensions}-D step {step} world {i}");
            assert!(close(e[2], o[h]), "{what}: H");
            assert!(close(norm(ev), o[speed]), "{what}: speed");
            assert!(
                close(gap(d), o[l_d]),
                "{what}: L_D {} vs {}",
                gap(d),
                o[l_d]
            );
            assert!(close(norm(dv), o[v_d]), "{what}: v_D");
            assert!((norm(q) - 1.0).abs() < 1e-12, "{what}: |q|");
            if scenario == Scenario::FlyToPoint {
                assert!(m.iter().chain(mv).all(|v| *v == 0.0), "{what}: no opponent");
            } else {
                assert!(close(gap(m), o[l_m]), "{what}: L_M");
                assert!(close(norm(mv), o[v_m]), "{what}: v_M");
            }
            if dimensions == 2 {
                assert!(e[1] == 0.0 && m[1] == 0.0 && d[1] == 0.0, "{what}: y");
            }
        }
        let actions: Vec<Vec<f64>> = roles
            .iter()
            .map(|_| {
                (0..n * b.action_size())
                    .map(|_| rng.random_range(0.5..0.7))
                    .collect()
            })
            .collect();
        let rows: Vec<&[f64]> = actions.iter().map(Vec::as_slice).collect();
        b.step(&rows).unwrap();
    }
}

#[test]
fn states_agree_with_the_observations_in_2d() {
    for s in [Scenario::FlyToPoint, Scenario::Evade, Scenario::Intercept] {
        check(s, 2);
    }
}

#[test]
fn states_agree_with_the_observations_in_3d() {
    for s in [Scenario::FlyToPoint, Scenario::Evade, Scenario::Intercept] {
        check(s, 3);
    }
}
