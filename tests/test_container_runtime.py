"""The server binary started the way the container starts it: the
Dockerfile's ``ENTRYPOINT``/``CMD`` and ``ENV`` only (a clean environment,
``UAVSIM_LISTEN`` with a free port), from a copy outside the repository, in
``/`` (the image has no ``WORKDIR``), as the image's unprivileged uid (through
``setpriv`` when the tests run as root). It must become SERVING through
``grpc.health.v1.Health/Check`` (the hand-made codec of container_helpers.py,
checked here too) and exit 0 within a few seconds of SIGTERM. Then the
``HEALTHCHECK`` command itself against that server, once the server offers
the ``healthcheck`` subcommand (skipped until then).

The binary is ``$UAVSIM_SERVER_BIN`` or ``target/debug/uavsim-server``.
"""

from __future__ import annotations

import re
import signal
import subprocess
import time
from pathlib import Path

import pytest
from container_helpers import (
    NOT_SERVING,
    SERVING,
    ContainerLike,
    decode_health_status,
    encode_health_request,
    env_of,
    free_port,
    grpc,
    has_subcommand,
    health_status,
    healthcheck_of,
    image_uid_gid,
)


def test_health_codec_round_trip():
    assert encode_health_request("") == b""
    assert encode_health_request("uavsim.v1.Simulator") == b"\x0a\x13uavsim.v1.Simulator"
    assert decode_health_status(b"\x08\x01") == SERVING
    assert decode_health_status(b"\x08\x02") == NOT_SERVING
    assert decode_health_status(b"") == 0


def test_entrypoint_serves_health_and_stops_on_sigterm(runtime, image_bin_dir):
    port = free_port()
    srv = ContainerLike(runtime, image_bin_dir, port)
    try:
        srv.wait_serving()
        # The overall status ("", what Kubernetes' grpc probe asks) and the
        # Simulator's own; an unknown service is NOT_FOUND.
        assert health_status(port, "") == SERVING
        assert health_status(port, "uavsim.v1.Simulator") == SERVING
        with pytest.raises(grpc.RpcError) as e:
            health_status(port, "no.such.Service")
        assert e.value.code() == grpc.StatusCode.NOT_FOUND
        # It listens where UAVSIM_LISTEN says (every interface, as in the image).
        deadline = time.monotonic() + 5
        while not srv.stdout_lines and time.monotonic() < deadline:
            time.sleep(0.05)
        assert srv.stdout_lines and srv.stdout_lines[0] == f"uavsim-server listening on {srv.env['UAVSIM_LISTEN']}", (
            srv.logs()
        )
        # Unprivileged, as USER makes it in the image.
        if srv.prefix:
            status = Path(f"/proc/{srv.proc.pid}/status").read_text()
            uid = int(re.search(r"^Uid:\s+(\d+)", status, re.M).group(1))
            assert uid != 0, status
            ids = image_uid_gid(runtime)
            if ids and "setpriv" in srv.prefix[0]:
                assert uid == ids[0]
        # SIGTERM (docker stop / kubelet) with a client connection still open.
        keep = grpc.insecure_channel(f"127.0.0.1:{port}", options=[("grpc.enable_http_proxy", 0)])
        try:
            grpc.channel_ready_future(keep).result(timeout=5)
            t0 = time.monotonic()
            srv.proc.send_signal(signal.SIGTERM)
            try:
                rc = srv.proc.wait(timeout=8)
            except subprocess.TimeoutExpired:
                pytest.fail(f"still running 8 s after SIGTERM\n{srv.logs()}")
            took = time.monotonic() - t0
        finally:
            keep.close()
        assert rc == 0, srv.logs()
        assert took < 6.0, f"SIGTERM to exit took {took:.1f} s"
    finally:
        srv.stop()
    if srv.unprivileged_skip:
        pytest.skip(f"served and stopped, but not as the image's user: {srv.unprivileged_skip}")


def test_dockerfile_healthcheck_command(runtime, image_bin_dir, server_help):
    """Runs the HEALTHCHECK CMD itself: exit 0 against a serving server,
    non-zero with nothing listening."""
    if not has_subcommand(server_help, "healthcheck"):
        pytest.skip("uavsim-server has no `healthcheck` subcommand yet (the image's HEALTHCHECK calls it)")
    _, cmd = healthcheck_of(runtime)
    port = free_port()
    # The server and its probe on a port other than the image's: `docker run
    # -e UAVSIM_LISTEN=0.0.0.0:PORT` moves both.
    env = {
        "PATH": f"{image_bin_dir}:/usr/bin:/bin",
        "HOME": "/nonexistent",
        **env_of(runtime),
        "UAVSIM_LISTEN": f"0.0.0.0:{port}",
    }
    down = subprocess.run(cmd, env=env, cwd="/", capture_output=True, text=True, timeout=30)
    assert down.returncode != 0, "the health check passed with no server listening"
    srv = ContainerLike(runtime, image_bin_dir, port)
    try:
        srv.wait_serving()
        up = subprocess.run(srv.prefix + cmd, env=env, cwd="/", capture_output=True, text=True, timeout=30)
        assert up.returncode == 0, f"{cmd}: rc {up.returncode}\n{up.stdout}\n{up.stderr}"
    finally:
        srv.stop()
