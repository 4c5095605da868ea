"""The batch-against-world goal of ``make bench`` is judged on paired windows:
``batch_pairs`` prints one row whose median lies within its rounds, and the
report takes that median, not criterion's two figures taken minutes apart."""

import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from local import batch_pairs  # noqa: E402
from report import GOALS, evaluate  # noqa: E402

BIN = HERE.parent / "target" / "debug" / "examples" / "batch_pairs"  # (make build-debug)


def test_batch_pairs_prints_one_row_within_its_rounds():
    row = batch_pairs(BIN, rounds=3, window_s=0.01)
    assert "error" not in row, row
    assert row["n"] == 1024 and row["rounds"] == 3
    assert 0 < row["ratio_min"] <= row["ratio_median"] <= row["ratio_max"]
    assert row["batch_median"] > 0 and row["world_alone_median"] > 0 and row["worlds_loop_median"] > 0


def _goal(res):
    (g,) = [g for g in evaluate(res) if g["goal"].startswith("Batch::step per world")]
    return g


def test_the_goal_takes_the_paired_median_over_criterion():
    crit = {
        "world_step/fly_to_point": {"per_s": 2.0e6},
        "batch_step/fly_to_point_1thread/1024": {"per_s": 1.2e6},  # minutes apart: 0.6
    }
    pair = {"rounds": 12, "ratio_median": 1.1, "ratio_min": 0.9, "ratio_max": 1.3, "ratio_to_loop_median": 1.05}
    pair |= {"batch_median": 2.1e6, "world_alone_median": 1.9e6, "worlds_loop_median": 2.0e6}
    res = {"rust_inprocess": {"criterion": crit, "batch_pairs": pair}}
    g = _goal(res)
    assert g["value"] == 1.1 and g["met"] is (1.1 >= GOALS["batch_over_world_step"])
    assert "paired windows" in g["detail"] and "1,200,000" in g["detail"]
    del res["rust_inprocess"]["batch_pairs"]
    g = _goal(res)
    assert abs(g["value"] - 0.6) < 1e-9 and g["met"] is False
