"""Train SAC, TD3 or DDPG on a uavsim scenario through a server.

    python -m uavsim.train --algo sac --scenario fly_to_point --address 127.0.0.1:50051
    python -m uavsim.train --algo td3 --scenario fly_to_point --spawn-server --max-wall-minutes 30

Built on torchrl: a ``SyncDataCollector`` over the batched remote
:class:`uavsim.torchrl.UavEnv` (``--num-worlds`` worlds in one session, the
collector resets finished worlds through partial resets), a
``TensorDictReplayBuffer`` and torchrl's ``SACLoss`` / ``TD3Loss`` /
``DDPGLoss`` with soft target updates. Actor and critics are 400-300 ReLU
MLPs (the paper). Policies are tanh-squashed into the action box [0, 1].

Observations use the server's NORMALIZED scaling (``observation_scaling=
"normalized"``: each value divided by the ``scale`` of its spec entry, so
about [-1, 1]); rewards are the server's, unscaled.

Intercept (scenario 3):
  * ``--role evader|interceptor`` trains that role against the server's
    baseline pilot flying the other one, unless
  * ``--create-session`` (prints ``session: <ticket>``, the session's join
    ticket; the other role is left to an agent) and, in a second process,
    ``--session <ticket> --role <other>``:
    self-play across processes, one learner per role, stepping in lockstep.
    Use the same ``--num-worlds``, ``--steps-per-batch`` and ``--seed`` in both.
  * ``--self-play single``: both roles learned in this process
    (:class:`uavsim.torchrl.UavMultiAgentEnv`, one learner per role).
  * ``--evader-updates-per-frame`` / ``--interceptor-updates-per-frame``
    give a role its own gradient steps per collected frame (else
    ``--updates-per-frame``; 0: the role acts, explores and is logged but
    does not learn). With one role slower, the other learns against a slowly
    changing partner (a two-timescale schedule). A resume may change them
    (train both, then slow or freeze one) and says so.
  * ``--interceptor-pilot-worlds K`` / ``--evader-pilot-worlds K`` (with
    ``--self-play single``): the baseline pilot (:class:`uavsim.evaluate.Pilot`,
    ``act_as``) flies the interceptor in the first K worlds / the evader in
    the last K, after the random warm-up. The other role meets a scripted
    opponent there; both learners learn from every world, so the flown
    role's learner also learns from the pilot's transitions. Those worlds'
    episodes go to ``episodes_<role>_pilot.csv``; ``episodes_<role>.csv``,
    ``--max-episodes`` and the evaluations count the other worlds only.
    ``--bc-weight W`` (TD3, DDPG) adds a TD3+BC-style behaviour-cloning
    term on the pilot's transitions (see :class:`uavsim._rl.AlgoConfig`);
    with ``--bc-states all`` on every transition of the flown role instead,
    each labelled with the pilot's action for its observation (DAgger-style:
    the learner is also taught on the states its own flights reach).

Gradient steps: after F frames collected while learning (past
``--init-random-frames``, with a batch in the buffer) a role has taken
floor(F x its rate) steps in the segment, a batch's worth at a time, so
that a small rate is kept on average instead of rounded per batch.

Outputs in ``--out`` (default ``runs/<scenario>-<algo>-<role>-s<seed>``):
``episodes.csv`` (one row per finished episode: final reward, outcome,
length, return, algo, seed, wall time, ...), ``policy_<role>.pt`` (actor
state_dict, small; what :mod:`uavsim.evaluate` loads), ``checkpoint_<role>.pt``
(actor, critics, targets, optimizers) every ``--checkpoint-minutes`` and at
the end, and ``config.json``.

``--resume DIR`` continues a run from its ``checkpoint_<role>.pt`` files:
networks, targets, optimizers and the update, episode, frame and wall-time
counters carry on, and ``episodes.csv`` grows (rows written after that
checkpoint are dropped, in ``eval.csv`` too). The replay buffer comes back
too when the run saved it (``--save-buffer``: ``buffer_<role>/`` beside each checkpoint, torchrl's ``dumps`` of the whole
``--buffer-size`` storage, about 126 MB at the default 1M, rewritten at every
checkpoint); otherwise it refills from the resumed policy, without
random-action warm-up. ``--save-buffer`` and the ``--eval-*`` options left
out of a resume keep the values of the run's latest segment (``--no-save-buffer``
and ``--eval-every-episodes 0`` turn them off). Resumed segment k draws
its episodes from session seed ``seed + k * 1000003`` (and seeds torch with
``seed + k``), so it does not replay the first segment's spawns and the whole
run stays reproducible from ``--seed``. Its arguments go to
``config-resume-<k>.json``; those that shape the run (algorithm, scenario,
seed, role, worlds, batch, update ratio, hyper-parameters, ``--set``) must
be the run's own; a role's own update ratio (above) may change. Self-play
across processes resumes both processes, each from its own folder; their
checkpoints must be of the same segment (the final ones are), or the
session refuses their resets as seeded differently.

``--eval-every-episodes E`` evaluates the deterministic policy (SAC: the
mode; TD3/DDPG: no noise) every E training episodes on a fixed set of
``--eval-episodes`` episodes (one session seeded ``--eval-seed``; in intercept
the other role is flown by the server's pilot, also in self-play, so every
evaluation has the same yardstick). Each evaluation is a row of ``eval.csv``;
the best one so far (success rate, then mean final reward) is kept as
``policy_<role>_best.pt`` and in the training checkpoints, so that a resumed
run carries it on. Learning curves of off-policy RL are noisy, and the last
policy is often not the best; keep the evaluation seed apart from the seeds
of your final test (``results/`` selects on 3000 and tests on 1000 and 2000),
since the selection makes the best row's own rate an optimistic one. The
evaluations change no training episode, but their wall time counts towards
``--max-wall-minutes`` (20-70 s for 100 evade episodes on 2 shared cores). A
failed evaluation is logged and skipped.

Reproducible from ``--seed``: it seeds torch, numpy and the server session
(worlds' episodes derive from (seed, world, episode)); torch runs with
``--threads`` threads (1 by default, deterministic on CPU).
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import json
import math
import os
import shutil
import sys
import time
import uuid
from dataclasses import asdict, replace
from pathlib import Path

import numpy as np
import torch

from . import _rl
from .enums import Role, Scenario


def _parse_settings(items: list[str]) -> dict[str, float]:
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


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m uavsim.train",
        description=__doc__.split("\n\n")[0],
        epilog=(
            "Observations: the server's NORMALIZED scaling (each value / its spec scale). "
            "Actions: tanh-squashed policies mapped to [0, 1]. Networks: 400-300 ReLU. "
            "Self-play across processes: A: --scenario intercept --role evader --create-session; "
            "B: --scenario intercept --role interceptor --session <join ticket printed by A>."
        ),
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    p.add_argument("--algo", choices=_rl.ALGOS, required=True)
    p.add_argument("--scenario", choices=["fly_to_point", "evade", "intercept"], required=True)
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
    for r in ("evader", "interceptor"):
        # Two learning speeds in self-play: the faster learner meets a
        # slowly changing partner (a two-timescale schedule).
        p.add_argument(
            f"--{r}-updates-per-frame",
            type=float,
            default=None,
            metavar="RATE",
            help=f"the {r}'s own gradient steps per collected frame (None: --updates-per-frame; "
            "0: it acts but does not learn; a resume may change it)",
        )
    for r, where in (("evader", "last"), ("interceptor", "first")):
        # A scripted opponent for the other role, and demonstrations for this one.
        p.add_argument(
            f"--{r}-pilot-worlds",
            type=int,
            default=None,
            metavar="K",
            help=f"--self-play single: the baseline pilot flies the {r} in the {where} K worlds "
            "(uavsim.evaluate.Pilot; both learners still learn from every world); their "
            f"episodes go to episodes_<role>_pilot.csv (default 0; a resume keeps the run's)",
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
        help="continue the run in DIR from its checkpoint_<role>.pt files (writes into DIR; "
        "the replay buffer comes back if the run saved it with --save-buffer, else it starts "
        "empty; --max-episodes/--max-frames count the whole run, --max-wall-minutes this process)",
    )
    p.add_argument(
        "--overwrite",
        action="store_true",
        help="start a new run in --out although it holds one (its outputs are removed)",
    )
    # These four default to None so that a resume can tell "not given" (keep
    # the run's value) from a given value; _carry_run_options fills them in.
    p.add_argument(
        "--save-buffer",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="save the replay buffer with every checkpoint (buffer_<role>/, the whole --buffer-size "
        "storage: ~126 MB at 1M) so that --resume restores it (default: off; a resume keeps "
        "the run's choice unless given)",
    )
    p.add_argument(
        "--eval-every-episodes",
        type=int,
        default=None,
        help="evaluate the deterministic policy every this many training episodes, log eval.csv and keep "
        "the best as policy_<role>_best.pt (default 0: off; a resume keeps the run's value "
        "unless given)",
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
        "--set",
        dest="settings",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="server setting override (changes the task: label such results)",
    )
    p.add_argument("--no-progress", action="store_true", help="no tqdm bar (prints a line per checkpoint instead)")
    c = _rl.AlgoConfig()
    for name, val in asdict(c).items():
        # (--bc-states: one of _rl.BC_STATES)
        choices = {"choices": _rl.BC_STATES} if name == "bc_states" else {}
        p.add_argument("--" + name.replace("_", "-"), type=type(val), default=val, **choices)
    return p


def _algo_config(args) -> _rl.AlgoConfig:
    return _rl.AlgoConfig(**{k: getattr(args, k) for k in asdict(_rl.AlgoConfig())})


def _pilot_expert(pilot, role: Role, scale):
    """The pilot's actions as torch for a batch of ``role``'s NORMALIZED
    observations (raw = NORMALIZED x ``scale``): the labels of ``--bc-states all``."""
    scale = np.asarray(scale, dtype=np.float64)

    def expert(obs: torch.Tensor) -> torch.Tensor:
        raw = obs.detach().to("cpu", torch.float64).numpy() * scale
        return torch.as_tensor(pilot.act_as(role, raw), dtype=obs.dtype)

    return expert


def role_updates_per_frame(args, role: Role) -> float:
    """The gradient steps per collected frame of ``role``: its own
    ``--<role>-updates-per-frame`` where given, else ``--updates-per-frame``."""
    own = getattr(args, f"{role.short_name}_updates_per_frame", None)
    return args.updates_per_frame if own is None else own


def updates_due(frames: int, rate: float) -> int:
    """Gradient steps owed after ``frames`` frames collected while learning at
    ``rate`` per frame: floor(frames x rate). One product of the totals, so
    that no rounding accumulates over a long run (the 1e-9 absorbs a product
    such as 90 x 0.7 landing just under its integer)."""
    return int(math.floor(frames * rate + 1e-9))


def _finite(losses: dict[str, float]) -> bool:
    return all(math.isfinite(v) for v in losses.values())


@contextlib.contextmanager
def _environment(name: str, value: str):
    """Set an environment variable for the block, then restore it."""
    old = os.environ.get(name)
    os.environ[name] = value
    try:
        yield
    finally:
        if old is None:
            os.environ.pop(name, None)
        else:
            os.environ[name] = old


# What a run writes into its folder (removed when --overwrite starts a new one there).
_RUN_OUTPUTS = (
    "checkpoint_*.pt",
    "policy_*.pt",
    "episodes*.csv",
    "eval.csv",
    "config.json",
    "config-resume-*.json",
    "summary.json",
    "buffer_*",
)

# Session-seed offset of resumed segment k (a prime, far from any seed a user would pick next).
_RESUME_SEED_STRIDE = 1_000_003


# Options a resume carries over from the run unless given again, with their
# defaults for a fresh run.
CARRIED_OPTIONS = {
    "save_buffer": False,
    "eval_every_episodes": 0,
    "eval_episodes": 100,
    "eval_seed": 3000,
    "evader_pilot_worlds": 0,
    "interceptor_pilot_worlds": 0,
}


def pilot_worlds(num_worlds: int, evader: int, interceptor: int) -> dict[Role, np.ndarray]:
    """The worlds (bool [N]) where the baseline pilot flies each role: the
    interceptor in the first ``interceptor`` worlds, the evader in the last
    ``evader``, so that the two never share a world."""
    idx = np.arange(num_worlds)
    return {Role.EVADER: idx >= num_worlds - evader, Role.INTERCEPTOR: idx < interceptor}


# The per-role learning speeds (None: --updates-per-frame).
PER_ROLE_RATES = ("evader_updates_per_frame", "interceptor_updates_per_frame")


def _segment_config(d: Path, segment: int) -> dict:
    """The arguments of the segment that wrote the checkpoint (``config-resume-<segment>.json``;
    ``config.json`` for the first segment, or where that file is missing or unreadable)."""
    for path in ([d / f"config-resume-{segment}.json"] if segment else []) + [d / "config.json"]:
        try:
            return json.loads(path.read_text())
        except (OSError, ValueError):
            continue
    return {}


def _carry_run_options(args, latest: dict) -> dict[str, object]:
    """Fill the options of CARRIED_OPTIONS left out: from ``latest`` (a resumed run's
    latest arguments) where it has them, else the defaults. Returns those taken from
    the run."""
    carried = {}
    for key, default in CARRIED_OPTIONS.items():
        if getattr(args, key, None) is not None:
            continue
        if latest.get(key) is not None:
            setattr(args, key, latest[key])
            carried[key] = latest[key]
        else:
            setattr(args, key, default)
    return carried


def _load_resume(args) -> dict | None:
    """The checkpoints of ``--resume DIR`` by role, and the counters they agree on."""
    if not args.resume:
        return None
    d = Path(args.resume)
    cks = {}
    for role in ("evader", "interceptor"):
        path = d / f"checkpoint_{role}.pt"
        if path.exists():
            ck = torch.load(path, map_location="cpu", weights_only=False)
            if ck.get("format") != _rl.CHECKPOINT_FORMAT or "train_state" not in ck:
                raise SystemExit(f"{path} is not a uavsim training checkpoint")
            cks[role] = ck
    if not cks:
        raise SystemExit(f"--resume {d}: no checkpoint_<role>.pt there")
    first = next(iter(cks.values()))
    if len({(int(ck.get("segment", 0)), int(ck["frames"])) for ck in cks.values()}) != 1:
        raise SystemExit(f"--resume {d}: the checkpoints of the two roles were written at different times")
    cfg_path = d / "config.json"
    if not cfg_path.exists():
        raise SystemExit(f"--resume {d}: no config.json there")
    before = json.loads(cfg_path.read_text())
    # Everything that shapes the run must match; only limits, output and
    # transport may change. (Adam would silently restore the old learning
    # rates, for one.)
    now = vars(args)
    fixed = [
        "algo",
        "scenario",
        "seed",
        "role",
        "self_play",
        "create_session",
        "num_worlds",
        "steps_per_batch",
        "updates_per_frame",
        *asdict(_rl.AlgoConfig()),
    ]
    # An AlgoConfig field newer than the run had its default then (a run
    # made before --bc-states existed cloned the pilot's flights).
    algo_defaults = asdict(_rl.AlgoConfig())
    differ = [
        k for k in fixed if (k in before or k in algo_defaults) and before.get(k, algo_defaults.get(k)) != now.get(k)
    ]
    if sorted(before.get("settings") or []) != sorted(args.settings or []):
        differ.append("set")
    if differ:
        was = " ".join(
            f"--{k.replace('_', '-')} {before.get('settings') if k == 'set' else before.get(k, algo_defaults.get(k))}"
            for k in differ
        )
        raise SystemExit(f"--resume {d}: the run was made with {was}; resume it with the same arguments")
    if args.max_episodes and int(first["episodes"]) >= args.max_episodes:
        raise SystemExit(
            f"--resume {d}: the run already has {first['episodes']} episodes (--max-episodes "
            f"{args.max_episodes}); raise the limit to go on"
        )
    for role, ck in cks.items():
        log = d / ("episodes.csv" if len(cks) == 1 else f"episodes_{role}.csv")
        if not log.exists():
            raise SystemExit(f"--resume {d}: {log.name} is missing")
        if int(ck.get("pilot_episodes", 0)) and not (d / f"episodes_{role}_pilot.csv").exists():
            raise SystemExit(f"--resume {d}: episodes_{role}_pilot.csv is missing")
    return {
        "roles": cks,
        "latest_config": _segment_config(d, int(first.get("segment", 0))),
        "segment": int(first.get("segment", 0)) + 1,
        "frames": int(first["frames"]),
        "wall_time_s": float(first["wall_time_s"]),
    }


EVAL_FIELDS = [
    "episodes",
    "frames",
    "updates",
    "wall_time_s",
    "role",
    "eval_seed",
    "eval_episodes",
    "success_rate",
    "reached_rate",
    "interception_rate",
    "crash_rate",
    "timeout_rate",
    "mean_final_reward",
    "mean_time_to_target_s",
    "mean_time_to_intercept_s",
    "eval_wall_s",
    "best",
]
_EVAL_RATES = EVAL_FIELDS[7:15]
_EVAL_INTS = ("episodes", "frames", "updates", "eval_seed", "eval_episodes", "best")


def _typed_eval_row(row: dict) -> dict:
    # (empty: a column the first version of the file did not have)
    return {
        k: (v if k == "role" or v in ("", None) else int(v) if k in _EVAL_INTS else float(v)) for k, v in row.items()
    }


def trim_eval_log(path: Path, episodes: int) -> list[dict]:
    """Keep the rows of ``eval.csv`` up to ``episodes`` (a resumed checkpoint's count); returns them typed."""
    if not path.exists():
        return []
    with open(path, newline="") as f:
        kept = [r for r in csv.DictReader(f) if int(r["episodes"]) <= episodes]
    tmp = path.with_suffix(".csv.tmp")
    with open(tmp, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=EVAL_FIELDS)
        w.writeheader()
        w.writerows(kept)
    os.replace(tmp, path)
    return [_typed_eval_row(r) for r in kept]


def resume_best(out: Path, roles: list[Role], checkpoints: dict[str, dict], rows: list[dict]) -> dict[str, dict]:
    """The best evaluation of each role as of the resumed checkpoints, and
    ``policy_<role>_best.pt`` rewritten (or removed) to match them.

    The state comes from the checkpoint (``best_eval``); for checkpoints
    written before it travelled there, from the last row flagged best in the
    trimmed ``eval.csv`` (``rows``) together with the best file, when that
    file is the row's policy. A best file of a dropped branch is removed.
    """
    states = {}
    for r in roles:
        name = r.short_name
        path = out / f"policy_{name}_best.pt"
        st = checkpoints[name].get("best_eval")
        if st is None and "best_eval" not in checkpoints[name]:
            flagged = [row for row in rows if row["role"] == name and row["best"] == 1]
            if flagged and path.exists():
                ck = torch.load(path, map_location="cpu", weights_only=False)
                if int(ck.get("episodes", -1)) == flagged[-1]["episodes"]:
                    meta = {k: v for k, v in ck.items() if k not in ("format", "algo", "observation_scaling", "actor")}
                    st = {"row": flagged[-1], "actor": ck["actor"], "algo": ck["algo"], "meta": meta}
        if st is None:
            if path.exists():
                print(
                    f"warning: {path.name} is not the resumed checkpoint's best; removed", file=sys.stderr, flush=True
                )
                path.unlink()
            continue
        _rl.save_policy_state(path, st["algo"], st["actor"], st["meta"])
        states[name] = st
    return states


class PeriodicEval:
    """Evaluates each role's deterministic policy every ``every`` training episodes and keeps the best.

    One row per role and evaluation in ``out/eval.csv``; the best evaluation
    so far (success rate, then mean final reward) is saved as
    ``policy_<role>_best.pt``. The best row and its actor also travel in the
    training checkpoints (:meth:`state`), so that a resumed run restores
    them as of its checkpoint (``restore``, from :func:`resume_best`, which
    also rewrites the best file): ``eval.csv``, the best file and the
    checkpoint then agree even after a kill between two checkpoints.
    """

    def __init__(
        self,
        out: Path,
        address: str,
        scenario: Scenario,
        roles: list[Role],
        *,
        every: int,
        episodes: int,
        seed: int,
        settings,
        training_config: dict | None = None,
        restore: dict[str, dict] | None = None,
        start_episode: int = 0,
    ):
        from .evaluate import obs_scale

        if every <= 0 or episodes <= 0:
            raise ValueError("PeriodicEval needs every > 0 and episodes > 0")
        self.out, self.address, self.scenario, self.roles = out, address, scenario, roles
        self.every, self.episodes, self.seed, self.settings = every, episodes, seed, settings
        self.path = out / "eval.csv"
        if not start_episode or not self.path.exists():
            with open(self.path, "w", newline="") as f:
                csv.DictWriter(f, fieldnames=EVAL_FIELDS).writeheader()
        # (a resumed run trimmed eval.csv to its checkpoint already)
        self.best: dict[str, dict] = {}
        self._best_actor: dict[str, dict] = {}
        self._algo: dict[str, str] = {}
        self._meta: dict[str, dict] = {}
        for name, st in (restore or {}).items():
            row = st["row"]
            was = (row.get("eval_seed"), row.get("eval_episodes"))
            if was[0] is not None and was != (seed, episodes):
                raise SystemExit(
                    f"the run's best {name} policy was evaluated with --eval-seed {was[0]} "
                    f"--eval-episodes {was[1]}; its evaluations can only go on with the same "
                    "(or start a new run)"
                )
            self.best[name] = row
            self._best_actor[name] = st["actor"]
            self._algo[name] = st["algo"]
            self._meta[name] = st["meta"]
        self.next = (start_episode // every + 1) * every
        self.last = -1
        if self.path.exists():
            with open(self.path, newline="") as f:
                done = [int(r["episodes"]) for r in csv.DictReader(f)]
            self.last = max(done, default=-1)
        self.scale = {}
        for r in roles:
            self.scale[r], config = obs_scale(address, scenario, r, settings, with_config=True)
            if training_config is not None and config != training_config:
                raise SystemExit(
                    "the evaluation sessions would not run the training session's task: pass "
                    "the same --set as the process that created the session"
                )

    @staticmethod
    def _key(row: dict):
        final = float(row["mean_final_reward"])
        return (float(row["success_rate"]), final if math.isfinite(final) else -math.inf)

    def due(self, episodes: int) -> bool:
        """Whether the run has passed the next evaluation point."""
        return episodes >= self.next

    def skip(self, episodes: int) -> None:
        """Give up the evaluation due at ``episodes`` (it failed): the next one is at the next point."""
        self.next = (episodes // self.every + 1) * self.every

    def state(self, role: Role) -> dict | None:
        """The best row and actor of ``role`` so far, for a training checkpoint (None: none yet)."""
        name = role.short_name
        if name not in self.best:
            return None
        return {
            "row": self.best[name],
            "actor": self._best_actor[name],
            "algo": self._algo[name],
            "meta": self._meta[name],
        }

    def run(
        self, learners: dict[Role, _rl.Learner], episodes: int, frames: int, wall_time_s: float, meta: dict
    ) -> dict[str, dict]:
        """Evaluate every role now; returns the rows written, by role name."""
        from .evaluate import _normalized, actor_policy, run_episodes, summarize

        rows = {}
        for r in self.roles:
            t = time.monotonic()
            policy = _normalized(actor_policy(learners[r].actor), self.scale[r])
            res = run_episodes(
                self.address, self.scenario, self.episodes, self.seed, {r: policy}, settings=self.settings
            )
            s = summarize(res, r)
            row = {
                "episodes": episodes,
                "frames": frames,
                "updates": learners[r].num_updates,
                "wall_time_s": round(wall_time_s, 2),
                "role": r.short_name,
                "eval_seed": self.seed,
                "eval_episodes": self.episodes,
                **{k: round(s[k], 6) for k in _EVAL_RATES},
                "eval_wall_s": round(time.monotonic() - t, 2),
                "best": 0,
            }
            name = r.short_name
            prev = self.best.get(name)
            if prev is None or self._key(row) > self._key(prev):
                row["best"] = 1
                self.best[name] = row
                self._best_actor[name] = {k: v.detach().clone() for k, v in learners[r].actor.state_dict().items()}
                self._algo[name] = learners[r].algo
                self._meta[name] = {
                    **meta,
                    "role": name,
                    "episodes": episodes,
                    "frames": frames,
                    "updates": learners[r].num_updates,
                    "eval": {"seed": self.seed, "episodes": self.episodes, **s},
                }
                _rl.save_policy_state(
                    self.out / f"policy_{name}_best.pt", learners[r].algo, self._best_actor[name], self._meta[name]
                )
            with open(self.path, "a", newline="") as f:
                csv.DictWriter(f, fieldnames=EVAL_FIELDS).writerow(row)
            rows[name] = row
        self.next = (episodes // self.every + 1) * self.every
        self.last = episodes
        return rows


def train(args) -> dict:
    """Run one training job; returns a summary dict (also written to ``summary.json``)."""
    for key in ("updates_per_frame", *PER_ROLE_RATES):
        rate = getattr(args, key, None)
        if rate is not None and not (math.isfinite(rate) and rate >= 0):
            raise SystemExit(f"--{key.replace('_', '-')} must be a finite number >= 0, not {rate}")
    resumed = _load_resume(args)
    carried = _carry_run_options(args, resumed["latest_config"] if resumed else {})
    if carried:
        print(
            "resume keeps the run's " + ", ".join(f"--{k.replace('_', '-')} {v}" for k, v in carried.items()),
            flush=True,
        )
    if args.bc_weight and args.algo == "sac":
        raise SystemExit("--bc-weight applies to td3 and ddpg (TD3+BC's normalisation)")
    if not (math.isfinite(args.bc_weight) and args.bc_weight >= 0):
        raise SystemExit(f"--bc-weight must be a finite number >= 0, not {args.bc_weight}")
    if args.bc_weight and not (args.evader_pilot_worlds or args.interceptor_pilot_worlds):
        raise SystemExit(
            "--bc-weight clones the pilot for the role(s) it flies in some worlds: give "
            "--interceptor-pilot-worlds or --evader-pilot-worlds"
        )
    if args.bc_states != "pilot" and not args.bc_weight:
        raise SystemExit(f"--bc-states {args.bc_states} chooses what --bc-weight clones: give --bc-weight")
    stand_ins = {Role.EVADER: args.evader_pilot_worlds, Role.INTERCEPTOR: args.interceptor_pilot_worlds}
    if any(stand_ins.values()):
        if args.self_play != "single":
            raise SystemExit("--evader-pilot-worlds/--interceptor-pilot-worlds apply to --self-play single only")
        if min(stand_ins.values()) < 0 or sum(stand_ins.values()) >= args.num_worlds:
            raise SystemExit(
                f"--evader-pilot-worlds {stand_ins[Role.EVADER]} and --interceptor-pilot-worlds "
                f"{stand_ins[Role.INTERCEPTOR]} must be >= 0 and leave at least one of the "
                f"{args.num_worlds} worlds to the two learners"
            )
    segment = resumed["segment"] if resumed else 0
    torch.manual_seed(args.seed + segment)
    np.random.seed(args.seed + segment)
    torch.set_num_threads(max(1, args.threads))
    try:  # torchrl < 0.15 name; 0.15 calls the single-process collector Collector
        from torchrl.collectors import SyncDataCollector
    except ImportError:  # pragma: no cover - depends on the torchrl version
        from torchrl.collectors import Collector as SyncDataCollector

    from .torchrl import UavEnv, UavMultiAgentEnv

    scenario = Scenario.parse(args.scenario)
    single = args.self_play == "single"
    if (single or args.create_session or args.session) and scenario != Scenario.INTERCEPT:
        raise SystemExit("--self-play/--create-session/--session apply to --scenario intercept only")
    if single and (args.create_session or args.session):
        raise SystemExit("--self-play single trains both roles here; it takes no --create-session/--session")
    role = Role.parse(args.role)
    roles = [Role.EVADER, Role.INTERCEPTOR] if single else [role]
    tag = "selfplay" if single else role.short_name
    if resumed:
        if args.out and args.out.resolve() != args.resume.resolve():
            raise SystemExit("--resume writes into the resumed run's folder; leave --out out or give the same folder")
        args.out = args.resume
        # (algo, scenario and seed were compared with the run's config.json.)
        if set(resumed["roles"]) != {r.short_name for r in roles}:
            raise SystemExit(
                f"{args.resume} holds checkpoints for {sorted(resumed['roles'])}; this run trains "
                f"{sorted(r.short_name for r in roles)}"
            )
    for key in PER_ROLE_RATES:
        if getattr(args, key, None) is not None and key.split("_")[0] not in {r.short_name for r in roles}:
            raise SystemExit(
                f"--{key.replace('_', '-')}: this run trains the {' and '.join(r.short_name for r in roles)} only"
            )
    if args.eval_every_episodes < 0 or args.eval_episodes <= 0:
        raise SystemExit("--eval-every-episodes must be >= 0 and --eval-episodes > 0")
    out = args.out or Path("runs") / f"{scenario.short_name}-{args.algo}-{tag}-s{args.seed}"
    out.mkdir(parents=True, exist_ok=True)
    settings = _parse_settings(args.settings)
    first_ck = next(iter(resumed["roles"].values())) if resumed else {}
    # Identifies the run across its segments (the buffer stamps carry it;
    # checkpoints of the first version have none).
    run_id = first_ck.get("run_id") or uuid.uuid4().hex
    best_states: dict[str, dict] = {}
    if resumed:
        # Evaluations after the checkpoint belong to a branch the resume drops.
        kept_evals = trim_eval_log(out / "eval.csv", int(first_ck["episodes"]))
        best_states = resume_best(out, roles, resumed["roles"], kept_evals)
    elif list(out.glob("checkpoint_*.pt")) and not args.overwrite:
        raise SystemExit(f"{out} holds a run: --resume {out} continues it, --overwrite starts a new one there")

    with contextlib.ExitStack() as stack:
        if getattr(args, "transport", None):
            # Every Client the envs open reads it; restored when the run ends.
            stack.enter_context(_environment("UAVSIM_TRANSPORT", args.transport))
        address = args.address
        if args.spawn_server:
            from .testing import running_server

            address = stack.enter_context(running_server(binary=args.server_bin)).address
        common = dict(address=address, seed=args.seed, observation_scaling=_rl.OBS_SCALING, settings=settings or None)
        if single:
            env = UavMultiAgentEnv(num_envs=args.num_worlds, **common)
        elif args.session:
            env = UavEnv(address=address, session=args.session, role=role, partner_wait=600.0)
        else:
            opponent = ("agent" if args.create_session else "baseline") if scenario == Scenario.INTERCEPT else None
            env = UavEnv(
                scenario=scenario, num_envs=args.num_worlds, role=role, opponent=opponent, partner_wait=600.0, **common
            )
        stack.callback(env.close)
        if not resumed:
            # A new run in an old folder (--overwrite): nothing of the old
            # run's may pass for this one's. Only now that the run has started.
            for old in _RUN_OUTPUTS:
                for f in out.glob(old):
                    if f.is_dir():
                        shutil.rmtree(f)
                    else:
                        f.unlink()
        if args.create_session:
            # The join ticket, not the bare id: the partner needs its secret.
            print(f"session: {env.join_ticket}", flush=True)
        n = env.num_envs
        cfg = _algo_config(args)
        # Worlds where the baseline pilot stands in for a role (self-play only).
        flown = pilot_worlds(n, stand_ins[Role.EVADER], stand_ins[Role.INTERCEPTOR])
        stand_in_worlds = flown[Role.EVADER] | flown[Role.INTERCEPTOR]
        pilot = None
        if single:
            from .evaluate import Pilot

            guards = env.spec_info.config.get("intercept", {}).get("target") == "evader_target"
            pilot = Pilot(interceptor_guards=guards)
        # --bc-weight clones the pilot's flights: a role the pilot does not fly keeps its plain loss.
        # Under --bc-states all the pilot labels every observation its learner samples.
        learners = {
            r: _rl.Learner(
                args.algo,
                cfg if flown[r].any() else replace(cfg, bc_weight=0.0),
                expert=_pilot_expert(pilot, r, env.spec_info.role(r).observation.scale) if flown[r].any() else None,
            )
            for r in roles
        }
        rates = {r: role_updates_per_frame(args, r) for r in roles}
        if resumed:
            # (Runs from before the per-role rates have none: their rate is --updates-per-frame.)
            was = resumed["latest_config"]
            for r in roles:
                prior = was.get(f"{r.short_name}_updates_per_frame")
                prior = was.get("updates_per_frame", args.updates_per_frame) if prior is None else prior
                if prior != rates[r]:
                    print(
                        f"resume changes the {r.short_name}'s gradient steps per frame from {prior} to {rates[r]}",
                        flush=True,
                    )
        # Frames collected while each role learns, and its steps taken (this segment).
        learn_frames = {r: 0 for r in roles}
        taken = {r: 0 for r in roles}
        if single:
            acting = {}
            for r in roles:
                acting[r.short_name] = learners[r].explore
                if flown[r].any():
                    scale = env.spec_info.role(r).observation.scale
                    acting[r.short_name] = _rl.StandInPolicy(
                        learners[r].explore, lambda o, r=r: pilot.act_as(r, o), flown[r], scale
                    )
            policy = _rl.GroupPolicy(acting)
        else:
            policy = learners[role].explore
        restored_buffers: dict[str, int] = {}
        if resumed:
            for r in roles:
                learners[r].load_state_dict(resumed["roles"][r.short_name]["train_state"])
                folder = out / f"buffer_{r.short_name}"
                want = {"run_id": run_id, "segment": segment - 1, "frames": resumed["frames"]}
                if "run_id" not in first_ck:  # (first-version checkpoint and stamp: no run id in either)
                    want = {k: v for k, v in want.items() if k != "run_id"}
                found, others = _rl.find_buffer(folder, want)
                if found is not None:
                    restored_buffers[r.short_name] = _rl.load_buffer(found, learners[r])
                    if found != folder:  # (killed between checkpoint and swap) the swap now
                        _rl.commit_buffer(folder)
                elif others:
                    print(
                        f"warning: {folder} was saved with another checkpoint ({others[0]}, this one is {want}); "
                        "the replay buffer starts empty",
                        file=sys.stderr,
                        flush=True,
                    )
        env.set_seed(args.seed + segment * _RESUME_SEED_STRIDE)
        fpb = n * args.steps_per_batch
        warm_up = 0 if resumed else args.init_random_frames  # (frames the collector acts at random)
        collector = SyncDataCollector(
            env,
            policy,
            frames_per_batch=fpb,
            total_frames=-1,
            init_random_frames=warm_up,
            device="cpu",
        )
        stack.callback(collector.shutdown)
        t_start = time.monotonic()
        # Wall time and frames count the whole run, across resumed segments.
        t0 = t_start - (resumed["wall_time_s"] if resumed else 0.0)
        logs = {
            r: _rl.EpisodeLog(
                out / "episodes.csv" if len(roles) == 1 else out / f"episodes_{r.short_name}.csv",
                n,
                algo=args.algo,
                scenario=scenario.short_name,
                role=r,
                seed=args.seed,
                t0=t0,
                start_episode=resumed["roles"][r.short_name]["episodes"] if resumed else 0,
                worlds=~stand_in_worlds,
            )
            for r in roles
        }
        # The episodes of the worlds a pilot flies, apart: the learned-vs-learned
        # log above (and --max-episodes, the evaluations) count none of them.
        # (a segment without pilot worlds carries the count on for a later one)
        pilot_episodes = {
            r: int(resumed["roles"][r.short_name].get("pilot_episodes", 0)) if resumed else 0 for r in roles
        }
        pilot_logs = {}
        if stand_in_worlds.any():
            pilot_logs = {
                r: _rl.EpisodeLog(
                    out / f"episodes_{r.short_name}_pilot.csv",
                    n,
                    algo=args.algo,
                    scenario=scenario.short_name,
                    role=r,
                    seed=args.seed,
                    t0=t0,
                    start_episode=pilot_episodes[r],
                    worlds=stand_in_worlds,
                )
                for r in roles
            }
        for lg in [*logs.values(), *pilot_logs.values()]:
            stack.callback(lg.close)
        evaluator = None
        if args.eval_every_episodes:
            from .envs import resolve_address

            where = resolve_address(address)  # (a list of replicas: the first serves the evaluations)
            evaluator = PeriodicEval(
                out,
                where if isinstance(where, str) else where[0],
                scenario,
                roles,
                every=args.eval_every_episodes,
                episodes=args.eval_episodes,
                seed=args.eval_seed,
                settings=settings or None,
                training_config=env.spec_info.config,
                restore=best_states,
                start_episode=logs[roles[0]].episodes,
            )
        meta = {
            "scenario": scenario.short_name,
            "seed": args.seed,
            "config": asdict(cfg),
            "segment": segment,
            "run_id": run_id,
        }
        config = {k: (str(v) if isinstance(v, Path) else v) for k, v in vars(args).items()}
        # A --session join ticket carries the session's join secret: the
        # files keep only its session id.
        argv = list(sys.argv)
        if args.session:
            config["session"] = env.session_id
            argv = [a.replace(args.session, env.session_id) for a in argv]
        config.update(session_id=env.session_id, num_worlds=n, argv=argv, torch=torch.__version__)
        name = f"config-resume-{segment}.json" if segment else "config.json"
        (out / name).write_text(json.dumps(config, indent=1))

        lead = roles[0]
        bar = None
        if not args.no_progress:
            from tqdm import tqdm

            bar = tqdm(
                total=args.max_episodes, unit="ep", dynamic_ncols=True, desc=f"{args.algo} {scenario.short_name} {tag}"
            )
        frames = resumed["frames"] if resumed else 0
        last_ck = t_start
        all_finite = True
        losses_seen: dict[str, dict[str, float]] = {}
        stop_reason = "max_episodes"

        def checkpoint(final: bool = False) -> None:
            for r in roles:
                m = {
                    **meta,
                    "role": r.short_name,
                    "frames": frames,
                    "episodes": logs[r].episodes,
                    "pilot_episodes": pilot_logs[r].episodes if r in pilot_logs else pilot_episodes[r],
                    "updates": learners[r].num_updates,
                    "wall_time_s": time.monotonic() - t0,
                }
                _rl.save_policy(out / f"policy_{r.short_name}.pt", learners[r], m)
                # The best evaluation so far travels with the training state
                # (and passes through a segment that does not evaluate).
                best = evaluator.state(r) if evaluator is not None else None
                if best is None:
                    best = best_states.get(r.short_name)
                buf = out / f"buffer_{r.short_name}"
                dumped = None
                if args.save_buffer:
                    try:
                        dumped = _rl.dump_buffer(
                            buf, learners[r], {"run_id": run_id, "segment": segment, "frames": frames}
                        )
                    except (OSError, RuntimeError) as exc:  # (disk full, say): the checkpoint still goes
                        print(f"warning: the replay buffer could not be saved: {exc}", file=sys.stderr, flush=True)
                _rl.save_full(out / f"checkpoint_{r.short_name}.pt", learners[r], {**m, "best_eval": best})
                if dumped:
                    _rl.commit_buffer(buf)
                elif not args.save_buffer and _rl.remove_buffer(buf):
                    # (a segment run with --no-save-buffer) an earlier
                    # segment's buffer matches no checkpoint from now on.
                    print(f"removed {buf.name}: the run no longer saves its replay buffer", flush=True)

        def evaluate_now() -> None:
            # An evaluation that fails (the server gone, say) costs its row,
            # never the run or its final checkpoint.
            try:
                ev = evaluator.run(learners, logs[lead].episodes, frames, time.monotonic() - t0, meta)
            except UavsimError as exc:
                print(
                    f"warning: evaluation at {logs[lead].episodes} episodes failed: {exc}", file=sys.stderr, flush=True
                )
                evaluator.skip(logs[lead].episodes)
                return
            if bar is None:
                print(
                    f"[{(time.monotonic() - t0) / 60:.1f} min] eval at {logs[lead].episodes} episodes: "
                    + " ".join(f"{k} success={v['success_rate']:.2f}" for k, v in ev.items()),
                    flush=True,
                )

        from .errors import UavsimError

        def batches():
            # A partner process that ends first closes or leaves the shared
            # session: stop cleanly (and still write the checkpoints).
            nonlocal stop_reason
            it = iter(collector)
            while True:
                try:
                    yield next(it)
                except StopIteration:
                    return
                except UavsimError as exc:
                    if not (args.session or args.create_session):
                        raise
                    stop_reason = f"session ended by the partner ({type(exc).__name__})"
                    return

        for batch in batches():
            # Batch of a [N]-batched env: [N, T], time last.
            frames += batch.numel()
            for r in roles:
                if single:
                    flat = _rl.group_transitions(batch, r.short_name)
                else:
                    flat = _rl.transitions(batch)
                if single:
                    # Which transitions the pilot flew (none in the random warm-up), for --bc-weight.
                    # Set in every self-play batch: a resume may change the pilot worlds, and a
                    # restored buffer's rows must all carry the flag.
                    piloted = flown[r] & (frames - batch.numel() >= warm_up)
                    flat.set("pilot", torch.as_tensor(piloted).reshape(n, 1).expand(batch.shape).clone())
                nxt = flat.get("next")
                for lg in (logs[r], pilot_logs.get(r)):
                    if lg is not None:
                        lg.add(
                            nxt.get("reward").squeeze(-1).numpy(),
                            nxt.get("done").squeeze(-1).numpy(),
                            batch.get(("next", "outcome")).squeeze(-1).numpy(),
                            frames,
                        )
                learners[r].extend(flat)
                if frames >= args.init_random_frames and len(learners[r].buffer) >= cfg.batch_size:
                    learn_frames[r] += batch.numel()
                    k = updates_due(learn_frames[r], rates[r]) - taken[r]
                else:
                    k = 0
                if k > 0:
                    taken[r] += k
                    ls = learners[r].update(k)
                    losses_seen[r.short_name] = ls
                    all_finite &= _finite(ls)
            el = time.monotonic() - t0
            eps = logs[lead].episodes
            if bar is not None:
                bar.n = min(eps, args.max_episodes)
                post = {"succ": f"{logs[lead].rate('success'):.2f}", "wsps": f"{frames / max(el, 1e-9):.0f}"}
                if single:
                    post["icpt"] = f"{logs[Role.INTERCEPTOR].rate('success'):.2f}"
                ls = losses_seen.get(lead.short_name, {})
                for k in ("loss_qvalue", "loss_value", "loss_actor"):
                    if k in ls:
                        post[k.replace("loss_", "L")] = f"{ls[k]:.3g}"
                bar.set_postfix(post, refresh=False)
                bar.refresh()
            if evaluator is not None and evaluator.due(eps):
                evaluate_now()
            if time.monotonic() - last_ck > args.checkpoint_minutes * 60:
                checkpoint()
                last_ck = time.monotonic()
                if bar is None:
                    print(
                        f"[{el / 60:.1f} min] frames={frames} episodes={eps} success={logs[lead].rate('success'):.3f} "
                        f"losses={losses_seen}",
                        flush=True,
                    )
            if eps >= args.max_episodes:
                break
            if args.max_frames and frames >= args.max_frames:
                stop_reason = "max_frames"
                break
            if args.max_wall_minutes and time.monotonic() - t_start >= args.max_wall_minutes * 60:
                stop_reason = "max_wall_minutes"
                break
        if bar is not None:
            bar.close()
        if evaluator is not None and evaluator.last != logs[lead].episodes:
            evaluate_now()
        checkpoint(final=True)
        summary = {
            "stop_reason": stop_reason,
            "frames": frames,
            "wall_time_s": round(time.monotonic() - t0, 1),
            "segment": segment,
            "restored_buffer": restored_buffers,
            "episodes": {r.short_name: logs[r].episodes for r in roles},
            "updates": {r.short_name: learners[r].num_updates for r in roles},
            "updates_per_frame": {r.short_name: rates[r] for r in roles},
            "pilot_worlds": {r.short_name: int(flown[r].sum()) for r in roles},
            "pilot_episodes": {r.short_name: lg.episodes for r, lg in pilot_logs.items()},
            "success_last200": {r.short_name: logs[r].rate("success") for r in roles},
            "losses": losses_seen,
            "losses_finite": bool(all_finite),
            "best_eval": dict(evaluator.best) if evaluator is not None else None,
            "out": str(out),
        }
        (out / "summary.json").write_text(json.dumps(summary, indent=1))
        return summary


def _sigterm(signum, frame):  # pragma: no cover - signal path
    raise SystemExit(128 + signum)


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    import signal

    signal.signal(signal.SIGTERM, _sigterm)  # so a spawned server is stopped too
    summary = train(args)
    print(json.dumps(summary), flush=True)
    return 0 if summary["losses_finite"] else 1


if __name__ == "__main__":
    sys.exit(main())
