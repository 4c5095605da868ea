"""``python -m uavsim.train``: train SAC, TD3 or DDPG on a uavsim scenario through a server.

    python -m uavsim.train --algo sac --scenario fly_to_point --address 127.0.0.1:50051
    python -m uavsim.train --algo td3 --scenario fly_to_point --spawn-server --max-wall-minutes 30

The loop is :func:`uavsim.rl.train.train`; the flags are :func:`uavsim.rl.options.build_parser`'s.
Experiments beyond the paper's method (pilot worlds, behaviour cloning,
per-role update rates) are scripts in ``clients/python/experiments/`` that
run this same entry point with their hooks (:func:`main`'s ``experiments``).
torch is imported only once the arguments are parsed, so that ``--help`` is quick.
"""

from __future__ import annotations

import json
import signal
import sys
from collections.abc import Sequence

from .rl.options import build_parser

__all__ = ["build_parser", "main"]


def _sigterm(signum, frame):  # pragma: no cover - signal path
    raise SystemExit(128 + signum)


def main(argv: list[str] | None = None, experiments: Sequence[type] = ()) -> int:
    """Parse ``argv``, train, print the summary; exit status 1 if a loss went non-finite.

    ``experiments``: :class:`uavsim.rl.hooks.Hook` classes whose flags join the
    parser and whose hooks (``from_args``) join the run."""
    parser = build_parser()
    if experiments:  # (an experiment's script: its own name and its flags in --help)
        parser.prog = f"python {sys.argv[0]}"
        parser.description += " Experiments: " + ", ".join(e.name for e in experiments) + "."
    for e in experiments:
        e.add_arguments(parser)
    args = parser.parse_args(argv)
    try:
        from .rl.train import train  # (torch: after --help has had its chance)
    except ModuleNotFoundError as exc:
        if exc.name and exc.name.split(".")[0] in ("torch", "torchrl", "tensordict", "tqdm"):
            parser.exit(
                2,
                f"uavsim.train needs the torch extra ({exc.name} is not installed): "
                "pip install './clients/python[torch]' (make venv installs it)\n",
            )
        raise

    signal.signal(signal.SIGTERM, _sigterm)  # so that a spawned server is stopped too
    summary = train(args, [e.from_args(args) for e in experiments])
    print(json.dumps(summary), flush=True)
    return 0 if summary["losses_finite"] else 1


if __name__ == "__main__":
    sys.exit(main())
