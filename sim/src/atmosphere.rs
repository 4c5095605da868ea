//! The ISA troposphere: density and the thrust ratio it implies.

use crate::config::AtmosphereParams;

/// Air density rho(H) in kg/m^3 at geopotential height `h` metres:
/// rho0 * (1 - L H / T0)^k.
pub fn density(p: &AtmosphereParams, h: f64) -> f64 {
    p.rho0 * density_ratio(p, h)
}

/// rho(H) / rho(0).
pub fn density_ratio(p: &AtmosphereParams, h: f64) -> f64 {
    base(p, h).powf(p.exponent)
}

/// Fmax(H) / Fmax(0) = cbrt(rho(H) / rho(0)).
pub fn thrust_ratio(p: &AtmosphereParams, h: f64) -> f64 {
    base(p, h).powf(p.exponent / 3.0)
}

/// 1 - L H / T0, kept positive so that a state far outside the arena (the
/// episode has ended by then) cannot produce NaN.
#[inline]
fn base(p: &AtmosphereParams, h: f64) -> f64 {
    (1.0 - p.lapse_rate * h / p.t0).max(1e-6)
}

/// Density and thrust ratio near a reference height, as exact series in the
/// height offset.
///
/// Inside one control period the height moves by a few metres, so
/// `(b / b0)^k = (1 + u)^k` with |u| < 1e-4; five terms of the binomial series
/// reproduce `powf` to the last bit while costing a handful of
/// multiplications, which keeps the two `powf` calls out of the integrator's
/// inner loop.
#[derive(Clone, Copy, Debug)]
pub struct LocalAtmosphere {
    pub(crate) h0: f64,
    pub(crate) rho0: f64,
    pub(crate) thrust0: f64,
    pub(crate) du_dh: f64,
    pub(crate) k: f64,
    pub(crate) k3: f64,
    /// Binomial coefficients of (1 + u)^k and (1 + u)^(k/3), u^1 to u^5.
    pub(crate) ck: [f64; 5],
    pub(crate) ck3: [f64; 5],
}

impl LocalAtmosphere {
    /// Expansion about height `h0`.
    #[inline]
    pub fn new(p: &AtmosphereParams, h0: f64) -> Self {
        let b0 = base(p, h0);
        let ln_b0 = b0.ln();
        Self {
            h0,
            rho0: p.rho0 * (p.exponent * ln_b0).exp(),
            thrust0: (p.exponent / 3.0 * ln_b0).exp(),
            du_dh: -p.lapse_rate / (p.t0 * b0),
            k: p.exponent,
            k3: p.exponent / 3.0,
            ck: binomial_coefficients(p.exponent),
            ck3: binomial_coefficients(p.exponent / 3.0),
        }
    }

    /// (rho(h), Fmax(h) / Fmax(0)).
    #[inline]
    pub fn at(&self, h: f64) -> (f64, f64) {
        let u = self.du_dh * (h - self.h0);
        if u.abs() > 1e-3 {
            // Far from the reference (never inside one control period): exact.
            let b = 1.0 + u;
            let b = b.max(1e-6);
            return (self.rho0 * b.powf(self.k), self.thrust0 * b.powf(self.k3));
        }
        (
            self.rho0 * series(&self.ck, u),
            self.thrust0 * series(&self.ck3, u),
        )
    }
}

/// The coefficients of u^1..u^5 in the binomial series of (1 + u)^p.
fn binomial_coefficients(p: f64) -> [f64; 5] {
    let c1 = p;
    let c2 = c1 * (p - 1.0) / 2.0;
    let c3 = c2 * (p - 2.0) / 3.0;
    let c4 = c3 * (p - 3.0) / 4.0;
    let c5 = c4 * (p - 4.0) / 5.0;
    [c1, c2, c3, c4, c5]
}

/// (1 + u)^p from its series coefficients; for |u| < 1e-3 the omitted terms
/// are below 1e-19.
#[inline(always)]
pub(crate) fn series(c: &[f64; 5], u: f64) -> f64 {
    1.0 + u * (c[0] + u * (c[1] + u * (c[2] + u * (c[3] + u * c[4]))))
}
