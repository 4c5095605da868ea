"""Where the client and the server run: one core shared, or one core each.

    .venv/bin/python bench/placement.py            # prints the table (needs the release binaries)
    .venv/bin/python bench/placement.py --quick

On a virtual machine a message between processes on two different vCPUs
wakes a halted vCPU through the hypervisor, which costs far more than a
context switch on one vCPU. This section measures that floor with no gRPC at
all (a 150-byte TCP ping-pong between two processes) and then the 1-world
unary Step from Rust (``loadgen``) and from Python (``uavsim.Agent.step``
over grpcio and over the native transport),
each with the client and the server pinned (``sched_setaffinity``) to the
same core and to two different cores. The server runs with
``--worker-threads 1`` in both, so only the placement changes.

``bench/run.py`` runs it as its ``placement`` section.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import re
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(ROOT / "clients" / "python" / "src"))

from uavsim.testing import ServerProcess  # noqa: E402

REL = ROOT / "target" / "release"
SERVER_BIN = REL / "uavsim-server"
LOADGEN = REL / "examples" / "loadgen"
MESSAGE = b"x" * 150


@contextlib.contextmanager
def pinned(cpu: int | None):
    """Pin this process's calling thread to ``cpu`` for the block, so that
    children started inside it inherit that one CPU; restore afterwards.
    ``None`` leaves the placement to the scheduler."""
    if cpu is None:
        yield
        return
    old = os.sched_getaffinity(0)
    os.sched_setaffinity(0, {cpu})
    try:
        yield
    finally:
        os.sched_setaffinity(0, old)


def percentiles(lat_ns) -> dict:
    """p50, p99 and mean in microseconds of latencies in nanoseconds ({} for none);
    ``bench/remote.py`` uses it too."""
    us = np.asarray(lat_ns, dtype=np.float64) / 1e3
    if us.size == 0:
        return {}
    return {
        "p50_us": float(np.percentile(us, 50)),
        "p99_us": float(np.percentile(us, 99)),
        "p99_9_us": float(np.percentile(us, 99.9)),
        "mean_us": float(us.mean()),
        "samples": int(us.size),
    }


def pingpong(client_cpu: int | None, server_cpu: int | None, rounds: int) -> dict:
    """Round trips of a 150-byte message between two processes over loopback
    TCP (TCP_NODELAY), back to back, with each process pinned to its CPU
    (``None``: wherever the scheduler puts it)."""
    listener = socket.socket()
    listener.bind(("127.0.0.1", 0))
    listener.listen(1)
    port = listener.getsockname()[1]
    pid = os.fork()
    if pid == 0:  # the echo side
        try:
            if server_cpu is not None:
                os.sched_setaffinity(0, {server_cpu})
            conn, _ = listener.accept()
            conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            while True:
                data = conn.recv(4096)
                if not data:
                    break
                conn.sendall(data)
        finally:
            os._exit(0)
    listener.close()
    lat = []
    with pinned(client_cpu):
        c = socket.create_connection(("127.0.0.1", port))
        c.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        pc = time.perf_counter_ns
        for i in range(rounds + rounds // 10):
            t = pc()
            c.sendall(MESSAGE)
            got = 0
            while got < len(MESSAGE):
                chunk = c.recv(4096)
                if not chunk:
                    raise RuntimeError("the echo process went away")
                got += len(chunk)
            if i >= rounds // 10:  # the first tenth warms up
                lat.append(pc() - t)
        c.close()
    os.waitpid(pid, 0)
    return percentiles(lat)


def _loadgen(address: str, secs: float) -> dict:
    p = subprocess.run(
        [
            str(LOADGEN),
            "--address",
            address,
            "--sessions",
            "1",
            "--worlds",
            "1",
            "--duration",
            str(secs),
            "--mode",
            "unary",
            "--depth",
            "1",
        ],
        capture_output=True,
        text=True,
        timeout=secs + 60,
    )
    m = re.search(r"p50 ([\d.]+)\s+p99 ([\d.]+)", p.stdout)
    r = re.search(r"= ([\d.]+) steps/s", p.stdout)
    if p.returncode != 0 or not m or not r:
        return {"error": (p.stderr or p.stdout)[-1000:]}
    return {"p50_us": float(m.group(1)) * 1e3, "p99_us": float(m.group(2)) * 1e3, "calls_per_s": float(r.group(1))}


#: The Python client loop, run in its own process so that every grpcio
#: thread it starts inherits the pinned CPU.
PY_CLIENT = """
import json, sys, time
import numpy as np
sys.path.insert(0, sys.argv[3])
import uavsim
with uavsim.Client(sys.argv[1], transport=sys.argv[4]) as c, c.create_session("fly_to_point", num_worlds=1, seed=1) as s:
    a = s.join("evader"); a.reset(); act = np.full((1, 2), 0.59)
    for _ in range(50):
        a.step(act)
    lat = []; pc = time.perf_counter_ns; end = time.perf_counter() + float(sys.argv[2])
    t0 = pc()
    while time.perf_counter() < end:
        t = pc(); a.step(act); lat.append(pc() - t)
    wall = (pc() - t0) / 1e9
print(json.dumps({"lat": lat, "wall": wall}))
"""


def _python(address: str, secs: float, transport: str) -> dict:
    p = subprocess.run(
        [sys.executable, "-c", PY_CLIENT, address, str(secs), str(ROOT / "clients" / "python" / "src"), transport],
        capture_output=True,
        text=True,
        timeout=secs + 60,
    )
    if p.returncode != 0:
        return {"error": p.stderr[-1000:]}
    r = json.loads(p.stdout.strip().splitlines()[-1])
    return {**percentiles(r["lat"]), "calls_per_s": len(r["lat"]) / r["wall"]}


def unary_latency(client_cpu: int, server_cpu: int, secs: float) -> dict:
    """1-world unary Step p50/p99 from Rust and Python with the server
    (``--worker-threads 1``) on ``server_cpu`` and the client on ``client_cpu``."""
    with pinned(server_cpu):
        server = ServerProcess(SERVER_BIN, args=["--log", "warn", "--worker-threads", "1"]).start()
    out: dict = {}
    try:
        with pinned(client_cpu):
            if LOADGEN.exists():
                out["rust"] = _loadgen(server.address, secs)
            out["python"] = _python(server.address, secs, "grpcio")
            out["python_native"] = _python(server.address, secs, "native")
    finally:
        server.stop()
    return out


def run(quick: bool = False, log=print) -> dict:
    """The whole section: ping-pong and unary Step, same core and two cores."""
    cpus = sorted(os.sched_getaffinity(0))
    if len(cpus) < 2:
        return {"error": f"needs 2 CPUs, this process may use {cpus}"}
    a, b = cpus[0], cpus[1]
    rounds = 3000 if quick else 20000
    secs = 1.5 if quick else 4.0
    out: dict = {"cpus": [a, b], "server_args": "--worker-threads 1"}
    for name, (cc, sc) in (("same_core", (a, a)), ("two_cores", (a, b))):
        log(f"placement {name}: TCP ping-pong")
        r = {"tcp_pingpong": pingpong(cc, sc, rounds)}
        log(f"placement {name}: unary Step, Rust and Python")
        r.update(unary_latency(cc, sc, secs))
        out[name] = r
    return out


def markdown(res: dict) -> str:
    """The section as a markdown table."""
    if "error" in res:
        return f"placement: {res['error']}\n"
    rows = [
        "| client and server | TCP ping-pong 150 B p50 / p99 us | Rust unary Step p50 / p99 us | "
        "Python unary Step (grpcio) p50 / p99 us | Python unary Step (native transport) p50 / p99 us |",
        "|---|---:|---:|---:|---:|",
    ]

    def cell(v):
        if not v or "error" in v:
            return "-"
        return f"{v['p50_us']:.0f} / {v['p99_us']:.0f}"

    for key, label in (
        ("same_core", f"one core (CPU {res['cpus'][0]})"),
        ("two_cores", f"two cores (CPU {res['cpus'][0]} and {res['cpus'][1]})"),
    ):
        r = res.get(key, {})
        rows.append(
            f"| {label} | {cell(r.get('tcp_pingpong'))} | {cell(r.get('rust'))} | {cell(r.get('python'))} | "
            f"{cell(r.get('python_native'))} |"
        )
    return "\n".join(rows) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="short windows")
    ap.add_argument("--json", help="also write the figures to this file")
    args = ap.parse_args(argv)
    if not SERVER_BIN.exists():
        print(f"{SERVER_BIN} missing: make bench (or cargo build --release -p uavsim-server)", file=sys.stderr)
        return 2
    res = run(args.quick, log=lambda m: print(f"[placement] {m}", file=sys.stderr, flush=True))
    if args.json:
        Path(args.json).write_text(json.dumps(res, indent=2))
    print(markdown(res))
    return 0


if __name__ == "__main__":
    sys.exit(main())
