//! [`dt_min`](super::dt_min) for `L` problems at once: the 2-D
//! Newton search for the speed boundary, where dt_min spends most of its
//! time, runs for all lanes side by side in structure-of-arrays form.
//!
//! One problem's Newton iterations are a serial chain (two divisions per
//! step); `L` chains side by side fill the pipeline and vector registers.
//! Each lane does the same operations in the same order as the scalar
//! search, nalgebra's dot products included (left to right for 2 and 3
//! components), and stops where the scalar search stops, so every result is
//! the scalar `dt_min`'s to the bit (`sim/tests/dt_min_lanes_match_scalar.rs`).

use nalgebra::SVector;

use super::{DtMinLimits, DtMinProblem};

/// dt_min of `L` problems, each (A, v_A, D, v_D) under its own limits;
/// lanes whose `active` flag is clear get 0 without being solved.
pub fn dt_min_lanes<const N: usize, const L: usize>(
    states: &[[SVector<f64, N>; 4]; L],
    limits: &[DtMinLimits; L],
    active: [bool; L],
) -> [f64; L] {
    // Filled in place: `std::array::from_fn` copies large elements over and over.
    let problem = |l: usize| {
        let [a, v_a, d, v_d] = &states[l];
        DtMinProblem::new(a, v_a, d, v_d, &limits[l])
    };
    let mut problems = [problem(0); L];
    for (l, p) in problems.iter_mut().enumerate().skip(1) {
        *p = problem(l);
    }
    let mut starts = [None; L];
    for l in 0..L {
        if active[l] {
            starts[l] = problems[l].speed.newton_start();
        }
    }
    let newton = boundary_newton_lanes(&problems, &starts);
    let mut out = [0.0; L];
    for l in 0..L {
        if !active[l] {
            continue;
        }
        let s_speed = match (starts[l], newton[l]) {
            (None, _) => f64::INFINITY,
            (Some(_), Some(s)) => s,
            (Some(s_half), None) => problems[l].speed.boundary_from_above(s_half),
        };
        out[l] = problems[l].finish(s_speed);
    }
    out
}

/// nalgebra's dot product of 2 or 3 components: left to right.
#[inline(always)]
fn dot<const N: usize, const L: usize>(a: &[[f64; L]; N], b: &[[f64; L]; N], l: usize) -> f64 {
    const { assert!(N == 2 || N == 3) };
    let mut acc = a[0][l] * b[0][l];
    for i in 1..N {
        acc += a[i][l] * b[i][l];
    }
    acc
}

/// `SpeedBound::boundary_newton` for the lanes with a start; `None` where
/// a lane has none or its search gives up. Uses AVX where the CPU has it
/// (same results: no fused operations either way).
fn boundary_newton_lanes<const N: usize, const L: usize>(
    problems: &[DtMinProblem<N>; L],
    starts: &[Option<f64>; L],
) -> [Option<f64>; L] {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx") {
        // SAFETY: the CPU supports AVX, checked just above.
        return unsafe { boundary_newton_avx(problems, starts) };
    }
    boundary_newton_body(problems, starts)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
fn boundary_newton_avx<const N: usize, const L: usize>(
    problems: &[DtMinProblem<N>; L],
    starts: &[Option<f64>; L],
) -> [Option<f64>; L] {
    boundary_newton_body(problems, starts)
}

#[inline(always)]
fn boundary_newton_body<const N: usize, const L: usize>(
    problems: &[DtMinProblem<N>; L],
    starts: &[Option<f64>; L],
) -> [Option<f64>; L] {
    let mut va = [[0.0; L]; N];
    let mut vd = [[0.0; L]; N];
    let mut delta = [[0.0; L]; N];
    // base = v_A + v_D; v_tt_part = (v_A + v_D) * 2, as the scalar search forms them.
    let mut base = [[0.0; L]; N];
    let mut v_tt_part = [[0.0; L]; N];
    let mut v_lim2 = [0.0; L];
    for (l, p) in problems.iter().enumerate() {
        let sb = &p.speed;
        for i in 0..N {
            va[i][l] = sb.v_a[i];
            vd[i][l] = sb.v_d[i];
            delta[i][l] = sb.delta[i];
            base[i][l] = sb.v_a[i] + sb.v_d[i];
            v_tt_part[i][l] = (sb.v_a[i] + sb.v_d[i]) * 2.0;
        }
        v_lim2[l] = sb.v_lim2;
    }
    let mut out = [None; L];
    let mut going = [false; L];
    let mut tau = [0.5; L];
    let mut s = [1.0; L];
    for l in 0..L {
        if let Some(s0) = starts[l] {
            going[l] = true;
            s[l] = s0;
        }
    }
    for _ in 0..12 {
        if !going.iter().any(|&g| g) {
            break;
        }
        let mut v1 = [[0.0; L]; N];
        let mut v = [[0.0; L]; N];
        let mut v_t = [[0.0; L]; N];
        let mut v_tt = [[0.0; L]; N];
        let mut v_s = [[0.0; L]; N];
        let mut v_ts = [[0.0; L]; N];
        for i in 0..N {
            for l in 0..L {
                let u = 1.0 - tau[l];
                v1[i][l] = delta[i][l] * (3.0 * s[l]) - base[i][l];
                v[i][l] = va[i][l] * (u * u)
                    + v1[i][l] * (2.0 * tau[l] * u)
                    + vd[i][l] * (tau[l] * tau[l]);
                v_t[i][l] = va[i][l] * (-2.0 * u)
                    + v1[i][l] * (2.0 * (1.0 - 2.0 * tau[l]))
                    + vd[i][l] * (2.0 * tau[l]);
                v_tt[i][l] = v_tt_part[i][l] - v1[i][l] * 4.0;
                v_s[i][l] = delta[i][l] * (6.0 * tau[l] * u);
                v_ts[i][l] = delta[i][l] * (6.0 * (1.0 - 2.0 * tau[l]));
            }
        }
        let mut d_tau = [0.0; L];
        let mut d_s = [0.0; L];
        let mut det = [0.0; L];
        for l in 0..L {
            let f = dot(&v, &v, l) - v_lim2[l];
            let g = dot(&v, &v_t, l);
            let f_t = 2.0 * g;
            let f_s = 2.0 * dot(&v, &v_s, l);
            let g_t = dot(&v_t, &v_t, l) + dot(&v, &v_tt, l);
            let g_s = dot(&v_s, &v_t, l) + dot(&v, &v_ts, l);
            det[l] = f_t * g_s - f_s * g_t;
            d_tau[l] = (g * f_s - f * g_s) / det[l];
            d_s[l] = (f * g_t - g * f_t) / det[l];
        }
        for l in 0..L {
            if !going[l] {
                continue;
            }
            if det[l] == 0.0 || !det[l].is_finite() {
                going[l] = false;
                continue;
            }
            tau[l] += d_tau[l];
            s[l] += d_s[l];
            if !(tau[l] > 0.0 && tau[l] < 1.0 && s[l] > 0.0) {
                going[l] = false;
                continue;
            }
            if d_s[l].abs() <= 1e-14 * s[l] && d_tau[l].abs() <= 1e-9 {
                going[l] = false;
                out[l] = problems[l]
                    .speed
                    .is_interior_maximum(tau[l], s[l])
                    .then_some(s[l]);
            }
        }
    }
    out
}
