"""The trajectory figure of a 3-D flight, from the server's world states
(:meth:`uavsim.Agent.world_states`, recorded by ``uavsim.evaluate
--trajectories``): a top view (x-y) and the two side views (x-H, y-H) of
the path flown, the opponent's and D with v_D, and the UAV's height and
dt_min over time."""

from __future__ import annotations

import numpy as np

__all__ = ["flight_3d_figure"]

#: (title, horizontal axis, vertical axis) of each projection, as indices into (x, y, H).
VIEWS = (("top view", 0, 1), ("side view x-H", 0, 2), ("side view y-H", 1, 2))
AXIS = ("x (m)", "y (m)", "H (m)")


def _track(states: np.ndarray, names: list[str], body: str, quantity: str = "") -> np.ndarray:
    """[T, 3]: ``body``'s position (or with ``quantity="v"`` velocity) over the recorded rows."""
    return np.stack([states[:, names.index(f"{body}_{quantity}{a}")] for a in "xyh"], axis=1)


def flight_3d_figure(plt, states: np.ndarray, names, dt_min: np.ndarray, period: float, title: str):
    """A figure of one 3-D episode: ``states`` [T, K] named by ``names``, ``dt_min``
    [T] the evader's, ``period`` seconds per row."""
    names = list(names)
    a = _track(states, names, "evader")
    m = _track(states, names, "opponent")
    d = _track(states, names, "target")[0]
    vd = _track(states, names, "target", "v")[0]
    has_opponent = bool(np.abs(m).max() > 0.0)
    fig, axes = plt.subplots(2, 2, figsize=(10, 8.5))
    span = max(float(np.ptp(np.vstack([a, d[None]]), axis=0).max()), 100.0)
    arrow = vd * (0.1 * span / max(float(np.linalg.norm(vd)), 1e-9))
    for ax, (name, i, j) in zip(axes.flat, VIEWS):
        ax.plot(a[:, i], a[:, j], color="tab:blue", lw=1.5, label="path flown (A)")
        ax.plot(a[0, i], a[0, j], "o", color="tab:blue", label="start")
        if has_opponent:
            ax.plot(m[:, i], m[:, j], color="tab:red", lw=1.2, label="opponent (M)")
        ax.plot(d[i], d[j], "*", color="k", ms=14, label="target D")
        ax.quiver(
            [d[i]],
            [d[j]],
            [arrow[i]],
            [arrow[j]],
            angles="xy",
            scale_units="xy",
            scale=1,
            color="tab:green",
            width=0.006,
            zorder=5,
            label=f"v_D ({np.linalg.norm(vd):.1f} m/s)",
        )
        ax.set_title(name)
        ax.set_xlabel(AXIS[i])
        ax.set_ylabel(AXIS[j])
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(alpha=0.3)
    axes.flat[0].legend(fontsize=7, loc="best")
    ax = axes.flat[3]
    t = np.arange(len(a)) * period
    ax.plot(t, a[:, 2], color="tab:blue", label="H (m)")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("H (m)")
    ax.grid(alpha=0.3)
    twin = ax.twinx()
    twin.plot(t, dt_min[: len(t)], color="tab:purple", label="dt_min (s)")
    twin.set_ylabel("dt_min (s)")
    ax.set_title("height and dt_min")
    fig.suptitle(title)
    return fig
