"""What the training tests share: small runs of ``uavsim.train`` and the experiment scripts as modules."""

import importlib.util
import sys
from pathlib import Path

from uavsim import train
from uavsim.rl.train import train as run_train

EXPERIMENTS = Path(__file__).resolve().parents[1] / "experiments"

SHORT = ["--set", "time_limit.cap=4"]  # 80 steps per episode at most
SMALL = [
    "--num-worlds",
    "16",
    "--steps-per-batch",
    "8",
    "--init-random-frames",
    "512",
    "--batch-size",
    "64",
    "--updates-per-frame",
    "0.03",
    "--no-progress",
    "--threads",
    "1",
    "--device",
    "cpu",
]


def experiment(name: str):
    """The module of ``clients/python/experiments/<name>.py`` (loaded once; the scripts are no package)."""
    key = f"uavsim_experiment_{name}"
    if key not in sys.modules:
        spec = importlib.util.spec_from_file_location(key, EXPERIMENTS / f"{name}.py")
        module = importlib.util.module_from_spec(spec)
        sys.modules[key] = module
        spec.loader.exec_module(module)
    return sys.modules[key]


def parse(argv, experiments=()):
    """``python -m uavsim.train``'s arguments, with those of ``experiments`` (Hook classes)."""
    p = train.build_parser()
    for e in experiments:
        e.add_arguments(p)
    return p.parse_args(argv)


def run(argv, experiments=()):
    """(arguments, summary) of a run as ``uavsim.train.main(argv, experiments)`` makes it."""
    args = parse(argv, experiments)
    return args, run_train(args, [e.from_args(args) for e in experiments])


def train_small(tmp_path, address, *extra, experiments=()):
    """(output folder, summary) of a small run of 2,500 frames (unless ``extra`` says otherwise)."""
    out = tmp_path / "run"
    argv = ["--address", address, "--out", str(out), "--max-frames", "2500", "--seed", "7", *SMALL, *SHORT, *extra]
    return out, run(argv, experiments)[1]


def resume(address, out, *extra, experiments=()):
    """(arguments, summary) of ``--resume out`` with the tests' usual arguments."""
    return run(["--address", address, "--resume", str(out), "--seed", "7", *SMALL, *SHORT, *extra], experiments)
