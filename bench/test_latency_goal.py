"""The latency goals of ``make bench`` are p50 over the same run's TCP ping-pong
floor, and their detail names what bounds the call: each side's CPU per call
and the p50 with both processes pinned to one core (``placement``)."""

import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from report import GOALS, evaluate  # noqa: E402


def _call(p50, server, client, floor):
    return {
        "p50_us": p50,
        "p99_us": p50 * 1.5,
        "p99_9_us": p50 * 2,
        "ratio_to_floor": p50 / floor,
        "server_cpu_us_per_call": server,
        "client_cpu_us_per_call": client,
        "cpu_ratio_to_floor": (server + client) / floor,
    }


def test_each_latency_goal_shows_both_cpus_and_the_one_core_p50():
    floor = 25.0
    lat = {"floor_p50_us": floor, "rust_current": _call(40.0, 30.0, 20.0, floor)}
    lat |= {"python_native": _call(200.0, 80.0, 150.0, floor), "python_grpcio": _call(450.0, 95.0, 360.0, floor)}
    pinned = {"rust": {"p50_us": 45.0}, "python_native": {"p50_us": 290.0}, "python": {"p50_us": 388.0}}
    res = {"latency": lat, "placement": {"same_core": pinned}}
    goals = [g for g in evaluate(res) if g["goal"].startswith("1-world unary Step p50")]
    assert len(goals) == 5
    rust, native, grpcio, rust_bell, py_bell = goals
    # Not measured in this result: no value, neither met nor failed.
    assert rust_bell["value"] is None and rust_bell["met"] is None and py_bell["met"] is None
    assert rust["value"] == 1.6 and rust["met"] is (1.6 <= GOALS["rust_unary_p50_over_floor"])
    assert native["value"] == 8.0 and native["met"] is False
    assert "server 30 us, client 20 us (together 2x the floor)" in rust["detail"]
    assert "its p50 is 45 us" in rust["detail"] and "its p50 is 290 us" in native["detail"]
    assert "its p50 is 388 us" in grpcio["detail"]
    lat |= {"rust_doorbell": _call(45.0, 12.0, 10.0, floor), "python_doorbell": _call(70.0, 12.0, 40.0, floor)}
    *_, rust_bell, py_bell = [g for g in evaluate(res) if g["goal"].startswith("1-world unary Step p50")]
    assert rust_bell["value"] == 1.8 and rust_bell["met"] is True
    assert py_bell["value"] == 2.8 and py_bell["met"] is True
    assert "same host only" in py_bell["detail"] and "its p50 is" not in py_bell["detail"]
    # Without a placement section the one-core figure is shown as missing, not invented.
    (g, *_) = [g for g in evaluate({"latency": lat}) if g["goal"].startswith("1-world unary Step p50")]
    assert "its p50 is - us" in g["detail"]
