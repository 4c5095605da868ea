"""Write results/summary.json from the honest runs' folders.

    python results/summarize.py            # reads results/runs_honest/*/, writes results/summary.json
    python results/summarize.py --table    # and prints the README's table: runs of one setting grouped

Each run folder holds what `python -m uavsim.train` wrote (config.json,
summary.json, the episode log gzipped, the final policy) and the 500-episode
evaluation of that final policy (`eval-500.json`, from `python -m
uavsim.evaluate --episodes 500 --seed 1000 --json ...`). One entry per
trained role: scenario, algorithm, seed, role, episodes, wall minutes (all
segments of a resumed run together), gradient steps, the checkpoint's path
and the evaluation's rates.
"""

from __future__ import annotations

import json
import sys
from dataclasses import asdict
from pathlib import Path

from uavsim.rl.options import AlgoConfig

HERE = Path(__file__).resolve().parent
RUNS = HERE / "runs_honest"
#: The trainer's default hyper-parameters: a run that changed one is its own setting.
DEFAULTS = asdict(AlgoConfig())
RATES = ("success_rate", "success_se", "reached_rate", "interception_rate", "crash_rate", "timeout_rate")


def entries(folder: Path) -> list[dict]:
    """The summary entries of one run folder (one per role it trained)."""
    config = json.loads((folder / "config.json").read_text())
    run = json.loads((folder / "summary.json").read_text())
    out = []
    for role, episodes in run["episodes"].items():
        policy = folder / f"policy_{role}.pt"
        ev_path = folder / ("eval-500.json" if len(run["episodes"]) == 1 else f"eval-500-{role}.json")
        ev = json.loads(ev_path.read_text()) if ev_path.exists() else None
        out.append(
            {
                "run": folder.name,
                "scenario": config["scenario"],
                "dimensions": config.get("dimensions", 2),
                "algorithm": config["algo"],
                "seed": config["seed"],
                "role": role,
                "episodes": episodes,
                "wall_minutes": round(run["wall_time_s"] / 60.0, 1),
                "gradient_steps": run["updates"][role],
                "frames": run["frames"],
                "action_repeat": config.get("action_repeat", 1),
                "updates_per_frame": config["updates_per_frame"],
                "max_wall_minutes": config.get("max_wall_minutes"),
                "num_worlds": config["num_worlds"],
                "experiments": config.get("experiments", []),
                "changed_hyperparameters": {k: config[k] for k, v in DEFAULTS.items() if config.get(k, v) != v},
                "settings": config.get("settings", []),
                "loadavg_start": config.get("loadavg_start"),
                "loadavg_end": run.get("loadavg_end"),
                "stop_reason": run["stop_reason"],
                # A run resumed from its checkpoint has config-resume-<k>.json per later segment.
                "segments": run.get("segment", 0) + 1,
                "checkpoint": str(policy.relative_to(HERE.parent)) if policy.exists() else None,
                "evaluation": None
                if ev is None
                else {"episodes": ev["policy"]["episodes"], "seed": ev["seed"], **{k: ev["policy"][k] for k in RATES}},
            }
        )
    return out


def _span(values, fmt="{:,.0f}") -> str:
    lo, hi = fmt.format(min(values)), fmt.format(max(values))
    return lo if lo == hi else f"{lo}-{hi}"


def _budget(r: dict) -> str:
    """What stopped the run: its episode budget (whatever its wall cap, which it did not
    reach) or its wall cap."""
    if r["stop_reason"] == "max_episodes":
        return "2,000 episodes" if r["episodes"] >= 2000 else f"{r['episodes']:,} episodes"
    if r["stop_reason"] == "max_frames":
        return f"{r['frames'] / 1e6:.2f} M frames"
    return f"{r['max_wall_minutes']:g} min"


def table(runs: list[dict]) -> str:
    """Markdown rows, one per setting (scenario, algorithm, role, update ratio,
    action repeat, budget, experiments): seeds, episodes, wall minutes, and
    the evaluated success rate as the mean over seeds with its range (a single
    seed shows its standard error instead)."""
    groups: dict[tuple, list[dict]] = {}
    for r in runs:
        if r["evaluation"] is None:
            continue
        key = (
            r["scenario"] + (" (3-D)" if r.get("dimensions", 2) == 3 else ""),
            r["algorithm"],
            r["role"],
            r["updates_per_frame"],
            r["action_repeat"],
            _budget(r),
            tuple(r["experiments"]),
            tuple(f"{k}={v:g}" for k, v in sorted(r["changed_hyperparameters"].items())),
        )
        groups.setdefault(key, []).append(r)
    lines = [
        "| scenario | algorithm | role | grad steps per decision | stopped by | seeds | episodes | wall min "
        "| success, mean (range or SE) | crashed / timed out / intercepted |",
        "| --- | --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | --- |",
    ]
    for key, rs in sorted(groups.items(), key=lambda kv: (kv[0][0], kv[0][1], kv[0][2], -kv[0][3], kv[0][5])):
        scenario, algo, role, ratio, _repeat, budget, exps, changed = key
        ev = [r["evaluation"] for r in rs]
        mean = sum(e["success_rate"] for e in ev) / len(ev)
        spread = (
            f"SE {100 * ev[0]['success_se']:.1f}"
            if len(ev) == 1
            else _span([100 * e["success_rate"] for e in ev], "{:.1f}")
        )
        fails = " / ".join(
            _span([100 * e[k] for e in ev], "{:.1f}") + "%" for k in ("crash_rate", "timeout_rate", "interception_rate")
        )
        name = (
            algo.upper() + (f" ({', '.join(changed)})" if changed else "") + (f" + {', '.join(exps)}" if exps else "")
        )
        lines.append(
            f"| {scenario} | {name} | {role} | 1/{round(1 / ratio)} | {budget} | {len(rs)} "
            f"| {_span([r['episodes'] for r in rs])} | {_span([r['wall_minutes'] for r in rs], '{:.0f}')} "
            f"| {100 * mean:.1f}% ({spread}) | {fails} |"
        )
    return "\n".join(lines)


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    runs = sorted(p for p in RUNS.iterdir() if (p / "summary.json").exists()) if RUNS.exists() else []
    summary = {"runs": [e for p in runs for e in entries(p)]}
    (HERE / "summary.json").write_text(json.dumps(summary, indent=1) + "\n")
    print(f"{len(summary['runs'])} entries from {len(runs)} runs -> {HERE / 'summary.json'}", file=sys.stderr)
    if "--table" in argv:
        print(table(summary["runs"]))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
