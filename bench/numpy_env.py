"""The fly_to_point world written the way a researcher would without the server:
a single-world ``gymnasium.Env`` in numpy + plain Python floats.

It is the baseline the benchmark (``bench/run.py``) compares the server against,
and ``bench/test_numpy_env_matches.py`` checks that it gives the server's
trajectories (observations, rewards, dt_min, episode ends) within float tolerance.

Same world as the server (docs/settings.md) with the server's defaults (scenario 1 only):

* state (x, H, vx, vy, beta, omega); thrust direction n = (-sin beta, cos beta);
  dv/dt = Fmax(H)(a1 + a2)/m n - g e_H - CxS rho(H)|v| v/(2m);
  d omega/dt = h Fmax(H)(a2 - a1)/Iz; Fmax(H) = Fmax(0) cbrt(rho(H)/rho0).
* ISA density rho0 (1 - L H/T0)^k, evaluated with ``**`` at every RK4 stage.
* classical RK4 with ``substeps`` fixed sub-steps per 0.05 s control period
  (default 2, as the server), on numpy arrays.
* dt_min: a direct port of ``sim/src/bezier.rs`` + ``sim/src/poly.rs`` (exact:
  Newton from above on the convex speed bound, the two acceleration quartics
  solved by derivative-split bracketed Newton); plain floats, since numpy on
  2-vectors is slower than scalar Python.
* rewards dt_min(s_{i-1}) - dt_min(s_i); terminal bonus (paper, guarded: speed
  floor 1 m/s, dt_min floor 0.05 s, ratio cap 3, scale 100); penalty 100 for
  leaving the arena or |omega| > 20; truncation at min(2 dt_min(s0) + 30, 1200) s.

Actions outside [0, 1] or not finite raise ``ValueError`` (never clipped).

``reset(options={"observation": obs13})`` starts from a server observation
vector: (H, omega, alpha, beta, |v|, L_D, |v_D|, phi_D, gamma_D) determines the
state up to a horizontal translation (the UAV is put at ``options.get("x", 0)``).
"""

from __future__ import annotations

import math

import gymnasium
import numpy as np

PI = math.pi
TWO_PI = 2.0 * math.pi

# --- parameters (the server's defaults) --------------------------------
MASS = 5.0
INERTIA = 1.25
DRAG_AREA = 0.2
ARM = 0.5
FMAX0 = 42.0
G = 9.80665
RHO0 = 1.225
T0 = 288.15
LAPSE = 0.0065
K_EXP = 4.255876
CONTROL_PERIOD = 0.05
ARENA_X = (-5000.0, 5000.0)
ARENA_H = (0.0, 3000.0)
OMEGA_LIMIT = 20.0
L_STOP = 10.0
PENALTY = 100.0
V_MAX = 35.0
A_MAX = 16.8
DT_MIN_CAP = 1.0e6
BONUS_SCALE, BONUS_SPEED_FLOOR, BONUS_DT_FLOOR, BONUS_RATIO_CAP = 100.0, 1.0, 0.05, 3.0
TL_FACTOR, TL_MARGIN, TL_CAP = 2.0, 30.0, 1200.0
SPAWN_X = (-4000.0, 4000.0)
SPAWN_H = (0.0, 2500.0)
SPAWN_SPEED = (0.0, 2.0)
SPAWN_BETA_DEG = (-10.0, 10.0)
SPAWN_OMEGA = (-0.01, 0.01)
SPAWN_TARGET_SPEED = (1.0, 13.0)

# Outcome codes (the protocol's).
RUNNING, REACHED, OUT_OF_BOUNDS, SPIN, TIME_LIMIT = 0, 1, 3, 4, 7


# --- polynomials (port of sim/src/poly.rs) --------------------------------------
def _eval(c, x):
    acc = 0.0
    for ci in reversed(c):
        acc = acc * x + ci
    return acc


def _eval_d(c, x):
    p = 0.0
    dp = 0.0
    for ci in reversed(c):
        dp = dp * x + p
        p = p * x + ci
    return p, dp


def _quadratic_roots(c0, c1, c2):
    disc = c1 * c1 - 4.0 * c2 * c0
    if disc < 0.0:
        return []
    q = -0.5 * (c1 + math.copysign(1.0, c1) * math.sqrt(disc))
    if q == 0.0:
        x1 = x2 = 0.0
    else:
        x1, x2 = q / c2, c0 / q
    if x1 > x2:
        x1, x2 = x2, x1
    return [x1] if x2 == x1 else [x1, x2]


def _bracketed_root(c, a, b, fa, rel_tol):
    if fa > 0.0:
        a, b = b, a
    x = 0.5 * (a + b)
    for _ in range(100):
        f, df = _eval_d(c, x)
        if f == 0.0:
            return x
        if f < 0.0:
            a = x
        else:
            b = x
        lo, hi = (a, b) if a < b else (b, a)
        newton = x - f / df if df != 0.0 else math.nan
        nxt = newton if (df != 0.0 and lo < newton < hi) else 0.5 * (a + b)
        if abs(nxt - x) <= rel_tol * max(abs(x), 2.2250738585072014e-308):
            return nxt
        if (hi - lo) <= 4.0 * 2.220446049250313e-16 * max(abs(hi), abs(lo)):
            return nxt
        x = nxt
    return x


def _roots_in(c, lo, hi):
    deg = min(len(c), 5)
    while deg > 0 and c[deg - 1] == 0.0:
        deg -= 1
    c = c[:deg]
    out = []
    if deg <= 1:
        return out
    if deg == 2:
        x = -c[0] / c[1]
        if lo < x < hi:
            out.append(x)
        return out
    if deg == 3:
        return [x for x in _quadratic_roots(c[0], c[1], c[2]) if lo < x < hi]
    d = [c[i] * i for i in range(1, deg)]
    crit = _roots_in(d, lo, hi)
    a = lo
    fa = _eval(c, a)
    for b in crit + [hi]:
        fb = _eval(c, b)
        if fb == 0.0 and b < hi:
            out.append(b)
        elif (fa < 0.0 < fb) or (fa > 0.0 > fb):
            out.append(_bracketed_root(c, a, b, fa, 1e-14))
        a, fa = b, fb
    return out[:4]


# --- dt_min (port of sim/src/bezier.rs, 2-D, acceleration bound) -----------------
def _accel_ok(p2x, p2y, p1x, p1y, bound, s):
    ax = p2x * (s * s) + p1x * s
    ay = p2y * (s * s) + p1y * s
    return ax * ax + ay * ay <= bound * bound


def _accel_feasible(p2x, p2y, p1x, p1y, bound):
    """Feasible s-intervals of |p2 s^2 + p1 s| <= bound (p0 = 0: acceleration bound)."""
    n2 = p2x * p2x + p2y * p2y
    n1 = p1x * p1x + p1y * p1y
    n0 = 0.0
    b2 = bound * bound
    q = [n0 - b2, 0.0, n1, 2.0 * (p2x * p1x + p2y * p1y), n2]
    m2, m1, m0 = math.sqrt(n2), math.sqrt(n1), math.sqrt(n0)
    if m2 > 0.0:
        s_up = (m1 + math.sqrt(m1 * m1 + 4.0 * m2 * (bound + m0))) / (2.0 * m2) * (1.0 + 1e-9) + 1e-300
    elif m1 > 0.0:
        s_up = (bound + m0) / m1 * (1.0 + 1e-9) + 1e-300
    else:
        return [(0.0, math.inf)]
    out = []
    lo = 0.0
    inside = True
    for x in _roots_in(q, 0.0, s_up):
        if inside:
            out.append((lo, x))
        else:
            lo = x
        inside = not inside
    if inside:
        out.append((lo, s_up))
    return out[:4]


def _max_speed2(s, dx, dy, vax, vay, vdx, vdy):
    v1x = dx * (3.0 * s) - (vax + vdx)
    v1y = dy * (3.0 * s) - (vay + vdy)
    ends = max(vax * vax + vay * vay, vdx * vdx + vdy * vdy)
    bx, by = v1x - vax, v1y - vay
    cx, cy = vax - 2.0 * v1x + vdx, vay - 2.0 * v1y + vdy
    p = [
        vax * bx + vay * by,
        (vax * cx + vay * cy) + 2.0 * (bx * bx + by * by),
        3.0 * (bx * cx + by * cy),
        cx * cx + cy * cy,
    ]
    if p[3] == 0.0:
        return ends, 0.0
    cr = _quadratic_roots(p[1], 2.0 * p[2], 3.0 * p[3])
    if len(cr) < 2:
        return ends, 0.0
    lo = max(cr[0], 0.0)
    hi = min(cr[1], 1.0)
    if lo >= hi:
        return ends, 0.0
    p_lo = _eval(p, lo)
    p_hi = _eval(p, hi)
    if not (p_lo > 0.0 and p_hi < 0.0):
        return ends, 0.0
    tau = _bracketed_root(p, lo, hi, p_lo, 1e-10)
    vx = vax + bx * (2.0 * tau) + cx * (tau * tau)
    vy = vay + by * (2.0 * tau) + cy * (tau * tau)
    n = vx * vx + vy * vy
    if n > ends:
        return n, 12.0 * tau * (1.0 - tau) * (vx * dx + vy * dy)
    return ends, 0.0


def _speed_largest_feasible(dx, dy, vax, vay, vdx, vdy, v_lim2):
    dn = dx * dx + dy * dy
    if dn == 0.0:
        return math.inf
    mx, my = (vax + vdx) * 0.25, (vay + vdy) * 0.25
    qa = 2.25 * dn
    qb = -3.0 * (dx * mx + dy * my)
    qc = (mx * mx + my * my) - v_lim2
    disc = max(qb * qb - 4.0 * qa * qc, 0.0)
    s = (-qb + math.sqrt(disc)) / (2.0 * qa)
    for _ in range(100):
        g, dg = _max_speed2(s, dx, dy, vax, vay, vdx, vdy)
        excess = g - v_lim2
        if excess <= 0.0 or dg <= 0.0:
            return s
        nxt = s - excess / dg
        if not (nxt < s) or nxt <= 0.0:
            return max(s, 0.0)
        step = s - nxt
        if step <= 1e-8 * s:
            return nxt - step
        s = nxt
    return s


def dt_min(ax, ay, vax, vay, px, py, vdx, vdy, v_max=V_MAX, a_max=A_MAX):
    """Smallest feasible Bezier flight time from (A, v_A) to (D, v_D), seconds (uncapped)."""
    dx, dy = px - ax, py - ay
    v_lim = max(v_max, math.sqrt(vax * vax + vay * vay), math.sqrt(vdx * vdx + vdy * vdy))
    v_lim2 = v_lim * v_lim
    p2x, p2y = dx * 6.0, dy * 6.0
    w0x, w0y = (vax * 2.0 + vdx) * -2.0, (vay * 2.0 + vdy) * -2.0
    w1x, w1y = (vax + vdx * 2.0) * 2.0, (vay + vdy * 2.0) * 2.0
    s_speed = _speed_largest_feasible(dx, dy, vax, vay, vdx, vdy, v_lim2)
    if (
        math.isfinite(s_speed)
        and _accel_ok(p2x, p2y, w0x, w0y, a_max, s_speed)
        and _accel_ok(-p2x, -p2y, w1x, w1y, a_max, s_speed)
    ):
        return 1.0 / s_speed if s_speed > 0.0 else math.inf
    start = _accel_feasible(p2x, p2y, w0x, w0y, a_max)
    end = _accel_feasible(-p2x, -p2y, w1x, w1y, a_max)
    inter = []
    for a_lo, a_hi in start:
        for b_lo, b_hi in end:
            lo, hi = max(a_lo, b_lo), min(a_hi, b_hi)
            if lo <= hi and len(inter) < 4:
                inter.append((lo, hi))
    best = None
    for lo, hi in reversed(inter):
        if lo <= s_speed:
            best = min(hi, s_speed)
            break
    if best is None:
        return math.inf
    if best == math.inf:
        return 0.0
    return 1.0 / best if best > 0.0 else math.inf


def capped_dt_min(*args):
    v = dt_min(*args)
    return min(v, DT_MIN_CAP) if math.isfinite(v) else DT_MIN_CAP


# --- physics ------------------------------------------------------------------------
def density_and_thrust_ratio(h):
    base = max(1.0 - LAPSE * h / T0, 1e-6)
    return RHO0 * base**K_EXP, base ** (K_EXP / 3.0)


def derivative(y, a_sum, a_diff):
    """d/dt of y = [x, H, vx, vy, beta, omega] (numpy array)."""
    rho, tr = density_and_thrust_ratio(y[1])
    fmax = FMAX0 * tr
    thrust = fmax * a_sum / MASS
    speed = np.sqrt(y[2] * y[2] + y[3] * y[3])
    drag = DRAG_AREA / (2.0 * MASS) * rho * speed
    return np.array(
        [
            y[2],
            y[3],
            -np.sin(y[4]) * thrust - drag * y[2],
            np.cos(y[4]) * thrust - G - drag * y[3],
            y[5],
            ARM / INERTIA * fmax * a_diff,
        ]
    )


def rk4(y, a1, a2, h):
    s, d = a1 + a2, a2 - a1
    k1 = derivative(y, s, d)
    k2 = derivative(y + 0.5 * h * k1, s, d)
    k3 = derivative(y + 0.5 * h * k2, s, d)
    k4 = derivative(y + h * k3, s, d)
    return y + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


def wrap_angle(x):
    if -PI < x <= PI:
        return x
    r = math.fmod(x, TWO_PI)
    if r < 0.0:
        r += TWO_PI
    return r - TWO_PI if r > PI else r


def _direction(x, y):
    return 0.0 if (x == 0.0 and y == 0.0) else math.atan2(y, x)


def observe(y, target_pos, target_vel):
    x, h, vx, vy, beta, omega = (float(v) for v in y)
    speed = math.sqrt(vx * vx + vy * vy)
    alpha = 0.0 if speed == 0.0 else wrap_angle(math.atan2(vy, vx) - beta)
    dx, dy = target_pos[0] - x, target_pos[1] - h
    los = _direction(dx, dy)
    return np.array(
        [
            h,
            omega,
            alpha,
            wrap_angle(beta),
            speed,
            math.sqrt(dx * dx + dy * dy),
            math.sqrt(target_vel[0] ** 2 + target_vel[1] ** 2),
            wrap_angle(los - beta),
            wrap_angle(los - _direction(target_vel[0], target_vel[1])),
            0.0,
            0.0,
            0.0,
            0.0,
        ]
    )


class NumpyFlyToPointEnv(gymnasium.Env):
    """Scenario 1 (fly_to_point), one world, raw SI observations (13 values)."""

    metadata = {"render_modes": []}

    def __init__(self, substeps: int = 2):
        self.substeps = int(substeps)
        big = 1e9
        self.observation_space = gymnasium.spaces.Box(-big, big, shape=(13,), dtype=np.float64)
        self.action_space = gymnasium.spaces.Box(0.0, 1.0, shape=(2,), dtype=np.float64)
        self.y = np.zeros(6)
        self.target_pos = (0.0, 0.0)
        self.target_vel = (0.0, 0.0)
        self.time = 0.0
        self.time_limit = 0.0
        self.prev_dt_min = 0.0

    def _dt_min(self):
        y = self.y
        return capped_dt_min(
            float(y[0]),
            float(y[1]),
            float(y[2]),
            float(y[3]),
            self.target_pos[0],
            self.target_pos[1],
            self.target_vel[0],
            self.target_vel[1],
        )

    def _spawn(self):
        r = self.np_random
        u = lambda lo_hi: float(r.uniform(*lo_hi))  # noqa: E731
        while True:
            a = (u(SPAWN_X), u(SPAWN_H))
            d = (u(SPAWN_X), u(SPAWN_H))
            if math.hypot(a[0] - d[0], a[1] - d[1]) > 2.0 * L_STOP:
                break
        ang, sp = u((-PI, PI)), u(SPAWN_SPEED)
        self.y = np.array(
            [a[0], a[1], sp * math.cos(ang), sp * math.sin(ang), math.radians(u(SPAWN_BETA_DEG)), u(SPAWN_OMEGA)]
        )
        ang, sp = u((-PI, PI)), u(SPAWN_TARGET_SPEED)
        self.target_pos = d
        self.target_vel = (sp * math.cos(ang), sp * math.sin(ang))

    def _from_observation(self, obs, x0=0.0):
        """State from (H, omega, alpha, beta, |v|, L_D, |v_D|, phi_D, gamma_D), UAV at x = x0."""
        h, omega, alpha, beta, speed, l_d, v_d, phi_d, gamma_d = (float(v) for v in obs[:9])
        th_v = alpha + beta
        self.y = np.array([x0, h, speed * math.cos(th_v), speed * math.sin(th_v), beta, omega])
        th_ad = phi_d + beta
        self.target_pos = (x0 + l_d * math.cos(th_ad), h + l_d * math.sin(th_ad))
        th_vd = th_ad - gamma_d
        self.target_vel = (v_d * math.cos(th_vd), v_d * math.sin(th_vd))

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        if options and "observation" in options:
            self._from_observation(np.asarray(options["observation"], dtype=np.float64), options.get("x", 0.0))
        else:
            self._spawn()
        self.time = 0.0
        self.prev_dt_min = self._dt_min()
        self.time_limit = min(TL_FACTOR * self.prev_dt_min + TL_MARGIN, TL_CAP)
        return observe(self.y, self.target_pos, self.target_vel), {"dt_min": self.prev_dt_min}

    def step(self, action):
        a = np.asarray(action, dtype=np.float64).reshape(2)
        if not (np.all(np.isfinite(a)) and np.all(a >= 0.0) and np.all(a <= 1.0)):
            raise ValueError(f"actions must be finite and in [0, 1], got {a}")
        a1, a2 = float(a[0]), float(a[1])
        h = CONTROL_PERIOD / self.substeps
        y = self.y
        for _ in range(self.substeps):
            y = rk4(y, a1, a2, h)
        self.y = y
        self.time += CONTROL_PERIOD
        x, hh, _, _, _, omega = (float(v) for v in y)
        finite = bool(np.all(np.isfinite(y)))
        outside = not (ARENA_X[0] <= x <= ARENA_X[1] and ARENA_H[0] <= hh <= ARENA_H[1] and finite)
        dx, dy = x - self.target_pos[0], hh - self.target_pos[1]
        if outside:
            outcome = OUT_OF_BOUNDS
        elif abs(omega) > OMEGA_LIMIT:
            outcome = SPIN
        elif dx * dx + dy * dy < L_STOP * L_STOP:
            outcome = REACHED
        elif self.time >= self.time_limit - 1e-9:
            outcome = TIME_LIMIT
        else:
            outcome = RUNNING
        now = self._dt_min()
        reward = self.prev_dt_min - now
        if outcome == REACHED:
            vx, vy = float(y[2]), float(y[3])
            mean = max(math.hypot(self.target_vel[0] + vx, self.target_vel[1] + vy), BONUS_SPEED_FLOOR)
            ratio = (2.0 * L_STOP / mean) / max(now, BONUS_DT_FLOOR)
            reward += BONUS_SCALE * min(ratio, BONUS_RATIO_CAP)
        elif outcome in (OUT_OF_BOUNDS, SPIN):
            reward -= PENALTY
        self.prev_dt_min = now
        terminated = outcome not in (RUNNING, TIME_LIMIT)
        truncated = outcome == TIME_LIMIT
        obs = observe(y, self.target_pos, self.target_vel)
        return obs, reward, terminated, truncated, {"dt_min": now, "outcome": outcome}


def make_env(substeps: int = 2):
    """Factory for gymnasium's vector envs."""
    return lambda: NumpyFlyToPointEnv(substeps=substeps)
