//! dt_min equals the smallest feasible flight time found by an independent
//! dense brute-force search, to 1e-6 relative, on 10,000+ random states
//! (non-interval and over-speed cases included, in 2-D and 3-D); no sampled
//! T below the returned one is feasible.

use nalgebra::SVector;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use uavsim::bezier::{dt_min, DtMinLimits};
use uavsim::config::AccelBound;

/// Max |v(tau)| over [0, 1] from `samples` samples, each discrete local
/// maximum refined by golden-section search within one sample either side
/// (independent of the library's cubic solver).
fn max_speed<const N: usize>(
    va: &SVector<f64, N>,
    v1: &SVector<f64, N>,
    vd: &SVector<f64, N>,
    samples: usize,
) -> f64 {
    let v = |tau: f64| {
        (va * ((1.0 - tau) * (1.0 - tau)) + v1 * (2.0 * tau * (1.0 - tau)) + vd * (tau * tau))
            .norm()
    };
    let f: Vec<f64> = (0..=samples)
        .map(|i| v(i as f64 / samples as f64))
        .collect();
    let mut best = f.iter().cloned().fold(0.0, f64::max);
    let phi = 0.5 * (5f64.sqrt() - 1.0);
    for i in 0..=samples {
        let left = if i > 0 { f[i - 1] } else { f64::NEG_INFINITY };
        let right = if i < samples {
            f[i + 1]
        } else {
            f64::NEG_INFINITY
        };
        if f[i] < left || f[i] < right {
            continue;
        }
        let mut lo = (i as f64 - 1.0).max(0.0) / samples as f64;
        let mut hi = (i as f64 + 1.0).min(samples as f64) / samples as f64;
        for _ in 0..50 {
            let a = hi - phi * (hi - lo);
            let b = lo + phi * (hi - lo);
            if v(a) > v(b) {
                hi = b;
            } else {
                lo = a;
            }
        }
        best = best.max(v(0.5 * (lo + hi)));
    }
    best
}

fn feasible<const N: usize>(
    a: &SVector<f64, N>,
    va: &SVector<f64, N>,
    d: &SVector<f64, N>,
    vd: &SVector<f64, N>,
    lim: &DtMinLimits,
    t: f64,
    samples: usize,
) -> bool {
    let s = 1.0 / t;
    let delta = d - a;
    let mut g = SVector::<f64, N>::zeros();
    if lim.bound == AccelBound::Thrust {
        g[N - 1] = lim.gravity;
    }
    // The acceleration is linear in tau: its extremes are the two ends.
    let a0 = delta * (6.0 * s * s) - (va * 2.0 + vd) * (2.0 * s) + g;
    let a1 = -delta * (6.0 * s * s) + (va + vd * 2.0) * (2.0 * s) + g;
    if a0.norm() > lim.a_max || a1.norm() > lim.a_max {
        return false;
    }
    let v_lim = lim.v_max.max(va.norm()).max(vd.norm());
    let v1 = delta * (3.0 * s) - (va + vd);
    // A relative slack of a few ulps absorbs rounding where the maximum sits at
    // an end with |v| = v_lim exactly (the over-speed rule).
    max_speed(va, &v1, vd, samples) <= v_lim * (1.0 + 4e-15)
}

const COARSE: usize = 64;
const DENSE: usize = 1024;

/// Smallest feasible T: a geometric grid (ratio 1.001) from 1e-4 s up with a
/// coarse check, continued with the dense check until it agrees, then
/// bisection with the dense check.
fn brute<const N: usize>(
    a: &SVector<f64, N>,
    va: &SVector<f64, N>,
    d: &SVector<f64, N>,
    vd: &SVector<f64, N>,
    lim: &DtMinLimits,
) -> f64 {
    let mut prev = 1e-4;
    if feasible(a, va, d, vd, lim, prev, DENSE) {
        return prev;
    }
    let mut t = prev;
    loop {
        t *= 1.001;
        assert!(t < 1e7, "no feasible T found");
        if feasible(a, va, d, vd, lim, t, COARSE) && feasible(a, va, d, vd, lim, t, DENSE) {
            break;
        }
        prev = t;
    }
    let (mut lo, mut hi) = (prev, t);
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if feasible(a, va, d, vd, lim, mid, DENSE) {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    hi
}

fn rand_vec<const N: usize>(rng: &mut ChaCha8Rng, scale: f64) -> SVector<f64, N> {
    SVector::<f64, N>::from_fn(|_, _| rng.random_range(-scale..=scale))
}

/// A random state of one of several families.
fn state<const N: usize>(rng: &mut ChaCha8Rng, family: usize) -> [SVector<f64, N>; 4] {
    let a = rand_vec::<N>(rng, 4000.0);
    match family {
        // Anywhere in the arena, ordinary speeds.
        0 => [
            a,
            rand_vec(rng, 25.0),
            rand_vec(rng, 4000.0),
            rand_vec(rng, 10.0),
        ],
        // Close to the target.
        1 => [
            a,
            rand_vec(rng, 25.0),
            a + rand_vec(rng, 30.0),
            rand_vec(rng, 10.0),
        ],
        // Over-speed: |v_A| or |v_D| above v_max.
        2 => [
            a,
            rand_vec(rng, 60.0),
            a + rand_vec(rng, 500.0),
            rand_vec(rng, 50.0),
        ],
        // Constant-velocity approach: v_A = v_D = v, Delta = v T* (non-interval).
        _ => {
            let v = rand_vec::<N>(rng, 30.0);
            let t_star = rng.random_range(0.5..20.0);
            let jitter = rand_vec::<N>(rng, 0.5);
            [a, v, a + v * t_star, v + jitter]
        }
    }
}

fn check<const N: usize>(cases: usize, seed: u64, lim: &DtMinLimits) -> (usize, usize) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut non_interval = 0;
    let mut over_speed = 0;
    for k in 0..cases {
        let [a, va, d, vd] = state::<N>(&mut rng, k % 4);
        let got = dt_min(&a, &va, &d, &vd, lim);
        let want = brute(&a, &va, &d, &vd, lim);
        assert!(got.is_finite() && got > 0.0, "case {k}: dt_min = {got}");
        let rel = (got - want).abs() / want;
        assert!(
            rel <= 1e-6,
            "case {k}: dt_min {got} vs brute force {want} (rel {rel:e}); a={a:?} va={va:?} d={d:?} vd={vd:?}"
        );
        // The returned T itself is feasible (a hair above, for rounding).
        assert!(
            feasible(&a, &va, &d, &vd, lim, got * (1.0 + 1e-9), DENSE),
            "case {k}: returned T infeasible"
        );
        if va.norm() > lim.v_max || vd.norm() > lim.v_max {
            over_speed += 1;
        }
        // Non-interval: some T above dt_min is infeasible.
        let mut t = got * 1.01;
        while t < got * 50.0 {
            if !feasible(&a, &va, &d, &vd, lim, t, COARSE) {
                non_interval += 1;
                break;
            }
            t *= 1.05;
        }
    }
    (non_interval, over_speed)
}

#[test]
fn matches_brute_force_in_2d() {
    let (non_interval, over_speed) = check::<2>(8000, 1, &DtMinLimits::paper());
    // The families must really exercise the traps.
    assert!(non_interval > 100, "only {non_interval} non-interval cases");
    assert!(over_speed > 500, "only {over_speed} over-speed cases");
}

#[test]
fn matches_brute_force_in_3d() {
    let (non_interval, _) = check::<3>(2000, 2, &DtMinLimits::paper());
    assert!(non_interval > 50, "only {non_interval} non-interval cases");
}

#[test]
fn matches_brute_force_with_the_thrust_bound() {
    let lim = DtMinLimits {
        v_max: 35.0,
        bound: AccelBound::Thrust,
        a_max: 16.8,
        gravity: 9.80665,
    };
    check::<2>(1000, 3, &lim);
}

#[test]
fn constant_velocity_approach_has_a_gap() {
    // v_A = v_D = (30, 0), Delta = 60 m: T* = 2 s flies at constant velocity,
    // T = 4 s needs |a(0)| = 6 v (T* - T) / T^2 = 22.5 > 16.8: infeasible,
    // while very long T are feasible again.
    let a = SVector::<f64, 2>::new(0.0, 0.0);
    let v = SVector::<f64, 2>::new(30.0, 0.0);
    let d = SVector::<f64, 2>::new(60.0, 0.0);
    let lim = DtMinLimits::paper();
    assert!(feasible(&a, &v, &d, &v, &lim, 2.0, DENSE));
    assert!(!feasible(&a, &v, &d, &v, &lim, 4.0, DENSE));
    assert!(feasible(&a, &v, &d, &v, &lim, 200.0, DENSE));
    let got = dt_min(&a, &v, &d, &v, &lim);
    assert!(got <= 2.0 && got > 1.0, "dt_min = {got}");
    assert!((got - brute(&a, &v, &d, &v, &lim)).abs() / got < 1e-6);
}

#[test]
fn at_rest_on_the_target_takes_no_time() {
    let z = SVector::<f64, 2>::zeros();
    assert_eq!(dt_min(&z, &z, &z, &z, &DtMinLimits::paper()), 0.0);
}
