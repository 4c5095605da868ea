"""The remote sections of the benchmark (``bench/run.py``): stepping a release
server from Python (``python_remote``: unary 1 world with p50/p99, unary
batches, StepStream, the client's own overhead, the native transport) and from
Rust (``rust_remote``: ``target/release/examples/loadgen``), and the 1-world
unary latency against a server with one async worker (``worker_threads_1``).

The server's CPU time is read from the pid in ``common.SERVER``.
"""

from __future__ import annotations

import os
import re
import resource
import subprocess
import time

import numpy as np

import common
import placement
import uavsim
from common import BATCH_SWEEP, BATCHES, HOVER, LOADGEN, SERVER_BIN, CpuMeter, batch_rate, log, proc_cpu
from uavsim.testing import ServerProcess

_pct = placement.percentiles


def _timed(step, n: int, secs: float, warmup: int) -> dict:
    """Calls ``step()`` back to back for ``secs`` after ``warmup`` calls: the
    rates, the call latency percentiles and the CPU per call."""
    for _ in range(warmup):
        step()
    lat = []
    pc = time.perf_counter_ns
    t_end = time.perf_counter() + secs
    with CpuMeter() as cm:
        t0 = pc()
        while time.perf_counter() < t_end:
            a = pc()
            step()
            lat.append(pc() - a)
        wall = (pc() - t0) / 1e9
    calls = len(lat)
    return {
        "num_worlds": n,
        "calls": calls,
        "calls_per_s": calls / wall,
        "world_steps_per_s": calls * n / wall,
        **_pct(lat),
        **cm.per(calls, n),
    }


def py_unary(client, n: int, secs: float, doorbell: bool = False) -> dict:
    """Unary steps of one n-world session; with ``doorbell`` through the
    server's step doorbell (a server on this host), else over gRPC."""
    with client.create_session("fly_to_point", num_worlds=n, seed=1, label=f"bench-py-{n}") as sess:
        agent = sess.join("evader")
        if doorbell and not (agent.share_results() and agent.uses_doorbell):
            raise RuntimeError("the server offers no step doorbell to this process")
        agent.reset()
        acts = np.full((n, 2), HOVER)
        out = _timed(lambda: agent.step(acts), n, secs, warmup=20)
        agent.leave()
    return out


def py_stream(client, n: int, depth: int, secs: float) -> dict:
    with client.create_session("fly_to_point", num_worlds=n, seed=2, label=f"bench-pystream-{n}") as sess:
        agent = sess.join("evader")
        agent.reset()
        acts = np.full((n, 2), HOVER)
        with agent.stream() as s:
            for _ in range(20):
                s.step(acts)
            sent = []
            lat = []
            pc = time.perf_counter_ns
            t_end = time.perf_counter() + secs
            t0 = pc()
            while True:
                running = time.perf_counter() < t_end
                while running and len(sent) < depth:
                    sent.append(pc())
                    s.send_step(acts)
                if not sent:
                    break
                s.recv()
                lat.append(pc() - sent.pop(0))
            wall = (pc() - t0) / 1e9
        agent.leave()
    calls = len(lat)
    return {
        "num_worlds": n,
        "depth": depth,
        "calls": calls,
        "calls_per_s": calls / wall,
        "world_steps_per_s": calls * n / wall,
        **_pct(lat),
    }


def py_breakdown(client, secs: float) -> dict:
    """Where a 1-world Python unary step goes, measured interleaved (same load for all):
    the bare grpcio call with a prebuilt request (no validation, no decoding), the same
    with a deadline (the client always sets one), and the client's ``agent.step``;
    plus the client library's encode + decode alone."""
    from uavsim.client import StepResult

    with client.create_session("fly_to_point", num_worlds=1, seed=4, label="bench-py-raw") as sess:
        agent = sess.join("evader")
        agent.reset()
        acts = np.full((1, 2), HOVER)
        req = agent._step_request(acts)
        stub, md = client._stub, client._metadata
        for _ in range(20):
            resp = stub.Step(req, metadata=md)
        lat = {"raw": [], "raw_deadline": [], "client": []}
        pc = time.perf_counter_ns
        t_end = time.perf_counter() + secs
        t0 = pc()
        while time.perf_counter() < t_end:
            a = pc()
            resp = stub.Step(req, metadata=md)
            b = pc()
            stub.Step(req, timeout=30, metadata=md)
            c = pc()
            agent.step(acts)
            d = pc()
            lat["raw"].append(b - a)
            lat["raw_deadline"].append(c - b)
            lat["client"].append(d - c)
        wall = (pc() - t0) / 1e9
        k = 5000
        a = pc()
        for _ in range(k):
            agent._step_request(acts)
        enc = (pc() - a) / k / 1e3
        a = pc()
        for _ in range(k):
            StepResult.from_proto(resp, 1, 13)
        dec = (pc() - a) / k / 1e3
        agent.leave()
    return {
        "interleaved": {k: {"num_worlds": 1, **_pct(v)} for k, v in lat.items()},
        "interleaved_calls": len(lat["raw"]),
        "interleaved_wall_s": wall,
        "client_encode_us": enc,
        "client_decode_us": dec,
    }


def py_vector_env(address: str, n: int, secs: float, transport: str, shards: int = 1, paired=None) -> dict:
    """The gymnasium vector env (``gymnasium.make_vec("uavsim/FlyToPoint-v0")``,
    the path users take) stepped with fixed actions: world-steps/s; with
    ``shards`` > 1 its worlds are split over that many sessions of the server,
    stepped concurrently.

    With ``paired`` (the ``batch_sweep`` binary), the time is cut into rounds
    that alternate a window of the env with a window of the in-process
    single-thread ``Batch::step`` of the same N (the server idle meanwhile), so
    that the ratio of the two sees one machine: a figure taken minutes apart
    differs by tens of percent on a shared VM."""
    import gymnasium

    old = os.environ.get("UAVSIM_TRANSPORT")
    os.environ["UAVSIM_TRANSPORT"] = transport
    try:
        env = gymnasium.make_vec(
            "uavsim/FlyToPoint-v0", num_envs=n, address=[address] * shards if shards > 1 else address, seed=1
        )
    finally:
        if old is None:
            del os.environ["UAVSIM_TRANSPORT"]
        else:
            os.environ["UAVSIM_TRANSPORT"] = old
    try:
        env.reset(seed=1)
        acts = np.full((n, 2), HOVER)
        if paired is None:
            out = _timed(lambda: env.step(acts), n, secs, warmup=10)
        else:
            out = _paired(lambda w: _timed(lambda: env.step(acts), n, w, warmup=3), paired, n, secs)
    finally:
        env.close()
    return {"transport": transport, "shards": shards, **out}


def _paired(remote, binary, n: int, secs: float, rounds: int = 6) -> dict:
    """Alternates ``remote(window)`` with ``binary``'s in-process single-thread
    rate at ``n`` worlds, in ``rounds`` rounds of two windows that split ``secs``
    for the remote side: the remote side's figures over all its windows, and the
    median per-round ratio of the two."""
    window = secs / rounds
    runs, inproc = [], []
    for k in range(rounds):
        sides = ("remote", "inproc") if k % 2 == 0 else ("inproc", "remote")
        for side in sides:
            if side == "remote":
                runs.append(remote(window))
            else:
                inproc.append(batch_rate(binary, n, window))
    ratios = sorted(r["world_steps_per_s"] / b for r, b in zip(runs, inproc))
    calls = sum(r["calls"] for r in runs)
    out = {k: float(np.median([r[k] for r in runs])) for k in runs[0] if isinstance(runs[0][k], float)}
    out |= {"num_worlds": n, "calls": calls, "rounds": rounds, "window_s": window}
    out["inprocess_1thread_median"] = float(np.median(inproc))
    out["paired_ratio_median"] = float(np.median(ratios))
    out["paired_ratio_min"], out["paired_ratio_max"] = ratios[0], ratios[-1]
    return out


def python_remote(address: str, quick: bool) -> dict:
    secs = 1.5 if quick else 4.0
    out: dict = {}
    with uavsim.Client(address) as c:
        log("python unary, 1 world")
        out["unary_1"] = py_unary(c, 1, secs)
        for n in BATCHES:
            log(f"python unary, {n} worlds")
            out[f"unary_{n}"] = py_unary(c, n, secs * 0.75)
        log("python unary breakdown (bare grpcio stub; client encode/decode)")
        br = py_breakdown(c, secs * 0.75)
        out["client_overhead"] = br
        log("python stream")
        out["stream_1_d1"] = py_stream(c, 1, 1, secs * 0.75)
        out["stream_1_d4"] = py_stream(c, 1, 4, secs * 0.75)
        out["stream_1024_d2"] = py_stream(c, 1024, 2, secs * 0.75)
    try:
        native = uavsim.Client(address, transport="native")
    except ImportError as exc:  # the extension is not installed
        out["native_error"] = str(exc)
        return out
    with native:
        log("python unary over the native transport, 1 and 1024 worlds")
        out["native_unary_1"] = py_unary(native, 1, secs)
        out["native_unary_1024"] = py_unary(native, 1024, secs * 0.75)
        log("python stream over the native transport")
        out["native_stream_1_d1"] = py_stream(native, 1, 1, secs * 0.75)
        out["native_stream_1024_d2"] = py_stream(native, 1024, 2, secs * 0.75)
    # Each vector env in rounds paired with in-process windows, when built.
    pair = BATCH_SWEEP if BATCH_SWEEP.exists() else None
    for transport in ("grpcio", "native"):
        log(f"python gymnasium vector env, 1024 worlds, {transport}")
        out[f"vector_env_1024_{transport}"] = py_vector_env(address, 1024, secs * 0.75, transport, paired=pair)
    log("python gymnasium vector env, 1024 worlds in 2 sessions, native")
    out["vector_env_1024_native_2_sessions"] = py_vector_env(
        address, 1024, secs * 0.75, "native", shards=2, paired=pair
    )
    return out


def loadgen(
    address: str,
    worlds: int,
    mode: str,
    secs: float,
    depth: int = 4,
    sessions: int = 1,
    binary=LOADGEN,
    runtime: str = "multi",
) -> dict:
    cmd = [
        str(binary),
        "--address",
        address,
        "--sessions",
        str(sessions),
        "--worlds",
        str(worlds),
        "--duration",
        str(secs),
        "--mode",
        mode,
        "--depth",
        str(depth),
        "--runtime",
        runtime,
    ]
    s0 = proc_cpu(common.SERVER["pid"])
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=secs + 60)
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    server_cpu = proc_cpu(common.SERVER["pid"]) - s0
    client_cpu = (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)
    txt = p.stdout
    r: dict = {"num_worlds": worlds, "mode": mode, "sessions": sessions, "runtime": runtime}
    if mode == "stream":
        r["depth"] = depth
    m = re.search(r"= ([\d.]+) steps/s \(([\d.]+) world-steps/s\), errors: (\d+)", txt)
    if m:
        r.update(calls_per_s=float(m.group(1)), world_steps_per_s=float(m.group(2)), errors=int(m.group(3)))
    m = re.search(r"p50 ([\d.]+)\s+p99 ([\d.]+)\s+p99.9 ([\d.]+).*mean ([\d.]+)", txt)
    if m:
        r.update(
            p50_us=float(m.group(1)) * 1e3,
            p99_us=float(m.group(2)) * 1e3,
            p99_9_us=float(m.group(3)) * 1e3,
            mean_us=float(m.group(4)) * 1e3,
        )
    if "calls_per_s" in r and r["calls_per_s"] > 0:
        calls = r["calls_per_s"] * secs  # setup/teardown CPU is included: an upper bound
        r.update(
            server_cpu_us_per_call=server_cpu / calls * 1e6,
            server_cpu_us_per_world_step=server_cpu / (calls * worlds) * 1e6,
            client_cpu_us_per_call=client_cpu / calls * 1e6,
        )
    if p.returncode != 0 or "calls_per_s" not in r:
        r["error"] = (p.stderr or txt)[-1500:]
    return r


def rust_remote(address: str, quick: bool) -> dict:
    if not LOADGEN.exists():
        return {"error": f"{LOADGEN} missing (cargo build --release -p uavsim-client --examples)"}
    secs = 1.5 if quick else 3.0
    out = {}
    log("rust loadgen unary, 1 world")
    out["unary_1"] = loadgen(address, 1, "unary", secs)
    for n in BATCHES:
        log(f"rust loadgen unary, {n} worlds")
        out[f"unary_{n}"] = loadgen(address, n, "unary", secs)
    log("rust loadgen stream")
    out["stream_1_d1"] = loadgen(address, 1, "stream", secs, depth=1)
    out["stream_1_d4"] = loadgen(address, 1, "stream", secs, depth=4)
    out["stream_1024_d2"] = loadgen(address, 1024, "stream", secs, depth=2)
    return out


def worker_threads_1(quick: bool) -> dict:
    """1-world unary latency against a server with one async worker thread."""
    secs = 1.5 if quick else 3.0
    one = ServerProcess(SERVER_BIN, args=["--log", "warn", "--worker-threads", "1"])
    one.start()
    common.SERVER["pid"] = one.process.pid
    out: dict = {"server_args": "--worker-threads 1"}
    try:
        with uavsim.Client(one.address) as c:
            log("python unary, 1 world, --worker-threads 1")
            out["python_unary_1"] = py_unary(c, 1, secs)
        if LOADGEN.exists():
            log("rust loadgen unary, 1 world, --worker-threads 1")
            out["rust_unary_1"] = loadgen(one.address, 1, "unary", secs)
    finally:
        one.stop()
    return out
