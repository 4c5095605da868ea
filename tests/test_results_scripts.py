"""The commands behind results/README.md's tables: ``results/summarize.py``'s
entries match the committed ``results/summary.json``, every checkpoint it
names exists and every evaluation's outcomes add up, and ``results/by_episodes.py`` counts reached and intercepted
episodes per window of a log, by episodes or by frames."""

from __future__ import annotations

import csv
import gzip
import json
import sys
from pathlib import Path

import pytest

RESULTS = Path(__file__).resolve().parents[1] / "results"
sys.path.insert(0, str(RESULTS))

import by_episodes  # noqa: E402

summarize = pytest.importorskip("summarize", reason="results/summarize.py needs uavsim[torch]")


def test_summary_json_is_what_the_run_folders_give():
    folders = sorted(p for p in summarize.RUNS.iterdir() if (p / "summary.json").exists())
    fresh = [e for p in folders for e in summarize.entries(p)]
    committed = json.loads((RESULTS / "summary.json").read_text())["runs"]
    assert fresh == committed, "results/summary.json is stale: run python results/summarize.py"
    for e in committed:
        assert e["checkpoint"] is not None and (RESULTS.parent / e["checkpoint"]).is_file(), e["run"]
    # Each evaluation's outcomes are shares of the same 500 episodes.
    keys = ("reached_rate", "interception_rate", "crash_rate", "other_crash_rate", "timeout_rate", "unfinished_rate")
    for path in summarize.RUNS.glob("*/eval-500*.json"):
        ev = json.loads(path.read_text())["policy"]
        assert ev["episodes"] == 500 and abs(sum(ev.get(k, 0.0) for k in keys) - 1.0) < 1e-9, path


def test_table_gives_the_mean_and_range_over_seeds():
    def run(seed, rate):
        ev = {"success_rate": rate, "success_se": 0.01, "crash_rate": 1 - rate, "timeout_rate": 0.0}
        return {
            "scenario": "fly_to_point",
            "algorithm": "td3",
            "role": "evader",
            "updates_per_frame": 0.0625,
            "action_repeat": 4,
            "stop_reason": "max_episodes",
            "episodes": 2000 + seed,
            "wall_minutes": 30.0 + seed,
            "experiments": [],
            "changed_hyperparameters": {},
            "evaluation": {**ev, "interception_rate": 0.0},
        }

    rows = summarize.table([run(0, 0.9), run(1, 0.96)]).splitlines()
    assert len(rows) == 3
    cells = [c.strip() for c in rows[2].strip("|").split("|")]
    assert cells[:8] == ["fly_to_point", "TD3", "evader", "1/16", "2,000 episodes", "2", "2,000-2,001", "30-31"]
    assert cells[8] == "93.0% (90.0-96.0)"


def test_by_episodes_counts_each_window(tmp_path, capsys):
    log = tmp_path / "episodes_evader.csv.gz"
    outcomes = [(0, 0), (1, 0), (0, 1), (1, 0), (0, 1)]  # (success, intercepted)
    with gzip.open(log, "wt", newline="") as f:
        w = csv.writer(f)
        w.writerow(["episode", "frames", "success", "intercepted"])
        w.writerows([k + 1, 100 * (k + 1), s, i] for k, (s, i) in enumerate(outcomes))
    assert by_episodes.main([str(log), "--window", "2"]) == 0
    assert capsys.readouterr().out.splitlines() == [
        "0-1: reached 50%, intercepted 0% (2 episodes)",
        "2-3: reached 50%, intercepted 50% (2 episodes)",
        "4-4: reached 0%, intercepted 100% (1 episodes)",
    ]
    assert by_episodes.main([str(log), "--start", "1", "--stop", "4"]) == 0
    assert capsys.readouterr().out.splitlines() == ["1-3: reached 67%, intercepted 33% (3 episodes)"]
    # By frames (episodes end at frames 100..500): (100, 300] and (300, 500], the first one excluded.
    assert by_episodes.main([str(log), "--frames", "200", "--first-frame", "100"]) == 0
    assert capsys.readouterr().out.splitlines() == [
        "frames 100-300: reached 50.0%, intercepted 50.0% (2 episodes)",
        "frames 300-500: reached 50.0%, intercepted 50.0% (2 episodes)",
    ]
