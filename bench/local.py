"""The sections of the benchmark (``bench/run.py``) that need no server of
their own: in-process Rust (``rust_inprocess``: criterion and ``step_loop``),
the numpy baseline alone and in gymnasium's vector envs (``numpy_baseline``),
and the subprocess benchmarks (``sac``: bench/sac_bench.py, ``updates``:
bench/update_bench.py, ``render``: bench/render_bench.py), each of which
prints one JSON line.
"""

from __future__ import annotations

import json
import re
import resource
import shutil
import subprocess
import sys
import time

import numpy as np

from common import BATCH_PAIRS, HERE, HOVER, ROOT, SCALING_PAIRS, STEP_LOOP, log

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
    if SCALING_PAIRS.exists():
        out["scaling_pairs"] = scaling_pairs(SCALING_PAIRS, rounds=4 if quick else 12, window_s=0.1 if quick else 0.25)
    if BATCH_PAIRS.exists():
        out["batch_pairs"] = batch_pairs(BATCH_PAIRS, rounds=4 if quick else 12, window_s=0.1 if quick else 0.25)
    return out


def batch_pairs(binary, rounds: int, window_s: float) -> dict:
    """``batch_pairs``: ``Batch::step`` (1 thread, 1,024 worlds) over a lone ``World::step``
    in alternating windows, as ``scaling_pairs`` does for the two-core goal: criterion's
    two figures are taken minutes apart, and the VM's speed drifts between them."""
    log(f"batch_pairs: {rounds} rounds of {window_s} s windows, Batch::step against World::step")
    p = subprocess.run([str(binary), str(rounds), str(window_s)], capture_output=True, text=True, timeout=600)
    if p.returncode != 0:
        return {"error": p.stderr[-2000:]}
    rows = [json.loads(ln) for ln in p.stdout.splitlines() if ln.startswith("{")]
    return rows[0] if rows else {"error": "no output"}


def scaling_pairs(binary, rounds: int, window_s: float) -> dict:
    """``scaling_pairs``: rayon's pool over one thread in alternating windows, by "scenario/n".

    The criterion pair (``batch_step/*_rayon`` and ``*_1thread``) runs one side after the
    other, seconds apart; on a shared VM one core's speed drifts within that time, so the
    two-core goal is judged on these paired windows instead.
    """
    log(f"scaling_pairs: {rounds} rounds of {window_s} s windows per scenario and batch")
    p = subprocess.run([str(binary), str(rounds), str(window_s)], capture_output=True, text=True, timeout=600)
    if p.returncode != 0:
        return {"error": p.stderr[-2000:]}
    rows = [json.loads(ln) for ln in p.stdout.splitlines() if ln.startswith("{")]
    return {f"{r['scenario']}/{r['n']}": r for r in rows}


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
