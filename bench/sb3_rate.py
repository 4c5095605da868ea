"""Stable-Baselines3's SAC against a server, with the settings docs/training.md gives.

    python bench/sb3_rate.py                       # 16 envs, 1 gradient step per 16 decisions, 120 s
    python bench/sb3_rate.py --seconds 30 --n-envs 16 --gradient-steps 1

Starts a server (uavsim.testing), builds the envs with ``make_vec_env`` as the
docs do (``symmetric_actions``, NORMALIZED float32 observations,
``action_repeat``), learns for ``--seconds`` after ``learning_starts``, and
prints one JSON object: decisions per second, gradient steps per second and
the machine's load average. One torch thread.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

# (before torch is imported, in main)
for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "clients" / "python" / "src"))


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--seconds", type=float, default=120.0, help="learning time measured (after learning_starts)")
    p.add_argument("--n-envs", type=int, default=16)
    p.add_argument("--gradient-steps", type=int, default=1, help="per step of the n envs (train_freq=1)")
    p.add_argument("--action-repeat", type=int, default=4)
    p.add_argument("--learning-starts", type=int, default=2000)
    args = p.parse_args(argv)

    import numpy as np
    import torch
    from stable_baselines3 import SAC
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.env_util import make_vec_env

    import uavsim  # noqa: F401  (registers the ids)
    from uavsim.testing import running_server

    torch.set_num_threads(1)

    class Clock(BaseCallback):
        """Stops after --seconds of learning and counts the decisions taken meanwhile."""

        def __init__(self):
            super().__init__()
            self.t0 = None
            self.steps0 = 0

        def _on_step(self) -> bool:
            if self.t0 is None and self.num_timesteps >= args.learning_starts:
                self.t0, self.steps0 = time.perf_counter(), self.num_timesteps
            return self.t0 is None or time.perf_counter() - self.t0 < args.seconds

    with running_server() as server:
        venv = make_vec_env(
            "uavsim/FlyToPoint-v0",
            n_envs=args.n_envs,
            seed=0,
            env_kwargs=dict(
                address=server.address,
                dtype=np.float32,
                symmetric_actions=True,
                observation_scaling="normalized",
                action_repeat=args.action_repeat,
            ),
        )
        model = SAC(
            "MlpPolicy",
            venv,
            policy_kwargs=dict(net_arch=[400, 300]),
            train_freq=1,
            gradient_steps=args.gradient_steps,
            learning_starts=args.learning_starts,
            buffer_size=200_000,
            seed=0,
            device="cpu",
        )
        clock = Clock()
        model.learn(10**9, callback=clock)
        elapsed = time.perf_counter() - clock.t0
        decisions = model.num_timesteps - clock.steps0
        venv.close()
    out = {
        "n_envs": args.n_envs,
        "gradient_steps_per_env_step": args.gradient_steps,
        "action_repeat": args.action_repeat,
        "seconds": round(elapsed, 1),
        "decisions_per_s": round(decisions / elapsed, 1),
        "gradient_steps_per_s": round(decisions / args.n_envs * args.gradient_steps / elapsed, 1),
        "loadavg": [round(x, 2) for x in os.getloadavg()],
    }
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
