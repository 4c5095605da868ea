"""Experiment: each role's own gradient steps per frame (two timescales, or a role frozen).

    python clients/python/experiments/role_rates.py --algo td3 --scenario intercept --self-play single \\
        --evader-updates-per-frame 0.001953125 --updates-per-frame 0.0078125 ...

``--evader-updates-per-frame`` / ``--interceptor-updates-per-frame`` give a
role its own rate (else ``--updates-per-frame``; 0: the role acts, explores
and is logged but does not learn). With one role slower, the other learns
against a slowly changing partner (a two-timescale schedule). A resume may
change them (train both, then slow or freeze one) and says so. Every other
flag is ``python -m uavsim.train``'s.
"""

from __future__ import annotations

import argparse
import math
import sys

from uavsim.enums import Role
from uavsim.rl.hooks import Hook, Run

ROLES = ("evader", "interceptor")


def role_updates_per_frame(args, role: Role) -> float:
    """The gradient steps per collected frame of ``role``: its own
    ``--<role>-updates-per-frame`` where given, else ``--updates-per-frame``."""
    own = getattr(args, f"{role.short_name}_updates_per_frame", None)
    return args.updates_per_frame if own is None else own


class RoleRates(Hook):
    """Sets :attr:`Run.rates` from ``--<role>-updates-per-frame``."""

    name = "role_rates"

    @classmethod
    def add_arguments(cls, parser: argparse.ArgumentParser) -> None:
        """``--evader-updates-per-frame``, ``--interceptor-updates-per-frame``."""
        for r in ROLES:
            parser.add_argument(
                f"--{r}-updates-per-frame",
                type=float,
                default=None,
                metavar="RATE",
                help=f"the {r}'s own gradient steps per collected frame (None: --updates-per-frame; "
                "0: it acts but does not learn; a resume may change it)",
            )

    def check(self, args) -> None:
        """Finite rates >= 0, for roles this run trains."""
        trained = ROLES if args.self_play == "single" else (args.role,)
        for r in ROLES:
            rate = getattr(args, f"{r}_updates_per_frame")
            if rate is None:
                continue
            if not (math.isfinite(rate) and rate >= 0):
                raise SystemExit(f"--{r}-updates-per-frame must be a finite number >= 0, not {rate}")
            if r not in trained:
                raise SystemExit(f"--{r}-updates-per-frame: this run trains the {' and '.join(trained)} only")

    def setup(self, run: Run) -> None:
        """Each role's rate; a resume that changes one says so."""
        for r in run.roles:
            run.rates[r] = role_updates_per_frame(run.args, r)
            if run.resumed:
                was = run.resumed["latest_config"]
                prior = was.get(f"{r.short_name}_updates_per_frame")
                prior = was["updates_per_frame"] if prior is None else prior
                if prior != run.rates[r]:
                    print(
                        f"resume changes the {r.short_name}'s gradient steps per frame from {prior} to {run.rates[r]}",
                        flush=True,
                    )


if __name__ == "__main__":
    from uavsim.train import main

    sys.exit(main(experiments=[RoleRates]))
