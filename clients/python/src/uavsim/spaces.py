"""The gymnasium spaces of a session's role, and the symmetric action mapping."""

from __future__ import annotations

import numpy as np
from gymnasium import spaces

__all__ = ["boxes", "to_unit"]


def boxes(role_spec, dtype, obs_size: int, act_size: int, symmetric: bool = False):
    """The observation and action :class:`gymnasium.spaces.Box` of a role's spec
    (unbounded observations where the spec gives no bounds; actions [0, 1], or
    [-1, 1] with ``symmetric``)."""
    dtype = np.dtype(dtype)
    obs = role_spec.observation
    low = obs.low if obs.low.size == obs_size else np.full(obs_size, -np.inf)
    high = obs.high if obs.high.size == obs_size else np.full(obs_size, np.inf)
    observation_space = spaces.Box(low.astype(dtype), high.astype(dtype), shape=(obs_size,), dtype=dtype)
    act = role_spec.action
    alow = act.low if act.low.size == act_size else np.zeros(act_size)
    ahigh = act.high if act.high.size == act_size else np.ones(act_size)
    if symmetric:
        alow, ahigh = -np.ones(act_size), np.ones(act_size)
    action_space = spaces.Box(alow.astype(dtype), ahigh.astype(dtype), shape=(act_size,), dtype=dtype)
    return observation_space, action_space


def to_unit(actions, symmetric: bool, clip: bool) -> np.ndarray:
    """Actions as the server takes them, in [0, 1]: ``symmetric`` ones in
    [-1, 1] map linearly onto [0, 1] (out-of-range values are refused, or
    clipped with ``clip``, by the client as usual)."""
    a = np.asarray(actions, dtype=np.float64)
    if not symmetric:
        return a
    if not clip and np.isfinite(a).all() and (np.abs(a) > 1.0).any():
        raise ValueError(
            f"actions must lie in [-1, 1] (symmetric_actions=True), got {a.min()!r}..{a.max()!r}; "
            "clip_actions=True clips instead"
        )
    return (a + 1.0) * 0.5
