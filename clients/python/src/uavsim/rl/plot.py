"""Plots of training logs and evaluated trajectories (matplotlib, Agg backend, PNG out).

    python -m uavsim.plot --csv 'runs/*/episodes*.csv' --out results/figures
    python -m uavsim.plot --trajectories results/eval/fly_to_point-sac.npz --out results/figures

Learning curves (the paper's figures 3 to 5): for each scenario, one panel per
role, one curve per algorithm: the mean final episode reward (the reward of
an episode's last step, which carries the terminal bonus or penalty) over the
last 200 episodes, with the band between the 2.5 and 97.5 percentiles of those
200 final rewards (the paper's "boundaries of the 95% percentile"); below it
the success rate over the same window. Files:
``fig3_fly_to_point.png``, ``fig4_evade.png``, ``fig5_intercept.png``.

Evaluation curves (``--evals 'runs/*/eval.csv'``, from ``uavsim.train
--eval-every-episodes``): the deterministic policy's success rate (solid) and
the interception rate (dashed) on the fixed evaluation episodes against
training episodes, one curve per run, the best evaluation starred; the run's
algorithm, scenario and seed come from the ``config.json`` beside each file.
Files: ``eval_<scenario>.png``.

Logs may be gzip-compressed (``--csv 'results/csv/*.csv.gz'``): a name ending in ``.gz``
is read through gzip, and a log's name drops ``.csv.gz`` as it drops ``.csv``.

Training tables (``--table --csv ... [--runs RUNS]``): a markdown row
per log (episodes, success of the last 200, final reward); updates,
wall time and the stop reason come from the run's ``summary.json`` where
``--runs`` holds one (``<runs>/<log name>/`` or, for a self-play log, the
name without its role), else ``-``.

Trajectory plots: the path flown (x, H), the target D, the required velocity
v_D at D, the opponent's path where there is one, and the Bezier estimate
curve (the cubic from A with v_A to D with v_D over T = dt_min) at a few
moments. Positions are rebuilt from the raw observations: H is observed, the
line of sight (phi_D + beta) and L_D give the UAV's position relative to the
fixed target D (x is shown relative to D's x = 0).
"""

from __future__ import annotations

import argparse
import csv
import glob
import gzip
import json
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np

from ..enums import Outcome, Scenario
from ..pilot import bezier_curve
from .plot3d import flight_3d_figure

WINDOW = 200
FIGURES = {"fly_to_point": "fig3_fly_to_point.png", "evade": "fig4_evade.png", "intercept": "fig5_intercept.png"}
COLORS = {"sac": "tab:blue", "td3": "tab:orange", "ddpg": "tab:green"}


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(plt, fig, path: Path, dpi: int) -> Path:
    """Lay out, write and close ``fig``; returns ``path``."""
    fig.tight_layout()
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return path


def _files(patterns: list[str]) -> list[str]:
    """The files the patterns (globs or plain paths) name, sorted, each once."""
    return sorted({f for p in patterns for f in (glob.glob(p) or ([p] if Path(p).is_file() else []))})


def _open_log(path):
    """A text handle on a CSV log, read through gzip where its name ends in ``.gz``."""
    if str(path).endswith(".gz"):
        return gzip.open(path, "rt", newline="")
    return open(path, newline="")


def log_name(path) -> str:
    """A log's name: its file name without ``.gz`` and ``.csv`` (``evade-td3-s0.csv.gz``: ``evade-td3-s0``)."""
    return Path(path).name.removesuffix(".gz").removesuffix(".csv")


def _by_scenario(groups: dict[tuple, list[dict]]):
    """(scenario, {role: [(algo, seed, file, rows)]}, roles in panel order: the evader first) per scenario."""
    by_scen: dict[str, dict[str, list]] = defaultdict(lambda: defaultdict(list))
    for (scen, role, algo, seed, f), rows in groups.items():
        by_scen[scen][role].append((algo, seed, f, rows))
    return [(scen, roles, sorted(roles, key=lambda r: (r != "evader", r))) for scen, roles in by_scen.items()]


def read_csvs(patterns: list[str]) -> dict[tuple, list[dict]]:
    """Rows grouped by (scenario, role, algo, seed, file), in episode order (``.csv`` or ``.csv.gz``)."""
    groups: dict[tuple, list[dict]] = defaultdict(list)
    files = _files(patterns)
    for f in files:
        with _open_log(f) as fh:
            for row in csv.DictReader(fh):
                groups[(row["scenario"], row["role"], row["algo"], row["seed"], f)].append(row)
    return groups


def rolling(values: np.ndarray, window: int = WINDOW):
    """(mean, 2.5th, 97.5th percentile) over the last ``window`` values at each index."""
    n = len(values)
    mean, lo, hi = np.empty(n), np.empty(n), np.empty(n)
    for i in range(n):
        w = values[max(0, i - window + 1) : i + 1]
        mean[i] = w.mean()
        lo[i], hi[i] = np.percentile(w, [2.5, 97.5])
    return mean, lo, hi


def race_summary(rows: list[dict], window: int = WINDOW, step: int = 10) -> dict:
    """Interceptions against arrivals along one training log (the rows of one CSV).

    Percentages of episodes ending ``intercepted`` and ``reached`` over episodes 1-1000, over
    all of them and over the last ``window``; the peak interception rate over windows of
    ``window`` episodes (starting every ``step``) with the episode that window ends at; and the
    end of the first window from the peak on in which arrivals outnumber interceptions (None
    if there is none): where the evader overtook.
    """
    caught = np.array([r["outcome"] == "intercepted" for r in rows], dtype=float)
    reached = np.array([r["outcome"] == "reached" for r in rows], dtype=float)
    n = len(rows)

    def pct(x):
        return 100.0 * float(x.mean()) if len(x) else float("nan")

    starts = range(0, max(1, n - window + 1), step)
    peak, peak_end = -1.0, 0
    for lo in starts:
        v = pct(caught[lo : lo + window])
        if v > peak:
            peak, peak_end = v, min(n, lo + window)
    if n == 0:
        peak = float("nan")
    overtaken = None
    for lo in starts:
        if lo + window >= peak_end and reached[lo : lo + window].sum() > caught[lo : lo + window].sum():
            overtaken = min(n, lo + window)
            break
    return {
        "episodes": n,
        "first_1000": (pct(caught[:1000]), pct(reached[:1000])),
        "all": (pct(caught), pct(reached)),
        "last": (pct(caught[-window:]), pct(reached[-window:])),
        "peak_intercepted": (peak, peak_end),
        "evader_ahead_from": overtaken,
    }


def training_summary(rows: list[dict], window: int = WINDOW, first: int = 2000) -> dict:
    """One training log's figures: episodes, frames and wall time at its last row, and the
    success, interception and crash rates over the last ``window`` episodes, plus the success
    rate over episodes 1-``first`` (the paper's 2,000-episode mark)."""

    def rate(part, key):
        return float(np.mean([int(r[key]) for r in part])) if part else float("nan")

    last = rows[-window:]
    return {
        "episodes": len(rows),
        "frames": int(rows[-1]["frames"]) if rows else 0,
        "wall_min": float(rows[-1]["wall_time_s"]) / 60 if rows else 0.0,
        "success_last": rate(last, "success"),
        "success_first": rate(rows[:first], "success"),
        "intercepted_last": rate(last, "intercepted"),
        "crashed_last": rate(last, "crashed"),
    }


def run_summary(csv_path: str, role: str, runs: Path | None) -> dict | None:
    """The ``summary.json`` of the run that wrote a log, looked up in ``runs`` by the log's
    name (``intercept-td3-s0``) or that name without its role (``intercept-td3-single-s2`` for
    ``intercept-td3-single-evader-s2``); None where there is none."""
    if runs is None:
        return None
    stem = log_name(csv_path)
    for name in (stem, stem.replace(f"-{role}", "", 1)):
        f = runs / name / "summary.json"
        if f.is_file():
            try:
                return json.loads(f.read_text())
            except ValueError:
                return None
    return None


def training_row(csv_path: str, role: str, rows: list[dict], runs: Path | None = None, window: int = WINDOW) -> str:
    """A markdown training-table row for one log."""
    t = training_summary(rows, window)
    s = run_summary(csv_path, role, runs)
    updates, wall, stop = "-", f"{t['wall_min']:.1f}", "-"
    if s is not None:
        updates = f"{int(s['updates'][role]):,}" if role in s.get("updates", {}) else "-"
        wall = f"{float(s['wall_time_s']) / 60:.1f}"
        stop = str(s.get("stop_reason", "-"))
        if int(s.get("segment", 0)):
            stop += f" ({int(s['segment'])} resume{'s' if int(s['segment']) > 1 else ''})"
    return (
        f"| {log_name(csv_path)} ({role}) | {t['episodes']} | {t['frames']:,} | {updates} | {wall} | "
        f"{t['success_last']:.3f} | {t['success_first']:.3f} | {t['intercepted_last']:.3f} | "
        f"{t['crashed_last']:.3f} | {stop} |"
    )


def _seed_style(seed) -> str:
    """A line style per seed (the colour is the algorithm's)."""
    styles = ["-", "--", ":", "-."]
    try:
        return styles[int(seed) % len(styles)]
    except ValueError:
        return "-"


def learning_curves(groups: dict[tuple, list[dict]], out: Path, window: int = WINDOW) -> list[Path]:
    """The paper's figures 3-5 from the CSV rows; returns the written PNG paths."""
    plt = _plt()
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for scen, roles, names in _by_scenario(groups):
        fig, axes = plt.subplots(
            2,
            len(names),
            figsize=(6.5 * len(names), 7),
            squeeze=False,
            gridspec_kw={"height_ratios": [2, 1]},
            sharex="col",
        )
        for j, role in enumerate(names):
            ax, ax2 = axes[0, j], axes[1, j]
            # The window a label names is the one the curves could fill.
            shown = min(window, max(len(t[3]) for t in roles[role]))
            for algo, seed, _f, rows in sorted(roles[role], key=lambda t: t[:2]):
                final = np.array([float(r["final_reward"]) for r in rows])
                succ = np.array([float(r["success"]) for r in rows])
                ep = np.arange(1, len(final) + 1)
                m, lo, hi = rolling(final, window)
                c = COLORS.get(algo)
                ls = _seed_style(seed)
                label = f"{algo.upper()} (seed {seed})"
                ax.plot(ep, m, color=c, ls=ls, label=label)
                ax.fill_between(ep, lo, hi, color=c, alpha=0.15)
                ax2.plot(ep, rolling(succ, window)[0], color=c, ls=ls, label=label)
            ax.set_title(f"{scen} - {role}")
            ax.set_ylabel(f"final episode reward\n(mean, 2.5-97.5 pct, last {shown})")
            ax.grid(alpha=0.3)
            ax.legend(fontsize=8)
            what = "reached" if role == "evader" else "intercepted"
            ax2.set_ylabel(f"success ({what})\nrate, last {shown}")
            ax2.set_xlabel("episode")
            ax2.set_ylim(-0.02, 1.02)
            ax2.grid(alpha=0.3)
        written.append(_save(plt, fig, out / FIGURES.get(scen, f"curves_{scen}.png"), 110))
    return written


def read_evals(patterns: list[str]) -> dict[tuple, list[dict]]:
    """``eval.csv`` rows grouped by (scenario, role, algo, seed, file); the labels come from the
    ``config.json`` beside each file."""
    groups: dict[tuple, list[dict]] = defaultdict(list)
    files = _files(patterns)
    for f in files:
        cfg_path = Path(f).with_name("config.json")
        if not cfg_path.is_file():
            raise FileNotFoundError(f"{f}: no config.json beside it (needed for the run's algorithm and scenario)")
        cfg = json.loads(cfg_path.read_text())
        with open(f, newline="") as fh:
            scen = Scenario.parse(cfg["scenario"]).short_name
            for row in csv.DictReader(fh):
                # (the file's first version lacks the evaluation's own
                # arguments: its config.json has them)
                row["eval_episodes"] = row.get("eval_episodes") or cfg.get("eval_episodes") or "?"
                groups[(scen, row["role"], cfg["algo"], str(cfg["seed"]), f)].append(row)
    return groups


def evaluation_curves(groups: dict[tuple, list[dict]], out: Path) -> list[Path]:
    """Success and interception rates of the periodic evaluations; returns the written PNG paths."""
    plt = _plt()
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for scen, roles, names in _by_scenario(groups):
        fig, axes = plt.subplots(1, len(names), figsize=(6.5 * len(names), 4.2), squeeze=False)
        for j, role in enumerate(names):
            ax = axes[0, j]
            for algo, seed, _f, rows in sorted(roles[role], key=lambda t: t[:2]):
                ep = np.array([int(r["episodes"]) for r in rows])
                succ = np.array([float(r["success_rate"]) for r in rows])
                icpt = np.array([float(r["interception_rate"]) for r in rows])
                c = COLORS.get(algo)
                k = rows[0]["eval_episodes"]
                ax.plot(ep, succ, color=c, marker=".", label=f"{algo.upper()} (seed {seed}, {k} episodes) success")
                if role == "evader" and scen != "fly_to_point":
                    ax.plot(ep, icpt, color=c, ls="--", alpha=0.7, label=f"{algo.upper()} intercepted")
                flagged = [i for i, r in enumerate(rows) if r["best"] == "1"]
                if flagged:  # the last new best is the run's best
                    ax.plot(ep[flagged[-1]], succ[flagged[-1]], marker="*", ms=14, color=c, ls="none")
            what = "reached" if role == "evader" else "intercepted"
            ax.set_title(f"{scen} - {role}: deterministic evaluations")
            ax.set_xlabel("training episode")
            ax.set_ylabel(f"rate ({what}: solid)")
            ax.set_ylim(-0.02, 1.02)
            ax.grid(alpha=0.3)
            ax.legend(fontsize=8)
        written.append(_save(plt, fig, out / f"eval_{scen}.png", 110))
    return written


# ------------------------------------------------------------------ trajectories


def reconstruct(obs: np.ndarray, dt_min: np.ndarray) -> dict:
    """Positions from one episode's raw observations [T, 13] (target D at x = 0). A 3-D
    episode's rows [T, 27] are drawn in the vertical plane through the UAV and D
    (:func:`uavsim.render.plane_view`): its observations carry no heading, so the flight's
    bearing around D is not recoverable, its height and distance to D are. (Evaluations
    that recorded the server's world states are drawn from those instead:
    :mod:`uavsim.rl.plot3d`.)"""
    if obs.shape[1] == 27:
        from ..render import plane_view

        obs = np.stack([plane_view(row) for row in obs])
    h, alpha, beta, speed = obs[:, 0], obs[:, 2], obs[:, 3], obs[:, 4]
    l_d, v_d, phi_d, gamma_d = obs[:, 5], obs[:, 6], obs[:, 7], obs[:, 8]
    l_m, phi_m = obs[:, 9], obs[:, 11]
    los = phi_d + beta
    d = np.array([0.0, h[0] + l_d[0] * np.sin(los[0])])
    a = d[None, :] - l_d[:, None] * np.stack([np.cos(los), np.sin(los)], axis=1)
    theta_v = alpha + beta
    v = speed[:, None] * np.stack([np.cos(theta_v), np.sin(theta_v)], axis=1)
    theta_vd = los - gamma_d
    vd = v_d[:, None] * np.stack([np.cos(theta_vd), np.sin(theta_vd)], axis=1)
    m = a + l_m[:, None] * np.stack([np.cos(phi_m + beta), np.sin(phi_m + beta)], axis=1)
    has_m = l_m > 0
    return {"A": a, "v": v, "D": d, "vD": vd, "M": np.where(has_m[:, None], m, np.nan), "dt_min": dt_min, "H": h}


def trajectory_plots(npz_path: Path, out: Path, prefix: str | None = None) -> list[Path]:
    """One PNG per recorded episode and case (policy / pilot) of an evaluation's ``.npz``."""
    plt = _plt()
    out.mkdir(parents=True, exist_ok=True)
    data = np.load(npz_path, allow_pickle=False)
    scen = str(data["scenario"])
    # traj.npz or traj_x.npz must not give traj_traj_... names.
    prefix = prefix or Path(npz_path).stem.removeprefix("traj").lstrip("_")
    stem = f"traj_{prefix}_" if prefix else "traj_"
    written = []
    cases = sorted({k.split("_")[0] for k in data.files if k.endswith("_length")})
    for case in cases:
        key = f"{case}_evader_obs"
        if key not in data.files:
            continue
        obs_all, dtm_all = data[key], data[f"{case}_evader_dt_min"]
        lengths, outcomes = data[f"{case}_length"], data[f"{case}_outcome"]
        # Seconds per recorded row: a decision holds action_repeat control periods.
        period = float(data["control_period"]) if "control_period" in data.files else 0.05
        if f"{case}_action_repeat" in data.files:
            period *= int(data[f"{case}_action_repeat"])
        states = data[f"{case}_states"] if f"{case}_states" in data.files else None
        for w in range(obs_all.shape[0]):
            n = int(lengths[w]) + 1
            title = f"{scen} {case} episode {w}: {Outcome(int(outcomes[w])).short_name}, {(n - 1) * period:.1f} s"
            if states is not None and obs_all.shape[-1] != 13:
                # A 3-D flight: its positions come from the server, not the observations.
                names = [str(x) for x in data["state_names"]]
                fig = flight_3d_figure(plt, states[w, :n], names, dtm_all[w, :n], period, title)
                written.append(_save(plt, fig, out / f"{stem}{case}_{w}.png", 100))
                continue
            r = reconstruct(obs_all[w, :n], dtm_all[w, :n])
            fig, ax = plt.subplots(figsize=(7, 5.5))
            ax.plot(r["A"][:, 0], r["A"][:, 1], color="tab:blue", lw=1.5, label="path flown (A)")
            ax.plot(*r["A"][0], "o", color="tab:blue", label="start")
            if np.isfinite(r["M"]).any():
                ax.plot(r["M"][:, 0], r["M"][:, 1], color="tab:red", lw=1.2, label="interceptor (M)")
            ax.plot(*r["D"], "*", color="k", ms=14, label="target D")
            span = max(np.ptp(r["A"][:, 0]), np.ptp(r["A"][:, 1]), 100.0)
            vd = r["vD"][0]
            arrow = vd * (0.1 * span / max(np.linalg.norm(vd), 1e-9))
            ax.quiver(
                [r["D"][0]],
                [r["D"][1]],
                [arrow[0]],
                [arrow[1]],
                angles="xy",
                scale_units="xy",
                scale=1,
                color="tab:green",
                width=0.006,
                zorder=5,
                label=f"required velocity v_D ({np.linalg.norm(vd):.1f} m/s, direction)",
            )
            for k, i in enumerate(np.unique(np.linspace(0, n - 1, 4).astype(int)[:-1])):
                curve = bezier_curve(r["A"][i], r["v"][i], r["D"], r["vD"][i], r["dt_min"][i])
                ax.plot(
                    curve[:, 0],
                    curve[:, 1],
                    "--",
                    color="tab:purple",
                    alpha=0.4 + 0.2 * k,
                    lw=1,
                    label="Bezier estimate (T = dt_min)" if k == 0 else None,
                )
                ax.text(
                    *r["A"][i], f" t={i * period:.0f}s, dt_min={r['dt_min'][i]:.0f}s", fontsize=7, color="tab:purple"
                )
            ax.set_title(title)
            ax.set_xlabel("x relative to target (m)")
            ax.set_ylabel("H (m)")
            ax.set_aspect("equal", adjustable="datalim")
            ax.grid(alpha=0.3)
            ax.legend(fontsize=7, loc="best")
            written.append(_save(plt, fig, out / f"{stem}{case}_{w}.png", 100))
    return written


def main(argv: list[str] | None = None) -> int:
    """``python -m uavsim.plot``: write the figures asked for (or print ``--summary``/``--table``)."""
    p = argparse.ArgumentParser(prog="python -m uavsim.plot", description=__doc__.split("\n\n")[0])
    p.add_argument(
        "--csv", nargs="*", default=[], help="episode CSVs (globs allowed; .csv or .csv.gz) from uavsim.train"
    )
    p.add_argument("--trajectories", nargs="*", default=[], help=".npz files from uavsim.evaluate --trajectories")
    p.add_argument(
        "--evals", nargs="*", default=[], help="eval.csv files (globs allowed) from uavsim.train --eval-every-episodes"
    )
    p.add_argument("--window", type=int, default=WINDOW)
    p.add_argument(
        "--summary",
        action="store_true",
        help="print race_summary (interceptions vs arrivals) of each --csv instead of plotting it",
    )
    p.add_argument(
        "--table", action="store_true", help="print a markdown training-table row for each --csv instead of plotting it"
    )
    p.add_argument("--runs", type=Path, help="with --table: the folder of the runs' summary.json files (results/runs)")
    p.add_argument(
        "--after-episode",
        type=int,
        default=0,
        metavar="K",
        help="with --summary: only the episodes after episode K of each log (a resumed segment, say); "
        "episode numbers stay the log's",
    )
    p.add_argument("--out", type=Path, default=Path("figures"))
    args = p.parse_args(argv)
    written: list[Path] = []
    if args.csv:
        groups = read_csvs(args.csv)
        if not groups:
            print("no CSV rows found", file=sys.stderr)
            return 1
        if args.table:
            for (_scen, role, _algo, _seed, f), rows in sorted(groups.items(), key=lambda kv: kv[0][4]):
                print(training_row(f, role, rows, args.runs, args.window))
        elif args.summary:
            k = args.after_episode
            for (_scen, role, algo, _seed, f), rows in sorted(groups.items(), key=lambda kv: kv[0][4]):
                r = race_summary([row for row in rows if int(row["episode"]) > k], args.window)
                peak, peak_end = r["peak_intercepted"]
                ahead = r["evader_ahead_from"]
                print(
                    f"{f} ({algo} {role}): {r['episodes']} episodes{f' after episode {k}' if k else ''}; "
                    f"intercepted vs reached: episodes {k + 1}-{k + 1000} %.1f%% vs %.1f%%, all %.1f%% vs %.1f%%, "
                    % (r["first_1000"] + r["all"])
                    + f"last {args.window} %.1f%% vs %.1f%%; " % r["last"]
                    + f"peak {peak:.1f}% interceptions (window ending at episode {peak_end + k}); "
                    + f"arrivals ahead from episode {None if ahead is None else ahead + k}"
                )
        else:
            written += learning_curves(groups, args.out, args.window)
    if args.evals:
        groups = read_evals(args.evals)
        if not groups:
            print("no eval.csv rows found", file=sys.stderr)
            return 1
        written += evaluation_curves(groups, args.out)
    for t in args.trajectories:
        written += trajectory_plots(Path(t), args.out)
    for w in written:
        print(w)
    return 0
