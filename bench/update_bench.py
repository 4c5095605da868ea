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

Beside it, ``sb3-sac`` and ``sb3-td3`` time Stable-Baselines3's own SAC and TD3
``train()`` with the same 400-300 networks and batch (whole steps only: SB3
has no phase hooks), so a user comparing the project's trainer with SB3 sees
what a gradient step costs in each.

    python bench/update_bench.py                      # sac, td3, ddpg x 1 and 2 threads, batch 256
    python bench/update_bench.py --algos sac --threads 1 --batch 128,256 --updates 100
    python bench/update_bench.py --algos sac,sb3-sac,sb3-td3 --threads 1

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


def time_sb3(algo: str, batch: int, updates: int, warmup: int, device) -> dict:
    """Milliseconds per gradient step of Stable-Baselines3's SAC or TD3 (``sb3-sac``, ``sb3-td3``)."""
    import gymnasium as gym
    import numpy as np
    from stable_baselines3 import SAC, TD3
    from stable_baselines3.common.logger import configure

    class Spaces(gym.Env):
        """The uavsim spaces (13 observations, 2 actions in SB3's [-1, 1]); never stepped."""

        observation_space = gym.spaces.Box(-np.inf, np.inf, (OBS,), np.float32)
        action_space = gym.spaces.Box(-1.0, 1.0, (ACT,), np.float32)

    cls = {"sb3-sac": SAC, "sb3-td3": TD3}[algo]
    model = cls(
        "MlpPolicy",
        Spaces(),
        batch_size=batch,
        buffer_size=20_000,
        learning_starts=0,
        policy_kwargs=dict(net_arch=[400, 300]),
        device=device,
        seed=0,
    )
    rng = np.random.default_rng(0)
    rb = model.replay_buffer
    rb.observations[:] = rng.standard_normal(rb.observations.shape, dtype=np.float32)
    rb.next_observations[:] = rng.standard_normal(rb.next_observations.shape, dtype=np.float32)
    rb.actions[:] = rng.uniform(-1.0, 1.0, rb.actions.shape).astype(np.float32)
    rb.rewards[:] = rng.standard_normal(rb.rewards.shape, dtype=np.float32)
    rb.full, rb.pos = True, 0
    model.set_logger(configure(None, []))  # (train() records its losses; here nowhere)
    model.train(gradient_steps=warmup, batch_size=batch)
    _sync(device)
    t = time.perf_counter()
    model.train(gradient_steps=updates, batch_size=batch)
    _sync(device)
    total = (time.perf_counter() - t) * 1e3 / updates
    return {
        "algo": algo,
        "batch": batch,
        "ms": {k: None for k in ("sample", "forward", "backward", "optimizer", "target")},
        "total_ms_median": round(total, 3),
        "total_ms_mean": round(total, 3),
        "updates_per_s": round(1e3 / total, 1),
    }


def markdown(res: dict) -> str:
    """The table ``bench/report.py`` puts in latest.md."""
    L = [
        f"device {res['device']}, torch {res['torch']}, load average {res['loadavg']}\n",
        "| algo | batch | threads | sample | forward | backward | optimizer | target | total ms | updates/s |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for c in res["cases"]:
        ph = " | ".join("-" if v is None else f"{v:.2f}" for v in c["ms"].values())
        L.append(
            f"| {c['algo']} | {c['batch']} | {c['threads']} | {ph} | {c['total_ms_median']:.2f} | "
            f"{c['updates_per_s']:.1f} |"
        )
    return "\n".join(L)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--algos", default="sac,td3,ddpg,sb3-sac,sb3-td3")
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
                timer = time_sb3 if algo.startswith("sb3-") else time_updates
                r = timer(algo, batch, args.updates, args.warmup, device)
                r["threads"] = threads
                cases.append(r)
                phases = ", ".join(f"{k} {v:.2f}" for k, v in r["ms"].items() if v is not None)
                print(
                    f"{algo:7s} batch {batch:4d} threads {threads}: {r['total_ms_median']:7.2f} ms "
                    f"({phases or 'whole steps'}) = {r['updates_per_s']} updates/s",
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
