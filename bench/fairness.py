"""Fairness: a light client's latency alone and beside a heavy tenant of the
same priority, in one run against one release server.

The light client (tenant ``light``) steps one 1-world session with unary
calls. It runs alone, then beside each of:

- the cost bomb (tenant ``bomb``): two 3-D sessions of 32 worlds at 1,000
  substeps and an action repeat of 100, stepped in a loop, each step some
  12.8 M work units (about a second of one core);
- the greedy tenant (tenant ``greedy``): 500 1-world sessions, each with a
  StepStream keeping 16 steps in flight, on one connection.

Each client is a ``loadgen`` process at the default priority, like the light
one; the goal is the light client's p99 beside each at most 3x alone.

    python bench/fairness.py [--secs 5] [--debug]

``--debug`` runs the debug binaries (a smoke test; the figures mean nothing).
"""

from __future__ import annotations

import argparse
import json
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from common import LOADGEN, SERVER_BIN, debug_bins, loadavg, log
from uavsim.testing import ServerProcess

#: The light client's p99 beside a heavy tenant, at most this many times alone.
GOAL_RATIO = 3.0

TOKENS = {"light": "fair-light-token", "bomb": "fair-bomb-token", "greedy": "fair-greedy-token"}

#: The light client: one stepping loop on a one-thread runtime (no hand-off
#: between threads of its own, as a latency-minded client would run it).
LIGHT = ["--sessions", "1", "--worlds", "1", "--mode", "unary", "--runtime", "current"]

#: loadgen arguments of each heavy tenant.
HEAVY = {
    "bomb": [
        "--sessions", "2", "--worlds", "32", "--dimensions", "3", "--substeps", "1000",
        "--action-repeat", "100", "--mode", "unary", "--connection-per-session",
    ],
    "greedy": ["--sessions", "500", "--worlds", "1", "--mode", "stream", "--depth", "16"],
}  # fmt: skip

#: The phases: (name, heavy tenant, its nice). The greedy tenant runs twice:
#: at the light client's priority (the clients then share the cores, and the
#: kernel decides as much as the server), and at nice 19 (what is left is
#: the server's own share of the light client's wait).
PHASES = [("bomb", "bomb", 0), ("greedy", "greedy", 0), ("greedy_nice19", "greedy", 19)]

#: Seconds a heavy tenant gets to set up and reach its steady state first.
WARMUP = {"bomb": 2.0, "greedy": 4.0}


def _parse(out: str) -> dict:
    m = re.search(r"= ([\d.]+) steps/s \(([\d.]+) world-steps/s\), errors: (\d+)", out)
    lat = re.search(r"p50 ([\d.]+)\s+p99 ([\d.]+)\s+p99\.9 ([\d.]+)\s+max ([\d.]+)", out)
    if not m or not lat:
        return {"error": out[-800:]}
    return {
        "steps_per_s": float(m.group(1)),
        "world_steps_per_s": float(m.group(2)),
        "errors": int(m.group(3)),
        "p50_ms": float(lat.group(1)),
        "p99_ms": float(lat.group(2)),
        "p999_ms": float(lat.group(3)),
        "max_ms": float(lat.group(4)),
    }


def _loadgen(loadgen_bin, address: str, tenant: str, extra: list, secs: float, nice: int = 0) -> subprocess.Popen:
    cmd = [str(loadgen_bin), "--address", address, "--token", TOKENS[tenant], "--duration", str(secs), *extra]
    if nice:
        cmd = ["nice", "-n", str(nice), *cmd]
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _finish(p: subprocess.Popen, timeout: float) -> dict:
    out, err = p.communicate(timeout=timeout)
    row = _parse(out)
    if p.returncode != 0:
        row["error"] = (err or out)[-800:]
    return row


def _light(loadgen_bin, address: str, secs: float) -> dict:
    p = _loadgen(loadgen_bin, address, "light", LIGHT, secs)
    return _finish(p, secs + 60)


def fairness(quick: bool = False, secs: float | None = None, server_bin=SERVER_BIN, loadgen_bin=LOADGEN) -> dict:
    if not loadgen_bin.exists():
        return {"error": f"{loadgen_bin} missing (cargo build --release -p uavsim-client --examples)"}
    secs = secs or (2.0 if quick else 5.0)
    with tempfile.TemporaryDirectory() as tmp:
        tenants = Path(tmp) / "tenants"
        # The light client is the unnamed tenant of --token; the heavy ones are named.
        tenants.write_text("".join(f"{name} {TOKENS[name]}\n" for name in HEAVY))
        srv = ServerProcess(server_bin, args=["--log", "warn", "--tenants-file", str(tenants)], token=TOKENS["light"])
        srv.start()
        out: dict = {"secs": secs, "loadavg_start": loadavg(), "goal_ratio": GOAL_RATIO}
        try:
            log("fairness: the light client alone")
            out["alone"] = _light(loadgen_bin, srv.address, secs)
            for phase, tenant, nice in PHASES:
                log(f"fairness: the light client beside the {tenant} tenant at nice {nice}")
                heavy = _loadgen(loadgen_bin, srv.address, tenant, HEAVY[tenant], secs + WARMUP[tenant] + 2.0, nice)
                time.sleep(WARMUP[tenant])
                light = _light(loadgen_bin, srv.address, secs)
                light["heavy"] = _finish(heavy, secs + 120)
                light["heavy_nice"] = nice
                out[f"beside_{phase}"] = light
        finally:
            srv.stop()
    out["loadavg_end"] = loadavg()
    alone = out["alone"].get("p99_ms")
    for phase, _, _ in PHASES:
        row = out[f"beside_{phase}"]
        if alone and row.get("p99_ms"):
            row["p99_ratio"] = row["p99_ms"] / alone
            row["p50_ratio"] = row["p50_ms"] / out["alone"]["p50_ms"]
            row["met"] = row["p99_ratio"] <= GOAL_RATIO and row.get("errors", 1) == 0
    return out


def markdown(res: dict) -> str:
    lines = [
        f"Light 1-world unary client, {res['secs']:.0f} s a phase; load average at start "
        f"{res['loadavg_start']}, at end {res['loadavg_end']}.",
        "",
        "| phase | p50 ms | p99 ms | p99.9 ms | p99 / alone | light errors | heavy world-steps/s | heavy errors |",
        "|---|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for key in ["alone", *(f"beside_{p}" for p, _, _ in PHASES)]:
        r = res[key]
        heavy = r.get("heavy", {})
        lines.append(
            f"| {key.replace('_', ' ')} | {r.get('p50_ms', float('nan')):.3f} | {r.get('p99_ms', float('nan')):.3f} "
            f"| {r.get('p999_ms', float('nan')):.3f} | {r.get('p99_ratio', 1.0):.2f} | {r.get('errors', '-')} "
            f"| {heavy.get('world_steps_per_s', float('nan')):.0f} | {heavy.get('errors', '-')} |"
        )
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--secs", type=float, default=None)
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--debug", action="store_true", help="the debug binaries (smoke test)")
    ap.add_argument("--out", default=None, help="write JSON and markdown to OUT.json / OUT.md")
    args = ap.parse_args(argv)
    res = fairness(args.quick, args.secs, **(debug_bins() if args.debug else {}))
    md = markdown(res)
    print(md)
    print(json.dumps(res))
    if args.out:
        Path(f"{args.out}.json").write_text(json.dumps(res, indent=2))
        Path(f"{args.out}.md").write_text(md)
    return 0


if __name__ == "__main__":
    sys.exit(main())
