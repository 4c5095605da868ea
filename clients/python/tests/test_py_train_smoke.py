"""Smoke tests of uavsim.train / uavsim.evaluate / uavsim.plot through a real server.

A few thousand frames per algorithm (finite losses, a CSV log and checkpoints
written), resuming, the periodic evaluations, the two intercept self-play
modes, evaluation and plots on that output. The experiments of
``clients/python/experiments/`` are tested in test_py_train_experiments.py.
The long training runs of results/ are never part of the tests. Episodes are
shortened here with the documented ``time_limit.cap`` setting so that the log
fills quickly.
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

from _train_helpers import SHORT, SMALL, experiment, resume, train_small  # noqa: E402

import uavsim.client as client_mod  # noqa: E402
from uavsim import evaluate, plot  # noqa: E402
from uavsim.enums import Outcome, Role, Scenario  # noqa: E402
from uavsim.rl import algorithms, checkpoint, logs, periodic_eval  # noqa: E402
from uavsim.rl import buffer as rb  # noqa: E402
from uavsim.rl import evaluate as rl_evaluate  # noqa: E402

_train = train_small


@pytest.fixture(scope="module")
def runs(tmp_path_factory, uavsim_server):  # noqa: F811 - fixture from conftest
    out = {}
    for algo in ("sac", "td3", "ddpg"):
        d = tmp_path_factory.mktemp(algo)
        out[algo] = _train(d, uavsim_server.address, "--algo", algo, "--scenario", "fly_to_point")
    return out


def test_train_over_the_native_transport(tmp_path, uavsim_server, monkeypatch):  # noqa: F811
    """--transport native (and --device auto): the same smoke run; the environment is restored after it."""
    import torch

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
        "--device",
        "auto",
    )
    assert summary["losses_finite"] and summary["frames"] >= 600
    # (--device auto: cuda where torch sees a GPU, none here)
    assert summary["device"] == ("cuda" if torch.cuda.is_available() else "cpu")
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
    for name in ("policy_evader.pt", "config.json", "summary.json"):
        assert (out / name).is_file()
    assert not (out / "checkpoint_evader.pt").exists()  # (no --save-critics: the actor alone)
    assert summary["device"] == "cpu"
    assert (out / "policy_evader.pt").stat().st_size < 1_000_000
    # The load average at both ends, to tell an honest run from a crowded one.
    config = json.loads((out / "config.json").read_text())
    assert len(config["loadavg_start"]) == 3 and len(summary["loadavg_end"]) == 3 and config["cpus"] >= 1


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
    """resume_best: the best file is rewritten from the checkpoint's best, and
    removed where the checkpoint has none (it belongs to a dropped branch)."""
    import torch

    learner = algorithms.Learner("td3", algorithms.AlgoConfig())
    actor = {k: v.clone() for k, v in learner.actor.state_dict().items()}
    path = tmp_path / "policy_evader_best.pt"
    row = {"role": "evader", "episodes": 40, "best": 1, "success_rate": 0.5}
    state = {"row": row, "actor": actor, "algo": "td3", "meta": {"episodes": 40}}

    # The checkpoint's best wins over whatever file is there.
    checkpoint.save_policy_state(path, "td3", {k: v + 1 for k, v in actor.items()}, {"episodes": 99})
    got = periodic_eval.resume_best(tmp_path, [Role.EVADER], {"evader": {"best_eval": state}})
    assert got["evader"]["row"] == row
    kept = torch.load(path, weights_only=False)
    assert kept["episodes"] == 40 and all(torch.equal(kept["actor"][k], v) for k, v in actor.items())
    # A checkpoint with no best yet: a best file left by a dropped branch goes.
    assert periodic_eval.resume_best(tmp_path, [Role.EVADER], {"evader": {"best_eval": None}}) == {}
    assert not path.exists()


def test_a_failed_evaluation_costs_only_its_row(tmp_path, uavsim_server, monkeypatch, capfd):  # noqa: F811
    """An evaluation that fails (its server gone) is logged and skipped; the
    run and its final checkpoint are not lost."""
    import grpc

    from uavsim import errors

    def gone(*a, **k):
        raise errors.Unavailable(grpc.StatusCode.UNAVAILABLE, "connection refused", "CreateSession")

    monkeypatch.setattr(rl_evaluate, "run_episodes", gone)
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
    assert (out / "policy_evader.pt").is_file() and not (out / "policy_evader_best.pt").exists()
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
    periodic_eval.PeriodicEval(
        tmp_path, uavsim_server.address, Scenario.FLY_TO_POINT, [Role.EVADER], settings={"time_limit.cap": 4}, **kw
    )
    with pytest.raises(SystemExit, match="same --set"):
        periodic_eval.PeriodicEval(
            tmp_path, uavsim_server.address, Scenario.FLY_TO_POINT, [Role.EVADER], settings=None, **kw
        )


def test_resume_continues_the_run(tmp_path, uavsim_server):  # noqa: F811
    """--resume: the learner comes back as saved, counters carry on, the CSV
    keeps its rows up to the checkpoint and grows from there."""
    import torch

    first_args = ["--algo", "td3", "--scenario", "fly_to_point"]
    evals = ["--eval-every-episodes", "10", "--eval-episodes", "8"]
    out, first = _train(tmp_path, uavsim_server.address, *first_args, *evals, "--save-critics")
    ck = torch.load(out / "checkpoint_evader.pt", weights_only=False)
    restored = algorithms.Learner("td3", algorithms.AlgoConfig(**ck["config"]))
    restored.load_state_dict(ck["train_state"])
    saved = ck["actor"]
    for k, v in restored.actor.state_dict().items():
        assert torch.equal(v, saved[k]), k
    assert restored.num_updates == first["updates"]["evader"] > 0
    with open(out / "episodes.csv", newline="") as f:
        before = list(csv.DictReader(f))
    # A row written after the checkpoint (a run killed between the two) is dropped.
    with open(out / "episodes.csv", "a", newline="") as f:
        csv.DictWriter(f, fieldnames=logs.CSV_FIELDS).writerow(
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
        csv.DictWriter(f, fieldnames=logs.EVAL_FIELDS).writerow(
            {**evals_before[-1], "episodes": 10**6, "success_rate": 1.0, "best": 1}
        )

    # The --eval-* and --save-critics options are left out: the resume keeps the run's.
    args, second = resume(uavsim_server.address, out, "--max-frames", "4000", *first_args)
    assert (args.eval_every_episodes, args.eval_episodes, args.eval_seed, args.save_critics) == (10, 8, 3000, True)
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
        with pytest.raises(SystemExit, match="resume it with the same arguments"):
            resume(uavsim_server.address, out, *other)
    # The flags of an experiment the run did not have are refused unless at what it had.
    pilot = experiment("pilot_worlds").PilotWorlds
    with pytest.raises(SystemExit, match="--bc-weight 0.0; resume it"):
        resume(uavsim_server.address, out, *first_args, "--bc-weight", "0.4", experiments=[pilot])


def test_resume_needs_the_critics(tmp_path, uavsim_server):  # noqa: F811
    """Without --save-critics a run writes the actor alone (policy_<role>.pt), which no
    resume can continue; the refusal says what to do instead."""
    import torch

    out, first = _train(
        tmp_path, uavsim_server.address, "--algo", "ddpg", "--scenario", "fly_to_point", "--max-frames", "600"
    )
    assert sorted(p.name for p in out.glob("*.pt")) == ["policy_evader.pt"]
    ck = torch.load(out / "policy_evader.pt", weights_only=False)
    assert "train_state" not in ck and ck["frames"] == first["frames"] and ck["updates"] == first["updates"]["evader"]
    with pytest.raises(SystemExit, match="only a run saved with --save-critics can be resumed"):
        resume(uavsim_server.address, out, "--algo", "ddpg", "--scenario", "fly_to_point", "--max-frames", "1200")
    with pytest.raises(SystemExit, match="needs --save-critics too"):
        _train(tmp_path / "b", uavsim_server.address, "--algo", "ddpg", "--scenario", "fly_to_point", "--save-buffer")


def test_resume_restores_a_saved_replay_buffer(tmp_path, uavsim_server, capfd):  # noqa: F811
    """--save-buffer: every transition collected so far is in the buffer a
    resumed run starts from; a buffer of another checkpoint is not used."""
    import json as _json

    import torch

    algo = ["--algo", "sac", "--scenario", "fly_to_point", "--buffer-size", "8192"]
    cfg = algorithms.AlgoConfig(batch_size=64, buffer_size=8192)
    out, first = _train(
        tmp_path, uavsim_server.address, *algo, "--save-critics", "--save-buffer", "--max-frames", "1500"
    )
    probe = algorithms.Learner("sac", cfg)
    # One transition per world-step collected: the buffer holds every frame.
    assert rb.load_buffer(out / "buffer_evader", probe.buffer) == first["frames"] > 0
    saved = probe.buffer[: first["frames"]]
    stamp = rb.buffer_stamp(out / "buffer_evader")
    assert {k: stamp[k] for k in ("segment", "frames")} == {"segment": 0, "frames": first["frames"]}
    # The transitions are the episodes logged: the done flags count them.
    done = saved.get(("next", "done")).sum().item()
    assert done == first["episodes"]["evader"]

    def again(max_frames, *more):
        return resume(uavsim_server.address, out, "--max-frames", str(max_frames), *algo, *more)[1]

    # The resumes leave --save-buffer out: they keep the run's choice, so
    # they save the buffer too.
    capfd.readouterr()
    second = again(3000)
    assert "resume keeps the run's --save-critics True, --save-buffer True" in capfd.readouterr().out
    assert second["restored_buffer"] == {"evader": first["frames"]}
    probe = algorithms.Learner("sac", cfg)
    assert rb.load_buffer(out / "buffer_evader", probe.buffer) == second["frames"]  # old and new transitions
    kept = probe.buffer[: first["frames"]]
    for key in (("observation",), ("action",), ("next", "reward"), ("next", "observation")):
        assert torch.equal(kept.get(key), saved.get(key)), key

    # Killed between the checkpoint and the swap: the new buffer is still in
    # .tmp; it is found there and swapped in.
    os.replace(out / "buffer_evader", out / "buffer_evader.tmp")
    third = again(3500)
    assert third["restored_buffer"] == {"evader": second["frames"]}
    assert (out / "buffer_evader").is_dir() and not (out / "buffer_evader.tmp").exists()

    # A buffer whose stamp is not the checkpoint's is left out, with a warning.
    stamp = out / "buffer_evader" / rb.BUFFER_STAMP
    stamp.write_text(_json.dumps({**_json.loads(stamp.read_text()), "frames": 1}))
    fourth = again(4000)
    assert fourth["restored_buffer"] == {} and fourth["segment"] == 3
    assert "the replay buffer starts empty" in capfd.readouterr().err

    # --no-save-buffer turns it off: the buffer comes back once more (it is
    # the checkpoint's), then goes, since no later checkpoint matches it. The
    # next resume keeps that choice (the checkpoint's segment's) and warns of
    # nothing.
    fifth = again(4500, "--no-save-buffer")
    assert fifth["restored_buffer"] == {"evader": fourth["frames"] - third["frames"]}  # (fourth began empty)
    assert not (out / "buffer_evader").exists() and not (out / "buffer_evader.tmp").exists()
    assert _json.loads((out / "config-resume-4.json").read_text())["save_buffer"] is False
    capfd.readouterr()
    sixth = again(5000)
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
    # traj.npz gives traj_<case>_<k>.png, not traj_traj_...
    assert sorted(p.name for p in trajs)[0] == "traj_pilot_0.png", [p.name for p in trajs]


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
            "--episodes",
            "4",
            "--seed",
            "1",
            "--no-pilot",
            "--max-steps",
            "3",
            "--json",
            str(js),
            *SHORT,
        ],
        check=True,
        capture_output=True,
        timeout=120,
    )

    def refuse(name):
        raise ValueError(f"not JSON: {name}")

    # Strict JSON: no episode ends in 3 steps, so the mean times are null, not NaN.
    rep = json.loads(js.read_text(), parse_constant=refuse)
    r = rep["policy"]
    assert r["episodes"] == 4 and "pilot" not in rep
    assert r["unfinished_rate"] == 1.0 and r["mean_time_to_target_s"] is None
    assert r["success_rate"] == 0.0 and r["success_se"] == 0.0
    # The scenario and role came from the run's config.json and the file name.
    assert json.loads((out / "config.json").read_text())["scenario"] == "fly_to_point"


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


def test_plot_rolling_band():
    v = np.arange(300, dtype=float)
    m, lo, hi = plot.rolling(v, 200)
    assert m[0] == 0 and m[-1] == np.mean(v[100:]) and lo[-1] < m[-1] < hi[-1]


def test_help_loads_no_torch():
    """The entry modules and the trainer's parser load no torch, so that
    ``python -m uavsim.train --help`` answers at once (it took 19 s on a loaded machine)."""
    code = (
        "import sys, uavsim.train, uavsim.evaluate, uavsim.plot; uavsim.train.build_parser(); "
        "uavsim.evaluate.build_parser(); print(sorted(m for m in sys.modules if m.split('.')[0] == 'torch'))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=True)
    assert out.stdout.strip() == "[]"
    helped = subprocess.run(
        [sys.executable, "-m", "uavsim.train", "--help"], capture_output=True, text=True, timeout=120, check=True
    )
    assert "--save-critics" in helped.stdout and "--device" in helped.stdout


def _imports(path, package: str, modules) -> set[str]:
    """The uavsim modules a file imports, anywhere in it (function bodies too)."""
    import ast

    names = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.rsplit(".", node.level - 1)[0] if node.level > 1 else package
                mod = f"{base}.{node.module}" if node.module else base
            else:
                mod = node.module or ""
            subs = {f"{mod}.{a.name}" for a in node.names if f"{mod}.{a.name}" in modules}
            # (from a package import its submodules: those, not the package's own names)
            names |= subs if len(subs) == len(node.names) else {mod, *subs}
    return {n for n in names if n == "uavsim" or n.startswith("uavsim.")}


def test_training_modules_import_no_cycle():
    """No import cycle runs through the training modules (uavsim.train/evaluate/plot and uavsim.rl),
    not even one hidden in a function body."""
    from pathlib import Path

    import uavsim

    root = Path(uavsim.__file__).parent
    modules = {}
    for f in root.rglob("*.py"):
        parts = f.relative_to(root.parent).with_suffix("").parts
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        modules[name] = f
    graph = {}
    for name, f in modules.items():
        package = name if f.name == "__init__.py" else name.rsplit(".", 1)[0]
        graph[name] = {m for m in _imports(f, package, modules) if m in modules and m != name}
    mine = {m for m in modules if m.startswith("uavsim.rl") or m in ("uavsim.train", "uavsim.evaluate", "uavsim.plot")}

    def reaches(start, goal, seen):
        for nxt in graph[start]:
            if nxt == goal or (nxt not in seen and not seen.add(nxt) and reaches(nxt, goal, seen)):
                return True
        return False

    cyclic = sorted(m for m in mine if reaches(m, m, set()))
    assert cyclic == [], cyclic


def test_device_option():
    """--device auto takes the CPU where torch sees no GPU; cuda without one is refused."""
    import torch

    assert algorithms.resolve_device("cpu") == torch.device("cpu")
    if torch.cuda.is_available():  # pragma: no cover - no GPU in CI
        assert algorithms.resolve_device("auto") == torch.device("cuda")
    else:
        assert algorithms.resolve_device("auto") == torch.device("cpu")
        with pytest.raises(SystemExit, match="no CUDA device"):
            algorithms.resolve_device("cuda")
