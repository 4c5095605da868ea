"""``docker/selfplay_session.py``, how the compose trainers hand the session's
join ticket across containers: ``publish`` with a stand-in trainer (relays
its output, writes the ticket for its owner only, forwards SIGTERM, removes
the file), and ``await`` against a server started as the container starts it
(container_helpers.ContainerLike).
"""

from __future__ import annotations

import signal
import subprocess
import sys
import time

import pytest
from container_helpers import SELFPLAY_SESSION, ContainerLike, free_port


@pytest.fixture(scope="module")
def running(runtime, image_bin_dir):
    srv = ContainerLike(runtime, image_bin_dir, free_port())
    try:
        srv.wait_serving()
        yield srv
    finally:
        srv.stop()


def test_selfplay_publish_relays_and_writes_the_id(tmp_path):
    """``publish`` relays the trainer's stdout, writes the join ticket it
    prints (for its owner's eyes only), forwards SIGTERM and returns the
    trainer's status, removing the file."""
    id_file = tmp_path / "session-id"
    id_file.write_text("stale\n")
    ticket = "s1-0123abcd:j0in5ecret"
    trainer = (
        "import signal, sys, time\n"
        "signal.signal(signal.SIGTERM, lambda *a: sys.exit(7))\n"
        "print('connecting', flush=True)\n"
        f"print('session: {ticket}', flush=True)\n"
        "time.sleep(60)\n"
    )
    proc = subprocess.Popen(
        [sys.executable, str(SELFPLAY_SESSION), "publish", "--file", str(id_file), "--", sys.executable, "-c", trainer],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        deadline = time.monotonic() + 20
        while time.monotonic() < deadline and not (id_file.exists() and id_file.read_text() == ticket + "\n"):
            time.sleep(0.05)
        assert id_file.read_text() == ticket + "\n"
        assert id_file.stat().st_mode & 0o077 == 0, oct(id_file.stat().st_mode)
        proc.send_signal(signal.SIGTERM)
        out, err = proc.communicate(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 7, err
    assert out.splitlines()[:2] == ["connecting", f"session: {ticket}"], out
    # The log names the session but keeps its join secret out.
    assert "s1-0123abcd" in err and "j0in5ecret" not in err, err
    assert not id_file.exists()


def test_selfplay_await_finds_the_evaders_session(running, tmp_path):
    """The compose interceptor's lookup: the join ticket in the shared file,
    printed once its session is live with the role free; the ticket joins
    from another client."""
    uavsim = pytest.importorskip("uavsim")
    address = f"127.0.0.1:{running.port}"

    def await_session(*args, timeout="20"):
        return subprocess.run(
            [
                sys.executable,
                str(SELFPLAY_SESSION),
                "await",
                "--address",
                address,
                "--timeout",
                timeout,
                "--poll",
                "0.1",
                *args,
            ],
            capture_output=True,
            text=True,
            timeout=60,
        )

    id_file = tmp_path / "session-id"
    id_file.write_text("s0-no-such-session:secret\n")  # a stale ticket from an earlier run
    assert await_session("--file", str(id_file), timeout="1").returncode == 1
    with uavsim.Client(address) as client:
        sess = client.create_session("intercept", num_worlds=2, seed=3, label="compose-selfplay")
        try:
            assert sess.join_ticket and sess.join_ticket.startswith(sess.session_id + ":")
            # A bare id is not offered: no other process could join with it.
            id_file.write_text(sess.session_id + "\n")
            assert await_session("--file", str(id_file), timeout="1").returncode == 1
            id_file.write_text(sess.join_ticket + "\n")
            out = await_session("--file", str(id_file))
            assert out.returncode == 0, out.stderr
            assert out.stdout.strip() == sess.join_ticket
            # What it printed is what the interceptor's trainer joins with.
            with uavsim.Client(address) as other:
                agent = other.join(out.stdout.strip(), "interceptor")
                # Once the interceptor's role is taken the session is no longer offered.
                try:
                    assert await_session("--file", str(id_file), timeout="1").returncode == 1
                finally:
                    agent.leave()
        finally:
            sess.close()
