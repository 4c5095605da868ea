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

pub mod lanes;
mod speed;

use speed::SpeedBound;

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
    let problem = DtMinProblem::new(a, v_a, d, v_d, limits);
    let s_speed = problem.speed.largest_feasible();
    problem.finish(s_speed)
}

/// [`dt_min`] set up: the speed bound whose boundary s_speed comes next
/// (by [`SpeedBound::largest_feasible`], or for several problems at once by
/// [`lanes`]), and what [`DtMinProblem::finish`] needs after it.
#[derive(Clone, Copy)]
struct DtMinProblem<const N: usize> {
    speed: SpeedBound<N>,
    p2: SVector<f64, N>,
    w0: SVector<f64, N>,
    w1: SVector<f64, N>,
    g_up: SVector<f64, N>,
    a_max: f64,
}

impl<const N: usize> DtMinProblem<N> {
    #[inline]
    fn new(
        a: &SVector<f64, N>,
        v_a: &SVector<f64, N>,
        d: &SVector<f64, N>,
        v_d: &SVector<f64, N>,
        limits: &DtMinLimits,
    ) -> Self {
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
        Self {
            speed,
            p2,
            w0,
            w1,
            g_up,
            a_max: limits.a_max,
        }
    }

    /// dt_min from the speed bound's boundary `s_speed`.
    #[inline]
    fn finish(&self, s_speed: f64) -> f64 {
        let (p2, w0, w1, g_up) = (self.p2, self.w0, self.w1, self.g_up);
        // Far from the target the speed bound binds and both acceleration bounds
        // hold there: then no quartic needs solving.
        if s_speed.is_finite()
            && accel_ok(&p2, &w0, &g_up, self.a_max, s_speed)
            && accel_ok(&(-p2), &w1, &g_up, self.a_max, s_speed)
        {
            return if s_speed > 0.0 {
                1.0 / s_speed
            } else {
                f64::INFINITY
            };
        }
        // Otherwise the largest acceleration-feasible s not above s_speed; the
        // acceleration-feasible set need not be an interval.
        let start = accel_feasible(&p2, &w0, &g_up, self.a_max);
        let end = accel_feasible(&(-p2), &w1, &g_up, self.a_max);
        let accel = start.intersect(&end);
        match accel.largest_at_most(s_speed) {
            // Delta = 0 and no acceleration needed: nothing depends on s.
            Some(s) if s == f64::INFINITY => 0.0,
            Some(s) if s > 0.0 => 1.0 / s,
            _ => f64::INFINITY,
        }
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
