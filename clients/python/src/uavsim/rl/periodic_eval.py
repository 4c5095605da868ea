"""Periodic deterministic evaluations during training (``--eval-every-episodes``), a :class:`Hook`.

Every ``every`` training episodes each role's deterministic policy (SAC: the
mode; TD3/DDPG: no noise) flies a fixed set of ``episodes`` episodes (one
session seeded ``seed``; in intercept the other role is the server's pilot,
also in self-play, so that every evaluation has the same yardstick). One row
per role and evaluation goes to ``eval.csv``; the best so far (success rate,
then mean final reward) is saved as ``policy_<role>_best.pt`` and travels in
the training checkpoints, so that a resumed run carries it on: ``eval.csv``,
the best file and the checkpoint then agree even after a kill between two
checkpoints. A failed evaluation is logged and skipped.
"""

from __future__ import annotations

import csv
import math
import sys
import time
from pathlib import Path

from ..enums import Role
from ..envs import resolve_address
from ..errors import UavsimError
from . import evaluate
from .checkpoint import save_policy_state
from .hooks import Hook, Run
from .logs import EVAL_FIELDS, EVAL_RATES, trim_eval_log
from .policies import actor_policy


def resume_best(out: Path, roles: list[Role], checkpoints: dict[str, dict]) -> dict[str, dict]:
    """The best evaluation of each role as of the resumed checkpoints (their ``best_eval``),
    and ``policy_<role>_best.pt`` rewritten to match them (removed where they have none: it
    belongs to a branch the resume drops)."""
    states = {}
    for r in roles:
        path = out / f"policy_{r.short_name}_best.pt"
        st = checkpoints[r.short_name]["best_eval"]
        if st is None:
            if path.exists():
                print(
                    f"warning: {path.name} is not the resumed checkpoint's best; removed", file=sys.stderr, flush=True
                )
                path.unlink()
            continue
        save_policy_state(path, st["algo"], st["actor"], st["meta"])
        states[r.short_name] = st
    return states


def restore_evaluations(run: Run) -> dict[str, dict]:
    """On resume, whether or not this segment evaluates: ``eval.csv`` trimmed to the checkpoint
    (later rows belong to a branch the resume drops) and the best policies restored from it."""
    trim_eval_log(run.out / "eval.csv", run.resumed["episodes"])
    return resume_best(run.out, run.roles, run.resumed["roles"])


def _key(row: dict):
    final = float(row["mean_final_reward"])
    return (float(row["success_rate"]), final if math.isfinite(final) else -math.inf)


class PeriodicEval(Hook):
    """Evaluates each role's deterministic policy every ``every`` training episodes and keeps the best."""

    def __init__(
        self,
        out: Path,
        address: str,
        scenario,
        roles: list[Role],
        *,
        every: int,
        episodes: int,
        seed: int,
        settings,
        training_config: dict | None = None,
        restore: dict[str, dict] | None = None,
        start_episode: int = 0,
        action_repeat: int = 1,
        dimensions: int = 2,
    ):
        """``restore``: the best states of a resumed run (:func:`resume_best`);
        ``training_config``: the training session's effective config, which the
        evaluation sessions must share; ``action_repeat``: the training session's, which the
        evaluations fly the policy with."""
        if every <= 0 or episodes <= 0:
            raise ValueError("PeriodicEval needs every > 0 and episodes > 0")
        self.out, self.address, self.scenario, self.roles = out, address, scenario, roles
        self.every, self.episodes, self.seed, self.settings = every, episodes, seed, settings
        self.action_repeat, self.dimensions = int(action_repeat), int(dimensions)
        self.path = out / "eval.csv"
        if not start_episode or not self.path.exists():
            with open(self.path, "w", newline="") as f:
                csv.DictWriter(f, fieldnames=EVAL_FIELDS).writeheader()
        #: The best state of each role: {"row", "actor", "algo", "meta"}.
        self.states: dict[str, dict] = {}
        for name, st in (restore or {}).items():
            row = st["row"]
            if (row["eval_seed"], row["eval_episodes"]) != (seed, episodes):
                raise SystemExit(
                    f"the run's best {name} policy was evaluated with --eval-seed {row['eval_seed']} "
                    f"--eval-episodes {row['eval_episodes']}; its evaluations can only go on with the same "
                    "(or start a new run)"
                )
            self.states[name] = st
        self.next = (start_episode // every + 1) * every
        with open(self.path, newline="") as f:
            self.last = max((int(r["episodes"]) for r in csv.DictReader(f)), default=-1)
        self.scale = {}
        for r in roles:
            self.scale[r], config = evaluate.obs_scale(
                address, scenario, r, settings, with_config=True, dimensions=self.dimensions
            )
            if training_config is not None and config != training_config:
                raise SystemExit(
                    "the evaluation sessions would not run the training session's task: pass "
                    "the same --set as the process that created the session"
                )

    @classmethod
    def for_run(cls, run: Run, address, settings, restore: dict[str, dict]) -> PeriodicEval:
        """The evaluations ``run``'s ``--eval-*`` options ask for; ``restore``: the resumed best
        states (:func:`restore_evaluations`)."""
        where = resolve_address(address)  # (a list of replicas: the first serves the evaluations)
        return cls(
            run.out,
            where if isinstance(where, str) else where[0],
            run.scenario,
            run.roles,
            every=run.args.eval_every_episodes,
            episodes=run.args.eval_episodes,
            seed=run.args.eval_seed,
            settings=settings,
            training_config=run.env.spec_info.config,
            restore=restore,
            start_episode=run.resumed["episodes"] if run.resumed else 0,
            action_repeat=run.env.spec_info.action_repeat,
            dimensions=run.env.spec_info.dimensions,
        )

    @property
    def best(self) -> dict[str, dict]:
        """The best row of each role so far."""
        return {name: st["row"] for name, st in self.states.items()}

    def due(self, episodes: int) -> bool:
        """Whether the run has passed the next evaluation point."""
        return episodes >= self.next

    def skip(self, episodes: int) -> None:
        """Give up the evaluation due at ``episodes`` (it failed): the next one is at the next point."""
        self.next = (episodes // self.every + 1) * self.every

    def run(self, learners: dict, episodes: int, frames: int, wall_time_s: float, meta: dict) -> dict[str, dict]:
        """Evaluate every role now; returns the rows written, by role name."""
        rows = {}
        for r in self.roles:
            t = time.monotonic()
            policy = evaluate.normalized(actor_policy(learners[r].actor), self.scale[r])
            res = evaluate.run_episodes(
                self.address,
                self.scenario,
                self.episodes,
                self.seed,
                {r: policy},
                settings=self.settings,
                action_repeat=self.action_repeat,
                dimensions=self.dimensions,
            )
            s = evaluate.summarize(res, r)
            row = {
                "episodes": episodes,
                "frames": frames,
                "updates": learners[r].num_updates,
                "wall_time_s": round(wall_time_s, 2),
                "role": r.short_name,
                "eval_seed": self.seed,
                "eval_episodes": self.episodes,
                **{k: round(s[k], 6) for k in EVAL_RATES},
                "eval_wall_s": round(time.monotonic() - t, 2),
                "best": 0,
            }
            name = r.short_name
            if name not in self.states or _key(row) > _key(self.states[name]["row"]):
                row["best"] = 1
                st = {
                    "row": row,
                    "actor": {k: v.detach().clone() for k, v in learners[r].actor.state_dict().items()},
                    "algo": learners[r].algo,
                    "meta": {
                        **meta,
                        "role": name,
                        "episodes": episodes,
                        "frames": frames,
                        "updates": learners[r].num_updates,
                        "eval": {"seed": self.seed, "episodes": self.episodes, **s},
                    },
                }
                self.states[name] = st
                save_policy_state(self.out / f"policy_{name}_best.pt", st["algo"], st["actor"], st["meta"])
            with open(self.path, "a", newline="") as f:
                csv.DictWriter(f, fieldnames=EVAL_FIELDS).writerow(row)
            rows[name] = row
        self.next = (episodes // self.every + 1) * self.every
        self.last = episodes
        return rows

    def _evaluate_now(self, run: Run, quiet: bool) -> None:
        # An evaluation that fails (the server gone, say) costs its row, never
        # the run or its final checkpoint.
        eps = run.logs[run.lead].episodes
        try:
            ev = self.run(run.learners, eps, run.frames, time.monotonic() - run.t0, run.meta)
        except UavsimError as exc:
            print(f"warning: evaluation at {eps} episodes failed: {exc}", file=sys.stderr, flush=True)
            self.skip(eps)
            return
        if not quiet:
            print(
                f"[{(time.monotonic() - run.t0) / 60:.1f} min] eval at {eps} episodes: "
                + " ".join(f"{k} success={v['success_rate']:.2f}" for k, v in ev.items()),
                flush=True,
            )

    def after_batch(self, run: Run) -> None:
        """Evaluate when the run has passed the next evaluation point."""
        if self.due(run.logs[run.lead].episodes):
            self._evaluate_now(run, quiet=not run.args.no_progress)

    def finish(self, run: Run) -> None:
        """A last evaluation of the final policies, unless one was just made."""
        if self.last != run.logs[run.lead].episodes:
            self._evaluate_now(run, quiet=not run.args.no_progress)

    def training_state(self, run: Run, role) -> dict:
        """The best state travels with the training state."""
        return {"best_eval": self.states.get(role.short_name)}

    def summary(self, run: Run) -> dict:
        """The best row of each role."""
        return {"best_eval": self.best}
