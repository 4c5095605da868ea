"""The trainer's command line and ``--set`` parsing (no torch here: ``--help`` stays fast).

Only the paper's method has flags here; an experiment (see ``clients/python/experiments/``)
adds its own to this parser through its hook's ``add_arguments``.
"""

from __future__ import annotations

import argparse
from dataclasses import asdict, dataclass
from pathlib import Path

ALGOS = ("sac", "td3", "ddpg")
SCENARIOS = ("fly_to_point", "evade", "intercept")


@dataclass
class AlgoConfig:
    """Hyper-parameters shared by the three algorithms (defaults used for results/).

    Defined here, without torch, so that the parser can offer them; the
    :class:`uavsim.rl.algorithms.Learner` takes one."""

    gamma: float = 0.99
    lr_actor: float = 3e-4
    lr_critic: float = 3e-4
    lr_alpha: float = 3e-4
    tau: float = 0.005
    batch_size: int = 256
    buffer_size: int = 1_000_000
    #: TD3/DDPG exploration noise (std, action units on [0, 1]).
    expl_sigma: float = 0.1
    #: TD3 target policy smoothing noise / clip (action units on [0, 1]).
    policy_noise: float = 0.1
    noise_clip: float = 0.25
    #: TD3 actor update period.
    policy_delay: int = 2
    #: SAC initial temperature.
    alpha_init: float = 0.2

    @classmethod
    def from_args(cls, args) -> AlgoConfig:
        """The config of parsed ``build_parser`` arguments."""
        return cls(**{k: getattr(args, k) for k in asdict(cls())})


def parse_settings(items: list[str] | None) -> dict[str, object]:
    """``--set KEY=VALUE`` items as a settings dict (numbers where they parse as one)."""
    out: dict[str, object] = {}
    for it in items or []:
        if "=" not in it:
            raise SystemExit(f"--set expects KEY=VALUE, got {it!r}")
        k, v = it.split("=", 1)
        try:
            out[k] = float(v) if any(c in v for c in ".eE") else int(v)
        except ValueError:
            out[k] = v
    return out


def add_set_option(p: argparse.ArgumentParser, help: str) -> None:
    """``--set KEY=VALUE`` (repeatable): a server setting override."""
    p.add_argument("--set", dest="settings", action="append", default=[], metavar="KEY=VALUE", help=help)


def build_parser(
    description: str = "Train SAC, TD3 or DDPG on a uavsim scenario through a server.",
) -> argparse.ArgumentParser:
    """The parser of ``python -m uavsim.train`` (the paper's method; experiments add their flags)."""
    p = argparse.ArgumentParser(
        prog="python -m uavsim.train",
        description=description,
        epilog=(
            "Observations: the server's NORMALIZED scaling (each value / its spec scale). "
            "Actions: tanh-squashed policies mapped to [0, 1]. Networks: 400-300 ReLU. "
            "Self-play across processes: A: --scenario intercept --role evader --create-session; "
            "B: --scenario intercept --role interceptor --session <join ticket printed by A>. "
            "Experiments beyond the paper (pilot worlds, behaviour cloning, per-role update rates): "
            "the scripts of clients/python/experiments/."
        ),
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    p.add_argument("--algo", choices=ALGOS, required=True)
    p.add_argument("--scenario", choices=SCENARIOS, required=True)
    g = p.add_mutually_exclusive_group()
    g.add_argument("--address", help="HOST:PORT of a running uavsim server (default $UAVSIM_ADDRESS)")
    g.add_argument("--spawn-server", action="store_true", help="start a local server (uavsim.testing) for this run")
    p.add_argument("--server-bin", help="server binary for --spawn-server (default: uavsim.testing's search)")
    p.add_argument(
        "--transport",
        choices=["grpcio", "native"],
        help="how steps reach the server: uavsim.Client's transport (default $UAVSIM_TRANSPORT, else grpcio)",
    )
    p.add_argument("--role", choices=["evader", "interceptor"], default="evader")
    p.add_argument(
        "--create-session",
        action="store_true",
        help="intercept: leave the other role to an agent and print the session's join ticket",
    )
    p.add_argument(
        "--session",
        help="intercept: join the session of this join ticket (printed by another process's --create-session)",
    )
    p.add_argument("--self-play", choices=["single"], help="intercept: train both roles in this process")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--num-worlds", type=int, default=128, help="worlds per session (the env's batch size)")
    p.add_argument(
        "--steps-per-batch", type=int, default=16, help="collector steps per batch (frames = worlds x steps)"
    )
    p.add_argument(
        "--updates-per-frame", type=float, default=1 / 32, help="gradient steps per collected frame (0: no learning)"
    )
    p.add_argument(
        "--action-repeat",
        type=int,
        default=1,
        help="control periods each decision holds its action for (1-100): the agent decides every k periods, "
        "a frame is one decision, its reward the sum over the k periods (the world is unchanged)",
    )
    p.add_argument(
        "--dimensions",
        type=int,
        choices=[2, 3],
        default=2,
        help="2: the paper's planar world; 3: the quadrotor world (fly_to_point and evade so far; 27 observations, "
        "4 rotor commands)",
    )
    p.add_argument("--init-random-frames", type=int, default=20_000, help="uniform random actions before learning")
    p.add_argument(
        "--max-episodes",
        type=int,
        default=2000,
        help="stop after this many finished episodes (of the evader/this role)",
    )
    p.add_argument("--max-frames", type=int, default=0, help="stop after this many frames (0: no limit)")
    p.add_argument("--max-wall-minutes", type=float, default=0.0, help="stop after this wall time (0: no limit)")
    p.add_argument("--checkpoint-minutes", type=float, default=5.0)
    p.add_argument("--out", type=Path, help="output folder")
    p.add_argument(
        "--resume",
        type=Path,
        metavar="DIR",
        help="continue the run in DIR from its checkpoint_<role>.pt files, which only a run saved with "
        "--save-critics has (writes into DIR; the replay buffer comes back if the run saved it with "
        "--save-buffer, else it starts empty; --max-episodes/--max-frames count the whole run, "
        "--max-wall-minutes this process)",
    )
    p.add_argument(
        "--overwrite",
        action="store_true",
        help="start a new run in --out although it holds one (its outputs are removed)",
    )
    # These default to None so that a resume can tell "not given" (keep the
    # run's value) from a given value; checkpoint.carry_options fills them in.
    p.add_argument(
        "--save-critics",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="also write checkpoint_<role>.pt (critics, targets, optimizers: what --resume needs) beside "
        "policy_<role>.pt, which holds the actor alone (default: off; a resume keeps the run's choice)",
    )
    p.add_argument(
        "--save-buffer",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="with --save-critics: save the replay buffer with every checkpoint (buffer_<role>/, the whole "
        "--buffer-size storage: ~126 MB at 1M) so that --resume restores it (default: off; a resume keeps "
        "the run's choice unless given)",
    )
    p.add_argument(
        "--eval-every-episodes",
        type=int,
        default=None,
        help="evaluate the deterministic policy every this many training episodes, log eval.csv and keep "
        "the best as policy_<role>_best.pt (default 0: off; a resume keeps the run's value unless given)",
    )
    p.add_argument(
        "--eval-episodes",
        type=int,
        default=None,
        help="episodes (worlds) of each evaluation (default 100; a resume keeps the run's)",
    )
    p.add_argument(
        "--eval-seed",
        type=int,
        default=None,
        help="session seed of the evaluation episodes (default 3000; a resume keeps the run's)",
    )
    p.add_argument("--threads", type=int, default=1, help="torch intra-op threads")
    p.add_argument(
        "--device",
        choices=["auto", "cpu", "cuda"],
        default="auto",
        help="where networks, losses and the replay buffer live (auto: cuda if torch sees a GPU); "
        "the env's tensors stay on the CPU",
    )
    add_set_option(p, "server setting override (changes the task: label such results)")
    p.add_argument("--no-progress", action="store_true", help="no tqdm bar (prints a line per checkpoint instead)")
    for name, val in asdict(AlgoConfig()).items():
        p.add_argument("--" + name.replace("_", "-"), type=type(val), default=val)
    return p
