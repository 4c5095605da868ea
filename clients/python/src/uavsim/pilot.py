"""The server's baseline pilot and Bezier curve, run from the sim's own Rust
code through the ``uavsim_native`` extension.

The pilot is the one a session uses for a role no agent flies, built from the
session's effective settings (so a run with ``--set uav.mass=6`` labels its
behaviour-cloning targets with its own model); the curve is the one whose
flight time ``dt_min`` is. Python keeps no port of either.

    pilot = Pilot(env.spec_info.config_json)
    actions = pilot.act_as("interceptor", raw_obs)   # [N, 13] -> [N, 2]
"""

from __future__ import annotations

import json
from typing import Any

import numpy as np

from .enums import Role

__all__ = ["Pilot", "bezier_curve"]


def _native():
    try:
        import uavsim_native
    except ImportError as exc:
        raise ImportError(
            "the baseline pilot and the Bezier curve come from the uavsim_native extension: "
            "pip install ./clients/python/native (make venv installs it)"
        ) from exc
    return uavsim_native


class Pilot:
    """The sim's baseline pilot (``uavsim::Pilot``) for one world's settings,
    vectorised over rows of raw (unscaled) observations."""

    def __init__(self, config: str | dict[str, Any] | None = None):
        """``config``: the session's effective settings, as a spec's
        ``config_json`` string or its parsed dict; ``None`` or ``""`` means
        the defaults. Invalid settings raise ``ValueError``."""
        if isinstance(config, dict):
            config = json.dumps(config)
        self._pilot = _native().Pilot(config or "{}")

    def act_as(self, role: Role | str, obs: np.ndarray) -> np.ndarray:
        """Rotor commands [N, 2] in [0, 1] for raw observations [N, 13] (or one
        row [13]) of ``role``, as the server's pilot flies that role."""
        rows = np.ascontiguousarray(np.atleast_2d(obs), dtype="<f8")
        if rows.ndim != 2 or rows.shape[1] != 13:
            raise ValueError(f"observations must be [N, 13], not {np.shape(obs)}")
        out = self._pilot.act_as(Role.parse(role).name.lower(), rows.tobytes())
        return np.frombuffer(out, dtype="<f8").reshape(-1, 2).copy()

    def act(self, obs: np.ndarray) -> np.ndarray:
        """The evader's commands: fly to the target, slowing on the approach."""
        return self.act_as(Role.EVADER, obs)


def bezier_curve(a, va, d, vd, t: float, n: int = 60) -> np.ndarray:
    """``n`` points [n, 2] of the cubic Bezier curve from (A, v_A) to (D, v_D)
    flown in time ``t``, at evenly spaced tau from 0 to 1."""

    def pair(p):
        x, y = np.asarray(p, dtype=np.float64).reshape(2)
        return float(x), float(y)

    pts = _native().bezier_curve(pair(a), pair(va), pair(d), pair(vd), float(t), int(n))
    return np.asarray(pts, dtype=np.float64)
