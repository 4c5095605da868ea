"""The benchmark commands still run and print their JSON line: the
gradient-update timer on the trainer's own Learner and on SB3's, the
renderer's frame rate, SB3's SAC against a server it starts, and the web
viewer's cost to stepping, the concurrent sessions, the single-call latency
against its floor, the split of a vector-env step and a light client beside
heavy tenants (debug binaries) (a few
iterations or seconds each; the figures themselves come from runs made
alone)."""

import json
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent


def run(script, *args):
    p = subprocess.run(
        [sys.executable, str(HERE / script), *args], capture_output=True, text=True, timeout=300, check=True
    )
    return json.loads([ln for ln in p.stdout.splitlines() if ln.startswith("{")][-1])


def test_update_bench_times_every_algorithm_and_sb3_beside_them():
    out = run("update_bench.py", "--updates", "3", "--warmup", "1", "--threads", "1", "--batch", "32")
    assert [c["algo"] for c in out["cases"]] == ["sac", "td3", "ddpg", "sb3-sac", "sb3-td3"]
    for c in out["cases"]:
        assert set(c["ms"]) == {"sample", "forward", "backward", "optimizer", "target"}
        assert c["updates_per_s"] > 0 and c["total_ms_median"] > 0
        if c["algo"].startswith("sb3-"):  # (SB3 is timed in whole steps)
            assert all(v is None for v in c["ms"].values())
        else:
            assert all(v >= 0 for v in c["ms"].values())


def test_render_bench_draws_frames():
    out = run("render_bench.py", "--steps", "50", "--frames", "5")
    assert out["frames"] == 5 and out["frames_per_s"] > 0


def test_sb3_rate_learns_for_the_time_given():
    out = run("sb3_rate.py", "--seconds", "3", "--n-envs", "4", "--learning-starts", "64")
    assert out["seconds"] >= 3 and out["decisions_per_s"] > 0 and out["gradient_steps_per_s"] > 0


def test_viewer_cost_steps_under_every_condition():
    out = run("viewer_cost.py", "--debug", "--secs", "0.5")
    for case in ("unary_1", "stream_1024"):
        rows = out["cases"][case]
        assert list(rows) == ["viewer off", "nobody watching", "stuck browser", "reading browser"]
        assert all(r.get("errors") == 0 and r["world_steps_per_s"] > 0 for r in rows.values()), rows
        assert rows["reading browser"]["frames_read"] > 0


def test_scaling_steps_every_session_count():
    out = run("scaling.py", "--debug", "--secs", "0.3", "--max-sessions", "8")
    assert [r["sessions"] for r in out["rows"]] == [1, 2, 4, 8]
    for r in out["rows"]:
        assert "error" not in r and r["errors"] == 0 and r["steps_per_s"] > 0, r
        assert r["processes"] == min(4, r["sessions"])


def test_latency_times_every_client_against_the_floor():
    out = run("latency.py", "--debug", "--secs", "0.3")
    floor = out["floor_p50_us"]
    assert floor > 0 and out["floor_before"]["samples"] > 0 and out["floor_after"]["samples"] > 0
    for key in ("rust_current", "rust_multi", "python_native", "python_grpcio"):
        r = out[key]
        assert "error" not in r, r
        assert r["p50_us"] <= r["p99_us"] <= r["p99_9_us"], r
        assert r["ratio_to_floor"] == r["p50_us"] / floor
        assert r["server_cpu_us_per_call"] > 0 and r["client_cpu_us_per_call"] > 0


def test_vector_env_split_times_each_link_of_a_step():
    out = run("vector_env_split.py", "--debug", "--secs", "0.3", "--worlds", "64")
    assert out["steps"] > 0 and out["num_worlds"] == 64
    assert 0 < out["in_call_us_per_step"] < out["wall_us_per_step"]
    total = out["in_call_us_per_step"] + out["outside_call_us_per_step"]
    assert abs(total - out["wall_us_per_step"]) < 1e-6 * out["wall_us_per_step"]
    assert out["server_cpu_us_per_step"] > 0 and out["in_process_1thread_world_steps_per_s"] > 0
    # The server's own time per step (its histogram) lies inside the call.
    assert 0 < out["server_us_per_step"] < out["in_call_us_per_step"]
    assert out["transport_us_per_step"] == out["in_call_us_per_step"] - out["server_us_per_step"]


def test_fairness_measures_the_light_client_in_every_phase():
    out = run("fairness.py", "--debug", "--secs", "0.5")
    for phase in ("alone", "beside_bomb", "beside_greedy", "beside_greedy_nice19"):
        row = out[phase]
        assert "error" not in row, row
        assert row["errors"] == 0 and row["steps_per_s"] > 0 and row["p99_ms"] >= row["p50_ms"] > 0
        if phase != "alone":
            assert row["heavy"]["world_steps_per_s"] > 0 and row["heavy"]["errors"] == 0, row["heavy"]
            assert row["p99_ratio"] > 0
