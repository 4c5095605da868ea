"""uavsim benchmark: the server against what a user would pick instead, in one run.

    .venv/bin/python bench/run.py            # (make bench builds the release binaries first)
    .venv/bin/python bench/run.py --quick    # shorter windows, for a smoke test

Measures, on this machine, in this order:
  1. in-process Rust world-steps/s (criterion ``cargo bench -p uavsim --bench sim``,
     bencher output; plus ``target/release/examples/step_loop``);
  2. remote stepping from Python against a release server started here: unary
     1 world (steps/s, p50/p99), unary batches N = 64, 256, 1024, 4096, and the
     StepStream path (pipelined);
  3. the same from Rust (``target/release/examples/loadgen``);
  4. the numpy baseline (bench/numpy_env.py) alone, in gymnasium's
     SyncVectorEnv and AsyncVectorEnv;
  5. torchrl SAC frames/s with the remote env and with the numpy env (bench/sac_bench.py);
  6. heap allocations per step (heaptrack): in-process World::step and the
     release server's Step RPC;
  7. placement (bench/placement.py): TCP ping-pong and the 1-world unary Step
     from Rust and Python with client and server pinned to one core, then to
     two cores;
  8. the trainer's gradient update by phase, per algorithm, on 1 and 2 threads
     (bench/update_bench.py);
  9. frames/s of the envs' renderer at 640x480 (bench/render_bench.py);
 10. what the web viewer costs stepping: off, unwatched, a stuck browser, a
     reading browser (bench/viewer_cost.py);
 11. 1 to 1,024 concurrent 1-world sessions from 4 loadgen processes (bench/scaling.py);
 12. the 1-world unary Step from Rust and Python against a TCP ping-pong, at
     default placement, with the CPU per call (bench/latency.py);
 13. a light client's latency alone and beside a cost bomb and a greedy tenant
     of 500 StepStreams (bench/fairness.py).
Writes bench/results/latest.json and bench/results/latest.md and prints the table.

This file is the entry point (the sections' ``--skip`` names and ``main``); the
sections live next to it: ``common`` (paths, log, machine, the server's CPU
time), ``remote`` (2, 3 and the one-worker server), ``local`` (1, 4, 5, 8, 9),
``allocations`` (6), ``placement`` (7), and ``report`` (the goals and the
markdown).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import common
import latency
import placement
from allocations import allocations
from common import HERE, SERVER_BIN, loadavg, log, machine
from fairness import fairness
from local import numpy_baseline, render, rust_inprocess, sac, updates
from remote import python_remote, rust_remote, worker_threads_1
from report import GOALS, evaluate, markdown
from scaling import scaling
from uavsim.testing import ServerProcess
from viewer_cost import viewer_cost

#: --skip names and the result keys of the sections they skip.
SECTION_KEYS = {
    "rust": "rust_inprocess",
    "python": "python_remote",
    "loadgen": "rust_remote",
    "numpy": "numpy",
    "sac": "sac",
    "worker1": "worker_threads_1",
    "alloc": "allocations",
    "placement": "placement",
    "updates": "updates",
    "render": "render",
    "viewer": "viewer",
    "scaling": "scaling",
    "latency": "latency",
    "fairness": "fairness",
}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description="uavsim benchmark (see the module docstring)")
    ap.add_argument("--quick", action="store_true", help="short windows (smoke test)")
    ap.add_argument(
        "--skip",
        default="",
        help="comma list of sections to skip: rust,python,loadgen,numpy,sac,worker1,alloc,placement,updates,render,viewer,scaling,latency,fairness",
    )
    ap.add_argument("--out", default=str(HERE / "results"))
    ap.add_argument(
        "--merge",
        action="store_true",
        help="update only the sections that ran in the existing OUT/latest.json (the others keep "
        "their figures and their run's date, listed under 'sections')",
    )
    args = ap.parse_args(argv)
    skip = set(filter(None, args.skip.split(",")))
    if not SERVER_BIN.exists():
        print(
            f"{SERVER_BIN} missing: cargo build --release -p uavsim -p uavsim-server -p uavsim-client --bins --examples",
            file=sys.stderr,
        )
        return 2
    t0 = time.time()
    res: dict = {
        "started": time.strftime("%Y-%m-%d %H:%M:%S"),
        "machine": machine(),
        "loadavg_start": loadavg(),
        "goals_spec": GOALS,
        "quick": args.quick,
    }
    if "rust" not in skip:
        res["rust_inprocess"] = rust_inprocess(args.quick)
    server = ServerProcess(SERVER_BIN, args=["--log", "warn"])
    server.start()
    common.SERVER["pid"] = server.process.pid
    log(f"release server at {server.address}")
    try:
        if "python" not in skip:
            res["python_remote"] = python_remote(server.address, args.quick)
        if "loadgen" not in skip:
            res["rust_remote"] = rust_remote(server.address, args.quick)
        if "numpy" not in skip:
            res["numpy"] = numpy_baseline(args.quick)
        if "sac" not in skip:
            res["sac"] = sac(server.address, args.quick)
    finally:
        server.stop()
    if "worker1" not in skip:
        res["worker_threads_1"] = worker_threads_1(args.quick)
    if "alloc" not in skip:
        res["allocations"] = allocations(args.quick)
    if "placement" not in skip:
        res["placement"] = placement.run(args.quick, log=log)
    if "updates" not in skip:
        res["updates"] = updates(args.quick)
    if "render" not in skip:
        res["render"] = render(args.quick)
    if "viewer" not in skip:
        res["viewer"] = viewer_cost(args.quick)
    if "scaling" not in skip:
        res["scaling"] = scaling(args.quick)
    if "latency" not in skip:
        res["latency"] = latency.run(args.quick, log=log)
    if "fairness" not in skip:
        res["fairness"] = fairness(args.quick)
    res["loadavg_end"] = loadavg()
    res["wall_s"] = time.time() - t0
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    ran = [k for k in SECTION_KEYS.values() if k in res]
    res["sections"] = {k: {"started": res["started"], "loadavg_start": res["loadavg_start"]} for k in ran}
    if args.merge and (out / "latest.json").exists():
        base = json.loads((out / "latest.json").read_text())
        sections = base.get("sections") or {
            k: {"started": base.get("started"), "loadavg_start": base.get("loadavg_start")}
            for k in SECTION_KEYS.values()
            if k in base
        }
        for k in ran:
            base[k] = res[k]
            sections[k] = res["sections"][k]
        base["sections"] = sections
        base["merged"] = res["started"]
        res = base
    res["goals"] = evaluate(res)
    (out / "latest.json").write_text(json.dumps(res, indent=2, default=float))
    md = markdown(res)
    (out / "latest.md").write_text(md)
    print(md)
    return 0


if __name__ == "__main__":
    sys.exit(main())
