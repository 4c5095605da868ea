"""torchrl SAC training throughput (frames/s) on the remote env and on the numpy env.

The same SAC for both: 400-300 ReLU actor and twin critics (torchrl ``SACLoss``,
tanh-normal policy into [0, 1]^2), ``SyncDataCollector`` over N worlds, a
replay buffer, batch 256, ``--utd`` gradient steps per collected frame, the
first ``--init-random`` frames random. Raw observations for both envs (the
figure is throughput, not learning). torch, OpenMP and OpenBLAS run with 1 thread.

    python bench/sac_bench.py --env remote --address 127.0.0.1:50051
    python bench/sac_bench.py --env numpy

Prints one JSON line: frames, wall seconds, frames/s, and the seconds spent in
collection (env + policy) and in gradient updates.
"""

from __future__ import annotations

import os

# One thread everywhere, set before numpy/torch load: an idle OpenBLAS/OpenMP pool
# spinning on a 2-core machine made the gradient updates 3-8x slower in the numpy run.
for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import argparse
import json
import sys
import time
from pathlib import Path

import torch
from tensordict import TensorDict
from tensordict.nn import NormalParamExtractor, TensorDictModule
from torch import nn

try:  # torchrl < 0.15
    from torchrl.collectors import SyncDataCollector
except ImportError:  # torchrl 0.15 calls the single-process collector Collector
    from torchrl.collectors import Collector as SyncDataCollector
from torchrl.data import Bounded, LazyTensorStorage, TensorDictReplayBuffer
from torchrl.modules import MLP, ProbabilisticActor, TanhNormal, ValueOperator
from torchrl.objectives import SACLoss, SoftUpdate

HIDDEN = [400, 300]


def make_env(kind: str, n: int, address: str | None, seed: int):
    if kind == "remote":
        from uavsim.torchrl import UavEnv

        return UavEnv(address, "fly_to_point", num_envs=n, seed=seed)
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from torchrl.envs import DoubleToFloat, GymWrapper, SerialEnv, TransformedEnv

    from numpy_env import NumpyFlyToPointEnv

    def one():
        return TransformedEnv(GymWrapper(NumpyFlyToPointEnv()), DoubleToFloat())

    env = SerialEnv(n, one) if n > 1 else one()
    env.set_seed(seed)
    return env


def build(obs_dim=13, act_dim=2):
    spec = Bounded(low=0.0, high=1.0, shape=(act_dim,), dtype=torch.float32)
    net = nn.Sequential(
        MLP(in_features=obs_dim, out_features=2 * act_dim, num_cells=HIDDEN, activation_class=nn.ReLU),
        NormalParamExtractor(scale_mapping="biased_softplus_1.0", scale_lb=1e-4),
    )
    actor = ProbabilisticActor(
        TensorDictModule(net, in_keys=["observation"], out_keys=["loc", "scale"]),
        in_keys=["loc", "scale"],
        out_keys=["action"],
        spec=spec,
        distribution_class=TanhNormal,
        distribution_kwargs={"low": spec.space.low, "high": spec.space.high},
        return_log_prob=False,
    )
    qnet = MLP(in_features=obs_dim + act_dim, out_features=1, num_cells=HIDDEN, activation_class=nn.ReLU)
    critic = ValueOperator(qnet, in_keys=["observation", "action"], out_keys=["state_action_value"])
    dummy = TensorDict({"observation": torch.zeros(4, obs_dim)}, batch_size=[4])
    with torch.no_grad():
        actor(dummy)
        critic(dummy)
    loss = SACLoss(actor, critic, num_qvalue_nets=2, loss_function="l2", action_spec=spec, delay_qvalue=True)
    loss.make_value_estimator(gamma=0.99)
    return actor, loss


def run(args) -> dict:
    torch.set_num_threads(1)
    torch.manual_seed(args.seed)
    env = make_env(args.env, args.num_envs, args.address, args.seed)
    actor, loss = build()
    target = SoftUpdate(loss, tau=0.005)
    opt = torch.optim.Adam(loss.parameters(), lr=3e-4)
    buf = TensorDictReplayBuffer(storage=LazyTensorStorage(args.frames + 1024), batch_size=256)
    collector = SyncDataCollector(
        env,
        actor,
        frames_per_batch=args.frames_per_batch,
        total_frames=args.frames,
        init_random_frames=args.init_random,
    )
    t_collect = t_update = 0.0
    frames = updates = 0
    t0 = time.perf_counter()
    t_mark = t0
    for batch in collector:
        t1 = time.perf_counter()
        t_collect += t1 - t_mark
        buf.extend(batch.reshape(-1))
        frames += batch.numel()
        if frames >= args.init_random:
            for _ in range(max(1, int(batch.numel() * args.utd))):
                out = loss(buf.sample())
                total = out["loss_actor"] + out["loss_qvalue"] + out["loss_alpha"]
                opt.zero_grad()
                total.backward()
                opt.step()
                target.step()
                updates += 1
        t_mark = time.perf_counter()
        t_update += t_mark - t1
    wall = time.perf_counter() - t0
    collector.shutdown()
    try:
        env.close()
    except Exception:  # noqa: BLE001
        pass
    return {
        "env": args.env,
        "num_envs": args.num_envs,
        "frames": frames,
        "updates": updates,
        "utd": args.utd,
        "wall_s": wall,
        "frames_per_s": frames / wall,
        "collect_s": t_collect,
        "update_s": t_update,
        "collect_frames_per_s": frames / t_collect if t_collect > 0 else None,
    }


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--env", choices=["remote", "numpy"], required=True)
    p.add_argument("--address", default=None)
    p.add_argument("--num-envs", type=int, default=8)
    p.add_argument("--frames", type=int, default=4096)
    p.add_argument("--frames-per-batch", type=int, default=256)
    p.add_argument("--init-random", type=int, default=1024)
    p.add_argument("--utd", type=float, default=0.125, help="gradient steps per collected frame")
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args(argv)
    print(json.dumps(run(args)))


if __name__ == "__main__":
    main()
