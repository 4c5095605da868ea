"""The README's quickstarts, run as written, so that the README cannot drift from the code.

The shell quickstart's commands run in a scratch folder (with ``.venv`` linked
to the repository's) exactly as the README gives them, plus limits appended
to make them short: argparse takes the last value of an option, so
``--max-wall-minutes 10`` becomes a few thousand frames and 100 evaluation
episodes become 4. The Python quickstart runs against the test server, its
address put in place of the README's ``127.0.0.1:50051``.
"""

import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

from uavsim.testing import uavsim_server  # noqa: F401  (session-scoped fixture)

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()

#: Appended to each command of the shell quickstart, by the module it runs.
SHORTER = {
    "uavsim.train": ["--max-frames", "3000", "--num-worlds", "16", "--init-random-frames", "512", "--batch-size", "64"],
    "uavsim.evaluate": ["--episodes", "4", "--max-steps", "40"],
    "uavsim.plot": [],
}


def section(title: str) -> str:
    """The README's text under ``## title``, up to the next ``## ``."""
    m = re.search(rf"^## {re.escape(title)}\n(.*?)(?=^## )", README, re.S | re.M)
    assert m, f"README.md has no section {title!r}"
    return m.group(1)


def blocks(text: str, lang: str) -> list[str]:
    """The fenced ``lang`` code blocks of ``text``."""
    return re.findall(rf"^```{lang}\n(.*?)^```", text, re.S | re.M)


def commands(block: str) -> list[list[str]]:
    """The shell commands of a block, continuation lines joined."""
    joined = block.replace("\\\n", " ")
    return [shlex.split(line) for line in joined.splitlines() if line.strip() and not line.startswith("#")]


def test_the_shell_quickstart_runs_as_written(tmp_path, uavsim_server):  # noqa: F811
    (quick,) = blocks(section("Quickstart: a trained policy in 10 minutes"), "sh")
    cmds = commands(quick)
    assert [c[2] for c in cmds] == list(SHORTER), cmds
    os.symlink(ROOT / ".venv", tmp_path / ".venv")
    env = {**os.environ, "UAVSIM_SERVER_BIN": str(Path(uavsim_server.binary).resolve())}
    for cmd in cmds:
        assert cmd[0] == ".venv/bin/python" and cmd[1] == "-m", cmd
        p = subprocess.run([*cmd, *SHORTER[cmd[2]]], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=600)
        assert p.returncode == 0, f"{shlex.join(cmd)}\n{p.stdout[-2000:]}\n{p.stderr[-4000:]}"
    out = tmp_path / "runs" / "quickstart"
    assert (out / "policy_evader.pt").is_file() and (out / "traj.npz").is_file()
    assert list(out.glob("fig3_*.png")) and list(out.glob("traj_*.png"))


def test_the_python_quickstart_runs_as_written(uavsim_server):  # noqa: F811
    (snippet,) = blocks(section("Python quickstart"), "python")
    assert "127.0.0.1:50051" in snippet
    code = snippet.replace("127.0.0.1:50051", uavsim_server.address)
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr[-4000:]
    # It prints dt_min and outcomes of four worlds.
    assert p.stdout.count("[") >= 2, p.stdout


@pytest.mark.parametrize("title", ["Quickstart: a trained policy in 10 minutes", "Python quickstart"])
def test_quickstarts_name_only_flags_that_exist(title):
    """Every ``--flag`` in a quickstart's shell block is one its command accepts."""
    for block in blocks(section(title), "sh"):
        for cmd in commands(block):
            if cmd[:2] != [".venv/bin/python", "-m"]:
                continue
            helptext = subprocess.run(
                [sys.executable, "-m", cmd[2], "--help"], capture_output=True, text=True, timeout=120, check=True
            ).stdout
            for flag in (a.split("=")[0] for a in cmd[3:] if a.startswith("--")):
                assert flag in helptext, f"{cmd[2]} has no {flag}"
