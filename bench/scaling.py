"""Concurrent sessions: 1, 2, 4, ... 1,024 sessions of 1 world each, stepped
(unary, one call in flight per session) from several Rust loadgen processes
at once against one release server. For each count: the aggregate steps/s,
the worst p50 and p99 over the processes, and the CPU the server and the
clients used, in cores. Where the server's share stops growing while the
clients' does not, the clients are the limit; where steps/s stops growing with
the server near the cores the clients leave it, the server is.

    python bench/scaling.py [--secs 2] [--max-sessions 1024] [--debug]

``--debug`` runs the debug binaries (a smoke test; the figures mean nothing).
"""

from __future__ import annotations

import argparse
import json
import re
import resource
import subprocess
import sys

from common import LOADGEN, SERVER_BIN, debug_bins, loadavg, log, proc_cpu
from uavsim.testing import ServerProcess

#: Client processes at most (each steps its share of the sessions).
PROCESSES = 4


def _run(address: str, sessions: int, secs: float, loadgen_bin, server_pid: int) -> dict:
    procs = min(PROCESSES, sessions)
    shares = [sessions // procs + (1 if i < sessions % procs else 0) for i in range(procs)]
    cmd = [str(loadgen_bin), "--address", address, "--worlds", "1", "--mode", "unary", "--duration", str(secs)]
    s0 = proc_cpu(server_pid)
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    running = [
        subprocess.Popen([*cmd, "--sessions", str(n)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        for n in shares
    ]
    outs = [p.communicate(timeout=secs + 120) for p in running]
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    server_cpu = proc_cpu(server_pid) - s0
    client_cpu = (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)
    row: dict = {
        "sessions": sessions,
        "processes": procs,
        "steps_per_s": 0.0,
        "errors": 0,
        "p50_ms": 0.0,
        "p99_ms": 0.0,
    }
    for p, (out, err) in zip(running, outs):
        m = re.search(r"= ([\d.]+) steps/s \(([\d.]+) world-steps/s\), errors: (\d+)", out)
        lat = re.search(r"p50 ([\d.]+)\s+p99 ([\d.]+)", out)
        if p.returncode != 0 or not m or not lat:
            row["error"] = (err or out)[-800:]
            continue
        row["steps_per_s"] += float(m.group(2))
        row["errors"] += int(m.group(3))
        row["p50_ms"] = max(row["p50_ms"], float(lat.group(1)))
        row["p99_ms"] = max(row["p99_ms"], float(lat.group(2)))
    # CPU over the whole call (setup included): an upper bound on each share.
    row["server_cores"] = server_cpu / secs
    row["client_cores"] = client_cpu / secs
    return row


def scaling(
    quick: bool = False, secs: float | None = None, max_sessions: int = 1024, server_bin=SERVER_BIN, loadgen_bin=LOADGEN
) -> dict:
    if not loadgen_bin.exists():
        return {"error": f"{loadgen_bin} missing (cargo build --release -p uavsim-client --examples)"}
    secs = secs or (1.0 if quick else 2.0)
    # Enough sessions, connections and RPCs for the largest count.
    srv = ServerProcess(server_bin, args=["--log", "warn", "--max-sessions", str(max(max_sessions, 1000) + 16)])
    srv.start()
    out: dict = {"secs": secs, "loadavg_start": loadavg(), "rows": []}
    try:
        n = 1
        while n <= max_sessions:
            log(f"scaling: {n} sessions")
            out["rows"].append(_run(srv.address, n, secs, loadgen_bin, srv.process.pid))
            n *= 2
    finally:
        srv.stop()
    out["loadavg_end"] = loadavg()
    return out


def table(res: dict) -> str:
    lines = [
        "| sessions | client processes | steps/s | worst p50 ms | worst p99 ms | server cores | client cores |",
        "| ---: | ---: | ---: | ---: | ---: | ---: | ---: |",
    ]
    for r in res.get("rows", []):
        lines.append(
            f"| {r['sessions']} | {r['processes']} | {r['steps_per_s']:,.0f} | {r['p50_ms']:.3f} | {r['p99_ms']:.3f} "
            f"| {r['server_cores']:.2f} | {r['client_cores']:.2f} |" + (" error" if "error" in r else "")
        )
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--secs", type=float, default=2.0)
    ap.add_argument("--max-sessions", type=int, default=1024)
    ap.add_argument("--debug", action="store_true", help="the debug binaries (a smoke test)")
    args = ap.parse_args(argv)
    bins = debug_bins() if args.debug else {}
    res = scaling(secs=args.secs, max_sessions=args.max_sessions, **bins)
    if "error" in res:
        print(res["error"], file=sys.stderr)
        return 1
    print(table(res))
    print(f"load average {res['loadavg_start']} -> {res['loadavg_end']}")
    print(json.dumps(res))
    return 0


if __name__ == "__main__":
    sys.exit(main())
