//! Real roots of low-degree polynomials inside an interval.
//!
//! The method splits the interval at the roots of the derivative (found the
//! same way, recursively), so every piece is monotone and holds at most one
//! root, which safeguarded Newton iteration then finds to machine precision.
//! Nothing here allocates; coefficients are in ascending order
//! (`c[0] + c[1] x + ...`).

/// Highest degree handled.
pub const MAX_DEGREE: usize = 4;

/// Value of the polynomial at `x` (Horner).
#[inline]
pub fn eval(c: &[f64], x: f64) -> f64 {
    let mut acc = 0.0;
    for &ci in c.iter().rev() {
        acc = acc * x + ci;
    }
    acc
}

/// Value and first derivative at `x`.
#[inline]
fn eval_with_derivative(c: &[f64], x: f64) -> (f64, f64) {
    let mut p = 0.0;
    let mut dp = 0.0;
    for &ci in c.iter().rev() {
        dp = dp * x + p;
        p = p * x + ci;
    }
    (p, dp)
}

/// Fixed-capacity list of roots, ascending.
#[derive(Clone, Copy, Debug, Default)]
pub struct Roots {
    values: [f64; MAX_DEGREE],
    len: usize,
}

impl Roots {
    /// The roots found.
    #[inline]
    pub fn as_slice(&self) -> &[f64] {
        &self.values[..self.len]
    }

    #[inline]
    fn push(&mut self, x: f64) {
        if self.len < MAX_DEGREE {
            self.values[self.len] = x;
            self.len += 1;
        }
    }
}

/// Real roots of `c` within the open interval `(lo, hi)`, ascending.
///
/// Roots of even multiplicity (tangencies) are reported only when the
/// polynomial vanishes exactly at a critical point; for the feasibility sets
/// built on top of this a tangency changes nothing.
pub fn roots_in(c: &[f64], lo: f64, hi: f64) -> Roots {
    let mut deg = c.len().min(MAX_DEGREE + 1);
    while deg > 0 && c[deg - 1] == 0.0 {
        deg -= 1;
    }
    let c = &c[..deg];
    let mut out = Roots::default();
    match deg {
        0 | 1 => {}
        2 => {
            let x = -c[0] / c[1];
            if x > lo && x < hi {
                out.push(x);
            }
        }
        3 => {
            for x in quadratic_roots(c[0], c[1], c[2]).as_slice() {
                if *x > lo && *x < hi {
                    out.push(*x);
                }
            }
        }
        _ => {
            // Critical points split (lo, hi) into monotone pieces.
            let mut d = [0.0; MAX_DEGREE];
            for i in 1..deg {
                d[i - 1] = c[i] * i as f64;
            }
            let crit = roots_in(&d[..deg - 1], lo, hi);
            let mut a = lo;
            let mut fa = eval(c, a);
            for &b in crit.as_slice().iter().chain(std::iter::once(&hi)) {
                let fb = eval(c, b);
                if fb == 0.0 && b < hi {
                    out.push(b);
                } else if (fa < 0.0 && fb > 0.0) || (fa > 0.0 && fb < 0.0) {
                    out.push(bracketed_root(c, a, b, fa, 1e-14));
                }
                a = b;
                fa = fb;
            }
        }
    }
    out
}

/// Real roots of `c0 + c1 x + c2 x^2` (c2 != 0), ascending, computed without
/// cancellation.
#[inline]
pub fn quadratic_roots(c0: f64, c1: f64, c2: f64) -> Roots {
    let mut out = Roots::default();
    let disc = c1 * c1 - 4.0 * c2 * c0;
    if disc < 0.0 {
        return out;
    }
    let q = -0.5 * (c1 + c1.signum() * disc.sqrt());
    let (mut x1, mut x2) = if q == 0.0 {
        (0.0, 0.0)
    } else {
        (q / c2, c0 / q)
    };
    if x1 > x2 {
        std::mem::swap(&mut x1, &mut x2);
    }
    out.push(x1);
    if x2 != x1 {
        out.push(x2);
    }
    out
}

/// The single root of `c` in `(a, b)`, given a sign change and monotonicity:
/// Newton steps, falling back to bisection whenever a step leaves the
/// bracket, until a step is below `rel_tol` relative.
#[inline]
pub fn bracketed_root(c: &[f64], a: f64, b: f64, fa: f64, rel_tol: f64) -> f64 {
    bracketed_root_from(c, a, b, fa, 0.5 * (a + b), rel_tol)
}

/// [`bracketed_root`] starting from `x0` (clamped into the bracket): a good
/// guess saves most of the iterations.
#[inline]
pub fn bracketed_root_from(
    c: &[f64],
    mut a: f64,
    mut b: f64,
    fa: f64,
    x0: f64,
    rel_tol: f64,
) -> f64 {
    let inside = x0 > a.min(b) && x0 < a.max(b);
    let mut x = if inside { x0 } else { 0.5 * (a + b) };
    // Orient so that f(a) < 0 < f(b).
    if fa > 0.0 {
        std::mem::swap(&mut a, &mut b);
    }
    for _ in 0..100 {
        let (f, df) = eval_with_derivative(c, x);
        if f == 0.0 {
            return x;
        }
        if f < 0.0 {
            a = x;
        } else {
            b = x;
        }
        let newton = x - f / df;
        let (lo, hi) = if a < b { (a, b) } else { (b, a) };
        let next = if df != 0.0 && newton > lo && newton < hi {
            newton
        } else {
            0.5 * (a + b)
        };
        if (next - x).abs() <= rel_tol * x.abs().max(f64::MIN_POSITIVE) {
            return next;
        }
        if (hi - lo) <= 4.0 * f64::EPSILON * hi.abs().max(lo.abs()) {
            return next;
        }
        x = next;
    }
    x
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_all_roots_of_a_quartic() {
        // (x-1)(x-2)(x-3)(x-4) = 24 - 50x + 35x^2 - 10x^3 + x^4
        let r = roots_in(&[24.0, -50.0, 35.0, -10.0, 1.0], 0.0, 10.0);
        let got = r.as_slice();
        assert_eq!(got.len(), 4);
        for (g, want) in got.iter().zip([1.0, 2.0, 3.0, 4.0]) {
            assert!((g - want).abs() < 1e-12, "{got:?}");
        }
    }

    #[test]
    fn respects_the_interval() {
        let r = roots_in(&[24.0, -50.0, 35.0, -10.0, 1.0], 1.5, 3.5);
        assert_eq!(r.as_slice().len(), 2);
    }

    #[test]
    fn cubic_with_one_real_root() {
        // x^3 + x + 1 has one real root near -0.6823278
        let r = roots_in(&[1.0, 1.0, 0.0, 1.0], -5.0, 5.0);
        assert_eq!(r.as_slice().len(), 1);
        assert!((r.as_slice()[0] + 0.682_327_803_828_019_3).abs() < 1e-13);
    }
}
