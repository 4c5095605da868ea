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
  9. frames/s of the envs' renderer at 640x480 (bench/render_bench.py).
Writes bench/results/latest.json and bench/results/latest.md and prints the table.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import re
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(ROOT / "clients" / "python" / "src"))

import placement  # noqa: E402
import uavsim  # noqa: E402
import update_bench  # noqa: E402
from uavsim.testing import ServerProcess  # noqa: E402

REL = ROOT / "target" / "release"
SERVER_BIN = REL / "uavsim-server"
LOADGEN = REL / "examples" / "loadgen"
STEP_LOOP = REL / "examples" / "step_loop"
BATCHES = [64, 256, 1024, 4096]
HOVER = 0.59

GOALS = {
    "inprocess_steps_per_core": 2_000_000,
    "python_batched_1024_fraction": 0.5,
    "python_unary_p50_us": 150.0,
    "rust_unary_p50_us": 60.0,
    "server_allocs_per_step": 0,
}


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


# ----------------------------------------------------------------------------- 1
BENCHER = re.compile(r"^test (\S+)\s+\.\.\. bench:\s+([\d,]+) ns/iter \(\+/- ([\d,]+)\)")


def rust_inprocess(quick: bool) -> dict:
    out: dict = {"criterion": {}, "step_loop": {}}
    cargo = shutil.which("cargo")
    if cargo:
        log("criterion: cargo bench -p uavsim --bench sim (world_step, batch_step, dt_min)")
        cmd = [cargo, "bench", "-p", "uavsim", "--bench", "sim", "--", "--output-format", "bencher"]
        if quick:
            cmd += ["--measurement-time", "1", "--warm-up-time", "0.3"]
        p = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=900)
        for line in p.stdout.splitlines():
            m = BENCHER.match(line.strip())
            if not m:
                continue
            name, ns, pm = m.group(1), float(m.group(2).replace(",", "")), float(m.group(3).replace(",", ""))
            parts = name.split("/")
            if parts[0] == "batch_step":
                n = int(parts[2])
            elif parts[0] == "dt_min":
                n = 4096
            else:
                n = 1
            out["criterion"][name] = {"ns_per_iter": ns, "plus_minus_ns": pm, "elements": n, "per_s": n * 1e9 / ns}
        if p.returncode != 0:
            out["criterion_error"] = p.stderr[-2000:]
    else:
        out["criterion_error"] = "cargo not found"
    if STEP_LOOP.exists():
        for scen in ["fly_to_point", "evade", "intercept"]:
            n = 500_000 if quick else 2_000_000
            r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
            p = subprocess.run([str(STEP_LOOP), str(n), scen], capture_output=True, text=True, timeout=300)
            r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
            cpu = (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)
            m = re.search(r"= (\d+) steps/s", p.stdout)
            if m:
                out["step_loop"][scen] = float(m.group(1))
                # per CPU-second of the process: what one core does when it is not shared
                out.setdefault("step_loop_per_cpu_s", {})[scen] = n / cpu if cpu > 0 else None
    return out


# ----------------------------------------------------------------------------- 2
SERVER_PID = None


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
        self.s0, self.c0 = proc_cpu(SERVER_PID), time.process_time()
        return self

    def __exit__(self, *exc):
        self.server = proc_cpu(SERVER_PID) - self.s0
        self.client = time.process_time() - self.c0

    def per(self, calls: int, worlds: int) -> dict:
        if not calls:
            return {}
        return {
            "server_cpu_us_per_call": self.server / calls * 1e6,
            "server_cpu_us_per_world_step": self.server / (calls * worlds) * 1e6,
            "client_cpu_us_per_call": self.client / calls * 1e6,
        }


_pct = placement.percentiles


def py_unary(client, n: int, secs: float) -> dict:
    with client.create_session("fly_to_point", num_worlds=n, seed=1, label=f"bench-py-{n}") as sess:
        agent = sess.join("evader")
        agent.reset()
        acts = np.full((n, 2), HOVER)
        for _ in range(20):
            agent.step(acts)
        lat = []
        pc = time.perf_counter_ns
        t_end = time.perf_counter() + secs
        with CpuMeter() as cm:
            t0 = pc()
            while time.perf_counter() < t_end:
                a = pc()
                agent.step(acts)
                lat.append(pc() - a)
            wall = (pc() - t0) / 1e9
        agent.leave()
    calls = len(lat)
    return {
        "num_worlds": n,
        "calls": calls,
        "calls_per_s": calls / wall,
        "world_steps_per_s": calls * n / wall,
        **_pct(lat),
        **cm.per(calls, n),
    }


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
    return out


# ----------------------------------------------------------------------------- 3
def loadgen(address: str, worlds: int, mode: str, secs: float, depth: int = 4, sessions: int = 1) -> dict:
    cmd = [
        str(LOADGEN),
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
    ]
    s0 = proc_cpu(SERVER_PID)
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=secs + 60)
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    server_cpu = proc_cpu(SERVER_PID) - s0
    client_cpu = (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)
    txt = p.stdout
    r: dict = {"num_worlds": worlds, "mode": mode, "sessions": sessions}
    if mode == "stream":
        r["depth"] = depth
    m = re.search(r"= ([\d.]+) steps/s \(([\d.]+) world-steps/s\), errors: (\d+)", txt)
    if m:
        r.update(calls_per_s=float(m.group(1)), world_steps_per_s=float(m.group(2)), errors=int(m.group(3)))
    m = re.search(r"p50 ([\d.]+)\s+p99 ([\d.]+)\s+p99.9 ([\d.]+).*mean ([\d.]+)", txt)
    if m:
        r.update(p50_us=float(m.group(1)) * 1e3, p99_us=float(m.group(2)) * 1e3, mean_us=float(m.group(4)) * 1e3)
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
    global SERVER_PID
    secs = 1.5 if quick else 3.0
    one = ServerProcess(SERVER_BIN, args=["--log", "warn", "--worker-threads", "1"])
    one.start()
    SERVER_PID = one.process.pid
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


# ----------------------------------------------------------------------------- 4
def _numpy_rate(env, n: int, secs: float, vector: bool) -> float:
    rng = np.random.default_rng(0)
    if vector:
        env.reset(seed=0)
        steps = 0
        t_end = time.perf_counter() + secs
        t0 = time.perf_counter()
        while time.perf_counter() < t_end:
            env.step(np.clip(HOVER + 0.02 * rng.standard_normal((n, 2)), 0, 1))
            steps += n
        return steps / (time.perf_counter() - t0)
    env.reset(seed=0)
    steps = 0
    t_end = time.perf_counter() + secs
    t0 = time.perf_counter()
    while time.perf_counter() < t_end:
        _, _, term, trunc, _ = env.step(np.clip(HOVER + 0.02 * rng.standard_normal(2), 0, 1))
        steps += 1
        if term or trunc:
            env.reset()
    return steps / (time.perf_counter() - t0)


def numpy_baseline(quick: bool) -> dict:
    import gymnasium

    from numpy_env import NumpyFlyToPointEnv, make_env

    secs = 1.0 if quick else 3.0
    out: dict = {}
    log("numpy env, single")
    out["single"] = {"world_steps_per_s": _numpy_rate(NumpyFlyToPointEnv(), 1, secs, False)}
    e = NumpyFlyToPointEnv()
    e.reset(seed=0)
    t0 = time.perf_counter()
    for _ in range(2000):
        e._dt_min()
    out["single"]["dt_min_us"] = (time.perf_counter() - t0) / 2000 * 1e6
    for n in [8, 64]:
        log(f"numpy SyncVectorEnv {n}")
        env = gymnasium.vector.SyncVectorEnv([make_env() for _ in range(n)])
        out[f"sync_{n}"] = {"num_envs": n, "world_steps_per_s": _numpy_rate(env, n, secs, True)}
        env.close()
    for n in [2, 8]:
        log(f"numpy AsyncVectorEnv {n}")
        env = gymnasium.vector.AsyncVectorEnv([make_env() for _ in range(n)])
        out[f"async_{n}"] = {"num_envs": n, "world_steps_per_s": _numpy_rate(env, n, secs, True)}
        env.close()
    return out


# ----------------------------------------------------------------------------- 5
def sac(address: str, quick: bool) -> dict:
    out = {}
    frames = 1024 if quick else 2048
    for kind in ["remote", "numpy"]:
        log(f"SAC {kind}: {frames} frames")
        cmd = [
            sys.executable,
            str(HERE / "sac_bench.py"),
            "--env",
            kind,
            "--frames",
            str(frames),
            "--init-random",
            str(frames // 4),
            "--utd",
            "0.0625",
            "--num-envs",
            "8",
        ]
        if kind == "remote":
            cmd += ["--address", address]
        p = subprocess.run(cmd, capture_output=True, text=True, timeout=600, cwd=ROOT)
        line = [ln for ln in p.stdout.splitlines() if ln.startswith("{")]
        out[kind] = json.loads(line[-1]) if line else {"error": p.stderr[-1500:]}
    return out


def updates(quick: bool) -> dict:
    n = "15" if quick else "60"
    log(f"gradient updates: {n} per case")
    cmd = [sys.executable, str(HERE / "update_bench.py"), "--updates", n]
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=1200, cwd=ROOT)
    line = [ln for ln in p.stdout.splitlines() if ln.startswith("{")]
    return json.loads(line[-1]) if line else {"error": p.stderr[-1500:]}


def render(quick: bool) -> dict:
    log("render: 640x480 frames")
    cmd = [sys.executable, str(HERE / "render_bench.py"), "--frames", "100" if quick else "300"]
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=600, cwd=ROOT)
    line = [ln for ln in p.stdout.splitlines() if ln.startswith("{")]
    return json.loads(line[-1]) if line else {"error": p.stderr[-1500:]}


# ----------------------------------------------------------------------------- 6
def _heaptrack_count(path: Path, stack_file: Path) -> dict:
    """Total allocation calls, and those whose backtrace passes through uavsim (sim) code."""
    p = subprocess.run(
        [
            "heaptrack_print",
            "-f",
            str(path),
            "--print-flamegraph",
            str(stack_file),
            "--flamegraph-cost-type",
            "allocations",
            "-p",
            "0",
            "-a",
            "0",
            "-T",
            "0",
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    m = re.search(r"calls to allocation functions: (\d+)", p.stdout)
    total = int(m.group(1)) if m else None
    sim = server = 0
    # heaptrack names frames "function (file.rs)": classify a stack by the files it passes through.
    # Match the sim crate by module path: a bare file name would also match
    # tonic's own interceptor.rs.
    sim_re = re.compile(
        r"(?<![\w])uavsim::(batch|world|bezier|dynamics|observation|poly|atmosphere|pilot|interceptor)::"
    )
    # The server crate likewise, by module path (the request path's modules).
    srv_re = re.compile(r"(?<![\w])uavsim_server::(edge|reply|session|registry|service|stream)::")
    try:
        for line in stack_file.read_text(errors="replace").splitlines():
            stack, _, cnt = line.rpartition(" ")
            c = int(cnt)
            if sim_re.search(stack):
                sim += c
            elif srv_re.search(stack):
                server += c
    except (OSError, ValueError):
        pass
    return {"total": total, "in_sim": sim, "in_server_code": server}


def _children(pid: int) -> list:
    out = []
    for t in Path(f"/proc/{pid}/task").glob("*"):
        try:
            out += [int(x) for x in (t / "children").read_text().split()]
        except OSError:
            pass
    return out


def _server_run(tmp: Path, tag: str, n: int, steps: int) -> dict:
    """Run the release server under heaptrack, make `steps` Step calls of n worlds, stop it."""
    from uavsim.testing import free_port

    out_base = tmp / f"srv-{tag}-{steps}"
    port = free_port()
    addr = f"127.0.0.1:{port}"
    sh = subprocess.Popen(
        ["heaptrack", "-o", str(out_base), str(SERVER_BIN), "--listen", addr, "--log", "warn"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        stdin=subprocess.DEVNULL,
    )
    server_pid = None
    try:
        deadline = time.time() + 60
        while True:
            try:
                with uavsim.Client(addr, connect_timeout=1.0) as c:
                    c.server_info()
                break
            except Exception:  # noqa: BLE001 - not up yet
                if time.time() > deadline or sh.poll() is not None:
                    return {"error": "server under heaptrack did not start"}
                time.sleep(0.2)
        with uavsim.Client(addr) as c, c.create_session("fly_to_point", num_worlds=n, seed=3) as s:
            a = s.join("evader")
            a.reset()
            acts = np.full((n, 2), HOVER)
            for _ in range(steps):
                a.step(acts)
            a.leave()
    finally:
        # heaptrack is a shell script: signal the server itself (its child), then let heaptrack finish writing
        for pid in _children(sh.pid):
            try:
                if Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0")[0].endswith(b"uavsim-server"):
                    server_pid = pid
                    os.kill(pid, 15)
            except OSError:
                pass
        try:
            sh.wait(timeout=60)
        except subprocess.TimeoutExpired:
            if server_pid:
                os.kill(server_pid, 9)
            sh.kill()
            sh.wait()
    files = [f for f in sorted(tmp.glob(f"srv-{tag}-{steps}*")) if f.suffix in (".zst", ".gz")]
    if not files:
        return {"error": "no heaptrack file"}
    return _heaptrack_count(files[-1], tmp / f"stacks-{tag}-{steps}.txt")


def allocations(quick: bool) -> dict:
    if not shutil.which("heaptrack") or not shutil.which("heaptrack_print"):
        return {"error": "heaptrack not installed (apt-get install heaptrack): not measured"}
    out: dict = {
        "method": "heaptrack; allocations/step = (count(run of k2 steps) - count(run of k1 steps)) / (k2 - k1)"
    }
    with tempfile.TemporaryDirectory() as td:
        tmp = Path(td)
        if STEP_LOOP.exists():
            log("heaptrack: in-process World::step (step_loop)")
            counts = {}
            for k in (20_000, 120_000):
                base = tmp / f"sl-{k}"
                subprocess.run(["heaptrack", "-o", str(base), str(STEP_LOOP), str(k)], capture_output=True, timeout=300)
                f = [x for x in tmp.glob(f"sl-{k}*") if x.suffix in (".zst", ".gz")]
                counts[k] = _heaptrack_count(f[0], tmp / f"sl-stacks-{k}.txt") if f else {"total": None}
            t1, t2 = counts[20_000]["total"], counts[120_000]["total"]
            out["world_step_in_process"] = {
                "allocs_per_step": (t2 - t1) / 100_000 if None not in (t1, t2) else None,
                "runs": {str(k): v for k, v in counts.items()},
            }
        for tag, n, k1, k2 in [("unary1", 1, 500, 2500), ("unary1024", 1024, 100, 500)]:
            if quick:
                k1, k2 = k1 // 5, k2 // 5
            log(f"heaptrack: release server, Step RPC, {n} worlds ({k1} and {k2} steps)")
            r1 = _server_run(tmp, tag, n, k1)
            r2 = _server_run(tmp, tag, n, k2)
            entry = {"num_worlds": n, "runs": {str(k1): r1, str(k2): r2}}
            if r1.get("total") is not None and r2.get("total") is not None:
                d = k2 - k1
                entry["allocs_per_step"] = (r2["total"] - r1["total"]) / d
                entry["allocs_per_step_in_sim"] = (r2["in_sim"] - r1["in_sim"]) / d
                entry["allocs_per_step_in_server_code"] = (r2["in_server_code"] - r1["in_server_code"]) / d
            out[f"server_{tag}"] = entry
    return out


# ----------------------------------------------------------------------------- report
def fmt(x, unit=""):
    if x is None:
        return "-"
    if isinstance(x, float) and x >= 1000:
        return f"{x:,.0f}{unit}"
    if isinstance(x, float):
        return f"{x:.3g}{unit}"
    return f"{x}{unit}"


def evaluate(res: dict) -> list:
    goals = []
    crit = res.get("rust_inprocess", {}).get("criterion", {})
    single = {
        int(k.rsplit("/", 1)[1]): v["per_s"]
        for k, v in crit.items()
        if k.startswith("batch_step/fly_to_point_1thread/")
    }
    ws = crit.get("world_step/fly_to_point", {}).get("per_s")
    ref = single.get(1024) or ws or res.get("rust_inprocess", {}).get("step_loop", {}).get("fly_to_point")
    best = max([*single.values(), ws or 0]) if (single or ws) else ref
    cpu = res.get("rust_inprocess", {}).get("step_loop_per_cpu_s", {}).get("fly_to_point")
    val = cpu or best
    goals.append(
        {
            "goal": "in-process world-steps/s per core >= 2,000,000",
            "value": val,
            "detail": (
                f"step_loop fly_to_point steps per CPU-second of the process (load-independent); "
                f"best wall-clock criterion single-thread figure {fmt(best)}"
            ),
            "met": bool(val and val >= GOALS["inprocess_steps_per_core"]),
        }
    )
    py = res.get("python_remote", {})
    b = py.get("unary_1024", {}).get("world_steps_per_s")
    bs = py.get("stream_1024_d2", {}).get("world_steps_per_s")
    bn = py.get("native_unary_1024", {}).get("world_steps_per_s")
    bns = py.get("native_stream_1024_d2", {}).get("world_steps_per_s")
    frac = b / ref if (b and ref) else None
    frac_s = bs / ref if (bs and ref) else None
    goals.append(
        {
            "goal": "Python batched N=1024 >= 50% of in-process single-core rate",
            "value": frac,
            "detail": (
                f"unary Step: {fmt(b)} / {fmt(ref)} world-steps/s (in-process: batch_step 1thread N=1024); "
                f"StepStream with two 1024-world requests in flight: {fmt(bs)}, i.e. {fmt(frac_s)} "
                f"({'meets' if frac_s and frac_s >= GOALS['python_batched_1024_fraction'] else 'misses'} it); "
                f"over the native transport: unary {fmt(bn)}, i.e. {fmt(bn / ref if (bn and ref) else None)}, "
                f"StepStream depth 2 {fmt(bns)}, i.e. {fmt(bns / ref if (bns and ref) else None)}"
            ),
            "met": bool(frac and frac >= GOALS["python_batched_1024_fraction"]),
        }
    )
    p50 = py.get("unary_1", {}).get("p50_us")
    np50 = py.get("native_unary_1", {}).get("p50_us")
    goals.append(
        {
            "goal": "Python unary step p50 <= 150 us",
            "value": p50,
            "detail": f"1 world, unary Step over grpcio; over the native transport: {fmt(np50)} us",
            "met": bool(p50 and p50 <= GOALS["python_unary_p50_us"]),
        }
    )
    rp50 = res.get("rust_remote", {}).get("unary_1", {}).get("p50_us")
    goals.append(
        {
            "goal": "Rust unary step p50 <= 60 us",
            "value": rp50,
            "detail": "loadgen, 1 session x 1 world, unary",
            "met": bool(rp50 is not None and rp50 <= GOALS["rust_unary_p50_us"]),
        }
    )
    pl = res.get("placement", {})
    floor = pl.get("two_cores", {}).get("tcp_pingpong", {}).get("p50_us")
    for lang, key, col in (
        ("Python", "python_unary_p50_us", "python"),
        ("Python (native transport)", "python_unary_p50_us", "python_native"),
        ("Rust", "rust_unary_p50_us", "rust"),
    ):
        one = pl.get("same_core", {}).get(col, {}).get("p50_us")
        two = pl.get("two_cores", {}).get(col, {}).get("p50_us")
        goals.append(
            {
                "goal": f"{lang} unary step p50 <= {GOALS[key]:.0f} us, client and server pinned to one core",
                "value": one,
                "detail": (
                    f"server --worker-threads 1; pinned to two cores instead: {fmt(two)} us; a bare "
                    f"150-byte TCP ping-pong between two cores already takes {fmt(floor)} us p50, on one "
                    f"core {fmt(pl.get('same_core', {}).get('tcp_pingpong', {}).get('p50_us'))} us"
                    if one is not None
                    else pl.get("error", "not measured")
                ),
                "met": bool(one is not None and one <= GOALS[key]) if one is not None else None,
            }
        )
    al = res.get("allocations", {})
    srv = al.get("server_unary1", {}).get("allocs_per_step")
    sim = al.get("server_unary1", {}).get("allocs_per_step_in_sim")
    goals.append(
        {
            "goal": "no heap allocation per step on the server's hot path",
            "value": srv,
            "detail": (
                f"server allocs/Step RPC (1 world): {fmt(srv)} in all, {fmt(sim)} inside sim code, "
                f"{fmt(al.get('server_unary1', {}).get('allocs_per_step_in_server_code'))} in server/src code "
                f"(the future box of tonic's async_trait service method), the rest in tonic/hyper/h2; "
                f"in-process World::step: {fmt(al.get('world_step_in_process', {}).get('allocs_per_step'))}"
                if srv is not None
                else al.get("error", "not measured")
            ),
            "met": (srv == 0) if srv is not None else None,
        }
    )
    return goals


def markdown(res: dict) -> str:
    L = []
    m = res["machine"]
    L.append(f"# uavsim bench ({res['started']})\n")
    L.append(
        f"{m['cpu']}, {m['cores']} cores, git {m['git']}; load average at start {res['loadavg_start']}, "
        f"end {res['loadavg_end']} (cores shared with other work: expect noise). Total {res['wall_s']:.0f} s.\n"
    )
    if res.get("merged"):
        L.append(
            "Sections rerun with `--merge` keep their own dates: "
            + ", ".join(f"{k} {v.get('started')} (load {v.get('loadavg_start')})" for k, v in res["sections"].items())
            + ".\n"
        )
    L.append("## World-steps per second\n")
    L.append(
        "| path | N worlds | world-steps/s | calls/s | p50 us | p99 us | server CPU us/world-step | client CPU us/call |"
    )
    L.append("|---|---:|---:|---:|---:|---:|---:|---:|")
    crit = res.get("rust_inprocess", {}).get("criterion", {})
    for k, v in crit.items():
        if k.startswith("dt_min"):
            continue
        n = v["elements"]
        L.append(
            f"| Rust in-process criterion {k} | {n} | {fmt(v['per_s'])} | {fmt(1e9 / v['ns_per_iter'])} | "
            f"{fmt(v['ns_per_iter'] / 1e3)} | - | - | - |"
        )
    for k, v in res.get("rust_inprocess", {}).get("step_loop", {}).items():
        L.append(f"| Rust in-process step_loop {k} | 1 | {fmt(v)} | {fmt(v)} | - | - | - | - |")
    for k, v in res.get("rust_inprocess", {}).get("step_loop_per_cpu_s", {}).items():
        L.append(
            f"| Rust in-process step_loop {k}, per CPU-second | 1 | {fmt(v)} | {fmt(v)} | - | - | {fmt(1e6 / v if v else None)} | - |"
        )
    for title, key in [("Python remote", "python_remote"), ("Rust remote (loadgen)", "rust_remote")]:
        for k, v in res.get(key, {}).items():
            if not isinstance(v, dict) or "world_steps_per_s" not in v:
                continue
            mode = k.replace("_", " ")
            L.append(
                f"| {title} {mode} | {v.get('num_worlds')} | {fmt(v.get('world_steps_per_s'))} | "
                f"{fmt(v.get('calls_per_s'))} | {fmt(v.get('p50_us'))} | {fmt(v.get('p99_us'))} | "
                f"{fmt(v.get('server_cpu_us_per_world_step'))} | {fmt(v.get('client_cpu_us_per_call'))} |"
            )
    for k, v in res.get("numpy", {}).items():
        n = v.get("num_envs", 1)
        L.append(
            f"| numpy gymnasium env {k.replace('_', ' ')} | {n} | {fmt(v['world_steps_per_s'])} | "
            f"{fmt(v['world_steps_per_s'] / n)} | - | - | - | - |"
        )
    co = res.get("python_remote", {}).get("client_overhead")
    if co:
        L.append("")
        il = co["interleaved"]
        L.append(
            f"Python 1-world unary step, interleaved p50: bare grpcio stub call {il['raw']['p50_us']:.0f} us, "
            f"with a deadline {il['raw_deadline']['p50_us']:.0f} us, uavsim agent.step {il['client']['p50_us']:.0f} us; "
            f"client library alone: encode+validate {co['client_encode_us']:.1f} us, decode {co['client_decode_us']:.1f} us."
        )
    dt = crit.get("dt_min/random_arena_states_2d")
    L.append("")
    if dt:
        L.append(
            f"dt_min alone (Rust, random arena states): {dt['ns_per_iter'] / 4096:.0f} ns per evaluation; "
            f"numpy-env port: {res.get('numpy', {}).get('single', {}).get('dt_min_us', float('nan')):.1f} us.\n"
        )
    L.append("## torchrl SAC (400-300, batch 256, 8 worlds, 1 torch thread)\n")
    L.append("| env | frames | updates | frames/s (whole loop) | collection frames/s | collect s | update s |")
    L.append("|---|---:|---:|---:|---:|---:|---:|")
    for k, v in res.get("sac", {}).items():
        if "error" in v:
            L.append(f"| {k} | error | | | | | |")
            continue
        L.append(
            f"| {k} | {v['frames']} | {v['updates']} | {fmt(v['frames_per_s'])} | {fmt(v['collect_frames_per_s'])} | "
            f"{v['collect_s']:.1f} | {v['update_s']:.1f} |"
        )
    rd = res.get("render")
    if rd:
        L.append("\n## Rendering (`bench/render_bench.py`, 640x480, goal 200 frames/s)\n")
        L.append(
            rd["error"]
            if "error" in rd
            else f"{rd['frames_per_s']} frames/s with a {rd['trail']}-step trail "
            f"(Bezier curve drawn: {rd['bezier_drawn']}; load {rd['loadavg']})"
        )
    up = res.get("updates")
    if up:
        L.append("\n## Gradient updates (`bench/update_bench.py`, ms per update, medians)\n")
        L.append(up["error"] if "error" in up else update_bench.markdown(up))
    w1 = res.get("worker_threads_1", {})
    if w1:
        L.append("\n## One async worker (`--worker-threads 1`), 1-world unary Step\n")
        for k, label in (("python_unary_1", "Python"), ("rust_unary_1", "Rust loadgen")):
            v = w1.get(k, {})
            L.append(
                f"- {label}: p50 {fmt(v.get('p50_us'))} us, p99 {fmt(v.get('p99_us'))} us, "
                f"{fmt(v.get('calls_per_s'))} calls/s"
            )
    pl = res.get("placement")
    if pl:
        L.append("\n## Placement: client and server on one core or on two (`bench/placement.py`)\n")
        L.append(placement.markdown(pl))
    L.append("\n## Heap allocations per step (heaptrack)\n")
    al = res.get("allocations", {})
    if "error" in al:
        L.append(al["error"])
    else:
        L.append(f"- in-process World::step: {fmt(al.get('world_step_in_process', {}).get('allocs_per_step'))}")
        for k in ("server_unary1", "server_unary1024"):
            v = al.get(k, {})
            L.append(
                f"- release server, Step RPC of {v.get('num_worlds')} worlds: {fmt(v.get('allocs_per_step'))} "
                f"allocations per call ({fmt(v.get('allocs_per_step_in_sim'))} with sim code on the stack, "
                f"{fmt(v.get('allocs_per_step_in_server_code'))} in server/src code (edge, reply, session, registry, service, stream), the rest in tonic/hyper/h2)"
            )
    L.append("\n## Goals\n")
    L.append("| goal | value | met | detail |")
    L.append("|---|---:|---|---|")
    for g in res["goals"]:
        met = {True: "met", False: "NOT met", None: "not measured"}[g["met"]]
        L.append(f"| {g['goal']} | {fmt(g['value'])} | {met} | {g['detail']} |")
    return "\n".join(L) + "\n"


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
}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description="uavsim benchmark (see the module docstring)")
    ap.add_argument("--quick", action="store_true", help="short windows (smoke test)")
    ap.add_argument(
        "--skip",
        default="",
        help="comma list of sections to skip: rust,python,loadgen,numpy,sac,worker1,alloc,placement,updates,render",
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
            f"{SERVER_BIN} missing: cargo build --release -p uavsim-server -p uavsim-client --bins --examples",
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
    global SERVER_PID
    SERVER_PID = server.process.pid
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
