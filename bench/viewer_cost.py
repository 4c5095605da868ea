"""What the web viewer costs a session's stepping: Rust loadgen's steps/s and
p50 against a release server, with the viewer off, on with nobody watching,
watched by a stuck browser (an event stream whose socket is never read), and
watched by a browser that reads every frame. A stuck browser should cost
nothing: its feed drops frames instead of waiting.

    python bench/viewer_cost.py [--secs 3] [--debug]

``--debug`` runs the debug binaries (a smoke test; the figures mean nothing).

It is also the ``viewer`` section of bench/run.py.
"""

from __future__ import annotations

import argparse
import json
import socket
import sys
import threading
import time
import urllib.request

import common
from common import LOADGEN, SERVER_BIN, debug_bins, loadavg, log
from remote import loadgen
from uavsim.testing import ServerProcess, free_port

#: (worlds, mode, depth) of each loadgen run.
CASES = [(1, "unary", 1), (1024, "stream", 2)]


def _sessions(base: str) -> list:
    with urllib.request.urlopen(base + "/api/sessions", timeout=5) as r:
        return json.loads(r.read())


def _watch(base: str, port: int, how: str, stop: threading.Event, seen: dict) -> None:
    """Waits for loadgen's session, then opens its frames: ``stuck`` never
    reads (a 2 KiB receive buffer), ``reading`` reads everything."""
    while not stop.is_set():
        live = _sessions(base)
        if live:
            break
        time.sleep(0.02)
    else:
        return
    sock = socket.socket()
    if how == "stuck":
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 2048)
    sock.connect(("127.0.0.1", port))
    sock.sendall(f"GET /api/sessions/{live[0]['id']}/frames HTTP/1.0\r\nHost: b\r\n\r\n".encode())
    got = 0
    try:
        while not stop.is_set():
            if how == "stuck":
                time.sleep(0.05)
                continue
            sock.settimeout(0.2)
            try:
                chunk = sock.recv(1 << 16)
            except TimeoutError:
                continue
            if not chunk:
                break
            got += chunk.count(b"data:")
    finally:
        seen["frames"] = got
        sock.close()


def viewer_cost(quick: bool = False, secs: float | None = None, server_bin=SERVER_BIN, loadgen_bin=LOADGEN) -> dict:
    if not loadgen_bin.exists():
        return {"error": f"{loadgen_bin} missing (cargo build --release -p uavsim-client --examples)"}
    secs = secs or (1.5 if quick else 3.0)
    port = free_port()
    out: dict = {"secs": secs, "loadavg_start": loadavg(), "cases": {}}
    plain = ServerProcess(server_bin, args=["--log", "warn"])
    viewed = ServerProcess(server_bin, args=["--log", "warn", "--viewer-listen", f"127.0.0.1:{port}"])
    base = f"http://127.0.0.1:{port}"
    for worlds, mode, depth in CASES:
        name = f"{mode}_{worlds}"
        rows = {}
        for cond in ("viewer off", "nobody watching", "stuck browser", "reading browser"):
            srv = plain if cond == "viewer off" else viewed
            if srv.process is None:
                srv.start()
            common.SERVER["pid"] = srv.process.pid
            stop, seen = threading.Event(), {}
            watcher = None
            if cond in ("stuck browser", "reading browser"):
                how = cond.split()[0]
                watcher = threading.Thread(target=_watch, args=(base, port, how, stop, seen), daemon=True)
                watcher.start()
            log(f"viewer cost: {name}, {cond}")
            r = loadgen(srv.address, worlds, mode, secs, depth=depth, binary=loadgen_bin)
            stop.set()
            if watcher:
                watcher.join(timeout=5)
                r["frames_read"] = seen.get("frames", 0)
            rows[cond] = r
        out["cases"][name] = rows
    plain.stop()
    viewed.stop()
    out["loadavg_end"] = loadavg()
    return out


def table(res: dict) -> str:
    lines = ["| case | condition | world-steps/s | p50 us | frames read |", "| --- | --- | ---: | ---: | ---: |"]
    for name, rows in res.get("cases", {}).items():
        for cond, r in rows.items():
            lines.append(
                f"| {name} | {cond} | {r.get('world_steps_per_s', float('nan')):,.0f} | "
                f"{r.get('p50_us', float('nan')):.0f} | {r.get('frames_read', '')} |"
            )
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--secs", type=float, default=3.0)
    ap.add_argument("--debug", action="store_true", help="the debug binaries (a smoke test)")
    args = ap.parse_args(argv)
    bins = debug_bins() if args.debug else {}
    res = viewer_cost(secs=args.secs, **bins)
    if "error" in res:
        print(res["error"], file=sys.stderr)
        return 1
    print(table(res))
    print(json.dumps(res))
    print(f"load average {res['loadavg_start']} -> {res['loadavg_end']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
