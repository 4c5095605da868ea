"""The installed distribution has a name of its own (``uavsim`` on PyPI is an
unrelated 2018 project), its version is the package's, and every install hint
the package prints points at this repository, not at the PyPI name."""

import importlib.metadata as md
import re
from pathlib import Path

import uavsim

SRC = Path(uavsim.__file__).resolve().parent


def test_the_distribution_is_uavsim_client():
    assert md.version("uavsim-client") == uavsim.__version__


def test_no_hint_installs_the_pypi_uavsim():
    hints = []
    for path in SRC.rglob("*.py"):
        if "_proto" in path.parts:
            continue
        for line in path.read_text().splitlines():
            if "pip install" in line:
                hints.append((path.name, line.strip()))
    assert hints, "the package has install hints (torchrl's, the native extension's)"
    for name, line in hints:
        assert not re.search(r"pip install '?uavsim(\[|'|\s|$)", line), (name, line)
