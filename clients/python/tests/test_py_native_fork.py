"""A native client opened before ``os.fork`` fails fast in the child (RuntimeError, no hang),
the child's own new client works, and the parent's connection, stream and role survive the child."""

import gc
import os
import time

import numpy as np
import pytest

import uavsim
from uavsim.testing import HOVER

pytestmark = pytest.mark.skipif(not hasattr(os, "fork"), reason="needs os.fork")

#: Exit codes of the child, one per way it can go wrong.
OK, NO_ERROR, WRONG_ERROR, OWN_CLIENT_FAILED, CRASHED = 0, 10, 11, 12, 13


def _child(client, agent, stream, address) -> int:
    """Runs in the forked child: every use of the parent's objects must raise
    RuntimeError naming the fork, and a client of its own must work."""
    for use in (
        client.server_info,
        lambda: agent.step(np.array([HOVER] * 2)),
        lambda: stream.step(np.array([HOVER] * 2)),
    ):
        try:
            use()
            return NO_ERROR
        except RuntimeError as e:
            if "fork" not in str(e):
                return WRONG_ERROR
    try:
        with uavsim.Client(address, transport="native") as own:
            own.server_info()
    except Exception:
        return OWN_CLIENT_FAILED
    # Closing the parent's objects here (a `with` block ending in the child)
    # must not touch the parent's connection.
    stream.close()
    client.close()
    gc.collect()
    return OK


def _exit_code(pid: int, seconds: float = 30.0) -> int:
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        done, status = os.waitpid(pid, os.WNOHANG)
        if done:
            return os.waitstatus_to_exitcode(status)
        time.sleep(0.05)
    os.kill(pid, 9)
    os.waitpid(pid, 0)
    pytest.fail(f"the forked child hung for {seconds} s")


def test_a_forked_child_fails_fast_and_the_parent_keeps_its_connection(address):
    with uavsim.Client(address, transport="native") as c, c.create_session("fly_to_point", num_worlds=2, seed=4) as s:
        agent = s.join("evader")
        agent.reset()
        hover = np.array([HOVER] * 2)
        assert agent.step(hover).tick == 2
        with agent.stream() as st:
            assert st.step(hover).tick == 3
            pid = os.fork()
            if pid == 0:
                code = CRASHED
                try:
                    code = _child(c, agent, st, address)
                finally:
                    os._exit(code)
            assert _exit_code(pid) == OK
            # The parent's stream, unary connection and role are untouched.
            assert st.step(hover).tick == 4
        assert agent.step(hover).tick == 5
        c.server_info()
