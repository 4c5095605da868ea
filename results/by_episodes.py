"""Reached / intercepted shares of a run's training episodes, by window: the
"training episodes by 200" tables of results/README.md.

    python results/by_episodes.py runs_honest/intercept-sac-ar4-r16-s1/episodes_evader.csv.gz
    python results/by_episodes.py LOG --start 1584   # one span: here, SAC seed 0's resumed segment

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
    args = p.parse_args(argv)
    opener = gzip.open if args.log.suffix == ".gz" else open
    with opener(args.log, "rt", newline="") as f:
        rows = list(csv.DictReader(f))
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
