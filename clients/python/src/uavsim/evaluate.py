"""``python -m uavsim.evaluate``: trained policies (and the baseline pilot) on a fixed seed set.

    python -m uavsim.evaluate --checkpoint runs/fly_to_point-sac-evader-s0/policy_evader.pt \\
        --scenario fly_to_point --episodes 200 --seed 1000 --spawn-server

See :mod:`uavsim.rl.evaluate`, which this module re-exports.
"""

from __future__ import annotations

import sys

from .rl.evaluate import build_parser, checkpoint_policy, evaluate, main, normalized, obs_scale, run_episodes, summarize

__all__ = [
    "build_parser",
    "checkpoint_policy",
    "evaluate",
    "main",
    "normalized",
    "obs_scale",
    "run_episodes",
    "summarize",
]

if __name__ == "__main__":
    sys.exit(main())
