"""Single-call latency against its floor, at default placement (nothing pinned).

    .venv/bin/python bench/latency.py            # prints the table (needs the release binaries)
    .venv/bin/python bench/latency.py --quick
    .venv/bin/python bench/latency.py --debug --secs 0.3   # debug binaries: a smoke test, figures mean nothing

The floor is a bare 150-byte TCP ping-pong between two Python processes, with
no gRPC at all, measured before and after the calls (the lower p50 is the
floor). Between the two, a release server with its default options takes
1-world unary Steps from Rust (``loadgen``, on tokio's current-thread and
multi-thread runtimes) and from Python (``uavsim.Agent.step`` over the native
transport and over grpcio), then the same from this host through the
server's step doorbell (a Unix socket and shared results instead of a gRPC
call: ``loadgen --mode doorbell``, ``Agent.share_results()``). Each call's p50, p99 and p99.9, its ratio to the
floor, and the CPU time the server and the client spend per call: a call is a
chain of work (client encode and send, server receive, step, reply, client
receive), so it takes at least the client's own CPU whatever the placement,
and, with both processes on one core where nothing overlaps, about the sum
of both (``placement.py`` measures that case).

``bench/run.py`` runs it as its ``latency`` section; the goals (``report.py``)
are ratios to this run's floor.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import common
import placement
import remote
import uavsim
from common import LOADGEN, SERVER_BIN, debug_bins, log
from uavsim.testing import ServerProcess

#: The clients measured, in order: result key and a label for the table.
CLIENTS = (
    ("rust_current", "Rust (loadgen, current-thread runtime)"),
    ("rust_multi", "Rust (loadgen, multi-thread runtime)"),
    ("python_native", "Python, native transport"),
    ("python_grpcio", "Python, grpcio"),
    ("rust_doorbell", "Rust, step doorbell (same host, current-thread runtime)"),
    ("python_doorbell", "Python, step doorbell (same host)"),
)


def _python(address: str, transport: str, secs: float, doorbell: bool = False) -> dict:
    with uavsim.Client(address, transport=transport) as c:
        return remote.py_unary(c, 1, secs, doorbell=doorbell)


def run(quick: bool = False, log=log, secs: float | None = None, server_bin=SERVER_BIN, loadgen_bin=LOADGEN) -> dict:
    """The whole section (see the module docstring)."""
    rounds = 5000 if quick else 30000
    secs = secs or (1.5 if quick else 4.0)
    out: dict = {"started": time.strftime("%Y-%m-%d %H:%M:%S"), "loadavg_start": common.loadavg()}
    log("latency: TCP ping-pong, default placement")
    out["floor_before"] = placement.pingpong(None, None, rounds)
    server = ServerProcess(server_bin, args=["--log", "warn"])
    server.start()
    common.SERVER["pid"] = server.process.pid
    try:
        if loadgen_bin.exists():
            for runtime in ("current", "multi"):
                log(f"latency: Rust unary Step, {runtime}-thread runtime")
                out[f"rust_{runtime}"] = remote.loadgen(
                    server.address, 1, "unary", secs, runtime=runtime, binary=loadgen_bin
                )
        for transport in ("native", "grpcio"):
            log(f"latency: Python unary Step over {transport}")
            try:
                out[f"python_{transport}"] = _python(server.address, transport, secs)
            except ImportError as exc:  # the native extension is not installed
                out[f"python_{transport}"] = {"error": str(exc)}
        if loadgen_bin.exists():
            log("latency: Rust Step through the doorbell")
            out["rust_doorbell"] = remote.loadgen(
                server.address, 1, "doorbell", secs, runtime="current", binary=loadgen_bin
            )
        log("latency: Python Step through the doorbell")
        try:
            out["python_doorbell"] = _python(server.address, "grpcio", secs, doorbell=True)
        except RuntimeError as exc:  # not on the server's host, or not Linux
            out["python_doorbell"] = {"error": str(exc)}
    finally:
        server.stop()
    log("latency: TCP ping-pong again")
    out["floor_after"] = placement.pingpong(None, None, rounds)
    floors = [out[k]["p50_us"] for k in ("floor_before", "floor_after") if out[k].get("p50_us")]
    floor = min(floors) if floors else None
    out["floor_p50_us"] = floor
    for key, _ in CLIENTS:
        r = out.get(key, {})
        if floor and r.get("p50_us"):
            r["ratio_to_floor"] = r["p50_us"] / floor
            cpu = (r.get("server_cpu_us_per_call") or 0) + (r.get("client_cpu_us_per_call") or 0)
            r["cpu_us_per_call"] = cpu
            r["cpu_ratio_to_floor"] = cpu / floor
    out["loadavg_end"] = common.loadavg()
    return out


def markdown(res: dict) -> str:
    """The section as a markdown table."""
    floor = res.get("floor_p50_us")
    fb, fa = res.get("floor_before", {}), res.get("floor_after", {})

    def us(v):
        return "-" if v is None else f"{v:,.0f}"

    rows = [
        f"TCP ping-pong (150 B, default placement) p50 / p99 / p99.9: {us(fb.get('p50_us'))} / "
        f"{us(fb.get('p99_us'))} / {us(fb.get('p99_9_us'))} us before, {us(fa.get('p50_us'))} / "
        f"{us(fa.get('p99_us'))} / {us(fa.get('p99_9_us'))} us after; floor {us(floor)} us "
        f"(load {res.get('loadavg_start')} -> {res.get('loadavg_end')}).",
        "",
        "| 1-world unary Step | p50 us | p99 us | p99.9 us | p50 / floor | server CPU us/call | "
        "client CPU us/call | (server + client CPU) / floor |",
        "|---|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for key, label in CLIENTS:
        r = res.get(key, {})
        if not r or "error" in r:
            rows.append(f"| {label} | {r.get('error', 'not measured')[:60] if r else 'not measured'} | | | | | | |")
            continue
        ratio = r.get("ratio_to_floor")
        cratio = r.get("cpu_ratio_to_floor")
        rows.append(
            f"| {label} | {us(r.get('p50_us'))} | {us(r.get('p99_us'))} | {us(r.get('p99_9_us'))} | "
            f"{'-' if ratio is None else f'{ratio:.1f}x'} | {us(r.get('server_cpu_us_per_call'))} | "
            f"{us(r.get('client_cpu_us_per_call'))} | {'-' if cratio is None else f'{cratio:.1f}x'} |"
        )
    return "\n".join(rows) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="short windows")
    ap.add_argument("--secs", type=float, help="seconds per client (default 4, 1.5 with --quick)")
    ap.add_argument("--debug", action="store_true", help="the debug binaries (a smoke test)")
    ap.add_argument("--json", help="also write the figures to this file")
    args = ap.parse_args(argv)
    bins = debug_bins() if args.debug else {}
    server_bin = bins.get("server_bin", SERVER_BIN)
    if not server_bin.exists():
        print(f"{server_bin} missing: make bench (or cargo build --release -p uavsim-server)", file=sys.stderr)
        return 2
    res = run(args.quick, log=lambda m: print(f"[latency] {m}", file=sys.stderr, flush=True), secs=args.secs, **bins)
    if args.json:
        Path(args.json).write_text(json.dumps(res, indent=2))
    print(markdown(res))
    print(json.dumps(res))
    return 0


if __name__ == "__main__":
    sys.exit(main())
