"""The vector-env goal of ``make bench`` is judged on paired windows: the env's
windows alternate with the in-process ``Batch::step`` of the same N
(``batch_sweep``'s single-point mode), and the report takes the median per-round
ratio, falling back to criterion's figure only when no pairs were measured."""

import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from remote import _paired  # noqa: E402
from report import GOALS, evaluate  # noqa: E402

BIN = HERE.parent / "target" / "debug" / "examples" / "batch_sweep"  # (make build-debug)


def test_paired_windows_alternate_with_the_in_process_batch():
    windows = []

    def remote(window):
        windows.append(window)
        rate = 1000.0 * len(windows)  # a remote side that speeds up round by round
        return {"calls": 10, "world_steps_per_s": rate, "calls_per_s": rate / 64, "p50_us": 5.0}

    out = _paired(remote, BIN, 64, secs=0.12, rounds=4)
    assert windows == [0.03] * 4
    assert out["rounds"] == 4 and out["calls"] == 40 and out["num_worlds"] == 64
    assert out["world_steps_per_s"] == 2500.0  # the median of 1000..4000
    assert out["inprocess_1thread_median"] > 0
    assert out["paired_ratio_min"] <= out["paired_ratio_median"] <= out["paired_ratio_max"]
    # The remote side grew fourfold over the rounds; the ratios spread with it.
    assert out["paired_ratio_max"] > out["paired_ratio_min"]


def _vector_goal(res):
    (g,) = [g for g in evaluate(res) if g["goal"].startswith("Python gymnasium vector env")]
    return g


def test_the_goal_takes_the_paired_ratio_over_criterion():
    crit = {"batch_step/fly_to_point_1thread/1024": {"per_s": 2.0e6}}
    paired = {"world_steps_per_s": 1.4e6, "inprocess_1thread_median": 1.6e6, "paired_ratio_median": 0.875}
    paired |= {"paired_ratio_min": 0.8, "paired_ratio_max": 0.9}
    res = {"rust_inprocess": {"criterion": crit}, "python_remote": {"vector_env_1024_native": paired}}
    g = _vector_goal(res)
    assert g["value"] == 0.875 and g["met"] is (0.875 >= GOALS["vector_env_1024_fraction"])
    assert "native: 1,400,000 against 1,600,000 in process" in g["detail"] and "2,000,000" in g["detail"]
    # Without pairs, criterion's figure minutes apart is what is left: 1.4 / 2.0.
    res["python_remote"]["vector_env_1024_native"] = {"world_steps_per_s": 1.4e6}
    g = _vector_goal(res)
    assert abs(g["value"] - 0.7) < 1e-12 and g["met"] is False
