"""The pieces a training run composes from, beside the paper's method.

The loop of :func:`uavsim.rl.train.train` calls each :class:`Hook` it is given
at fixed points; a hook changes the run through the :class:`Run` it receives
(its policy, a role's gradient steps per frame, the worlds the logs count,
the actor's loss) and adds its own outputs. The periodic evaluations are one
(:class:`uavsim.rl.periodic_eval.PeriodicEval`); the experiments in
``clients/python/experiments/`` are the others.
"""

from __future__ import annotations

import argparse
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any


@dataclass
class Run:
    """A training run as its hooks see it; the loop owns it, hooks may change the fields marked so."""

    args: argparse.Namespace
    out: Path
    env: Any
    scenario: Any
    roles: list
    #: Both roles in this process (``--self-play single``).
    single: bool
    learners: dict
    #: The collector's policy (``GroupPolicy`` in self-play); a hook may wrap it in :meth:`Hook.setup`.
    policy: Any
    #: Each role's gradient steps per collected frame; a hook may change them in :meth:`Hook.setup`.
    rates: dict
    #: bool [N]: the worlds whose episodes ``episodes*.csv``, ``--max-episodes`` and the
    #: evaluations count; a hook may narrow it in :meth:`Hook.setup`.
    log_worlds: Any
    #: The resumed checkpoints (:func:`uavsim.rl.checkpoint.load_resume`), or None for a fresh run.
    resumed: dict | None
    segment: int
    #: Frames the collector acts at random before the policies fly.
    warm_up: int
    #: ``time.monotonic()`` the run's wall time counts from (earlier segments included).
    t0: float = 0.0
    frames: int = 0
    #: The episode logs by role (set before :meth:`Hook.start`).
    logs: dict = field(default_factory=dict)
    #: Checkpoint metadata every role shares (set before :meth:`Hook.start`).
    meta: dict = field(default_factory=dict)

    @property
    def lead(self):
        """The role whose episodes count towards ``--max-episodes`` (the evader, or the only role)."""
        return self.roles[0]

    def role_meta(self, role) -> dict:
        """What a policy checkpoint of ``role`` records of the run at this moment."""
        return {
            **self.meta,
            "role": role.short_name,
            "frames": self.frames,
            "episodes": self.logs[role].episodes,
            "updates": self.learners[role].num_updates,
            "wall_time_s": time.monotonic() - self.t0,
        }


class Hook:
    """One piece of a run that is not the paper's method; every method here does nothing.

    An experiment's hook adds its flags (:meth:`add_arguments`) to the
    trainer's parser and is built from the parsed arguments (:meth:`from_args`).
    """

    #: Recorded in ``config.json`` (``experiments``): a resume must run it again.
    #: Empty for a hook of the core trainer.
    name: str = ""
    #: Options a resume keeps from the run unless given again, with their fresh-run defaults.
    carried: dict[str, Any] = {}
    #: Options that shape the run (a resume must give the run's), with the value a run without the hook had.
    fixed: dict[str, Any] = {}

    @classmethod
    def add_arguments(cls, parser: argparse.ArgumentParser) -> None:
        """Add this hook's flags to the trainer's parser."""

    @classmethod
    def from_args(cls, args: argparse.Namespace) -> Hook:
        """The hook of parsed arguments."""
        return cls()

    def check(self, args: argparse.Namespace) -> None:
        """Refuse bad options (SystemExit) before any server is contacted."""

    def setup(self, run: Run) -> None:
        """The env and learners exist, nothing is restored or collected yet: change the run."""

    def start(self, run: Run) -> None:
        """The logs are open and the collector is about to run."""

    def on_transitions(self, run: Run, role, flat, batch) -> None:
        """A role's transitions of one batch, before the episode log and the learner get them
        (a hook may add keys to ``flat``)."""

    def after_batch(self, run: Run) -> None:
        """A batch has been logged and learned from."""

    def checkpoint_meta(self, run: Run, role) -> dict:
        """Extra entries of ``role``'s checkpoints (the policy's and the training one)."""
        return {}

    def training_state(self, run: Run, role) -> dict:
        """Extra entries of ``role``'s training checkpoint only (``--save-critics``)."""
        return {}

    def finish(self, run: Run) -> None:
        """The loop has stopped; the final checkpoints come next."""

    def summary(self, run: Run) -> dict:
        """Extra entries of ``summary.json``."""
        return {}

    def close(self) -> None:
        """Release what the hook opened (also when the run fails)."""
