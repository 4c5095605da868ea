"""The two-core goal of ``make bench`` is judged on paired windows: ``scaling_pairs``
prints a row per scenario and batch size whose median lies within its rounds, with the
same ratio from outside the pool and the machine's own two-thread ceiling beside it, and
the report takes the fly_to_point 4,096-world median, not criterion's back-to-back pair."""

import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from local import scaling_pairs  # noqa: E402
from report import GOALS, evaluate  # noqa: E402

BIN = HERE.parent / "target" / "debug" / "examples" / "scaling_pairs"  # (make build-debug)


def test_scaling_pairs_prints_a_row_per_scenario_and_batch():
    rows = scaling_pairs(BIN, rounds=3, window_s=0.01)
    assert "error" not in rows, rows
    assert sorted(rows) == sorted(f"{s}/{n}" for s in ("fly_to_point", "evade", "intercept") for n in (1024, 4096))
    for r in rows.values():
        assert r["rounds"] == 3 and r["threads"] >= 1
        assert 0 < r["ratio_min"] <= r["ratio_median"] <= r["ratio_max"]
        assert r["one_thread_median"] > 0 and r["pool_median"] > 0
        assert r["outside_median"] > 0 and r["apart_median"] > 0
        assert min(r["outside_ratio_median"], r["ceiling_median"], r["pool_of_ceiling_median"]) > 0


def _two_core(res):
    (g,) = [g for g in evaluate(res) if g["goal"].startswith("Batch::step on both cores")]
    return g


def test_the_goal_takes_the_paired_median_over_criterion():
    pair = {"scenario": "fly_to_point", "n": 4096, "threads": 2, "rounds": 12, "ratio_median": 1.84}
    pair |= {"ratio_min": 1.5, "ratio_max": 1.9, "one_thread_median": 1.2e6, "pool_median": 2.2e6}
    pair |= {"outside_ratio_median": 1.71, "ceiling_median": 1.93, "pool_of_ceiling_median": 0.953}
    crit = {
        "batch_step/fly_to_point_rayon/4096": {"per_s": 2.0e6},
        "batch_step/fly_to_point_1thread/4096": {"per_s": 1.6e6},  # back to back: 1.25x
    }
    res = {"rust_inprocess": {"criterion": crit, "scaling_pairs": {"fly_to_point/4096": pair}}}
    g = _two_core(res)
    assert g["value"] == 1.84 and g["met"] is (1.84 >= GOALS["two_core_scaling_4096"])
    assert "1.25" in g["detail"]
    assert "outside the pool 1.71" in g["detail"] and "ceiling" in g["detail"] and "0.953" in g["detail"]
    res["rust_inprocess"]["scaling_pairs"] = {"error": "boom"}
    g = _two_core(res)
    assert g["value"] is None and g["met"] is None and g["detail"].startswith("boom")
