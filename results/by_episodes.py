"""Reached / intercepted shares of a run's training episodes, by window: the
"training episodes by 200" tables of results/README.md.

    python results/by_episodes.py runs_honest/intercept-sac-ar4-r16-s1/episodes_evader.csv.gz
    python results/by_episodes.py LOG --start 1584   # one span: here, SAC seed 0's resumed segment
    python results/by_episodes.py LOG --frames 200000 --first-frame 20000   # the ghost runs' phases

Reads the evader's (or fly_to_point's) episode log, gzipped or not.
"""

from __future__ import annotations

import argparse
import csv
import gzip
from pathlib import Path


def shares(rows: list[dict]) -> tuple[float, float]:
    """Percent of `rows` that reached the target and that were intercepted."""
    reached = sum(r["success"] == "1" for r in rows)
    intercepted = sum(r["intercepted"] == "1" for r in rows)
    return 100 * reached / len(rows), 100 * intercepted / len(rows)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("log", type=Path)
    p.add_argument("--window", type=int, default=200)
    p.add_argument("--start", type=int, help="first episode of one span (with --stop)")
    p.add_argument("--stop", type=int, help="episode after the span's last")
    p.add_argument(
        "--frames",
        type=int,
        help="windows of this many collected frames instead (by the log's frames column, the frame "
        "count when each episode ended), from --first-frame: a ghost run's phases",
    )
    p.add_argument("--first-frame", type=int, default=0)
    args = p.parse_args(argv)
    opener = gzip.open if args.log.suffix == ".gz" else open
    with opener(args.log, "rt", newline="") as f:
        rows = list(csv.DictReader(f))
    if args.frames:
        ends = [int(r["frames"]) for r in rows]
        edges = range(args.first_frame, max(ends) + args.frames, args.frames)
        for lo in edges:
            span = [r for r, f in zip(rows, ends) if lo < f <= lo + args.frames]
            if span:
                r, i = shares(span)
                print(f"frames {lo:,}-{lo + args.frames:,}: reached {r:.1f}%, intercepted {i:.1f}% ({len(span)} episodes)")
        return 0
    if args.start is not None:
        spans = [(args.start, min(args.stop or len(rows), len(rows)))]
    else:
        spans = [(i, min(i + args.window, len(rows))) for i in range(0, len(rows), args.window)]
    for a, b in spans:
        r, i = shares(rows[a:b])
        print(f"{a:,}-{b - 1:,}: reached {r:.0f}%, intercepted {i:.0f}% ({b - a} episodes)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
