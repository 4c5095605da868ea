"""Policy and training checkpoints, and resuming a run from them.

``policy_<role>.pt`` holds the actor alone (its ``state_dict``, what is needed
to rebuild it, and the run's counters): what :mod:`uavsim.rl.evaluate` loads.
``checkpoint_<role>.pt`` (``--save-critics`` only) adds the critics, targets
and optimizers: what ``--resume`` needs.
"""

from __future__ import annotations

import json
import os
import shutil
from dataclasses import asdict
from pathlib import Path

import torch
from tensordict import TensorDict

from .algorithms import OBS_SCALING, Learner, make_actor
from .options import AlgoConfig

CHECKPOINT_FORMAT = "uavsim-policy-v1"

#: What a run writes into its folder (removed when --overwrite starts a new one there).
RUN_OUTPUTS = (
    "checkpoint_*.pt",
    "policy_*.pt",
    "episodes*.csv",
    "eval.csv",
    "config.json",
    "config-resume-*.json",
    "summary.json",
    "buffer_*",
)

#: Options a resume carries over from the run unless given again, with their defaults for a fresh run.
CARRIED_OPTIONS = {
    "save_critics": False,
    "save_buffer": False,
    "eval_every_episodes": 0,
    "eval_episodes": 100,
    "eval_seed": 3000,
}

#: Options that shape the run: a resume must give the run's own (Adam would
#: silently restore the old learning rates, for one). Limits, output and
#: transport may change.
FIXED_OPTIONS = (
    "algo",
    "scenario",
    "seed",
    "role",
    "self_play",
    "create_session",
    "num_worlds",
    "steps_per_batch",
    "updates_per_frame",
    *asdict(AlgoConfig()),
)

_MISSING = object()


def _atomic_save(obj: dict, path: Path) -> None:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(path.suffix + ".tmp")
    torch.save(obj, tmp)
    os.replace(tmp, path)


def save_policy_state(path: Path, algo: str, actor_state: dict, meta: dict) -> None:
    """A policy checkpoint from an actor ``state_dict`` (the live one or a kept copy)."""
    _atomic_save(
        {"format": CHECKPOINT_FORMAT, "algo": algo, "observation_scaling": OBS_SCALING, "actor": actor_state, **meta},
        path,
    )


def save_policy(path: Path, learner: Learner, meta: dict) -> None:
    """Small checkpoint: the actor's state_dict and what is needed to rebuild it."""
    save_policy_state(path, learner.algo, learner.actor.state_dict(), meta)


def save_full(path: Path, learner: Learner, meta: dict) -> None:
    """Training checkpoint: actor, critics, targets and optimizers (state_dicts)."""
    save_policy_state(path, learner.algo, learner.actor.state_dict(), {"train_state": learner.state_dict(), **meta})


def network_dims(algo: str, actor_state: dict) -> tuple[int, int]:
    """(observations, actions) of an actor from its ``state_dict``: the first layer's inputs
    and the last layer's outputs (SAC's last layer gives a mean and a scale per action)."""
    weights = [v for k, v in actor_state.items() if k.endswith("weight") and v.dim() == 2]
    out = int(weights[-1].shape[0])
    return int(weights[0].shape[1]), out // 2 if algo == "sac" else out


def load_policy(path: Path, device: torch.device | str = "cpu"):
    """(actor module in eval mode on ``device``, checkpoint dict) from a policy or training checkpoint."""
    ck = torch.load(Path(path), map_location="cpu", weights_only=False)
    if ck.get("format") != CHECKPOINT_FORMAT:
        raise ValueError(f"{path} is not a uavsim policy checkpoint")
    obs_dim, act_dim = network_dims(ck["algo"], ck["actor"])
    actor = make_actor(ck["algo"], obs_dim, act_dim, device=device)
    with torch.no_grad():  # (sets the lazy shapes)
        actor(TensorDict({"observation": torch.zeros(1, obs_dim, device=device)}, batch_size=[1]))
    actor.load_state_dict(ck["actor"])
    actor.eval()
    return actor, ck


def clear_outputs(out: Path) -> None:
    """Remove what an earlier run left in ``out`` (``--overwrite``): nothing of it may pass for the new run's."""
    for pattern in RUN_OUTPUTS:
        for f in out.glob(pattern):
            if f.is_dir():
                shutil.rmtree(f)
            else:
                f.unlink()


def carry_options(args, latest: dict, defaults: dict) -> dict[str, object]:
    """Fill the options of ``defaults`` left out (None): from ``latest`` (a resumed run's
    latest arguments) where it has them, else the defaults. Returns those taken from the run."""
    carried = {}
    for key, default in defaults.items():
        if getattr(args, key, None) is not None:
            continue
        if latest.get(key) is not None:
            setattr(args, key, latest[key])
            carried[key] = latest[key]
        else:
            setattr(args, key, default)
    return carried


def _flag(key: str) -> str:
    return "--" + key.replace("_", "-")


def load_resume(args, *, fixed: dict[str, object], experiments: list[str]) -> dict | None:
    """The checkpoints of ``--resume DIR`` by role, the counters they agree on and the run's
    latest arguments; refuses (SystemExit) a run this command would not continue as it was.

    ``fixed``: options beyond :data:`FIXED_OPTIONS` that must be the run's (an
    experiment's), each with the value a run without it had. ``experiments``:
    the names of this command's experiments; each of the run's must be among them."""
    if not args.resume:
        return None
    d = Path(args.resume)
    cks = {}
    for role in ("evader", "interceptor"):
        path = d / f"checkpoint_{role}.pt"
        if path.exists():
            ck = torch.load(path, map_location="cpu", weights_only=False)
            if ck.get("format") != CHECKPOINT_FORMAT or "train_state" not in ck:
                raise SystemExit(f"{path} is not a uavsim training checkpoint")
            cks[role] = ck
    if not cks:
        raise SystemExit(
            f"--resume {d}: no checkpoint_<role>.pt there; only a run saved with --save-critics can be "
            "resumed (policy_<role>.pt holds the actor alone)"
        )
    first = next(iter(cks.values()))
    if len({(int(ck["segment"]), int(ck["frames"])) for ck in cks.values()}) != 1:
        raise SystemExit(f"--resume {d}: the checkpoints of the two roles were written at different times")
    segment = int(first["segment"])
    try:
        before = json.loads((d / "config.json").read_text())
        latest = json.loads((d / (f"config-resume-{segment}.json" if segment else "config.json")).read_text())
    except (OSError, ValueError) as exc:
        raise SystemExit(f"--resume {d}: the run's arguments cannot be read ({exc})") from None
    missing = [e for e in latest.get("experiments", []) if e not in experiments]
    if missing:
        raise SystemExit(
            f"--resume {d}: the run was made with the experiment {', '.join(missing)}; resume it with "
            f"clients/python/experiments/{missing[0]}.py"
        )
    now = vars(args)
    # (action_repeat, dimensions: runs from before the options decided every period, in 2-D)
    wanted = {**{k: _MISSING for k in FIXED_OPTIONS}, "action_repeat": 1, "dimensions": 2, **fixed}
    differ = {k: before.get(k, v) for k, v in wanted.items() if before.get(k, v) != now.get(k)}
    if sorted(before.get("settings") or []) != sorted(args.settings or []):
        differ["set"] = before.get("settings")
    if differ:
        was = " ".join(f"{_flag(k)} {'(none recorded)' if v is _MISSING else v}" for k, v in differ.items())
        raise SystemExit(f"--resume {d}: the run was made with {was}; resume it with the same arguments")
    if args.max_episodes and int(first["episodes"]) >= args.max_episodes:
        raise SystemExit(
            f"--resume {d}: the run already has {first['episodes']} episodes (--max-episodes "
            f"{args.max_episodes}); raise the limit to go on"
        )
    for role in cks:
        log = d / ("episodes.csv" if len(cks) == 1 else f"episodes_{role}.csv")
        if not log.exists():
            raise SystemExit(f"--resume {d}: {log.name} is missing")
    return {
        "roles": cks,
        "latest_config": latest,
        "segment": segment + 1,
        "run_id": first["run_id"],
        "episodes": int(first["episodes"]),
        "frames": int(first["frames"]),
        "wall_time_s": float(first["wall_time_s"]),
    }
