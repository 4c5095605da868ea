//! `dt_min_lanes` gives every lane the scalar `dt_min`'s value to the bit, on
//! random 2-D and 3-D states (far, near, over-speed, at the target, both
//! acceleration bounds) and with lanes switched off.

use nalgebra::SVector;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use uavsim::bezier::lanes::dt_min_lanes;
use uavsim::bezier::{dt_min, DtMinLimits};
use uavsim::config::AccelBound;

fn random_state<const N: usize>(rng: &mut ChaCha8Rng) -> [SVector<f64, N>; 4] {
    let mut v = |s: f64| SVector::<f64, N>::from_fn(|_, _| rng.random_range(-s..s));
    let kind = v(1.0)[0];
    let reach = if kind < -0.5 {
        20.0
    } else if kind < 0.0 {
        300.0
    } else {
        4000.0
    };
    let a = v(reach);
    let mut d = v(reach);
    let mut va = v(40.0);
    let mut vd = v(12.0);
    if kind > 0.9 {
        // Degenerate: at the target, at rest.
        d = a;
        va = SVector::zeros();
        vd = SVector::zeros();
    } else if kind > 0.8 {
        d = a;
    }
    [a, va, d, vd]
}

fn limits(rng: &mut ChaCha8Rng) -> DtMinLimits {
    let mut lim = DtMinLimits::paper();
    if rng.random_bool(0.3) {
        lim.bound = AccelBound::Thrust;
        lim.a_max = rng.random_range(5.0..40.0);
    }
    lim
}

fn check<const N: usize>(seed: u64, rounds: usize) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut solved = 0;
    for _ in 0..rounds {
        let states: [[SVector<f64, N>; 4]; 4] = std::array::from_fn(|_| random_state(&mut rng));
        let lims: [DtMinLimits; 4] = std::array::from_fn(|_| limits(&mut rng));
        let active: [bool; 4] = std::array::from_fn(|_| rng.random_bool(0.9));
        let got = dt_min_lanes(&states, &lims, active);
        for l in 0..4 {
            if !active[l] {
                assert_eq!(got[l], 0.0);
                continue;
            }
            let [a, va, d, vd] = &states[l];
            let want = dt_min(a, va, d, vd, &lims[l]);
            assert_eq!(
                got[l].to_bits(),
                want.to_bits(),
                "lane {l}: {} vs scalar {want} for {:?}",
                got[l],
                states[l]
            );
            solved += 1;
        }
    }
    assert!(solved > rounds * 3, "too few lanes solved: {solved}");
}

#[test]
fn two_dimensional_lanes_equal_scalar_dt_min() {
    check::<2>(1, 20_000);
}

#[test]
fn three_dimensional_lanes_equal_scalar_dt_min() {
    check::<3>(2, 10_000);
}
