"""A Python evader against the Rust client's interceptor (the ``self_play`` example, ``--join``)."""

import subprocess
import time
from pathlib import Path

import numpy as np
import pytest

import uavsim
from uavsim.testing import find_repo_root

TICKS = 300


def _rust_self_play():
    root = find_repo_root()
    if root is None:
        return None
    found = [Path(root, "target", p, "examples", "self_play") for p in ("release", "debug")]
    found = [p for p in found if p.is_file()]
    return max(found, key=lambda p: p.stat().st_mtime) if found else None


def test_python_evader_vs_rust_interceptor(client, address):
    binary = _rust_self_play()
    if binary is None:
        pytest.skip(
            "the Rust client's self_play example is not built "
            "(cargo build -p uavsim-client --example self_play); nothing to play against"
        )
    with client.create_session("intercept", num_worlds=4, seed=3, label="py-vs-rust") as s:
        agent = s.join("evader")
        rust = subprocess.Popen(
            [str(binary), "--address", address, "--join", s.join_ticket, "--ticks", str(TICKS)],
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
        )
        try:
            deadline = time.monotonic() + 60
            while True:  # the Rust side may still be starting: retry the reset tick
                try:
                    agent.reset()
                    break
                except uavsim.DeadlineExceeded:
                    if time.monotonic() > deadline or rust.poll() is not None:
                        raise
            ticks = []
            for _ in range(TICKS):
                res = agent.step(np.tile([0.6, 0.6], (4, 1)))
                ticks.append(res.tick)
            agent.leave()
            out, _ = rust.communicate(timeout=60)
        finally:
            if rust.poll() is None:
                rust.kill()
        assert rust.returncode == 0, out
        assert f"interceptor: {TICKS} ticks" in out, out
        assert ticks == list(range(ticks[0], ticks[0] + TICKS))
