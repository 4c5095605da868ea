//! The Bezier curve of `curve_point` starts at A with velocity v_A and ends
//! at D with velocity v_D when flown in time T (r'(tau) / T at the ends),
//! and flown in dt_min it keeps |v| within the speed bound.

use nalgebra::Vector2;
use uavsim::bezier::curve_point;
use uavsim::{dt_min, DtMinLimits};

#[test]
fn ends_and_end_velocities_are_the_boundary_conditions() {
    let a = Vector2::new(-120.0, 900.0);
    let va = Vector2::new(14.0, -3.0);
    let d = Vector2::new(300.0, 1250.0);
    let vd = Vector2::new(-5.0, 8.0);
    let t = 37.5;
    let r = |tau| curve_point(&a, &va, &d, &vd, t, tau);
    assert!((r(0.0) - a).norm() < 1e-12);
    assert!((r(1.0) - d).norm() < 1e-12);
    // One-sided differences: velocity along the curve is r'(tau) / T.
    let h = 1e-6;
    let v0 = (r(h) - r(0.0)) / (h * t);
    let v1 = (r(1.0) - r(1.0 - h)) / (h * t);
    assert!((v0 - va).norm() < 1e-4, "{v0} vs {va}");
    assert!((v1 - vd).norm() < 1e-4, "{v1} vs {vd}");
}

#[test]
fn flown_in_dt_min_the_speed_stays_within_the_bound() {
    let limits = DtMinLimits::paper();
    let a = Vector2::new(0.0, 1000.0);
    let va = Vector2::new(10.0, 0.0);
    let d = Vector2::new(800.0, 1300.0);
    let vd = Vector2::new(0.0, 5.0);
    let t = dt_min(&a, &va, &d, &vd, &limits);
    let n = 2000;
    let mut fastest: f64 = 0.0;
    for k in 0..n {
        let (t0, t1) = (k as f64 / n as f64, (k + 1) as f64 / n as f64);
        let step = curve_point(&a, &va, &d, &vd, t, t1) - curve_point(&a, &va, &d, &vd, t, t0);
        fastest = fastest.max(step.norm() / ((t1 - t0) * t));
    }
    assert!(
        fastest <= limits.v_max * (1.0 + 1e-3),
        "{fastest} > {}",
        limits.v_max
    );
    assert!(
        fastest >= limits.v_max * 0.5,
        "the bound is the binding one here: {fastest}"
    );
}
