"""``python -m uavsim.plot``: learning curves, evaluation curves, trajectories and tables.

    python -m uavsim.plot --csv 'runs/*/episodes*.csv' --out results/figures

See :mod:`uavsim.rl.plot`, which this module re-exports.
"""

from __future__ import annotations

import sys

from .rl.plot import (
    WINDOW,
    evaluation_curves,
    learning_curves,
    log_name,
    main,
    race_summary,
    read_csvs,
    read_evals,
    reconstruct,
    rolling,
    run_summary,
    training_row,
    training_summary,
    trajectory_plots,
)

__all__ = [
    "WINDOW",
    "evaluation_curves",
    "learning_curves",
    "log_name",
    "main",
    "race_summary",
    "read_csvs",
    "read_evals",
    "reconstruct",
    "rolling",
    "run_summary",
    "trajectory_plots",
    "training_row",
    "training_summary",
]

if __name__ == "__main__":
    sys.exit(main())
