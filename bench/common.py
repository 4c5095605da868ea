"""What every section of the benchmark (``bench/run.py``) shares: the paths of
the release binaries, the log line, the load average, the machine's
description, and the CPU time of the server under test.

Importing it puts ``bench/`` and ``clients/python/src`` on ``sys.path``, so
that the sibling modules and ``uavsim`` import without an installed client.
"""

from __future__ import annotations

import os
import platform
import re
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
for _p in (str(HERE), str(ROOT / "clients" / "python" / "src")):
    if _p not in sys.path:
        sys.path.insert(0, _p)

REL = ROOT / "target" / "release"
SERVER_BIN = REL / "uavsim-server"
LOADGEN = REL / "examples" / "loadgen"
STEP_LOOP = REL / "examples" / "step_loop"
SCALING_PAIRS = REL / "examples" / "scaling_pairs"
BATCH_PAIRS = REL / "examples" / "batch_pairs"
BATCH_SWEEP = REL / "examples" / "batch_sweep"
BATCHES = [64, 256, 1024, 4096]
HOVER = 0.59

#: The server whose CPU time the remote sections measure: ``bench/run.py``
#: sets ``pid`` once it has started the release server, ``worker_threads_1``
#: once it has started its own.
SERVER: dict = {"pid": None}


def batch_rate(binary, n: int, secs: float) -> float:
    """World-steps/s of ``batch_sweep``'s single-thread batch of ``n``
    fly_to_point worlds stepped for ``secs`` (its single-point mode)."""
    p = subprocess.run([str(binary), str(secs), str(n)], capture_output=True, text=True, timeout=120, check=True)
    return float(re.search(r'"world_steps_per_s":(\d+)', p.stdout).group(1))


def debug_bins() -> dict:
    """The debug server and loadgen, as ``server_bin``/``loadgen_bin`` keywords
    (for the benches' ``--debug`` smoke tests)."""
    dbg = ROOT / "target" / "debug"
    return {"server_bin": dbg / "uavsim-server", "loadgen_bin": dbg / "examples" / "loadgen"}


def log(msg: str) -> None:
    print(f"[bench {time.strftime('%H:%M:%S')}] {msg}", file=sys.stderr, flush=True)


def loadavg() -> list:
    try:
        return [float(x) for x in Path("/proc/loadavg").read_text().split()[:3]]
    except OSError:
        return []


def machine() -> dict:
    cpu = ""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    rev = subprocess.run(
        ["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True
    ).stdout.strip()
    dirty = subprocess.run(
        ["git", "status", "--porcelain", "--untracked-files=no"], cwd=ROOT, capture_output=True, text=True
    ).stdout.strip()
    return {
        "cpu": cpu,
        "cores": os.cpu_count(),
        "python": platform.python_version(),
        "git": rev + ("+dirty" if dirty else ""),
        "server_binary": str(SERVER_BIN),
        "server_binary_mtime": time.ctime(SERVER_BIN.stat().st_mtime) if SERVER_BIN.exists() else None,
    }


def proc_cpu(pid) -> float:
    """utime + stime of a process, seconds (0 when unknown)."""
    try:
        f = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
        return (int(f[11]) + int(f[12])) / os.sysconf("SC_CLK_TCK")
    except (OSError, ValueError, IndexError, TypeError):
        return 0.0


class CpuMeter:
    """CPU seconds of the server and of this (client) process over a block."""

    def __enter__(self):
        self.s0, self.c0 = proc_cpu(SERVER["pid"]), time.process_time()
        return self

    def __exit__(self, *exc):
        self.server = proc_cpu(SERVER["pid"]) - self.s0
        self.client = time.process_time() - self.c0

    def per(self, calls: int, worlds: int) -> dict:
        if not calls:
            return {}
        return {
            "server_cpu_us_per_call": self.server / calls * 1e6,
            "server_cpu_us_per_world_step": self.server / (calls * worlds) * 1e6,
            "client_cpu_us_per_call": self.client / calls * 1e6,
        }
