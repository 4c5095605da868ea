//! The cubic Bezier flight-time estimate `dt_min`, exact and generic over the
//! dimension.
//!
//! With T the flight time, s = 1/T and Delta = D - A, the curve
//! r(tau) = (1-tau)^3 A + 3 tau (1-tau)^2 B + 3 tau^2 (1-tau) C + tau^3 D
//! (B = A + v_A T/3, C = D - v_D T/3) has the velocity hodograph
//! v(tau) = (1-tau)^2 v_A + 2 tau (1-tau) V1 + tau^2 v_D, V1 = 3 Delta s - (v_A + v_D),
//! and an acceleration linear in tau, so that |a| peaks at tau = 0 or 1:
//! a(0) = 6 Delta s^2 - 2 (2 v_A + v_D) s,  a(1) = -6 Delta s^2 + 2 (v_A + 2 v_D) s.
//!
//! `dt_min` is the smallest T with |v| <= v_lim and |a| <= a_max along the
//! whole curve. In s:
//! - each acceleration bound is `q(s) <= 0` for a quartic q with q(0) < 0, so
//!   its feasible set is `[0, r1]` or `[0, r1] U [r2, r3]`: NOT an interval
//!   in general. The roots come from [`crate::poly::roots_in`].
//! - the speed bound is `g(s) = max_tau |v(tau; s)|^2 <= v_lim^2`; g is convex
//!   in s (a maximum of convex quadratics) and g(0) <= v_lim^2, so its
//!   feasible set is an interval `[0, s_v]`, and Newton's method from above
//!   converges to s_v monotonically.
//!
//! The answer is 1 / (the largest s in the intersection).
//!
//! Over-speed rule: when |v_A| or |v_D| exceeds v_max no T would satisfy the
//! speed bound, so the bound used is v_lim = max(v_max, |v_A|, |v_D|).

use nalgebra::SVector;

use crate::config::AccelBound;
use crate::poly;

/// The bounds `dt_min` works with.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DtMinLimits {
    /// Speed bound v_max, m/s (raised to the endpoint speeds when they exceed it).
    pub v_max: f64,
    /// Which acceleration bound applies.
    pub bound: AccelBound,
    /// Acceleration bound: a_max for [`AccelBound::Acceleration`], the thrust
    /// acceleration 2 Fmax(H) / m for [`AccelBound::Thrust`], m/s^2.
    pub a_max: f64,
    /// Gravity g (used by [`AccelBound::Thrust`] only; it acts along the last axis), m/s^2.
    pub gravity: f64,
}

impl DtMinLimits {
    /// The paper's default bounds: 35 m/s and 16.8 m/s^2.
    pub fn paper() -> Self {
        Self {
            v_max: 35.0,
            bound: AccelBound::Acceleration,
            a_max: 16.8,
            gravity: 9.80665,
        }
    }
}

/// A closed interval of s.
#[derive(Clone, Copy, Debug)]
struct Interval {
    lo: f64,
    hi: f64,
}

/// Up to 3 disjoint intervals, ascending.
#[derive(Clone, Copy, Debug)]
struct IntervalSet {
    items: [Interval; 4],
    len: usize,
}

impl IntervalSet {
    fn new() -> Self {
        Self {
            items: [Interval { lo: 0.0, hi: 0.0 }; 4],
            len: 0,
        }
    }
    fn push(&mut self, lo: f64, hi: f64) {
        if self.len < 4 && lo <= hi {
            self.items[self.len] = Interval { lo, hi };
            self.len += 1;
        }
    }
    fn as_slice(&self) -> &[Interval] {
        &self.items[..self.len]
    }
    fn intersect(&self, other: &IntervalSet) -> IntervalSet {
        let mut out = IntervalSet::new();
        for a in self.as_slice() {
            for b in other.as_slice() {
                let lo = a.lo.max(b.lo);
                let hi = a.hi.min(b.hi);
                if lo <= hi {
                    out.push(lo, hi);
                }
            }
        }
        out
    }
    /// The largest element not above `cap`, if any.
    fn largest_at_most(&self, cap: f64) -> Option<f64> {
        self.as_slice()
            .iter()
            .rev()
            .find(|i| i.lo <= cap)
            .map(|i| i.hi.min(cap))
    }
}

/// The point r(tau) of the cubic Bezier curve from (A, v_A) to (D, v_D) flown
/// in time T: the curve whose flight time [`dt_min`] minimises (the module's
/// formula, with B = A + v_A T/3 and C = D - v_D T/3). tau runs from 0 (A)
/// to 1 (D).
pub fn curve_point<const N: usize>(
    a: &SVector<f64, N>,
    v_a: &SVector<f64, N>,
    d: &SVector<f64, N>,
    v_d: &SVector<f64, N>,
    t: f64,
    tau: f64,
) -> SVector<f64, N> {
    let b = a + v_a * (t / 3.0);
    let c = d - v_d * (t / 3.0);
    let u = 1.0 - tau;
    a * (u * u * u) + b * (3.0 * tau * u * u) + c * (3.0 * tau * tau * u) + d * (tau * tau * tau)
}

/// The smallest feasible flight time from (A, v_A) to (D, v_D), seconds.
///
/// Exact up to floating-point rounding (the tests hold it to 1e-6 relative
/// against brute force). Returns 0 when A = D and both velocities vanish,
/// and infinity only when no T at all meets the bounds (the thrust bound
/// below gravity).
pub fn dt_min<const N: usize>(
    a: &SVector<f64, N>,
    v_a: &SVector<f64, N>,
    d: &SVector<f64, N>,
    v_d: &SVector<f64, N>,
    limits: &DtMinLimits,
) -> f64 {
    let delta = d - a;
    let v_lim = limits.v_max.max(v_a.norm()).max(v_d.norm());
    let v_lim2 = v_lim * v_lim;

    // Acceleration at each end of the curve: a_j(s) = p2 s^2 + p1 s + p0.
    let mut g_up = SVector::<f64, N>::zeros();
    if limits.bound == AccelBound::Thrust {
        g_up[N - 1] = limits.gravity;
    }
    let p2 = delta * 6.0;
    let w0 = (v_a * 2.0 + v_d) * -2.0;
    let w1 = (v_a + v_d * 2.0) * 2.0;

    // The speed bound alone: s in [0, s_speed].
    let speed = SpeedBound {
        delta,
        v_a: *v_a,
        v_d: *v_d,
        v_lim2,
    };
    let s_speed = speed.largest_feasible();
    // Far from the target the speed bound binds and both acceleration bounds
    // hold there: then no quartic needs solving.
    if s_speed.is_finite()
        && accel_ok(&p2, &w0, &g_up, limits.a_max, s_speed)
        && accel_ok(&(-p2), &w1, &g_up, limits.a_max, s_speed)
    {
        return if s_speed > 0.0 {
            1.0 / s_speed
        } else {
            f64::INFINITY
        };
    }
    // Otherwise the largest acceleration-feasible s not above s_speed; the
    // acceleration-feasible set need not be an interval.
    let start = accel_feasible(&p2, &w0, &g_up, limits.a_max);
    let end = accel_feasible(&(-p2), &w1, &g_up, limits.a_max);
    let accel = start.intersect(&end);
    match accel.largest_at_most(s_speed) {
        // Delta = 0 and no acceleration needed: nothing depends on s.
        Some(s) if s == f64::INFINITY => 0.0,
        Some(s) if s > 0.0 => 1.0 / s,
        _ => f64::INFINITY,
    }
}

/// |p2 s^2 + p1 s + p0| <= bound at one s.
#[inline]
fn accel_ok<const N: usize>(
    p2: &SVector<f64, N>,
    p1: &SVector<f64, N>,
    p0: &SVector<f64, N>,
    bound: f64,
    s: f64,
) -> bool {
    (p2 * (s * s) + p1 * s + p0).norm_squared() <= bound * bound
}

/// The s >= 0 with |p2 s^2 + p1 s + p0| <= bound.
fn accel_feasible<const N: usize>(
    p2: &SVector<f64, N>,
    p1: &SVector<f64, N>,
    p0: &SVector<f64, N>,
    bound: f64,
) -> IntervalSet {
    let mut set = IntervalSet::new();
    let n2 = p2.norm_squared();
    let n1 = p1.norm_squared();
    let n0 = p0.norm_squared();
    let b2 = bound * bound;
    if n0 > b2 {
        // Only the thrust bound can start infeasible (g above thrust).
        return set;
    }
    // |a|^2 - bound^2 as a quartic in s, ascending coefficients.
    let q = [
        n0 - b2,
        2.0 * p1.dot(p0),
        n1 + 2.0 * p2.dot(p0),
        2.0 * p2.dot(p1),
        n2,
    ];
    // Beyond s_up, |a| >= |p2| s^2 - |p1| s - |p0| > bound.
    let (m2, m1, m0) = (n2.sqrt(), n1.sqrt(), n0.sqrt());
    let s_up = if m2 > 0.0 {
        (m1 + (m1 * m1 + 4.0 * m2 * (bound + m0)).sqrt()) / (2.0 * m2) * (1.0 + 1e-9) + 1e-300
    } else if m1 > 0.0 {
        (bound + m0) / m1 * (1.0 + 1e-9) + 1e-300
    } else {
        set.push(0.0, f64::INFINITY);
        return set;
    };
    let roots = poly::roots_in(&q, 0.0, s_up);
    let r = roots.as_slice();
    // q(0) < 0 and q(s_up) > 0: feasible runs are [0, r0], [r1, r2], ...
    let mut lo = 0.0;
    let mut inside = true;
    for &x in r {
        if inside {
            set.push(lo, x);
        } else {
            lo = x;
        }
        inside = !inside;
    }
    if inside {
        // A tangency swallowed a root: close the last run at s_up.
        set.push(lo, s_up);
    }
    set
}

/// The speed bound max_tau |v(tau; s)|^2 <= v_lim^2.
struct SpeedBound<const N: usize> {
    delta: SVector<f64, N>,
    v_a: SVector<f64, N>,
    v_d: SVector<f64, N>,
    v_lim2: f64,
}

impl<const N: usize> SpeedBound<N> {
    /// max_tau |v(tau; s)|^2, its derivative in s at the maximiser, and the
    /// maximiser (`tau_guess` starts the search there when it is interior).
    ///
    /// |v(tau)|^2 is a quartic in tau with a non-negative leading
    /// coefficient, so it has at most one interior local maximum: the root of
    /// its derivative between the derivative's own two critical points.
    #[inline]
    fn max_speed2(&self, s: f64, tau_guess: f64) -> (f64, f64, f64) {
        let v1 = self.delta * (3.0 * s) - (self.v_a + self.v_d);
        let na = self.v_a.norm_squared();
        let nd = self.v_d.norm_squared();
        let ends = na.max(nd);
        // v(tau) = v_A + 2 b tau + c tau^2.
        let b = v1 - self.v_a;
        let c = self.v_a - v1 * 2.0 + self.v_d;
        // p(tau) = (1/2) d|v|^2/dtau = v . (b + c tau), a cubic.
        let p = [
            self.v_a.dot(&b),
            self.v_a.dot(&c) + 2.0 * b.norm_squared(),
            3.0 * b.dot(&c),
            c.norm_squared(),
        ];
        if p[3] == 0.0 {
            // v linear in tau: |v|^2 convex, the maximum sits at an end.
            return (ends, 0.0, tau_guess);
        }
        // p'(tau) = p1 + 2 p2 tau + 3 p3 tau^2; p falls between its roots t1 < t2.
        let crit = poly::quadratic_roots(p[1], 2.0 * p[2], 3.0 * p[3]);
        let cr = crit.as_slice();
        if cr.len() < 2 {
            return (ends, 0.0, tau_guess);
        }
        let lo = cr[0].max(0.0);
        let hi = cr[1].min(1.0);
        if lo >= hi {
            return (ends, 0.0, tau_guess);
        }
        let p_lo = poly::eval(&p, lo);
        let p_hi = poly::eval(&p, hi);
        if !(p_lo > 0.0 && p_hi < 0.0) {
            return (ends, 0.0, tau_guess);
        }
        // The maximum's value is quadratic in tau's error: 1e-9 is plenty.
        let tau = poly::bracketed_root_from(&p, lo, hi, p_lo, tau_guess, 1e-10);
        let v = self.v_a + b * (2.0 * tau) + c * (tau * tau);
        let n = v.norm_squared();
        if n > ends {
            // d v / d s = 2 tau (1 - tau) * 3 Delta.
            (n, 12.0 * tau * (1.0 - tau) * v.dot(&self.delta), tau)
        } else {
            (ends, 0.0, tau)
        }
    }

    /// The speed boundary as the joint root of F = |v(tau, s)|^2 - v_lim^2
    /// and G = v . dv/dtau (an interior maximum touching v_lim), by 2-D
    /// Newton from (1/2, s0). Converges quadratically in a few cheap
    /// iterations in the common case; returns `None` (and the caller falls
    /// back to the 1-D method) unless it converges to an interior tau that is
    /// a maximum, which by uniqueness of the interior maximum and convexity
    /// in s makes s the boundary.
    #[inline]
    fn boundary_newton(&self, s0: f64) -> Option<f64> {
        let (va, vd, delta) = (&self.v_a, &self.v_d, &self.delta);
        let base = va + vd;
        let v_tt_part = (va + vd) * 2.0;
        let mut tau = 0.5;
        let mut s = s0;
        for _ in 0..12 {
            let v1 = delta * (3.0 * s) - base;
            let u = 1.0 - tau;
            let v = va * (u * u) + v1 * (2.0 * tau * u) + vd * (tau * tau);
            let v_t = va * (-2.0 * u) + v1 * (2.0 * (1.0 - 2.0 * tau)) + vd * (2.0 * tau);
            let v_tt = v_tt_part - v1 * 4.0;
            let v_s = delta * (6.0 * tau * u);
            let v_ts = delta * (6.0 * (1.0 - 2.0 * tau));
            let f = v.norm_squared() - self.v_lim2;
            let g = v.dot(&v_t);
            let f_t = 2.0 * g;
            let f_s = 2.0 * v.dot(&v_s);
            let g_t = v_t.norm_squared() + v.dot(&v_tt);
            let g_s = v_s.dot(&v_t) + v.dot(&v_ts);
            let det = f_t * g_s - f_s * g_t;
            if det == 0.0 || !det.is_finite() {
                return None;
            }
            let d_tau = (g * f_s - f * g_s) / det;
            let d_s = (f * g_t - g * f_t) / det;
            tau += d_tau;
            s += d_s;
            if !(tau > 0.0 && tau < 1.0 && s > 0.0) {
                return None;
            }
            if d_s.abs() <= 1e-14 * s && d_tau.abs() <= 1e-9 {
                // Accept only a genuine interior maximum in tau.
                let v1 = delta * (3.0 * s) - base;
                let v_tt = v_tt_part - v1 * 4.0;
                let u = 1.0 - tau;
                let v = va * (u * u) + v1 * (2.0 * tau * u) + vd * (tau * tau);
                let v_t = va * (-2.0 * u) + v1 * (2.0 * (1.0 - 2.0 * tau)) + vd * (2.0 * tau);
                let curvature = v_t.norm_squared() + v.dot(&v_tt);
                return (curvature < 0.0).then_some(s);
            }
        }
        None
    }

    /// The largest s with max |v|^2 <= v_lim^2 (infinite when Delta = 0,
    /// where the speed bound does not depend on s).
    fn largest_feasible(&self) -> f64 {
        let dn = self.delta.norm_squared();
        if dn == 0.0 {
            return f64::INFINITY;
        }
        // Start above the answer, at the largest s meeting the necessary
        // condition at tau = 1/2:
        // |v(1/2)| = |1.5 Delta s - (v_A + v_D)/4| <= v_lim.
        let m = (self.v_a + self.v_d) * 0.25;
        let qa = 2.25 * dn;
        let qb = -3.0 * self.delta.dot(&m);
        let qc = m.norm_squared() - self.v_lim2;
        // qc < 0 since |m| <= v_lim / 2: one positive root.
        let disc = (qb * qb - 4.0 * qa * qc).max(0.0);
        let s_half = (-qb + disc.sqrt()) / (2.0 * qa);
        if let Some(s) = self.boundary_newton(s_half) {
            return s;
        }
        let mut s = s_half;
        let mut tau = 0.5;
        // Newton from above on a convex function: monotone, never below the root.
        for _ in 0..100 {
            let (g, dg, t) = self.max_speed2(s, tau);
            tau = t;
            let excess = g - self.v_lim2;
            if excess <= 0.0 || dg <= 0.0 {
                return s;
            }
            let next = s - excess / dg;
            if next.partial_cmp(&s) != Some(std::cmp::Ordering::Less) || next <= 0.0 {
                return s.max(0.0);
            }
            // Once a step is below 1e-8 relative, stop without another
            // evaluation. Newton's error ratio here is at most 1/2 (1/2 at a
            // tangential maximum, far less where convergence is quadratic),
            // so the root lies no further below `next` than one more step:
            // `next - step` is feasible and within 2e-8 of exact.
            let step = s - next;
            if step <= 1e-8 * s {
                return next - step;
            }
            s = next;
        }
        s
    }
}

/// Whether a flight time T meets every bound, by dense sampling of tau
/// (tests and diagnostics only: slow).
pub fn feasible_by_sampling<const N: usize>(
    a: &SVector<f64, N>,
    v_a: &SVector<f64, N>,
    d: &SVector<f64, N>,
    v_d: &SVector<f64, N>,
    limits: &DtMinLimits,
    t: f64,
    samples: usize,
) -> bool {
    let s = 1.0 / t;
    let delta = d - a;
    let v_lim = limits.v_max.max(v_a.norm()).max(v_d.norm());
    let v1 = delta * (3.0 * s) - (v_a + v_d);
    let mut g_up = SVector::<f64, N>::zeros();
    if limits.bound == AccelBound::Thrust {
        g_up[N - 1] = limits.gravity;
    }
    let a0 = delta * (6.0 * s * s) - (v_a * 2.0 + v_d) * (2.0 * s) + g_up;
    let a1 = -delta * (6.0 * s * s) + (v_a + v_d * 2.0) * (2.0 * s) + g_up;
    if a0.norm() > limits.a_max || a1.norm() > limits.a_max {
        return false;
    }
    for i in 0..=samples {
        let tau = i as f64 / samples as f64;
        let v =
            v_a * ((1.0 - tau) * (1.0 - tau)) + v1 * (2.0 * tau * (1.0 - tau)) + v_d * (tau * tau);
        if v.norm() > v_lim {
            return false;
        }
    }
    true
}
