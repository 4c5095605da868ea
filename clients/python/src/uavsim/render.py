"""Frames of one world, drawn from what its agent observes.

The protocol carries observations, not the world's state, so the picture is
rebuilt from one role's 13 raw values each step: the UAV's height, attitude
and velocity; its target D (or the target its objective shows) with the
required velocity v_D; the opponent with its velocity. Horizontal positions
are relative: the evader's frame has D fixed at x = 0 (D never moves), the
interceptor's own x is dead-reckoned from its velocity from 0 at the reset.
The arena's ground and ceiling come from the session's settings; its side
walls cannot be placed from the observations and are not drawn.

    r = Renderer(spec.config, role="evader")
    r.reset(raw_obs, dt_min)
    r.record(raw_obs, action, dt_min, outcome, steps)
    frame = r.frame()            # (480, 640, 3) uint8

Pillow draws; :func:`uavsim.pilot.bezier_curve` (the sim's own curve, from
the native extension) adds the current Bezier estimate when it is installed.
"""

from __future__ import annotations

import math
import os
import sys
import warnings
from typing import Any

import numpy as np
from PIL import Image, ImageDraw, ImageFont

from .enums import Outcome, Role

__all__ = ["RENDER_MODES", "Renderer", "WorldViews", "check_render_mode", "plane_view", "world_points"]

SKY = (232, 240, 250)
GROUND = (120, 150, 95)
CEILING = (170, 170, 190)
TRAIL = (60, 90, 200)
UAV = (20, 30, 60)
THRUST = (230, 120, 20)
TARGET = (20, 150, 60)
OPPONENT = (200, 40, 40)
CURVE = (150, 80, 200)
TEXT = (10, 10, 10)


def world_points(obs: np.ndarray, x: float) -> dict[str, Any]:
    """Positions and velocities (x, H) of one raw observation row, with the
    UAV at horizontal position ``x``: A, v_A, D, v_D, M, v_M (M is None with
    no opponent) and the attitude beta."""
    h, _omega, alpha, beta, speed = (float(v) for v in obs[:5])
    l_d, v_d, phi_d, gamma_d, l_m, v_m, phi_m, gamma_m = (float(v) for v in obs[5:13])
    a = np.array([x, h])
    theta_v = alpha + beta
    los_d = phi_d + beta
    los_m = phi_m + beta
    out = {
        "A": a,
        "vA": speed * np.array([math.cos(theta_v), math.sin(theta_v)]),
        "D": a + l_d * np.array([math.cos(los_d), math.sin(los_d)]),
        "vD": v_d * np.array([math.cos(los_d - gamma_d), math.sin(los_d - gamma_d)]),
        "M": None,
        "vM": None,
        "beta": beta,
    }
    if l_m > 0.0:
        out["M"] = a + l_m * np.array([math.cos(los_m), math.sin(los_m)])
        out["vM"] = v_m * np.array([math.cos(los_m - gamma_m), math.sin(los_m - gamma_m)])
    return out


class Renderer:
    """The frames of one world as seen by ``role``."""

    def __init__(
        self,
        config: dict[str, Any] | None = None,
        *,
        role: Role | str = Role.EVADER,
        width: int = 640,
        height: int = 480,
        trail: int = 5000,
    ):
        """``config``: the session's effective settings (``spec.config``), for
        the arena's height range and the control period."""
        config = config or {}
        arena = config.get("arena", {}).get("h", {})
        self.floor = float(arena.get("min", 0.0))
        self.ceiling = float(arena.get("max", 10_000.0))
        self.period = float(config.get("control_period", 0.05))
        self.role = Role.parse(role)
        self.size = (int(width), int(height))
        self.trail_len = int(trail)
        self._curve = _curve_fn()
        # Pillow's bitmap font: its FreeType default costs 1.4 ms a line.
        self._font = ImageFont.load_default_imagefont()
        self.reset(np.zeros(13), 0.0)

    def reset(self, obs: np.ndarray, dt_min: float) -> None:
        """A new episode starts at raw observation ``obs``."""
        self._x = 0.0
        # Positions flown, appended in place; twice the kept length so that
        # dropping the oldest half is rare (amortised O(1) a step).
        self._trail = np.empty((2 * max(self.trail_len, 1), 2))
        self._trail_n = 0
        self._box: list[float] | None = None
        self._steps = 0
        self._outcome = Outcome.RUNNING
        self._action = np.zeros(2)
        self._set(obs, dt_min)

    def record(self, obs: np.ndarray, action, dt_min: float, outcome: Outcome | int, steps: int) -> None:
        """The world stepped with ``action`` to raw observation ``obs``."""
        prev_v = self._pts["vA"]
        self._action = np.clip(np.asarray(action, dtype=np.float64).reshape(-1)[:2], 0.0, 1.0)
        self._steps = int(steps)
        self._outcome = Outcome(int(outcome))
        if self.role == Role.INTERCEPTOR:
            # Its own x is not observable: integrate its velocity (trapezoid).
            v = world_points(obs, 0.0)["vA"]
            self._x += 0.5 * (prev_v[0] + v[0]) * self.period
        self._set(obs, dt_min)

    def _set(self, obs: np.ndarray, dt_min: float) -> None:
        obs = np.asarray(obs, dtype=np.float64).reshape(-1)
        if self.role == Role.EVADER:
            # D is fixed: put it at x = 0.
            l_d, los = float(obs[5]), float(obs[7] + obs[3])
            self._x = -l_d * math.cos(los)
        self._pts = world_points(obs, self._x)
        self._dt_min = float(dt_min)
        if self._trail_n == len(self._trail):
            keep = self.trail_len - 1
            self._trail[:keep] = self._trail[self._trail_n - keep : self._trail_n]
            self._trail_n = keep
        self._trail[self._trail_n] = self._pts["A"]
        self._trail_n += 1
        self._grow([self._pts["A"], self._pts["D"]] + ([self._pts["M"]] if self._pts["M"] is not None else []))

    def _grow(self, points) -> None:
        """The view only grows within an episode, so that it does not shake."""
        xs = [float(p[0]) for p in points]
        ys = [float(p[1]) for p in points]
        box = [min(xs), max(xs), min(ys), max(ys)]
        if self._box is None:
            self._box = box
        else:
            b = self._box
            self._box = [min(b[0], box[0]), max(b[1], box[1]), min(b[2], box[2]), max(b[3], box[3])]

    def _transform(self):
        w, h = self.size
        x0, x1, y0, y1 = self._box
        span = max(x1 - x0, (y1 - y0) * w / h, 100.0) * 1.25
        cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
        scale = w / span
        return lambda x, y: (w / 2 + (x - cx) * scale, h / 2 - (y - cy) * scale), scale

    def frame(self) -> np.ndarray:
        """The current frame, (height, width, 3) uint8."""
        w, h = self.size
        img = Image.new("RGB", self.size, SKY)
        d = ImageDraw.Draw(img)
        to_px, scale = self._transform()
        ground = to_px(0.0, self.floor)[1]
        if ground < h:
            d.rectangle([0, max(ground, 0), w, h], fill=GROUND)
        top = to_px(0.0, self.ceiling)[1]
        if top > 0:
            d.rectangle([0, 0, w, min(top, h)], fill=CEILING)
        if self._trail_n > 1:
            # The trail in one vectorised transform: it is most of a frame's points.
            t = self._trail[max(0, self._trail_n - self.trail_len) : self._trail_n]
            cx, cy = to_px(0.0, 0.0)
            px = np.empty_like(t)
            px[:, 0] = cx + t[:, 0] * scale
            px[:, 1] = cy - t[:, 1] * scale
            d.line(px.ravel().tolist(), fill=TRAIL, width=2)
        p = self._pts
        arrow_s = 2.0  # seconds of flight an arrow shows
        self._marker(d, to_px(*p["D"]), TARGET, 7)
        self._arrow(d, to_px(*p["D"]), to_px(*(p["D"] + arrow_s * p["vD"])), TARGET)
        if p["M"] is not None:
            self._marker(d, to_px(*p["M"]), OPPONENT, 6)
            self._arrow(d, to_px(*p["M"]), to_px(*(p["M"] + arrow_s * p["vM"])), OPPONENT)
        if self._curve is not None and self._dt_min > 0.0 and math.isfinite(self._dt_min):
            pts = self._curve(p["A"], p["vA"], p["D"], p["vD"], self._dt_min, 40)
            d.line([to_px(x, y) for x, y in pts], fill=CURVE, width=1)
        self._uav(d, to_px(*p["A"]), p["beta"])
        self._arrow(d, to_px(*p["A"]), to_px(*(p["A"] + arrow_s * p["vA"])), UAV)
        t = self._steps * self.period
        d.text(
            (8, 6),
            f"{self.role.short_name}  t {t:7.2f} s   dt_min {self._dt_min:7.2f} s   {self._outcome.name.lower()}",
            fill=TEXT,
            font=self._font,
        )
        return np.asarray(img, dtype=np.uint8)

    @staticmethod
    def _marker(d, c, color, r) -> None:
        d.ellipse([c[0] - r, c[1] - r, c[0] + r, c[1] + r], outline=color, width=2)

    @staticmethod
    def _arrow(d, a, b, color) -> None:
        d.line([a, b], fill=color, width=2)
        dx, dy = b[0] - a[0], b[1] - a[1]
        n = math.hypot(dx, dy)
        if n < 4:
            return
        ux, uy = dx / n, dy / n
        for s in (0.5, -0.5):
            c, si = math.cos(math.pi - s), math.sin(math.pi - s)
            d.line([b, (b[0] + 8 * (ux * c - uy * si), b[1] + 8 * (ux * si + uy * c))], fill=color, width=2)

    def _uav(self, d, c, beta) -> None:
        """The body (fixed 30 px wide, tilted by beta) and each rotor's thrust."""
        ax, ay = math.cos(beta), -math.sin(beta)  # body axis in pixels (y down)
        nx, ny = -math.sin(beta), -math.cos(beta)  # the body's "up", where thrust points
        half = 15.0
        left = (c[0] - half * ax, c[1] - half * ay)
        right = (c[0] + half * ax, c[1] + half * ay)
        d.line([left, right], fill=UAV, width=4)
        # Rotor 1 on the body's -x side, rotor 2 on its +x side (a2 > a1 turns it counter-clockwise).
        for end, a in ((left, self._action[0]), (right, self._action[1])):
            length = 4.0 + 22.0 * float(a)
            d.line([end, (end[0] + length * nx, end[1] + length * ny)], fill=THRUST, width=3)


def _curve_fn():
    try:
        from .pilot import bezier_curve

        bezier_curve((0, 0), (0, 0), (1, 0), (0, 0), 1.0, 2)
    except ImportError:
        return None
    return bezier_curve


RENDER_MODES = ("rgb_array", "human")


def check_render_mode(mode: str | None) -> None:
    """Refuse a render mode the envs do not offer (``None`` is no rendering)."""
    if mode is not None and mode not in RENDER_MODES:
        raise ValueError(f"render_mode must be one of {RENDER_MODES} or None, not {mode!r}")


def _angle(x: float, y: float) -> float:
    return 0.0 if x == 0.0 and y == 0.0 else math.atan2(y, x)


def _wrap(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def plane_view(obs: np.ndarray) -> np.ndarray:
    """The 13 values of the 2-D layout for one raw 27-value 3-D row, seen in
    the vertical plane through the UAV and D: x along the horizontal line of
    sight to D, H up. What lies off that plane (a sideways velocity, the
    rates about other axes) is projected away; it is a picture, not a state."""
    o = np.asarray(obs, dtype=np.float64).reshape(-1)
    up = -o[4:7]
    los = o[12:15]
    horiz = los - np.dot(los, up) * up
    n = np.linalg.norm(horiz)
    if n < 1e-9:
        # D straight above or below: any horizontal body direction will do.
        horiz = np.array([1.0, 0.0, 0.0]) - up[0] * up
        n = np.linalg.norm(horiz)
    e_x = horiz / n if n > 0 else np.array([1.0, 0.0, 0.0])

    def planar(v: np.ndarray) -> tuple[float, float]:
        return float(np.dot(v, e_x)), float(np.dot(v, up))

    zx, zh = planar(np.array([0.0, 0.0, 1.0]))
    beta = math.atan2(-zx, zh)
    vx, vh = planar(o[7] * o[8:11])
    lx, lh = planar(o[11] * los)
    dvx, dvh = planar(o[15] * o[16:19])
    omega = float(np.dot(o[1:4], np.cross(e_x, up)))
    theta_v, theta_los, theta_d = _angle(vx, vh), _angle(lx, lh), _angle(dvx, dvh)
    mx, mh = planar(o[19] * o[20:23])
    mvx, mvh = planar(o[23] * o[24:27])
    out = np.zeros(13)
    if o[19] > 0.0:
        # The opponent, projected onto the plane (its offset across it dropped).
        theta_m = _angle(mx, mh)
        out[9:13] = [math.hypot(mx, mh), math.hypot(mvx, mvh), _wrap(theta_m - beta), _wrap(theta_m - _angle(mvx, mvh))]
    out[:9] = [
        o[0],
        omega,
        _wrap(theta_v - beta) if (vx or vh) else 0.0,
        beta,
        math.hypot(vx, vh),
        math.hypot(lx, lh),
        math.hypot(dvx, dvh),
        _wrap(theta_los - beta),
        _wrap(theta_los - theta_d),
    ]
    return out


class WorldViews:
    """What an env keeps to render: one :class:`Renderer` per drawn world,
    fed the raw observations of every reset and step, and a window in
    ``"human"`` mode. A world whose ``episode_steps`` is 0 after a step has
    been reset (autoreset), so its picture starts again."""

    def __init__(self, mode: str, spec, role: Role, worlds: int, *, width: int = 640, height: int = 480):
        """``mode``: ``"rgb_array"`` or ``"human"``; ``spec``: the session's
        :class:`uavsim.SessionSpec`; ``worlds``: how many worlds to draw (the
        first ones)."""
        check_render_mode(mode)
        self.mode = mode
        role_spec = next(r for r in spec.roles if r.role == role)
        normalized = spec.observation_scaling.name == "NORMALIZED"
        self._unscale = role_spec.observation.scale if normalized else None
        self.views = [Renderer(spec.config, role=role, width=width, height=height) for _ in range(worlds)]
        # One frame per step, and a step holds the actions for action_repeat periods.
        repeat = int(getattr(spec, "action_repeat", 1))
        for v in self.views:
            v.period *= repeat
        self.fps = 1.0 / (float(spec.config.get("control_period", 0.05)) * repeat)
        self._window = None
        if mode == "human":
            if _has_display():
                self._window = _Window(width, height, self.fps)
            else:
                # A warning, not an error: env checkers make every declared mode
                # on headless machines, and the env itself works the same.
                warnings.warn(
                    "render_mode='human' has no display here (DISPLAY or WAYLAND_DISPLAY is unset), "
                    "so nothing is shown; render_mode='rgb_array' gives the frames",
                    stacklevel=3,
                )

    def _raw(self, obs: np.ndarray) -> np.ndarray:
        obs = np.atleast_2d(np.asarray(obs, dtype=np.float64))
        raw = obs * self._unscale if self._unscale is not None else obs
        # A 3-D world is drawn in the vertical plane through the UAV and D.
        return np.stack([plane_view(r) for r in raw]) if raw.shape[1] == 27 else raw

    @staticmethod
    def _actions(actions) -> np.ndarray:
        acts = np.atleast_2d(np.asarray(actions, dtype=np.float64))
        # 3-D: the rear pair (rotors 1, 2) and the front pair (0, 3), as the 2-D a1 and a2.
        return (
            np.stack([(acts[:, 1] + acts[:, 2]) / 2, (acts[:, 0] + acts[:, 3]) / 2], axis=1)
            if acts.shape[1] == 4
            else acts
        )

    def reset(self, obs, dt_min, mask=None) -> None:
        """Worlds reset to ``obs`` (only those in ``mask``, when given)."""
        raw, dt = self._raw(obs), np.atleast_1d(dt_min)
        for i, v in enumerate(self.views):
            if mask is None or mask[i]:
                v.reset(raw[i], float(dt[i]))
        self._show()

    def step(self, obs, actions, dt_min, outcome, episode_steps) -> None:
        """Every world stepped with ``actions`` to ``obs``."""
        raw, acts = self._raw(obs), self._actions(actions)
        dt, out, steps = np.atleast_1d(dt_min), np.atleast_1d(outcome), np.atleast_1d(episode_steps)
        for i, v in enumerate(self.views):
            if steps[i] == 0:
                v.reset(raw[i], float(dt[i]))
            else:
                v.record(raw[i], acts[i], float(dt[i]), int(out[i]), int(steps[i]))
        self._show()

    def frames(self) -> list[np.ndarray]:
        """The current frame of each drawn world."""
        return [v.frame() for v in self.views]

    def _show(self) -> None:
        if self._window is not None:
            self._window.show(self.views[0].frame())

    def close(self) -> None:
        """Close the window, if any."""
        if self._window is not None:
            self._window.close()
            self._window = None


def _has_display() -> bool:
    """Whether a window can open (on Linux: an X or Wayland display is set)."""
    if not sys.platform.startswith("linux"):
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


class _Window:
    """A matplotlib window showing frames at the world's pace (``"human"`` mode)."""

    def __init__(self, width: int, height: int, fps: float):
        try:
            import matplotlib.pyplot as plt
        except ImportError as exc:
            raise RuntimeError("render_mode='human' draws with matplotlib: pip install matplotlib") from exc
        self._plt = plt
        plt.ion()
        self._fig, ax = plt.subplots(figsize=(width / 100, height / 100), dpi=100)
        ax.set_axis_off()
        self._fig.subplots_adjust(0, 0, 1, 1)
        self._im = ax.imshow(np.zeros((height, width, 3), dtype=np.uint8))
        self._pause = 1.0 / fps

    def show(self, frame: np.ndarray) -> None:
        self._im.set_data(frame)
        self._fig.canvas.draw_idle()
        self._plt.pause(self._pause)

    def close(self) -> None:
        self._plt.close(self._fig)
