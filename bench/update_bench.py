"""The trainer's gradient update, timed by phase, per algorithm and thread count.

A training run's budget is counted in gradient steps, so this measures what one
step of :class:`uavsim.rl.algorithms.Learner` costs (the very object the trainer
uses: 400-300 ReLU actor and critics, torchrl's SACLoss / TD3Loss / DDPGLoss,
Adam, soft target updates) on random transitions, split into:

  sample    drawing the batch from the replay buffer,
  forward   the loss module (actor, critics and target critics),
  backward  the gradients (``_step`` less the optimizer steps),
  optimizer the Adam steps,
  target    the soft target update.

    python bench/update_bench.py                      # sac, td3, ddpg x 1 and 2 threads, batch 256
    python bench/update_bench.py --algos sac --threads 1 --batch 128,256 --updates 100

Prints one JSON object (and a table on stderr): per case the median
milliseconds of each phase over ``--updates`` steps after ``--warmup`` steps,
and updates per second. TD3's figure is the mean over its delayed actor steps.
"""

from __future__ import annotations

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "clients" / "python" / "src"))

OBS, ACT = 13, 2


def random_transitions(n: int, device):
    """``n`` transitions shaped as the trainer stores them (next-state keys included)."""
    import torch
    from tensordict import TensorDict

    g = torch.Generator().manual_seed(0)

    def r(*shape):
        return torch.randn(*shape, generator=g, dtype=torch.float32).to(device)

    return TensorDict(
        {
            "observation": r(n, OBS),
            "action": torch.rand(n, ACT, generator=g).to(device),
            ("next", "observation"): r(n, OBS),
            ("next", "reward"): r(n, 1),
            ("next", "done"): torch.zeros(n, 1, dtype=torch.bool, device=device),
            ("next", "terminated"): torch.zeros(n, 1, dtype=torch.bool, device=device),
        },
        batch_size=[n],
    )


class _Timed:
    """Wraps a callable and adds its wall time to ``total``."""

    def __init__(self, fn):
        self.fn, self.total = fn, 0.0

    def __call__(self, *a, **k):
        t = time.perf_counter()
        try:
            return self.fn(*a, **k)
        finally:
            self.total += time.perf_counter() - t


def _sync(device) -> None:
    import torch

    if device.type == "cuda":
        torch.cuda.synchronize()


def time_updates(algo: str, batch: int, updates: int, warmup: int, device) -> dict:
    """Median milliseconds per phase of ``updates`` Learner steps."""
    from uavsim.rl.algorithms import AlgoConfig, Learner

    learner = Learner(algo, AlgoConfig(batch_size=batch, buffer_size=20_000), device=device)
    learner.extend(random_transitions(20_000, device))
    opts = [o for o in (learner.opt_actor, learner.opt_critic, learner.opt_alpha) if o is not None]
    timers = [_Timed(o.step) for o in opts]
    for o, t in zip(opts, timers, strict=True):
        o.step = t
    phases: dict[str, list[float]] = {k: [] for k in ("sample", "forward", "backward", "optimizer", "target")}
    for i in range(warmup + updates):
        before = sum(t.total for t in timers)
        t0 = time.perf_counter()
        sample = learner.buffer.sample()
        _sync(device)
        t1 = time.perf_counter()
        out = learner.loss(sample)
        _sync(device)
        t2 = time.perf_counter()
        learner.num_updates += 1
        learner._step(out)
        _sync(device)
        t3 = time.perf_counter()
        learner.target.step()
        _sync(device)
        t4 = time.perf_counter()
        if i < warmup:
            continue
        opt = sum(t.total for t in timers) - before
        for k, v in (
            ("sample", t1 - t0),
            ("forward", t2 - t1),
            ("backward", t3 - t2 - opt),
            ("optimizer", opt),
            ("target", t4 - t3),
        ):
            phases[k].append(v * 1e3)
    ms = {k: round(statistics.median(v), 3) for k, v in phases.items()}
    total = [sum(p[i] for p in phases.values()) for i in range(updates)]
    return {
        "algo": algo,
        "batch": batch,
        "ms": ms,
        "total_ms_median": round(statistics.median(total), 3),
        "total_ms_mean": round(statistics.fmean(total), 3),
        "updates_per_s": round(1e3 / statistics.fmean(total), 1),
    }


def markdown(res: dict) -> str:
    """The table ``bench/report.py`` puts in latest.md."""
    L = [
        f"device {res['device']}, torch {res['torch']}, load average {res['loadavg']}\n",
        "| algo | batch | threads | sample | forward | backward | optimizer | target | total ms | updates/s |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for c in res["cases"]:
        ms = c["ms"]
        L.append(
            f"| {c['algo']} | {c['batch']} | {c['threads']} | {ms['sample']:.2f} | {ms['forward']:.2f} | "
            f"{ms['backward']:.2f} | {ms['optimizer']:.2f} | {ms['target']:.2f} | {c['total_ms_median']:.2f} | "
            f"{c['updates_per_s']:.1f} |"
        )
    return "\n".join(L)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--algos", default="sac,td3,ddpg")
    p.add_argument("--threads", default="1,2", help="torch intra-op threads, comma-separated")
    p.add_argument("--batch", default="256", help="batch sizes, comma-separated")
    p.add_argument("--updates", type=int, default=60)
    p.add_argument("--warmup", type=int, default=10)
    p.add_argument("--device", default="cpu", help="auto, cpu or cuda")
    args = p.parse_args(argv)
    # torch is imported here, not at the top: bench/report.py imports this module for its table.
    import torch

    from uavsim.rl.algorithms import resolve_device

    device = resolve_device(args.device)
    torch.manual_seed(0)
    cases = []
    for threads in (int(t) for t in args.threads.split(",")):
        torch.set_num_threads(threads)
        for algo in args.algos.split(","):
            for batch in (int(b) for b in args.batch.split(",")):
                r = time_updates(algo, batch, args.updates, args.warmup, device)
                r["threads"] = threads
                cases.append(r)
                ms = r["ms"]
                print(
                    f"{algo:4s} batch {batch:4d} threads {threads}: {r['total_ms_median']:7.2f} ms "
                    f"(sample {ms['sample']:.2f}, forward {ms['forward']:.2f}, backward {ms['backward']:.2f}, "
                    f"optimizer {ms['optimizer']:.2f}, target {ms['target']:.2f}) = {r['updates_per_s']} updates/s",
                    file=sys.stderr,
                )
    out = {
        "device": str(device),
        "torch": torch.__version__,
        "loadavg": [round(x, 2) for x in os.getloadavg()],
        "cases": cases,
    }
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
