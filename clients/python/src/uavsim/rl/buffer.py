"""Collector batches into the transitions the losses learn from, and replay-buffer dumps.

A dump goes in two steps either side of the checkpoint it belongs to
(:func:`dump_buffer` into ``<path>.tmp``, then :func:`commit_buffer`), so that a
run killed at any moment leaves, in ``path`` or ``<path>.tmp``, a complete
buffer stamped with its checkpoint (see :func:`find_buffer`).
"""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

from tensordict import TensorDict, TensorDictBase

BUFFER_STAMP = "uavsim.json"


def transitions(td: TensorDictBase) -> TensorDict:
    """The keys the losses need, from a collector batch of a single-role env (any batch shape)."""
    nxt = td.get("next")
    return TensorDict(
        {
            "observation": td.get("observation"),
            "action": td.get("action"),
            "next": TensorDict(
                {k: nxt.get(k) for k in ("observation", "reward", "done", "terminated")}, batch_size=td.batch_size
            ),
        },
        batch_size=td.batch_size,
    )


def group_transitions(td: TensorDictBase, group: str) -> TensorDict:
    """Flat transitions of one group of a :class:`uavsim.torchrl.UavMultiAgentEnv` batch."""
    g = td.get(group)
    ng = td.get(("next", group))

    def sq(t):  # [.., 1, k] -> [.., k]: one agent per group
        return t.squeeze(-2)

    return TensorDict(
        {
            "observation": sq(g.get("observation")),
            "action": sq(g.get("action")),
            "next": TensorDict(
                {
                    "observation": sq(ng.get("observation")),
                    "reward": sq(ng.get("reward")),
                    # Both roles' episodes end together.
                    "done": td.get(("next", "done")),
                    "terminated": sq(ng.get("terminated")),
                },
                batch_size=td.batch_size,
            ),
        },
        batch_size=td.batch_size,
    )


def _sibling(path: Path, suffix: str) -> Path:
    return path.with_name(path.name + suffix)


def dump_buffer(path: Path, buffer, stamp: dict) -> Path | None:
    """Write ``buffer`` (torchrl's ``dumps``) into ``<path>.tmp``, stamped with
    ``stamp`` (the checkpoint it goes with) once complete; :func:`commit_buffer`
    then swaps it in. Returns the folder, or None for an empty buffer (nothing written)."""
    if len(buffer) == 0:
        return None
    tmp = _sibling(Path(path), ".tmp")
    shutil.rmtree(tmp, ignore_errors=True)
    buffer.dumps(tmp)
    (tmp / BUFFER_STAMP).write_text(json.dumps(stamp))
    return tmp


def commit_buffer(path: Path) -> None:
    """Swap ``<path>.tmp`` (from :func:`dump_buffer`) in as ``path``."""
    path = Path(path)
    old = _sibling(path, ".old")
    shutil.rmtree(old, ignore_errors=True)
    if path.exists():
        os.replace(path, old)
    os.replace(_sibling(path, ".tmp"), path)
    shutil.rmtree(old, ignore_errors=True)


def buffer_stamp(path: Path) -> dict | None:
    """The stamp of a buffer folder written by :func:`dump_buffer`, or None."""
    f = Path(path) / BUFFER_STAMP
    return json.loads(f.read_text()) if f.is_file() else None


def remove_buffer(path: Path) -> bool:
    """Delete a saved buffer (``path`` and its ``.tmp`` and ``.old`` companions); True if there was one."""
    path = Path(path)
    found = False
    for p in (path, _sibling(path, ".tmp"), _sibling(path, ".old")):
        if p.exists():
            found = True
            shutil.rmtree(p, ignore_errors=True)
    return found


def find_buffer(path: Path, stamp: dict) -> tuple[Path | None, list[dict]]:
    """The folder among ``path`` and ``<path>.tmp`` whose stamp is ``stamp`` (None if none), and the
    other stamps found."""
    path = Path(path)
    seen = []
    # (.old never holds the newest checkpoint's buffer: commit_buffer moves the
    # previous one there, after the new one is complete in .tmp)
    for cand in (path, _sibling(path, ".tmp")):
        st = buffer_stamp(cand)
        if st is None:
            continue
        if st == stamp:
            return cand, seen
        seen.append(st)
    return None, seen


def load_buffer(path: Path, buffer) -> int:
    """Refill ``buffer`` from a :func:`dump_buffer` folder; returns its length."""
    buffer.loads(Path(path))
    return len(buffer)
