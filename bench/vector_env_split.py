"""Where a step of the gymnasium vector env (1,024 worlds) spends its time.

    .venv/bin/python bench/vector_env_split.py                  # native transport, release binaries
    .venv/bin/python bench/vector_env_split.py --transport grpcio
    .venv/bin/python bench/vector_env_split.py --debug --secs 0.3   # a smoke test, figures mean nothing

A step is a chain: the env's Python code (validate and encode the actions,
decode the results, build the infos), then the Step call, inside which the
server decodes, steps on its cores, writes the results and answers. This
script times the call on the client's connection and the whole step, and
reads the CPU time of both processes and the server's own time per Step
(its ``uavsim_step_duration_seconds`` metric: validation to reply, the step
on its cores and the results written to shared memory included), so that
each link shows beside the in-process single-thread ``Batch::step`` of the
same worlds (``batch_sweep``, run before and after the env, the server idle
meanwhile). The call (the step doorbell's round trip when the env rings it,
else the gRPC call) minus the server's time is the transport's: the HTTP/2
round trip and the hand-offs at both ends.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import socket
import sys
import time
import urllib.request

import numpy as np

import common
from common import BATCH_SWEEP, HOVER, ROOT, SERVER_BIN, batch_rate, debug_bins, proc_cpu
from uavsim.testing import ServerProcess


def free_port() -> int:
    """A TCP port free on 127.0.0.1 now (for the server's metrics listener)."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def step_seconds(metrics_url: str) -> tuple[float, float]:
    """Sum and count of the server's ``uavsim_step_duration_seconds``."""
    text = urllib.request.urlopen(metrics_url, timeout=10).read().decode()

    def value(part):
        return float(re.search(rf"^uavsim_step_duration_seconds_{part}\S* (\S+)", text, re.M).group(1))

    return value("sum"), value("count")


def split(address: str, server_pid: int, n: int, secs: float, transport: str, metrics_url: str) -> dict:
    """Per-step wall, call, server and CPU times of the vector env on ``address``."""
    import gymnasium

    os.environ["UAVSIM_TRANSPORT"] = transport
    env = gymnasium.make_vec("uavsim/FlyToPoint-v0", num_envs=n, address=address, seed=1)
    try:
        # The step's call: the doorbell's round trip when the env rings it, else the gRPC call.
        bell = env.unwrapped._agent._doorbell if env.unwrapped._agent.uses_doorbell else None
        target, name = (bell, "step") if bell is not None else (env.unwrapped._shards.clients[0], "_call")
        inner, in_call = getattr(target, name), [0]

        def timed_call(*a, **k):
            t = time.perf_counter_ns()
            try:
                return inner(*a, **k)
            finally:
                in_call[0] += time.perf_counter_ns() - t

        setattr(target, name, timed_call)  # on the instance: only this env's
        env.reset(seed=1)
        acts = np.full((n, 2), HOVER)
        for _ in range(5):
            env.step(acts)
        in_call[0], steps = 0, 0
        m0 = step_seconds(metrics_url)
        s0, c0, t0 = proc_cpu(server_pid), time.process_time(), time.perf_counter()
        while time.perf_counter() - t0 < secs:
            env.step(acts)
            steps += 1
        wall = time.perf_counter() - t0
        server, client_cpu = proc_cpu(server_pid) - s0, time.process_time() - c0
        m1 = step_seconds(metrics_url)
    finally:
        env.close()
    us = 1e6 / steps
    return {
        "transport": transport,
        "path": "doorbell" if bell is not None else "grpc",
        "num_worlds": n,
        "steps": steps,
        "world_steps_per_s": steps * n / wall,
        "wall_us_per_step": wall * us,
        "in_call_us_per_step": in_call[0] / 1e3 / steps,
        "server_us_per_step": (m1[0] - m0[0]) / (m1[1] - m0[1]) * 1e6,
        "transport_us_per_step": in_call[0] / 1e3 / steps - (m1[0] - m0[0]) / (m1[1] - m0[1]) * 1e6,
        "outside_call_us_per_step": (wall - in_call[0] / 1e9) * us,
        "client_cpu_us_per_step": client_cpu * us,
        "server_cpu_us_per_step": server * us,
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--transport", default="native", choices=("native", "grpcio"))
    ap.add_argument("--worlds", type=int, default=1024)
    ap.add_argument("--secs", type=float, default=4.0)
    ap.add_argument("--debug", action="store_true", help="the debug binaries (a smoke test)")
    args = ap.parse_args(argv)
    server_bin = debug_bins()["server_bin"] if args.debug else SERVER_BIN
    sweep = ROOT / "target" / "debug" / "examples" / "batch_sweep" if args.debug else BATCH_SWEEP
    res = {"started": time.strftime("%Y-%m-%d %H:%M:%S"), "loadavg_start": common.loadavg()}
    before = batch_rate(sweep, args.worlds, min(args.secs, 1.0))
    port = free_port()
    server = ServerProcess(server_bin, args=["--log", "warn", "--metrics-listen", f"127.0.0.1:{port}"])
    server.start()
    try:
        url = f"http://127.0.0.1:{port}/metrics"
        res |= split(server.address, server.process.pid, args.worlds, args.secs, args.transport, url)
    finally:
        server.stop()
    after = batch_rate(sweep, args.worlds, min(args.secs, 1.0))
    rate = (before + after) / 2
    res["in_process_1thread_world_steps_per_s"] = rate
    res["in_process_1thread_us_per_step"] = args.worlds / rate * 1e6
    res["fraction_of_in_process"] = res["world_steps_per_s"] / rate
    res["loadavg_end"] = common.loadavg()
    print(
        f"{args.transport} ({res['path']}), {args.worlds} worlds: {res['wall_us_per_step']:.0f} us a step "
        f"({res['fraction_of_in_process']:.2f} of in-process, {res['in_process_1thread_us_per_step']:.0f} us): "
        f"{res['in_call_us_per_step']:.0f} in the Step call (the server {res['server_us_per_step']:.0f} from "
        f"validation to reply, the transport {res['transport_us_per_step']:.0f}), "
        f"{res['outside_call_us_per_step']:.0f} in the env's Python around it; CPU per step: client {res['client_cpu_us_per_step']:.0f}, "
        f"server {res['server_cpu_us_per_step']:.0f} us",
        file=sys.stderr,
    )
    print(json.dumps(res))
    return 0


if __name__ == "__main__":
    sys.exit(main())
