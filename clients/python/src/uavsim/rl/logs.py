"""The per-episode training log (``episodes*.csv``) and the evaluation log (``eval.csv``)."""

from __future__ import annotations

import csv
import os
import time
from pathlib import Path

import numpy as np

from ..enums import Outcome, Role

CSV_FIELDS = [
    "episode",
    "wall_time_s",
    "frames",
    "algo",
    "scenario",
    "role",
    "seed",
    "world",
    "length",
    "return",
    "final_reward",
    "outcome",
    "success",
    "intercepted",
    "crashed",
    "timeout",
]

_CRASH = {
    Role.EVADER: {Outcome.EVADER_OUT_OF_BOUNDS, Outcome.EVADER_SPIN},
    Role.INTERCEPTOR: {Outcome.INTERCEPTOR_OUT_OF_BOUNDS, Outcome.INTERCEPTOR_SPIN},
}

#: How many of the latest episodes the running rates cover.
RECENT = 200


def outcome_flags(role: Role, outcome: int) -> dict:
    """success / intercepted / crashed / timeout of one finished episode, seen from ``role``."""
    o = Outcome(int(outcome))
    success = o == Outcome.REACHED if role == Role.EVADER else o == Outcome.INTERCEPTED
    return {
        "success": int(success),
        "intercepted": int(o == Outcome.INTERCEPTED),
        "crashed": int(o in _CRASH[role]),
        "timeout": int(o == Outcome.TIME_LIMIT),
    }


def _rewrite(path: Path, fields: list[str], rows: list[dict]) -> None:
    """Replace a CSV's rows through a temporary file, so that its history survives a failure here."""
    tmp = path.with_suffix(".csv.tmp")
    with open(tmp, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=fields)
        w.writeheader()
        w.writerows(rows)
    os.replace(tmp, path)


class EpisodeLog:
    """Accumulates per-world returns over collector batches and writes one CSV row per finished episode."""

    def __init__(
        self,
        path: Path,
        num_worlds: int,
        *,
        algo: str,
        scenario: str,
        role: Role,
        seed: int,
        t0: float,
        start_episode: int = 0,
        worlds: np.ndarray | None = None,
    ):
        """``start_episode > 0`` continues an existing log (a resumed run): rows
        are appended and numbered from ``start_episode + 1``; rows beyond it
        (written after the checkpoint being resumed) are dropped first.
        ``worlds`` (bool [N]): log the episodes of these worlds only (default: all).
        ``t0``: the ``time.monotonic()`` the run's wall time counts from."""
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        kept: list[dict] = []
        if start_episode:
            with open(self.path, newline="") as f:
                kept = [r for r in csv.DictReader(f) if int(r["episode"]) <= start_episode]
            if len(kept) != start_episode:
                raise ValueError(f"{self.path} has {len(kept)} episodes, the checkpoint {start_episode}")
            _rewrite(self.path, CSV_FIELDS, kept)
            self._f = open(self.path, "a", newline="")
            self._w = csv.DictWriter(self._f, fieldnames=CSV_FIELDS)
        else:
            self._f = open(self.path, "w", newline="")
            self._w = csv.DictWriter(self._f, fieldnames=CSV_FIELDS)
            self._w.writeheader()
        self.ret = np.zeros(num_worlds)
        self.len = np.zeros(num_worlds, dtype=np.int64)
        self.worlds = np.ones(num_worlds, dtype=bool) if worlds is None else np.asarray(worlds, dtype=bool)
        self.meta = {"algo": algo, "scenario": scenario, "role": role.short_name, "seed": seed}
        self.role = role
        self.t0 = t0
        self.episodes = start_episode
        flags = ("success", "intercepted", "crashed", "timeout")
        self.recent: list[dict] = [{**r, **{k: float(r[k]) for k in flags}} for r in kept[-RECENT:]]

    def add(self, reward: np.ndarray, done: np.ndarray, outcome: np.ndarray, frames: int) -> None:
        """``reward``, ``done``, ``outcome`` of shape [N, T] (time last)."""
        now = time.monotonic() - self.t0
        for t in range(reward.shape[1]):
            self.ret += reward[:, t]
            self.len += 1
            for i in np.flatnonzero(done[:, t]):
                if self.worlds[i]:
                    row = {
                        "episode": self.episodes + 1,
                        "wall_time_s": round(now, 2),
                        "frames": frames,
                        **self.meta,
                        "world": int(i),
                        "length": int(self.len[i]),
                        "return": round(float(self.ret[i]), 4),
                        "final_reward": round(float(reward[i, t]), 4),
                        "outcome": Outcome(int(outcome[i, t])).short_name,
                        **outcome_flags(self.role, outcome[i, t]),
                    }
                    self.episodes += 1
                    self._w.writerow(row)
                    self.recent.append(row)
                self.ret[i] = 0.0
                self.len[i] = 0
        self.recent = self.recent[-RECENT:]
        self._f.flush()

    def add_batch(self, flat, batch, frames: int) -> None:
        """:meth:`add` from a role's transitions ``flat`` and the collector batch (for the outcome)."""
        nxt = flat.get("next")
        self.add(
            nxt.get("reward").squeeze(-1).cpu().numpy(),
            nxt.get("done").squeeze(-1).cpu().numpy(),
            batch.get(("next", "outcome")).squeeze(-1).cpu().numpy(),
            frames,
        )

    def rate(self, key: str) -> float:
        """Mean of ``key`` over the last (up to) 200 episodes."""
        return float(np.mean([r[key] for r in self.recent])) if self.recent else float("nan")

    def close(self) -> None:
        """Close the file."""
        self._f.close()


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
#: The columns of an evaluation's summary (:func:`uavsim.rl.evaluate.summarize`) that ``eval.csv`` keeps.
EVAL_RATES = EVAL_FIELDS[7:15]


def trim_eval_log(path: Path, episodes: int) -> None:
    """Keep the rows of ``eval.csv`` up to ``episodes`` (a resumed checkpoint's count)."""
    if path.exists():
        with open(path, newline="") as f:
            kept = [r for r in csv.DictReader(f) if int(r["episodes"]) <= episodes]
        _rewrite(path, EVAL_FIELDS, kept)
