"""Frames per second of ``uavsim.render.Renderer`` at 640x480 (the rendering
goal is at least 200), on a synthetic evade flight of ``--steps`` steps: a
trail that long, D with v_D, the opponent and the Bezier estimate.

    python bench/render_bench.py [--steps 2000] [--frames 300]

Prints one JSON line: frames, seconds, frames/s, whether the Bezier curve was
drawn (it needs the native extension), and the load average.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "clients" / "python" / "src"))

from uavsim.render import Renderer  # noqa: E402


def synthetic(k: int) -> np.ndarray:
    """A raw evader observation k steps into a looping flight towards D."""
    t = 0.05 * k
    return np.array(
        [1200 + 200 * math.sin(t / 9), 0.1, 0.2, 0.05 * math.sin(t), 22.0,
         900 - 0.4 * t * 10, 6.0, 0.4 + 0.2 * math.sin(t / 5), 0.3,
         300 + 50 * math.cos(t / 4), 18.0, -0.6, 0.2],
    )  # fmt: skip


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--steps", type=int, default=2000, help="steps recorded before timing (the trail's length)")
    p.add_argument("--frames", type=int, default=300)
    args = p.parse_args(argv)
    r = Renderer({"arena": {"h": {"min": 0, "max": 3000}}, "control_period": 0.05}, role="evader")
    r.reset(synthetic(0), 40.0)
    for k in range(1, args.steps + 1):
        r.record(synthetic(k), [0.6, 0.62], 40.0 - k * 0.01, 0, k)
    r.frame()
    t0 = time.perf_counter()
    for _ in range(args.frames):
        r.frame()
    dt = time.perf_counter() - t0
    out = {
        "frames": args.frames,
        "trail": args.steps,
        "seconds": round(dt, 3),
        "frames_per_s": round(args.frames / dt, 1),
        "bezier_drawn": r._curve is not None,
        "loadavg": [round(x, 2) for x in os.getloadavg()],
    }
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
