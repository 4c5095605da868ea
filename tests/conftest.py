"""Fixtures shared by the container tests (test_dockerfile.py,
test_compose_k8s.py, test_container_runtime.py, test_selfplay_session.py):
docker/Dockerfile parsed and its runtime stage, the server's ``--help``, and a
copy of the server binary outside the repository. Each is module-scoped, as
it was when the tests were one module.

The helpers come from container_helpers.py, imported inside the fixtures:
that module skips its importer when grpc is missing, which only a test module
(not a conftest) can do; a fixture only runs for a test module that imported
it already.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import tempfile
from pathlib import Path

import pytest


@pytest.fixture(scope="module")
def dockerfile():
    from container_helpers import DOCKERFILE, parse_dockerfile

    assert DOCKERFILE.is_file(), "docker/Dockerfile is missing"
    return parse_dockerfile(DOCKERFILE)


@pytest.fixture(scope="module")
def runtime(dockerfile):
    return dockerfile[1][-1]


@pytest.fixture(scope="module")
def server_help() -> str:
    from container_helpers import server_bin

    out = subprocess.run([str(server_bin()), "--help"], capture_output=True, text=True, timeout=30)
    assert out.returncode == 0, out.stderr
    return out.stdout


@pytest.fixture(scope="module")
def image_bin_dir():
    """A copy of the server binary outside the repository, in a folder the
    unprivileged user can read (standing in for /usr/local/bin)."""
    from container_helpers import server_bin

    d = Path(tempfile.mkdtemp(prefix="uavsim-image-"))
    try:
        os.chmod(d, 0o755)
        shutil.copy2(server_bin(), d / "uavsim-server")
        os.chmod(d / "uavsim-server", 0o755)
        yield d
    finally:
        shutil.rmtree(d, ignore_errors=True)
