"""Smoke tests of uavsim.train / uavsim.evaluate / uavsim.plot through a real server.

A few thousand frames per algorithm (finite losses, a CSV log and checkpoints
written), the two intercept self-play modes, evaluation and plots on that
output, and the numpy port of the baseline pilot. The long training runs of
results/ are never part of the tests. Episodes are shortened here with the
documented ``time_limit.cap`` setting so that the log fills quickly.
"""

import csv
import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest

pytest.importorskip("torchrl")
pytest.importorskip("matplotlib")

import uavsim.client as client_mod  # noqa: E402
from uavsim import evaluate, plot, train  # noqa: E402
from uavsim.enums import Outcome, Role, Scenario  # noqa: E402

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
]


def _train(tmp_path, address, *extra):
    out = tmp_path / "run"
    args = train.build_parser().parse_args(
        ["--address", address, "--out", str(out), "--max-frames", "2500", "--seed", "7", *SMALL, *SHORT, *extra]
    )
    return out, train.train(args)


@pytest.fixture(scope="module")
def runs(tmp_path_factory, uavsim_server):  # noqa: F811 - fixture from conftest
    out = {}
    for algo in ("sac", "td3", "ddpg"):
        d = tmp_path_factory.mktemp(algo)
        out[algo] = _train(d, uavsim_server.address, "--algo", algo, "--scenario", "fly_to_point")
    return out


def test_train_over_the_native_transport(tmp_path, uavsim_server, monkeypatch):  # noqa: F811
    """--transport native: the same smoke run; the environment is restored after it."""
    monkeypatch.delenv("UAVSIM_TRANSPORT", raising=False)
    seen = []

    init = client_mod.Client.__init__

    def spy(self, *a, **k):
        init(self, *a, **k)
        seen.append(self.transport)

    monkeypatch.setattr(client_mod.Client, "__init__", spy)
    out, summary = _train(
        tmp_path,
        uavsim_server.address,
        "--algo",
        "sac",
        "--scenario",
        "fly_to_point",
        "--max-frames",
        "600",
        "--transport",
        "native",
    )
    assert summary["losses_finite"] and summary["frames"] >= 600
    assert seen and set(seen) == {"native"}
    assert "UAVSIM_TRANSPORT" not in os.environ


@pytest.mark.parametrize("algo", ["sac", "td3", "ddpg"])
def test_train_writes_log_and_checkpoints(runs, algo):
    out, summary = runs[algo]
    assert summary["losses_finite"]
    losses = summary["losses"]["evader"]
    assert losses and all(math.isfinite(v) for v in losses.values())
    assert summary["updates"]["evader"] > 0 and summary["frames"] >= 2500
    with open(out / "episodes.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == summary["episodes"]["evader"] > 0
    for r in rows:
        assert r["algo"] == algo and r["seed"] == "7" and r["scenario"] == "fly_to_point"
        assert int(r["length"]) >= 1 and math.isfinite(float(r["final_reward"])) and math.isfinite(float(r["return"]))
        assert r["outcome"] in {o.short_name for o in Outcome}
    for name in ("policy_evader.pt", "checkpoint_evader.pt", "config.json", "summary.json"):
        assert (out / name).is_file()
    assert (out / "policy_evader.pt").stat().st_size < 1_000_000


def _rows(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def _check_best_flags(rows):
    """``best`` is set exactly on each new maximum of (success rate, mean final
    reward), per role; returns the best row of each role."""
    best = {}
    for r in rows:
        key = (float(r["success_rate"]), float(r["mean_final_reward"]))
        prev = best.get(r["role"])
        improved = prev is None or key > (float(prev["success_rate"]), float(prev["mean_final_reward"]))
        assert int(r["best"]) == int(improved), r
        if improved:
            best[r["role"]] = r
    return best


def test_periodic_evaluation_keeps_the_best_policy(runs, tmp_path, uavsim_server):  # noqa: F811
    """--eval-every-episodes: a row per evaluation point crossed, the best flag
    on each new maximum, a best policy that scores what its row says, and a
    training run that is the same as without the evaluations."""
    every, k, seed = 10, 12, 5
    out, summary = _train(
        tmp_path,
        uavsim_server.address,
        "--algo",
        "td3",
        "--scenario",
        "fly_to_point",
        "--eval-every-episodes",
        str(every),
        "--eval-episodes",
        str(k),
        "--eval-seed",
        str(seed),
        "--max-frames",
        "6000",
    )
    rows = _rows(out / "eval.csv")
    eps = [int(r["episodes"]) for r in rows]
    assert len(rows) >= 3 and eps[0] >= every
    # One evaluation per multiple of `every` crossed, and a last one at the end of the run.
    assert all(b // every > a // every for a, b in zip(eps, eps[1:-1] + [eps[-1] + every]))
    assert eps[-1] == summary["episodes"]["evader"]
    updates = [int(r["updates"]) for r in rows]
    assert updates == sorted(updates) and updates[-1] == summary["updates"]["evader"]
    for r in rows:
        assert r["role"] == "evader" and 0.0 <= float(r["success_rate"]) <= 1.0
        assert (int(r["eval_seed"]), int(r["eval_episodes"])) == (seed, k)
        rates = sum(float(r[c]) for c in ("reached_rate", "crash_rate", "timeout_rate"))
        assert rates == pytest.approx(1.0, abs=1e-5)  # fly_to_point: every episode ends one of three ways
    best_row = _check_best_flags(rows)["evader"]
    assert summary["best_eval"]["evader"]["episodes"] == int(best_row["episodes"])
    figs = plot.evaluation_curves(plot.read_evals([str(out / "eval.csv")]), tmp_path / "fig")
    assert [f.name for f in figs] == ["eval_fly_to_point.png"] and figs[0].stat().st_size > 10_000

    # The kept policy is the one that scored the best row: evaluated again, on
    # the same episodes, through uavsim.evaluate's own loading path.
    again = evaluate.evaluate(
        uavsim_server.address,
        "fly_to_point",
        k,
        seed,
        str(out / "policy_evader_best.pt"),
        pilot=False,
        settings={"time_limit.cap": 4},
    )["policy"]
    assert again["success_rate"] == pytest.approx(float(best_row["success_rate"]), abs=1e-9)
    assert again["mean_final_reward"] == pytest.approx(float(best_row["mean_final_reward"]), abs=1e-5)

    # Evaluating does not touch the training run: its first episodes are those
    # of the fixture's shorter run with the same arguments and no evaluations
    # (wall times aside).
    plain = _rows(runs["td3"][0] / "episodes.csv")
    with_eval = _rows(out / "episodes.csv")
    assert len(with_eval) > len(plain) > 0

    def strip(rs):
        return [{k: v for k, v in r.items() if k != "wall_time_s"} for r in rs]

    assert strip(with_eval[: len(plain)]) == strip(plain)

    # The folder now holds a run: a new one there needs --overwrite, which
    # clears every output of the old run first.
    with pytest.raises(SystemExit, match="holds a run"):
        _train(tmp_path, uavsim_server.address, "--algo", "td3", "--scenario", "fly_to_point")
    _, again = _train(
        tmp_path,
        uavsim_server.address,
        "--algo",
        "td3",
        "--scenario",
        "fly_to_point",
        "--max-frames",
        "300",
        "--overwrite",
    )
    assert not (out / "eval.csv").exists() and not (out / "policy_evader_best.pt").exists()
    assert len(_rows(out / "episodes.csv")) == again["episodes"]["evader"]


def test_resume_best_matches_the_checkpoint(tmp_path):
    """resume_best: the best file is rewritten from the checkpoint's best, kept
    when a first-version checkpoint's eval.csv names it, removed otherwise."""
    import torch

    from uavsim import _rl

    learner = _rl.Learner("td3", _rl.AlgoConfig())
    actor = {k: v.clone() for k, v in learner.actor.state_dict().items()}
    path = tmp_path / "policy_evader_best.pt"
    row = {"role": "evader", "episodes": 40, "best": 1, "success_rate": 0.5}
    state = {"row": row, "actor": actor, "algo": "td3", "meta": {"episodes": 40}}

    # The checkpoint's best wins over whatever file is there.
    _rl.save_policy_state(path, "td3", {k: v + 1 for k, v in actor.items()}, {"episodes": 99})
    got = train.resume_best(tmp_path, [Role.EVADER], {"evader": {"best_eval": state}}, [])
    assert got["evader"]["row"] == row
    kept = torch.load(path, weights_only=False)
    assert kept["episodes"] == 40 and all(torch.equal(kept["actor"][k], v) for k, v in actor.items())

    # A first-version checkpoint (no best_eval key): the file of the best row is kept ...
    got = train.resume_best(tmp_path, [Role.EVADER], {"evader": {}}, [row])
    assert got["evader"]["row"] == row and path.exists()
    assert all(torch.equal(got["evader"]["actor"][k], v) for k, v in actor.items())
    # ... one of another evaluation (a dropped branch) is not.
    assert train.resume_best(tmp_path, [Role.EVADER], {"evader": {}}, [{**row, "episodes": 20}]) == {}
    assert not path.exists()
    # A checkpoint with no best yet: a best file left by a dropped branch goes.
    _rl.save_policy_state(path, "td3", actor, {"episodes": 99})
    assert train.resume_best(tmp_path, [Role.EVADER], {"evader": {"best_eval": None}}, [row]) == {}
    assert not path.exists()


def test_a_failed_evaluation_costs_only_its_row(tmp_path, uavsim_server, monkeypatch, capfd):  # noqa: F811
    """An evaluation that fails (its server gone) is logged and skipped; the
    run and its final checkpoint are not lost."""
    import grpc

    from uavsim import errors

    def gone(*a, **k):
        raise errors.Unavailable(grpc.StatusCode.UNAVAILABLE, "connection refused", "CreateSession")

    monkeypatch.setattr(evaluate, "run_episodes", gone)
    out, summary = _train(
        tmp_path,
        uavsim_server.address,
        "--algo",
        "ddpg",
        "--scenario",
        "fly_to_point",
        "--eval-every-episodes",
        "10",
        "--max-frames",
        "1500",
    )
    assert summary["losses_finite"] and summary["best_eval"] == {}
    assert (out / "checkpoint_evader.pt").is_file() and not (out / "policy_evader_best.pt").exists()
    assert _rows(out / "eval.csv") == []
    # Tried once per evaluation point (and at the end), not again at every batch.
    tries = capfd.readouterr().err.count("warning: evaluation at")
    assert 1 <= tries <= summary["episodes"]["evader"] // 10 + 1


def test_evaluations_refuse_another_task(tmp_path, uavsim_server):  # noqa: F811
    """The evaluation sessions must run the training session's task (a
    --session joiner's --set must be the creator's)."""
    from uavsim.client import Client

    with Client(uavsim_server.address) as c:
        with c.create_session(Scenario.FLY_TO_POINT, num_worlds=1, seed=0, settings={"time_limit.cap": 4}) as sess:
            config = sess.spec.config
    kw = dict(every=10, episodes=4, seed=0, training_config=config)
    train.PeriodicEval(
        tmp_path, uavsim_server.address, Scenario.FLY_TO_POINT, [Role.EVADER], settings={"time_limit.cap": 4}, **kw
    )
    with pytest.raises(SystemExit, match="same --set"):
        train.PeriodicEval(tmp_path, uavsim_server.address, Scenario.FLY_TO_POINT, [Role.EVADER], settings=None, **kw)


def test_resume_continues_the_run(tmp_path, uavsim_server):  # noqa: F811
    """--resume: the learner comes back as saved, counters carry on, the CSV
    keeps its rows up to the checkpoint and grows from there."""
    import torch

    from uavsim import _rl

    first_args = ["--algo", "td3", "--scenario", "fly_to_point"]
    evals = ["--eval-every-episodes", "10", "--eval-episodes", "8"]
    out, first = _train(tmp_path, uavsim_server.address, *first_args, *evals)
    ck = torch.load(out / "checkpoint_evader.pt", weights_only=False)
    restored = _rl.Learner("td3", _rl.AlgoConfig(**ck["config"]))
    restored.load_state_dict(ck["train_state"])
    saved = ck["actor"]
    for k, v in restored.actor.state_dict().items():
        assert torch.equal(v, saved[k]), k
    assert restored.num_updates == first["updates"]["evader"] > 0
    with open(out / "episodes.csv", newline="") as f:
        before = list(csv.DictReader(f))
    # A row written after the checkpoint (a run killed between the two) is dropped.
    with open(out / "episodes.csv", "a", newline="") as f:
        csv.DictWriter(f, fieldnames=_rl.CSV_FIELDS).writerow(
            {**before[-1], "episode": len(before) + 1, "frames": 10**9}
        )
    evals_before = _rows(out / "eval.csv")
    assert evals_before and int(evals_before[-1]["episodes"]) == len(before)
    best_before = _check_best_flags(evals_before)["evader"]
    # The checkpoint carries the best evaluation; make it unbeatable, so that
    # a resume that forgot it would flag (and save) a new best.
    assert ck["best_eval"]["row"]["episodes"] == int(best_before["episodes"])
    ck["best_eval"]["row"]["success_rate"] = 2.0
    torch.save(ck, out / "checkpoint_evader.pt")
    with open(out / "eval.csv", "a", newline="") as f:
        csv.DictWriter(f, fieldnames=train.EVAL_FIELDS).writerow(
            {**evals_before[-1], "episodes": 10**6, "success_rate": 1.0, "best": 1}
        )

    # The --eval-* options are left out: the resume keeps the run's.
    args = train.build_parser().parse_args(
        [
            "--address",
            uavsim_server.address,
            "--resume",
            str(out),
            "--max-frames",
            "4000",
            "--seed",
            "7",
            *SMALL,
            *SHORT,
            *first_args,
        ]
    )
    second = train.train(args)
    assert (args.eval_every_episodes, args.eval_episodes, args.eval_seed) == (10, 8, 3000)
    assert second["segment"] == 1 and second["losses_finite"]
    batch = 16 * 8  # --num-worlds x --steps-per-batch
    new_batches = (second["frames"] - first["frames"]) // batch
    assert second["frames"] == first["frames"] + new_batches * batch and new_batches >= 10
    # Every new batch trained from the saved count on, with no random
    # warm-up: a fresh run would restart at 0 and skip its first 512 frames.
    # floor(frames x --updates-per-frame) steps over the segment's frames.
    assert second["updates"]["evader"] == first["updates"]["evader"] + math.floor(new_batches * batch * 0.03 + 1e-9)
    with open(out / "episodes.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert rows[: len(before)] == before
    assert [int(r["episode"]) for r in rows] == list(range(1, second["episodes"]["evader"] + 1))
    assert len(rows) > len(before)
    assert all(first["frames"] < int(r["frames"]) <= second["frames"] for r in rows[len(before) :])
    walls = [float(r["wall_time_s"]) for r in rows]
    assert walls == sorted(walls)
    assert (out / "config.json").is_file() and (out / "config-resume-1.json").is_file()
    # eval.csv likewise: rows up to the checkpoint kept (the one after it
    # dropped, with its claim to be the best), new ones after them.
    evals_after = _rows(out / "eval.csv")
    assert evals_after[: len(evals_before)] == evals_before
    assert len(evals_after) > len(evals_before)
    assert all(
        len(before) < int(r["episodes"]) <= second["episodes"]["evader"] for r in evals_after[len(evals_before) :]
    )
    # The best carries on from the checkpoint: nothing new beats it, and the
    # best file is rewritten from it.
    assert all(r["best"] == "0" for r in evals_after[len(evals_before) :])
    assert second["best_eval"]["evader"]["success_rate"] == 2.0
    kept = torch.load(out / "policy_evader_best.pt", weights_only=False)
    assert kept["episodes"] == int(best_before["episodes"])
    for k, v in ck["best_eval"]["actor"].items():
        assert torch.equal(kept["actor"][k], v), k

    # A checkpoint resumed with other arguments is refused, not silently mixed.
    for other in (
        ["--algo", "sac", "--scenario", "fly_to_point"],
        [*first_args, "--lr-actor", "0.001"],
        [*first_args, "--num-worlds", "8"],
    ):
        wrong = train.build_parser().parse_args(
            ["--address", uavsim_server.address, "--resume", str(out), "--seed", "7", *SMALL, *SHORT, *other]
        )
        with pytest.raises(SystemExit, match="resume it with the same arguments"):
            train.train(wrong)
    # A run from before a hyper-parameter existed had its default: another value is refused too.
    made = json.loads((out / "config.json").read_text())
    del made["policy_noise"]
    (out / "config.json").write_text(json.dumps(made))
    wrong = train.build_parser().parse_args(
        [
            "--address",
            uavsim_server.address,
            "--resume",
            str(out),
            "--seed",
            "7",
            *SMALL,
            *SHORT,
            *first_args,
            "--policy-noise",
            "0.3",
        ]
    )
    with pytest.raises(SystemExit, match="--policy-noise 0.1; resume it"):
        train.train(wrong)


def test_resume_restores_a_saved_replay_buffer(tmp_path, uavsim_server, capfd):  # noqa: F811
    """--save-buffer: every transition collected so far is in the buffer a
    resumed run starts from; a buffer of another checkpoint is not used."""
    import json as _json

    import torch

    from uavsim import _rl

    algo = ["--algo", "sac", "--scenario", "fly_to_point", "--buffer-size", "8192"]
    cfg = _rl.AlgoConfig(batch_size=64, buffer_size=8192)
    out, first = _train(tmp_path, uavsim_server.address, *algo, "--save-buffer", "--max-frames", "1500")
    probe = _rl.Learner("sac", cfg)
    # One transition per world-step collected: the buffer holds every frame.
    assert _rl.load_buffer(out / "buffer_evader", probe) == first["frames"] > 0
    saved = probe.buffer[: first["frames"]]
    stamp = _rl.buffer_stamp(out / "buffer_evader")
    assert {k: stamp[k] for k in ("segment", "frames")} == {"segment": 0, "frames": first["frames"]}
    # The transitions are the episodes logged: the done flags count them.
    done = saved.get(("next", "done")).sum().item()
    assert done == first["episodes"]["evader"]

    def resume(max_frames, *more):
        args = train.build_parser().parse_args(
            [
                "--address",
                uavsim_server.address,
                "--resume",
                str(out),
                "--max-frames",
                str(max_frames),
                "--seed",
                "7",
                *SMALL,
                *SHORT,
                *algo,
                *more,
            ]
        )
        return train.train(args)

    # The resumes leave --save-buffer out: they keep the run's choice, so
    # they save the buffer too.
    capfd.readouterr()
    second = resume(3000)
    assert "resume keeps the run's --save-buffer True" in capfd.readouterr().out
    assert second["restored_buffer"] == {"evader": first["frames"]}
    probe = _rl.Learner("sac", cfg)
    assert _rl.load_buffer(out / "buffer_evader", probe) == second["frames"]  # old and new transitions
    kept = probe.buffer[: first["frames"]]
    for key in (("observation",), ("action",), ("next", "reward"), ("next", "observation")):
        assert torch.equal(kept.get(key), saved.get(key)), key

    # Killed between the checkpoint and the swap: the new buffer is still in
    # .tmp; it is found there and swapped in.
    os.replace(out / "buffer_evader", out / "buffer_evader.tmp")
    third = resume(3500)
    assert third["restored_buffer"] == {"evader": second["frames"]}
    assert (out / "buffer_evader").is_dir() and not (out / "buffer_evader.tmp").exists()

    # A buffer whose stamp is not the checkpoint's is left out, with a warning.
    stamp = out / "buffer_evader" / _rl.BUFFER_STAMP
    stamp.write_text(_json.dumps({**_json.loads(stamp.read_text()), "frames": 1}))
    fourth = resume(4000)
    assert fourth["restored_buffer"] == {} and fourth["segment"] == 3
    assert "the replay buffer starts empty" in capfd.readouterr().err

    # --no-save-buffer turns it off: the buffer comes back once more (it is
    # the checkpoint's), then goes, since no later checkpoint matches it. The
    # next resume keeps that choice (the checkpoint's segment's) and warns of
    # nothing.
    fifth = resume(4500, "--no-save-buffer")
    assert fifth["restored_buffer"] == {"evader": fourth["frames"] - third["frames"]}  # (fourth began empty)
    assert not (out / "buffer_evader").exists() and not (out / "buffer_evader.tmp").exists()
    assert _json.loads((out / "config-resume-4.json").read_text())["save_buffer"] is False
    capfd.readouterr()
    sixth = resume(5000)
    assert sixth["restored_buffer"] == {} and sixth["segment"] == 5
    assert "replay buffer" not in capfd.readouterr().err
    assert _json.loads((out / "config-resume-5.json").read_text())["save_buffer"] is False


def test_evaluate_and_plot_on_smoke_output(runs, uavsim_server, tmp_path):
    out, _ = runs["sac"]
    npz = tmp_path / "traj.npz"
    rep = evaluate.evaluate(
        uavsim_server.address,
        "fly_to_point",
        8,
        3,
        str(out / "policy_evader.pt"),
        settings={"time_limit.cap": 4},
        trajectories=str(npz),
        num_trajectories=2,
    )
    for case in ("policy", "pilot"):
        r = rep[case]
        assert r["episodes"] == 8 and r["unfinished_rate"] == 0.0
        total = r["reached_rate"] + r["crash_rate"] + r["timeout_rate"]
        assert abs(total - 1.0) < 1e-9
    figs = plot.learning_curves(plot.read_csvs([str(d / "episodes.csv") for d, _ in runs.values()]), tmp_path / "fig")
    assert [p.name for p in figs] == ["fig3_fly_to_point.png"] and figs[0].stat().st_size > 10_000
    trajs = plot.trajectory_plots(npz, tmp_path / "fig")
    assert len(trajs) == 4 and all(p.stat().st_size > 5_000 for p in trajs)


def test_evaluate_cli(runs, uavsim_server, tmp_path):
    out, _ = runs["td3"]
    js = tmp_path / "r.json"
    subprocess.run(
        [
            sys.executable,
            "-m",
            "uavsim.evaluate",
            "--address",
            uavsim_server.address,
            "--checkpoint",
            str(out / "policy_evader.pt"),
            "--scenario",
            "fly_to_point",
            "--episodes",
            "4",
            "--seed",
            "1",
            "--no-pilot",
            "--json",
            str(js),
            *SHORT,
        ],
        check=True,
        capture_output=True,
        timeout=120,
    )
    rep = json.loads(js.read_text())
    assert rep["policy"]["episodes"] == 4 and "pilot" not in rep


def test_self_play_single_process(tmp_path, uavsim_server):  # noqa: F811
    """--self-play single: both roles learned, logged and (each against the
    server's pilot) evaluated."""
    out, summary = _train(
        tmp_path,
        uavsim_server.address,
        "--algo",
        "td3",
        "--scenario",
        "intercept",
        "--self-play",
        "single",
        "--eval-every-episodes",
        "10",
        "--eval-episodes",
        "6",
    )
    assert summary["losses_finite"] and set(summary["losses"]) == {"evader", "interceptor"}
    for role in ("evader", "interceptor"):
        assert (out / f"policy_{role}.pt").is_file()
        with open(out / f"episodes_{role}.csv", newline="") as f:
            rows = list(csv.DictReader(f))
        assert rows and all(r["role"] == role for r in rows)
    evals = _rows(out / "eval.csv")
    by_role = {role: [r for r in evals if r["role"] == role] for role in ("evader", "interceptor")}
    # Each evaluation point has a row per role, at the same training episode.
    assert [r["episodes"] for r in by_role["evader"]] == [r["episodes"] for r in by_role["interceptor"]]
    assert by_role["evader"] and len(evals) == 2 * len(by_role["evader"])
    best = _check_best_flags(evals)
    assert set(summary["best_eval"]) == {"evader", "interceptor"}
    for role in ("evader", "interceptor"):
        assert summary["best_eval"][role]["episodes"] == int(best[role]["episodes"])
        assert (out / f"policy_{role}_best.pt").is_file()
    # The interceptor's success is an interception.
    for r in by_role["interceptor"]:
        assert float(r["success_rate"]) == float(r["interception_rate"])


def test_self_play_per_role_update_rates(tmp_path, uavsim_server, capsys):  # noqa: F811
    """--evader-/--interceptor-updates-per-frame: in self-play each role takes
    its own gradient steps, floor(frames x rate) over the frames collected
    while learning; a resume may change a rate, and 0 freezes a role."""
    rates = ["--interceptor-updates-per-frame", "0.04"]
    out, first = _train(
        tmp_path,
        uavsim_server.address,
        "--algo",
        "td3",
        "--scenario",
        "intercept",
        "--self-play",
        "single",
        "--max-frames",
        "1500",
        "--evader-updates-per-frame",
        "0.01",
        *rates,
    )
    batch = 16 * 8  # --num-worlds x --steps-per-batch of SMALL
    batches = -(-1500 // batch)  # the run stops at the first batch past --max-frames
    learning = sum(1 for b in range(1, batches + 1) if b * batch >= 512)  # after --init-random-frames
    assert first["frames"] == batches * batch and learning == 9
    # 9 x 128 x 0.01 = 11.52 and 9 x 128 x 0.04 = 46.08 steps: the ratio
    # kept, where a per-batch rounding would give 9 (1 per batch) and 45.
    assert first["updates"] == {"evader": 11, "interceptor": 46}
    assert first["updates_per_frame"] == {"evader": 0.01, "interceptor": 0.04}
    assert first["losses_finite"] and set(first["losses"]) == {"evader", "interceptor"}

    # Resumed with the evader frozen: it still flies and is logged, but
    # takes no step; the interceptor learns from the first batch (no warm-up).
    # 2,000 more frames are 125 steps per world, past the 80-step time limit.
    capsys.readouterr()
    args = train.build_parser().parse_args(
        [
            "--address",
            uavsim_server.address,
            "--resume",
            str(out),
            "--max-frames",
            "3500",
            "--seed",
            "7",
            *SMALL,
            *SHORT,
            "--algo",
            "td3",
            "--scenario",
            "intercept",
            "--self-play",
            "single",
            "--evader-updates-per-frame",
            "0",
            *rates,
        ]
    )
    second = train.train(args)
    assert "resume changes the evader's gradient steps per frame from 0.01 to 0.0" in capsys.readouterr().out
    new_frames = second["frames"] - first["frames"]
    assert new_frames > 0 and second["updates"]["evader"] == first["updates"]["evader"]
    assert second["updates"]["interceptor"] == first["updates"]["interceptor"] + math.floor(new_frames * 0.04 + 1e-9)
    assert second["episodes"]["evader"] > first["episodes"]["evader"]
    assert set(second["losses"]) == {"interceptor"}


def test_per_role_update_rates_unit():
    """floor(frames x rate) steps, none at rate 0; a role without its own rate
    takes --updates-per-frame."""
    assert train.updates_due(10**6, 0.0) == 0
    assert train.updates_due(127, 1 / 128) == 0 and train.updates_due(128, 1 / 128) == 1
    assert train.updates_due(90, 0.7) == 63  # 90 x 0.7 is 62.99999999999999 in floats
    args = train.build_parser().parse_args(
        [
            "--algo",
            "td3",
            "--scenario",
            "intercept",
            "--self-play",
            "single",
            "--updates-per-frame",
            "0.5",
            "--interceptor-updates-per-frame",
            "0",
        ]
    )
    assert train.role_updates_per_frame(args, Role.EVADER) == 0.5
    assert train.role_updates_per_frame(args, Role.INTERCEPTOR) == 0.0


@pytest.mark.parametrize(
    "extra, message",
    [
        (
            ["--scenario", "intercept", "--self-play", "single", "--evader-updates-per-frame", "-0.1"],
            "finite number >= 0",
        ),
        (
            ["--scenario", "intercept", "--self-play", "single", "--interceptor-updates-per-frame", "nan"],
            "finite number >= 0",
        ),
        (["--scenario", "fly_to_point", "--updates-per-frame", "inf"], "finite number >= 0"),
        (["--scenario", "fly_to_point", "--interceptor-updates-per-frame", "0.1"], "trains the evader only"),
        (["--scenario", "intercept", "--interceptor-pilot-worlds", "4"], "apply to --self-play single only"),
        (
            [
                "--scenario",
                "intercept",
                "--self-play",
                "single",
                "--interceptor-pilot-worlds",
                "100",
                "--evader-pilot-worlds",
                "28",
            ],
            "leave at least one of the 128 worlds",
        ),
        (["--scenario", "intercept", "--self-play", "single", "--evader-pilot-worlds", "-1"], "must be >= 0"),
        (["--scenario", "fly_to_point", "--algo", "sac", "--bc-weight", "0.4"], "applies to td3 and ddpg"),
        (["--scenario", "fly_to_point", "--bc-weight", "-1"], "finite number >= 0"),
        (["--scenario", "intercept", "--self-play", "single", "--bc-weight", "0.4"], "give --interceptor-pilot-worlds"),
        (
            [
                "--scenario",
                "intercept",
                "--self-play",
                "single",
                "--interceptor-pilot-worlds",
                "4",
                "--bc-states",
                "all",
            ],
            "give --bc-weight",
        ),
    ],
)
def test_per_role_options_refused(tmp_path, extra, message):
    """Bad rates or pilot worlds, and a rate for a role the run does not
    train, are refused before any server is contacted (the address here
    serves nothing)."""
    args = train.build_parser().parse_args(
        ["--algo", "td3", "--address", "127.0.0.1:9", "--out", str(tmp_path / "run"), *extra]
    )
    with pytest.raises(SystemExit, match=message):
        train.train(args)
    assert not (tmp_path / "run").exists()


def test_self_play_two_processes(tmp_path, uavsim_server):  # noqa: F811
    common = [
        "--algo",
        "ddpg",
        "--scenario",
        "intercept",
        "--address",
        uavsim_server.address,
        "--max-frames",
        "1500",
        "--seed",
        "5",
        *SMALL,
        *SHORT,
    ]
    a = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "uavsim.train",
            *common,
            "--role",
            "evader",
            "--create-session",
            "--out",
            str(tmp_path / "ev"),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
    )
    try:
        line = a.stdout.readline()
        assert line.startswith("session: "), line
        ticket = line.split()[1]  # the join ticket "<session_id>:<join_secret>"
        assert ":" in ticket, line
        b = subprocess.run(
            [
                sys.executable,
                "-m",
                "uavsim.train",
                *common,
                "--role",
                "interceptor",
                "--session",
                ticket,
                "--out",
                str(tmp_path / "in"),
            ],
            capture_output=True,
            text=True,
            timeout=150,
        )
        assert b.returncode == 0, b.stderr[-2000:]
        assert a.wait(timeout=60) == 0
    finally:
        if a.poll() is None:
            a.kill()
    for role, d in (("evader", "ev"), ("interceptor", "in")):
        s = json.loads((tmp_path / d / "summary.json").read_text())
        assert s["losses_finite"] and role in s["losses"]
        assert (tmp_path / d / f"policy_{role}.pt").is_file()
    # The joiner's saved config names the session but keeps the join secret out.
    saved = (tmp_path / "in" / "config.json").read_text()
    assert ticket.split(":", 1)[0] in saved and ticket.split(":", 1)[1] not in saved
    # Both sides saw the same episodes end (they share the worlds).
    ev = list(csv.DictReader(open(tmp_path / "ev" / "episodes.csv")))
    inn = list(csv.DictReader(open(tmp_path / "in" / "episodes.csv")))
    assert [(r["world"], r["length"], r["outcome"]) for r in ev] == [
        (r["world"], r["length"], r["outcome"]) for r in inn
    ]


def test_pilot_port_reaches_most_targets(uavsim_server):  # noqa: F811
    res = evaluate.run_episodes(
        uavsim_server.address, Scenario.FLY_TO_POINT, 12, 2024, {Role.EVADER: evaluate.Pilot().act}
    )
    s = evaluate.summarize(res, Role.EVADER)
    assert s["reached_rate"] >= 0.75, s
    assert s["crash_rate"] <= 0.1


def test_pilot_actions_in_box():
    rng = np.random.default_rng(0)
    obs = rng.normal(size=(500, 13)) * np.array([1000, 3, 2, 2, 20, 3000, 10, 2, 2, 0, 0, 0, 0])
    obs[:, 0] = np.abs(obs[:, 0])
    obs[:, 4:7] = np.abs(obs[:, 4:7])
    a = evaluate.Pilot().act(obs)
    assert a.shape == (500, 2) and np.isfinite(a).all() and (a >= 0).all() and (a <= 1).all()


def test_plot_rolling_band():
    v = np.arange(300, dtype=float)
    m, lo, hi = plot.rolling(v, 200)
    assert m[0] == 0 and m[-1] == np.mean(v[100:]) and lo[-1] < m[-1] < hi[-1]


def test_interceptor_pilot_port_flies_as_the_server_pilot(uavsim_server):  # noqa: F811
    """Pilot.act_as(interceptor), the numpy port of the server's lead pursuit,
    ends the episodes of 24 worlds as the server's own pilot interceptor does
    against the same (ported) pilot evader: same outcomes, nearly same lengths."""
    p = evaluate.Pilot()
    server = evaluate.run_episodes(uavsim_server.address, Scenario.INTERCEPT, 24, 5, {Role.EVADER: p.act})
    port = evaluate.run_episodes(
        uavsim_server.address,
        Scenario.INTERCEPT,
        24,
        5,
        {Role.EVADER: p.act, Role.INTERCEPTOR: lambda o: p.act_as(Role.INTERCEPTOR, o)},
    )
    assert (server["outcome"] != Outcome.RUNNING).all()
    assert (port["outcome"] == server["outcome"]).mean() >= 0.9
    assert np.abs(port["length"] - server["length"]).max() <= 2
    # The target-terms flight (Pilot.act) is another interceptor: it must not pass.
    chase = evaluate.run_episodes(
        uavsim_server.address, Scenario.INTERCEPT, 24, 5, {Role.EVADER: p.act, Role.INTERCEPTOR: p.act}
    )
    assert (chase["outcome"] == server["outcome"]).mean() < 0.9


def test_stand_in_policy_replaces_the_flown_worlds():
    """StandInPolicy: the pilot's actions, from raw (= normalized x scale)
    observations, in the flown worlds; the learner's elsewhere."""
    import torch
    from tensordict import TensorDict
    from tensordict.nn import TensorDictModule

    from uavsim import _rl

    learner = TensorDictModule(
        lambda o: torch.full(o.shape[:-1] + (2,), 0.5), in_keys=["observation"], out_keys=["action"]
    )
    scale = np.arange(1, 14, dtype=np.float64)
    seen = []

    def pilot(raw):
        seen.append(raw)
        return np.stack([raw[:, 0] / 100.0, raw[:, 12] / 100.0], axis=1)

    worlds = np.array([True, False, True, False, False])
    policy = _rl.StandInPolicy(learner, pilot, worlds, scale)
    obs = torch.rand(5, 1, 13)
    td = policy(TensorDict({"observation": obs}, batch_size=[5, 1]))
    act = td.get("action").reshape(5, 2).numpy()
    np.testing.assert_allclose(seen[0], obs.reshape(5, 13).double().numpy()[worlds] * scale)
    np.testing.assert_allclose(act[~worlds], 0.5)
    raw = obs.reshape(5, 13).double().numpy() * scale
    np.testing.assert_allclose(act[worlds], np.stack([raw[worlds, 0], raw[worlds, 12]], axis=1) / 100.0, rtol=1e-6)
    assert train.pilot_worlds(6, 2, 3)[Role.EVADER].tolist() == [False] * 4 + [True] * 2
    assert train.pilot_worlds(6, 2, 3)[Role.INTERCEPTOR].tolist() == [True] * 3 + [False] * 3


def test_self_play_with_pilot_worlds(tmp_path, uavsim_server, monkeypatch, capsys):  # noqa: F811
    """--interceptor-pilot-worlds / --evader-pilot-worlds: the pilot flies that
    role in its worlds, the learner's buffer gets the pilot's actions there,
    and those worlds' episodes are logged apart from the learned-vs-learned
    ones; a resume keeps the worlds and continues both logs."""
    from uavsim import _rl

    fed = []
    extend = _rl.Learner.extend
    monkeypatch.setattr(_rl.Learner, "extend", lambda self, td: (fed.append(td.clone()), extend(self, td))[1])
    out, summary = _train(
        tmp_path,
        uavsim_server.address,
        "--algo",
        "td3",
        "--scenario",
        "intercept",
        "--self-play",
        "single",
        "--max-frames",
        "1500",
        "--interceptor-pilot-worlds",
        "4",
        "--evader-pilot-worlds",
        "2",
        "--bc-weight",
        "0.4",
    )
    assert summary["losses_finite"] and set(summary["losses"]) == {"evader", "interceptor"}
    assert all("loss_bc" in summary["losses"][r] for r in ("evader", "interceptor"))
    assert summary["pilot_worlds"] == {"evader": 2, "interceptor": 4}
    for role in ("evader", "interceptor"):
        main = list(csv.DictReader(open(out / f"episodes_{role}.csv")))
        flown = list(csv.DictReader(open(out / f"episodes_{role}_pilot.csv")))
        assert main and flown and len(main) == summary["episodes"][role]
        assert {int(r["world"]) for r in main} <= set(range(4, 14))
        assert {int(r["world"]) for r in flown} <= {0, 1, 2, 3, 14, 15}
        assert summary["pilot_episodes"][role] == len(flown)
    # Extended in role order each batch; the first 4 batches (512 frames of
    # 128) are the collector's random warm-up, the later ones act by policy.
    scale = {
        r: evaluate.obs_scale(uavsim_server.address, Scenario.INTERCEPT, r) for r in (Role.EVADER, Role.INTERCEPTOR)
    }
    p = evaluate.Pilot()
    for k, td in enumerate(fed):
        role = (Role.EVADER, Role.INTERCEPTOR)[k % 2]
        worlds = train.pilot_worlds(16, 2, 4)[role]
        flags = td.get("pilot").numpy()
        if k < 2 * 4:
            assert not flags.any()  # random actions: nothing to clone
            continue
        obs = td.get("observation").double().numpy()  # [N, T, 13]
        act = td.get("action").double().numpy()
        want = p.act_as(role, obs.reshape(-1, 13) * scale[role]).reshape(16, -1, 2)
        np.testing.assert_allclose(act[worlds], want[worlds], atol=1e-5)
        # The flag --bc-weight clones from: the pilot's worlds.
        assert flags.tolist() == np.broadcast_to(worlds[:, None], act.shape[:2]).tolist()
        assert not np.allclose(act[~worlds], want[~worlds], atol=1e-3)
    assert len(fed) > 2 * 5
    before = {
        role: list(csv.DictReader(open(out / f"episodes_{role}_pilot.csv"))) for role in ("evader", "interceptor")
    }

    capsys.readouterr()
    args = train.build_parser().parse_args(
        [
            "--address",
            uavsim_server.address,
            "--resume",
            str(out),
            "--max-frames",
            "3000",
            "--seed",
            "7",
            *SMALL,
            *SHORT,
            "--algo",
            "td3",
            "--scenario",
            "intercept",
            "--self-play",
            "single",
            "--bc-weight",
            "0.4",
        ]
    )
    again = train.train(args)
    assert "--evader-pilot-worlds 2, --interceptor-pilot-worlds 4" in capsys.readouterr().out
    assert again["pilot_worlds"] == summary["pilot_worlds"]
    for role in ("evader", "interceptor"):
        for name, count in (
            (f"episodes_{role}.csv", again["episodes"][role]),
            (f"episodes_{role}_pilot.csv", again["pilot_episodes"][role]),
        ):
            rows = list(csv.DictReader(open(out / name)))
            assert [int(r["episode"]) for r in rows] == list(range(1, count + 1))
        kept = list(csv.DictReader(open(out / f"episodes_{role}_pilot.csv")))[: len(before[role])]
        assert kept == before[role] and again["pilot_episodes"][role] > summary["pilot_episodes"][role]

    # A role the pilot does not fly keeps its plain loss under --bc-weight.
    weights = []
    init = _rl.Learner.__init__
    monkeypatch.setattr(
        _rl.Learner,
        "__init__",
        lambda self, algo, cfg, **kw: (weights.append(cfg.bc_weight), init(self, algo, cfg, **kw))[1],
    )
    _, plain = _train(
        tmp_path / "plain",
        uavsim_server.address,
        "--algo",
        "td3",
        "--scenario",
        "intercept",
        "--self-play",
        "single",
        "--max-frames",
        "1000",
        "--interceptor-pilot-worlds",
        "4",
        "--bc-weight",
        "0.4",
    )
    assert weights == [0.0, 0.4]  # (evader, interceptor)
    assert "loss_bc" in plain["losses"]["interceptor"] and "loss_bc" not in plain["losses"]["evader"]


def test_bc_states_all_labels_with_the_pilot(tmp_path, uavsim_server, monkeypatch):  # noqa: F811
    """--bc-states all: the flown role's learner gets the pilot as its expert,
    which labels NORMALIZED observations with the pilot's action for the raw
    ones; the other role gets none, and the run's cloning loss is finite."""
    import torch

    from uavsim import _rl

    experts = {}
    init = _rl.Learner.__init__

    def spy(self, algo, cfg, **kw):
        experts[len(experts)] = (cfg, kw.get("expert"))
        init(self, algo, cfg, **kw)

    monkeypatch.setattr(_rl.Learner, "__init__", spy)
    _, summary = _train(
        tmp_path,
        uavsim_server.address,
        "--algo",
        "ddpg",
        "--scenario",
        "intercept",
        "--self-play",
        "single",
        "--max-frames",
        "1000",
        "--interceptor-pilot-worlds",
        "4",
        "--bc-weight",
        "0.4",
        "--bc-states",
        "all",
    )
    (ev_cfg, ev_expert), (in_cfg, in_expert) = experts[0], experts[1]  # (evader, interceptor)
    assert ev_expert is None and ev_cfg.bc_weight == 0.0
    assert in_cfg.bc_states == "all" and in_cfg.bc_weight == 0.4
    assert summary["losses_finite"] and np.isfinite(summary["losses"]["interceptor"]["loss_bc"])
    assert "loss_bc" not in summary["losses"]["evader"]
    scale = evaluate.obs_scale(uavsim_server.address, Scenario.INTERCEPT, Role.INTERCEPTOR)
    obs = torch.rand(32, 13, dtype=torch.float32) * 2 - 1
    got = in_expert(obs)
    assert got.dtype == torch.float32 and got.shape == (32, 2)
    want = evaluate.Pilot().act_as(Role.INTERCEPTOR, obs.double().numpy() * scale)
    np.testing.assert_allclose(got.numpy(), want, atol=1e-6)


@pytest.mark.parametrize("algo", ["td3", "ddpg"])
def test_bc_weight_pulls_the_actor_to_the_pilot(algo):
    """--bc-weight: on transitions flagged as the pilot's, the actor's
    deterministic action is drawn to the pilot's action, not to the actions
    of the unflagged ones; without the flag (or at weight 0) the same
    updates leave it elsewhere."""
    import torch
    from tensordict import TensorDict
    from torchrl.envs.utils import ExplorationType, set_exploration_type

    from uavsim import _rl

    torch.manual_seed(0)
    n = 512
    obs = torch.rand(n, 13) * 2 - 1
    target = torch.tensor([0.4, 0.6])  # inside the box: an actor left to a made-up Q saturates
    flagged = torch.arange(n) % 2 == 0
    action = torch.where(flagged[:, None], target, torch.tensor([0.95, 0.05]))  # the learner's, elsewhere
    data = TensorDict(
        {
            "observation": obs,
            "action": action,
            "pilot": flagged,
            "next": TensorDict(
                {
                    "observation": obs.roll(1, 0),
                    "reward": torch.rand(n, 1),
                    "done": torch.zeros(n, 1, dtype=torch.bool),
                    "terminated": torch.zeros(n, 1, dtype=torch.bool),
                },
                batch_size=[n],
            ),
        },
        batch_size=[n],
    )

    def trained(weight, with_flags=True):
        torch.manual_seed(1)
        cfg = _rl.AlgoConfig(batch_size=64, bc_weight=weight)
        learner = _rl.Learner(algo, cfg)
        learner.extend(data if with_flags else data.exclude("pilot"))
        losses = learner.update(400)
        with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
            act = learner.actor(TensorDict({"observation": obs}, batch_size=[n])).get("action")
        return (act[flagged] - target).abs().max().item(), losses

    err, losses = trained(10.0)
    assert err < 0.05 and "loss_bc" in losses and np.isfinite(losses["loss_bc"])
    for weight, with_flags in ((0.0, True), (10.0, False)):
        other, losses = trained(weight, with_flags)
        assert other > 0.2 and "loss_bc" not in losses


@pytest.mark.parametrize("algo", ["td3", "ddpg"])
def test_bc_states_all_pulls_the_actor_to_the_expert_everywhere(algo):
    """bc_states="all": on every transition, flagged or not, the actor's
    deterministic action is drawn to the expert's action for that
    observation (here one that varies with it), not to the stored actions;
    with bc_states="pilot" and no flags the same updates leave it elsewhere."""
    import torch
    from tensordict import TensorDict
    from torchrl.envs.utils import ExplorationType, set_exploration_type

    from uavsim import _rl

    torch.manual_seed(0)
    n = 512
    obs = torch.rand(n, 13) * 2 - 1

    def expert(o):
        return torch.stack([0.5 + 0.3 * o[:, 0], 0.5 - 0.3 * o[:, 1]], dim=1)

    stored = torch.tensor([0.95, 0.05]).expand(n, 2)  # what the learner flew: not the expert's
    data = TensorDict(
        {
            "observation": obs,
            "action": stored,
            "pilot": torch.zeros(n, dtype=torch.bool),
            "next": TensorDict(
                {
                    "observation": obs.roll(1, 0),
                    "reward": torch.rand(n, 1),
                    "done": torch.zeros(n, 1, dtype=torch.bool),
                    "terminated": torch.zeros(n, 1, dtype=torch.bool),
                },
                batch_size=[n],
            ),
        },
        batch_size=[n],
    )

    def trained(states):
        torch.manual_seed(1)
        learner = _rl.Learner(algo, _rl.AlgoConfig(batch_size=64, bc_weight=10.0, bc_states=states), expert=expert)
        learner.extend(data)
        losses = learner.update(600)
        with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
            act = learner.actor(TensorDict({"observation": obs}, batch_size=[n])).get("action")
        return (act - expert(obs)).abs().mean().item(), losses

    err, losses = trained("all")
    assert err < 0.05 and np.isfinite(losses["loss_bc"])
    other, losses = trained("pilot")
    assert other > 0.15 and "loss_bc" not in losses
    with pytest.raises(ValueError, match="give expert"):
        _rl.Learner(algo, _rl.AlgoConfig(bc_weight=1.0, bc_states="all"))
    with pytest.raises(ValueError, match="bc_states must be one of"):
        _rl.Learner(algo, _rl.AlgoConfig(bc_weight=1.0, bc_states="some"))
