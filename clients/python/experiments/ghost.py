"""Experiment: self-play against a pool of past opponents (ML-Agents' ghost trainer).

    python clients/python/experiments/ghost.py --algo td3 --scenario intercept --self-play single \\
        --ghost-team-change 200000 --ghost-save 40000 --ghost-swap 20000 --ghost-window 10 ...

Two learners that always meet each other's latest policy can chase each other
round a cycle. ML-Agents' ghost trainer breaks the chase: one role learns at a
time, and the other, the ghost, flies snapshots of its own past policies.

* Only the learning role takes gradient steps (``--updates-per-frame``); the
  ghost acts, explores and is logged, and its flights still fill its replay
  buffer, but it does not learn.
* Every ``--ghost-save`` frames the learning role's policy is kept as a
  snapshot; each role keeps its last ``--ghost-window``.
* Every ``--ghost-swap`` frames the ghost flies another of its snapshots,
  drawn uniformly, or its latest policy with probability ``--ghost-play-latest``.
* Every ``--ghost-team-change`` frames the roles change places; the
  interceptor learns first. Both roles' policies at that moment are kept in
  ``OUT/phases/KK-ROLE/policy_<role>.pt`` (KK: the phase, ROLE: the role that
  learned in it), so each phase's end can be evaluated with
  ``python -m uavsim.evaluate --checkpoint``, after either role's phase.

Frames are the run's collected frames (decisions of all worlds). Bound a run
by ``--max-frames`` or ``--max-wall-minutes``, not by episodes: while the
evader is a ghost that has not learned, it crashes within seconds (3,000
episodes in the first 315k frames of the TD3 run). A resume starts the
schedule afresh with empty pools. Every other flag is ``python -m uavsim.train``'s.
"""

from __future__ import annotations

import argparse
import copy
import math
import random
import sys
from collections import deque

from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase
from torch import nn

from uavsim.enums import Role
from uavsim.rl.checkpoint import save_policy
from uavsim.rl.hooks import Hook, Run


class GhostPolicy(TensorDictModuleBase):
    """A role's live exploration policy, or its ghost (a copy loaded with a snapshot) while ``ghosted``."""

    def __init__(self, live: nn.Module):
        super().__init__()
        self.live = live
        self.ghost = copy.deepcopy(live)
        for p in self.ghost.parameters():
            p.requires_grad_(False)
        self.ghosted = False
        self.in_keys = list(getattr(live, "in_keys", ["observation"]))
        self.out_keys = list(getattr(live, "out_keys", ["action"]))

    def fly(self, snapshot: dict | None) -> None:
        """Fly ``snapshot`` (a ``state_dict`` of the live policy), or the live policy itself (None)."""
        self.ghosted = snapshot is not None
        if snapshot is not None:
            self.ghost.load_state_dict(snapshot)

    def forward(self, td: TensorDictBase) -> TensorDictBase:
        """The ghost's actions while ghosted, else the live policy's."""
        return (self.ghost if self.ghosted else self.live)(td)


def snapshot(module: nn.Module) -> dict:
    """A detached copy of ``module``'s state."""
    return {k: v.detach().clone() for k, v in module.state_dict().items()}


class Ghost(Hook):
    """The ghost trainer's schedule over a ``--self-play single`` run."""

    name = "ghost"
    fixed = {
        "ghost_team_change": None,
        "ghost_save": None,
        "ghost_swap": None,
        "ghost_window": None,
        "ghost_play_latest": None,
    }

    def __init__(self, team_change: int, save: int, swap: int, window: int, play_latest: float, seed: int = 0):
        self.team_change, self.save, self.swap = team_change, save, swap
        self.window, self.play_latest = window, play_latest
        self.rng = random.Random(seed)
        self.pools: dict[Role, deque] = {r: deque(maxlen=window) for r in (Role.EVADER, Role.INTERCEPTOR)}
        self.policies: dict[Role, GhostPolicy] = {}
        self.learning = Role.INTERCEPTOR
        self.marks = {"change": 0, "save": 0, "swap": 0}
        self.changes = 0
        self.swaps = 0
        self.ghost_flights = 0

    @classmethod
    def add_arguments(cls, parser: argparse.ArgumentParser) -> None:
        """``--ghost-team-change``, ``--ghost-save``, ``--ghost-swap``, ``--ghost-window``, ``--ghost-play-latest``."""
        # ML-Agents' proportions (team change = 5 saves, swap = half a save), scaled so that the
        # frames of a plain intercept run of 2,000 episodes (about 1.4 M at 128 worlds and
        # action repeat 4) change teams about 7 times.
        g = parser.add_argument_group("ghost trainer (opponent pool)")
        g.add_argument("--ghost-team-change", type=int, default=200_000, metavar="FRAMES")
        g.add_argument("--ghost-save", type=int, default=40_000, metavar="FRAMES")
        g.add_argument("--ghost-swap", type=int, default=20_000, metavar="FRAMES")
        g.add_argument("--ghost-window", type=int, default=10, metavar="SNAPSHOTS")
        g.add_argument("--ghost-play-latest", type=float, default=0.5, metavar="P")

    @classmethod
    def from_args(cls, args: argparse.Namespace) -> Ghost:
        """The hook of parsed arguments."""
        return cls(
            args.ghost_team_change,
            args.ghost_save,
            args.ghost_swap,
            args.ghost_window,
            args.ghost_play_latest,
            args.seed,
        )

    def check(self, args) -> None:
        """Self-play in one process, positive periods, a probability."""
        if args.self_play != "single":
            raise SystemExit("ghost.py trains both roles: give --scenario intercept --self-play single")
        if min(args.ghost_team_change, args.ghost_save, args.ghost_swap, args.ghost_window) <= 0:
            raise SystemExit("--ghost-team-change, --ghost-save, --ghost-swap and --ghost-window must be > 0")
        if not (math.isfinite(args.ghost_play_latest) and 0.0 <= args.ghost_play_latest <= 1.0):
            raise SystemExit(f"--ghost-play-latest is a probability, not {args.ghost_play_latest}")

    def setup(self, run: Run) -> None:
        """Each role's policy becomes a GhostPolicy; the interceptor learns first."""
        for r in run.roles:
            self.policies[r] = GhostPolicy(run.learners[r].explore)
            run.policy.policies[r.short_name] = self.policies[r]
        self._set_rates(run)

    def _set_rates(self, run: Run) -> None:
        for r in run.roles:
            run.rates[r] = run.args.updates_per_frame if r == self.learning else 0.0

    @property
    def ghosted(self) -> Role:
        """The role that flies snapshots now."""
        return Role.EVADER if self.learning == Role.INTERCEPTOR else Role.INTERCEPTOR

    def _swap(self, run: Run) -> None:
        pool = self.pools[self.ghosted]
        use_latest = not pool or self.rng.random() < self.play_latest
        self.policies[self.ghosted].fly(None if use_latest else self.rng.choice(list(pool)))
        self.policies[self.learning].fly(None)
        self.swaps += 1
        self.ghost_flights += not use_latest

    def after_batch(self, run: Run) -> None:
        """Snapshots, swaps and team changes as the frames pass (only after the random warm-up)."""
        f = run.frames - run.warm_up
        if f <= 0:
            return
        if f - self.marks["save"] >= self.save:
            self.marks["save"] = f
            self.pools[self.learning].append(snapshot(run.learners[self.learning].explore))
        if f - self.marks["change"] >= self.team_change:
            self.marks["change"] = self.marks["swap"] = f
            self._keep_phase_end(run)
            # The role that stops learning keeps what it learned last as a snapshot.
            self.pools[self.learning].append(snapshot(run.learners[self.learning].explore))
            self.learning = self.ghosted
            self.changes += 1
            self._set_rates(run)
            self._swap(run)
        elif f - self.marks["swap"] >= self.swap:
            self.marks["swap"] = f
            self._swap(run)

    def _keep_phase_end(self, run: Run) -> None:
        phase = run.out / "phases" / f"{self.changes + 1:02d}-{self.learning.short_name}"
        for r in run.roles:
            save_policy(phase / f"policy_{r.short_name}.pt", run.learners[r], run.role_meta(r))

    def summary(self, run: Run) -> dict:
        """The schedule's counts and the role learning at the end."""
        return {
            "ghost": {
                "learning_at_end": self.learning.short_name,
                "team_changes": self.changes,
                "swaps": self.swaps,
                "swaps_to_a_snapshot": self.ghost_flights,
                "pool_sizes": {r.short_name: len(p) for r, p in self.pools.items()},
            }
        }


if __name__ == "__main__":
    from uavsim.train import main

    sys.exit(main(experiments=[Ghost]))
