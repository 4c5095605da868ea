//! The speed bound of `dt_min`: the largest s = 1/T at which the curve's
//! peak speed stays within v_lim, by 2-D Newton on the joint conditions and,
//! where that gives up, 1-D Newton from above.

use nalgebra::SVector;

use crate::poly;

/// The speed bound max_tau |v(tau; s)|^2 <= v_lim^2.
#[derive(Clone, Copy)]
pub(super) struct SpeedBound<const N: usize> {
    pub(super) delta: SVector<f64, N>,
    pub(super) v_a: SVector<f64, N>,
    pub(super) v_d: SVector<f64, N>,
    pub(super) v_lim2: f64,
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
                return self.is_interior_maximum(tau, s).then_some(s);
            }
        }
        None
    }

    /// Whether the speed at `tau` is a genuine interior maximum in tau at
    /// `s`: the only boundary the Newton searches accept.
    #[inline]
    pub(super) fn is_interior_maximum(&self, tau: f64, s: f64) -> bool {
        let (va, vd, delta) = (&self.v_a, &self.v_d, &self.delta);
        let base = va + vd;
        let v_tt_part = (va + vd) * 2.0;
        let v1 = delta * (3.0 * s) - base;
        let v_tt = v_tt_part - v1 * 4.0;
        let u = 1.0 - tau;
        let v = va * (u * u) + v1 * (2.0 * tau * u) + vd * (tau * tau);
        let v_t = va * (-2.0 * u) + v1 * (2.0 * (1.0 - 2.0 * tau)) + vd * (2.0 * tau);
        let curvature = v_t.norm_squared() + v.dot(&v_tt);
        curvature < 0.0
    }

    /// The largest s with max |v|^2 <= v_lim^2 (infinite when Delta = 0,
    /// where the speed bound does not depend on s).
    pub(super) fn largest_feasible(&self) -> f64 {
        let Some(s_half) = self.newton_start() else {
            return f64::INFINITY;
        };
        if let Some(s) = self.boundary_newton(s_half) {
            return s;
        }
        self.boundary_from_above(s_half)
    }

    /// Where the search for the boundary starts; `None` when Delta = 0
    /// (the bound does not depend on s: the boundary is at infinity).
    #[inline]
    pub(super) fn newton_start(&self) -> Option<f64> {
        let dn = self.delta.norm_squared();
        if dn == 0.0 {
            return None;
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
        Some((-qb + disc.sqrt()) / (2.0 * qa))
    }

    /// The boundary by 1-D Newton on max_tau |v|^2 from `s_half` (above
    /// it), where [`SpeedBound::boundary_newton`] gives up.
    pub(super) fn boundary_from_above(&self, s_half: f64) -> f64 {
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
