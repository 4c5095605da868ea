"""The ``alloc`` section of the benchmark (``bench/run.py``): heap allocations
per step, counted by heaptrack, of the in-process ``World::step``
(``step_loop``) and of the release server's Step RPC (1 and 1024 worlds), and
the server's allocations per Step RPC by owner, from perf.

heaptrack: per step = the difference of two runs of k1 and k2 steps over
k2 - k1 (without heaptrack it says "not measured"). Its frames are mostly
DWARF names without crate paths, so the owners come from perf instead: uprobes on libc's allocation functions,
recorded with DWARF call graphs while a warm session takes a known number of
steps, and each allocation charged to the crate of the nearest physical frame
that is not the allocator, ``std``, ``alloc``, ``core`` or a container crate
(``Vec::with_capacity`` called from h2 is h2's).
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np

import common  # noqa: F401  (first: it puts clients/python/src on sys.path)
import uavsim
from common import HOVER, SERVER_BIN, STEP_LOOP, log


def _heaptrack_count(path: Path) -> dict:
    """Total allocation calls of a heaptrack recording (its frames carry no crate
    paths, so the owners come from perf: see ``perf_owners``)."""
    p = subprocess.run(
        ["heaptrack_print", "-f", str(path), "-p", "0", "-a", "0", "-T", "0"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    m = re.search(r"calls to allocation functions: (\d+)", p.stdout)
    return {"total": int(m.group(1)) if m else None}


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
    return _heaptrack_count(files[-1])


#: Crates an allocation is not charged to: the allocator's own, the standard
#: library's and generic containers (the caller owns what they allocate).
NOT_OWNERS = {"alloc", "core", "std", "hashbrown", "bytes", "__rustc", "smallvec", "indexmap", "slab"}
ALLOC_FUNCTIONS = ("malloc", "calloc", "realloc", "posix_memalign")


def _libc_path() -> str | None:
    for line in Path("/proc/self/maps").read_text().splitlines():
        path = line.split()[-1]
        if re.search(r"/libc\.so\.6$", path) or re.search(r"/libc-[\d.]+\.so$", path):
            return path
    return None


#: A service method of tonic's generated ``#[async_trait]`` trait itself, not
#: its body (``{{closure}}``): all it does is box the body's future, as the
#: trait's ``Pin<Box<dyn Future>>`` return type demands.
ASYNC_TRAIT_BOX = re.compile(r" as uavsim_proto::[\w:]+::(Simulator|Health)>::\w+$")


def _owner(frames: list) -> str:
    """The crate an allocation's call chain (leaf first) is charged to."""
    text = "\n".join(frames)
    if "chores::every" in text:
        return "uavsim_server (periodic chores)"
    for f in frames:
        m = re.match(r"\s*[0-9a-f]+ (.*) \((.*)\)$", f)
        if not m or f.endswith("(inlined)") or "libc" in m.group(2):
            continue
        sym = m.group(1).lstrip("<&*").removeprefix("dyn ").removeprefix("mut ")
        if ASYNC_TRAIT_BOX.search(sym):
            return "async_trait (tonic's service trait)"
        c = re.match(r"([A-Za-z_][A-Za-z0-9_]*)::", sym)
        if c and c.group(1) not in NOT_OWNERS:
            return c.group(1)
    return "unknown"


def perf_owners(n: int, steps: int, tmp: Path) -> dict:
    """Allocation calls of the release server per Step RPC of n worlds, by owner
    (see the module docstring)."""
    libc = _libc_path()
    if not shutil.which("perf") or not libc:
        return {"error": "perf (or libc) not found: not measured"}
    for fn in ALLOC_FUNCTIONS:  # an existing probe is fine
        subprocess.run(["perf", "probe", "-q", "-x", libc, "--add", fn], capture_output=True, timeout=60)
    events = ",".join(f"probe_libc:{fn}" for fn in ALLOC_FUNCTIONS)
    data = tmp / f"perf-alloc-{n}.data"
    from uavsim.testing import ServerProcess

    server = ServerProcess(SERVER_BIN, args=["--log", "warn"]).start()
    try:
        with uavsim.Client(server.address) as c, c.create_session("fly_to_point", num_worlds=n, seed=3) as s:
            a = s.join("evader")
            a.reset()
            acts = np.full((n, 2), HOVER)
            for _ in range(200):
                a.step(acts)
            pid = str(server.process.pid)
            # perf stat counts every call exactly; perf record's call graphs
            # (which can lose samples when its buffer fills) give the shares.
            stat = subprocess.Popen(
                ["perf", "stat", "-x", ",", "-e", events, "-p", pid],
                stdout=subprocess.DEVNULL,
                stderr=subprocess.PIPE,
                text=True,
            )
            rec = subprocess.Popen(
                ["perf", "record", "-q", "-m", "4096", "-e", events, "--call-graph", "dwarf,16384"]
                + ["-p", pid, "-o", str(data)],
                stdout=subprocess.DEVNULL,
                stderr=subprocess.PIPE,
            )
            time.sleep(1.5)  # perf attaches
            for _ in range(steps):
                a.step(acts)
            time.sleep(0.3)
            rec.send_signal(2)
            stat.send_signal(2)
            _, err = rec.communicate(timeout=120)
            _, stat_err = stat.communicate(timeout=60)
    finally:
        server.stop()
    counted = 0
    for line in stat_err.splitlines():  # "<count>,,probe_libc:malloc,..."
        f = line.split(",")
        if len(f) > 2 and f[2].startswith("probe_libc:") and f[0].isdigit():
            counted += int(f[0])
    p = subprocess.run(
        ["perf", "script", "-i", str(data), "-F", "event,ip,sym,dso"], capture_output=True, text=True, timeout=600
    )
    if p.returncode != 0 or "probe_libc" not in p.stdout:
        return {"error": f"perf record/script failed: {(err or b'').decode()[-300:]} {p.stderr[-300:]}"}
    owners: dict = {}
    for block in p.stdout.split("\n\n"):
        lines = [ln for ln in block.splitlines() if ln.strip()]
        if not lines or "probe_libc" not in lines[0]:
            continue
        o = _owner(lines[1:])
        owners[o] = owners.get(o, 0) + 1
    periodic = owners.pop("uavsim_server (periodic chores)", 0)
    sampled = sum(owners.values())
    if not sampled or not counted:
        return {"error": f"no allocation counted ({counted}) or sampled ({sampled})"}
    # The chores' share comes off the exact count too.
    per_step = counted * sampled / (sampled + periodic) / steps
    return {
        "method": "perf stat counts of uprobes on " + ", ".join(ALLOC_FUNCTIONS) + "; shares from perf record's "
        "DWARF call graphs, owner = crate of the nearest physical frame outside " + ", ".join(sorted(NOT_OWNERS)),
        "num_worlds": n,
        "steps": steps,
        "allocs_per_step": per_step,
        "by_owner_per_step": {k: per_step * v / sampled for k, v in sorted(owners.items(), key=lambda kv: -kv[1])},
        "sampled_chains": sampled,
        "counted": counted,
        "periodic_chores_sampled": periodic,
    }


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
                counts[k] = _heaptrack_count(f[0]) if f else {"total": None}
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
            out[f"server_{tag}"] = entry
        for n, steps in ((1, 100 if quick else 500), (1024, 20 if quick else 100)):
            log(f"perf: the server's allocations by owner, Step RPC of {n} worlds")
            out[f"owners_{n}"] = perf_owners(n, steps, tmp)
    return out
