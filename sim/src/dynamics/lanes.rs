//! RK4 sub-steps of `L` UAVs at once, in structure-of-arrays form
//! (`y[component][lane]`), for batches of worlds.
//!
//! One UAV's sub-step is a serial chain (k1, then k2, ...) with divisions in
//! the attitude series; `L` independent chains side by side fill the
//! pipeline and the vector registers. Every lane does the same operations in
//! the same order as [`Dynamics::rk4_substep`], so its result is that
//! sub-step's to the bit (`sim/tests/lanes_match_scalar.rs`); branches
//! (large attitude steps, heights far from the expansion point) are taken
//! per lane after the branch-free pass, as the scalar code takes them.

use super::{rotate, rotate_series, Dynamics, UavState};
use crate::atmosphere::{series, LocalAtmosphere};

/// Structure-of-arrays states of `L` UAVs: x, H, vx, vy, beta, omega.
pub type LaneStates<const L: usize> = [[f64; L]; 6];

/// Gathers `L` states into lanes.
#[inline]
pub fn gather<const L: usize>(states: &[&UavState; L]) -> LaneStates<L> {
    let mut y = [[0.0; L]; 6];
    for (l, u) in states.iter().enumerate() {
        y[0][l] = u.x;
        y[1][l] = u.h;
        y[2][l] = u.vx;
        y[3][l] = u.vy;
        y[4][l] = u.beta;
        y[5][l] = u.omega;
    }
    y
}

/// Lane `l` of `y` as a state.
#[inline]
pub fn lane<const L: usize>(y: &LaneStates<L>, l: usize) -> UavState {
    UavState {
        x: y[0][l],
        h: y[1][l],
        vx: y[2][l],
        vy: y[3][l],
        beta: y[4][l],
        omega: y[5][l],
    }
}

impl Dynamics {
    /// [`Dynamics::rk4_substep`] for `L` UAVs: lane `l` holds rotor
    /// commands (a1, a2) as `sum[l] = a1 + a2`, `diff[l] = a2 - a1`, and its
    /// own local atmosphere. Uses AVX where the CPU has it (same results:
    /// no fused operations either way).
    #[inline]
    pub fn rk4_substep_lanes<const L: usize>(
        &self,
        y: &mut LaneStates<L>,
        sum: &[f64; L],
        diff: &[f64; L],
        h: f64,
        local: &[LocalAtmosphere; L],
    ) {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx") {
            // SAFETY: the CPU supports AVX, checked just above.
            unsafe { self.rk4_lanes_avx(y, sum, diff, h, local) };
            return;
        }
        self.rk4_lanes(y, sum, diff, h, local);
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx")]
    fn rk4_lanes_avx<const L: usize>(
        &self,
        y: &mut LaneStates<L>,
        sum: &[f64; L],
        diff: &[f64; L],
        h: f64,
        local: &[LocalAtmosphere; L],
    ) {
        self.rk4_lanes(y, sum, diff, h, local);
    }

    #[inline(always)]
    fn rk4_lanes<const L: usize>(
        &self,
        y: &mut LaneStates<L>,
        sum: &[f64; L],
        diff: &[f64; L],
        h: f64,
        local: &[LocalAtmosphere; L],
    ) {
        let air = LaneAir::new(local);
        let mut sin_b = [0.0; L];
        let mut cos_b = [0.0; L];
        for l in 0..L {
            (sin_b[l], cos_b[l]) = y[4][l].sin_cos();
        }
        let base = (&sin_b, &cos_b);
        let k1 = self.derivative_lanes(y, base, sum, diff, &air, local);
        let y2 = axpy(y, 0.5 * h, &k1);
        let (s2, c2) = rotate_lanes(base, &y2[4], &y[4]);
        let k2 = self.derivative_lanes(&y2, (&s2, &c2), sum, diff, &air, local);
        let y3 = axpy(y, 0.5 * h, &k2);
        let (s3, c3) = rotate_lanes(base, &y3[4], &y[4]);
        let k3 = self.derivative_lanes(&y3, (&s3, &c3), sum, diff, &air, local);
        let y4 = axpy(y, h, &k3);
        let (s4, c4) = rotate_lanes(base, &y4[4], &y[4]);
        let k4 = self.derivative_lanes(&y4, (&s4, &c4), sum, diff, &air, local);
        for i in 0..6 {
            for l in 0..L {
                y[i][l] += h / 6.0 * (k1[i][l] + 2.0 * k2[i][l] + 2.0 * k3[i][l] + k4[i][l]);
            }
        }
    }

    /// [`Dynamics::derivative`] per lane.
    #[inline(always)]
    fn derivative_lanes<const L: usize>(
        &self,
        s: &LaneStates<L>,
        (sin_b, cos_b): (&[f64; L], &[f64; L]),
        sum: &[f64; L],
        diff: &[f64; L],
        air: &LaneAir<L>,
        local: &[LocalAtmosphere; L],
    ) -> LaneStates<L> {
        let (rho, ratio) = air.at(&s[1], local);
        let mut out = [[0.0; L]; 6];
        for l in 0..L {
            let fmax = self.fmax0 * ratio[l];
            let thrust = fmax * sum[l] * self.inv_mass;
            let speed = (s[2][l] * s[2][l] + s[3][l] * s[3][l]).sqrt();
            let drag = self.drag_over_2m * rho[l] * speed;
            out[0][l] = s[2][l];
            out[1][l] = s[3][l];
            out[2][l] = -sin_b[l] * thrust - drag * s[2][l];
            out[3][l] = cos_b[l] * thrust - self.gravity - drag * s[3][l];
            out[4][l] = s[5][l];
            out[5][l] = self.arm_over_inertia * fmax * diff[l];
        }
        out
    }
}

/// The lanes' [`LocalAtmosphere`]s as arrays (the series coefficients are
/// the same for every lane of one atmosphere).
struct LaneAir<const L: usize> {
    h0: [f64; L],
    rho0: [f64; L],
    thrust0: [f64; L],
    du_dh: [f64; L],
    ck: [f64; 5],
    ck3: [f64; 5],
}

impl<const L: usize> LaneAir<L> {
    #[inline(always)]
    fn new(local: &[LocalAtmosphere; L]) -> Self {
        Self {
            h0: std::array::from_fn(|l| local[l].h0),
            rho0: std::array::from_fn(|l| local[l].rho0),
            thrust0: std::array::from_fn(|l| local[l].thrust0),
            du_dh: std::array::from_fn(|l| local[l].du_dh),
            ck: local[0].ck,
            ck3: local[0].ck3,
        }
    }

    /// [`LocalAtmosphere::at`] per lane: the series for every lane, then the
    /// exact value where a lane is far from its expansion point.
    #[inline(always)]
    fn at(&self, h: &[f64; L], local: &[LocalAtmosphere; L]) -> ([f64; L], [f64; L]) {
        let mut u = [0.0; L];
        let mut rho = [0.0; L];
        let mut ratio = [0.0; L];
        let mut far = false;
        for l in 0..L {
            u[l] = self.du_dh[l] * (h[l] - self.h0[l]);
            rho[l] = self.rho0[l] * series(&self.ck, u[l]);
            ratio[l] = self.thrust0[l] * series(&self.ck3, u[l]);
            far |= u[l].abs() > 1e-3;
        }
        if far {
            for l in 0..L {
                if u[l].abs() > 1e-3 {
                    (rho[l], ratio[l]) = local[l].at(h[l]);
                }
            }
        }
        (rho, ratio)
    }
}

/// [`rotate`] per lane: the series for every lane, then the exact rotation
/// for a lane whose angle step exceeds the series' range.
#[inline(always)]
fn rotate_lanes<const L: usize>(
    (sin_b, cos_b): (&[f64; L], &[f64; L]),
    beta: &[f64; L],
    beta0: &[f64; L],
) -> ([f64; L], [f64; L]) {
    let mut d = [0.0; L];
    let mut s = [0.0; L];
    let mut c = [0.0; L];
    let mut wide = false;
    for l in 0..L {
        d[l] = beta[l] - beta0[l];
        (s[l], c[l]) = rotate_series((sin_b[l], cos_b[l]), d[l]);
        wide |= d[l].abs() > 0.5;
    }
    if wide {
        for l in 0..L {
            if d[l].abs() > 0.5 {
                (s[l], c[l]) = rotate((sin_b[l], cos_b[l]), d[l]);
            }
        }
    }
    (s, c)
}

#[inline(always)]
fn axpy<const L: usize>(y: &LaneStates<L>, a: f64, k: &LaneStates<L>) -> LaneStates<L> {
    let mut out = [[0.0; L]; 6];
    for i in 0..6 {
        for l in 0..L {
            out[i][l] = y[i][l] + a * k[i][l];
        }
    }
    out
}
