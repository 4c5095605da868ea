"""The experiments of ``clients/python/experiments/`` through a real server.

``role_rates.py`` (each role's own gradient steps per frame, a role frozen),
``ghost.py`` (an opponent pool, ML-Agents' ghost trainer) and
``pilot_worlds.py`` (the baseline pilot in some worlds of self-play, behaviour
cloning of it), each as hooks of the training loop and once as the script it is.
"""

import csv
import math
import os
import subprocess
import sys

import numpy as np
import pytest

pytest.importorskip("torchrl")
import torch  # noqa: E402
from _train_helpers import EXPERIMENTS, SHORT, SMALL, experiment, parse, resume, run, train_small  # noqa: E402

from uavsim import evaluate  # noqa: E402
from uavsim.enums import Outcome, Role, Scenario  # noqa: E402
from uavsim.pilot import Pilot  # noqa: E402
from uavsim.rl import algorithms  # noqa: E402

RATES = experiment("role_rates")
PILOT = experiment("pilot_worlds")
BOTH = [RATES.RoleRates, PILOT.PilotWorlds]


def test_self_play_per_role_update_rates(tmp_path, uavsim_server, capsys):  # noqa: F811
    """--evader-/--interceptor-updates-per-frame: in self-play each role takes
    its own gradient steps, floor(frames x rate) over the frames collected
    while learning; a resume may change a rate, and 0 freezes a role."""
    rates = ["--interceptor-updates-per-frame", "0.04"]
    out, first = train_small(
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
        "--save-critics",
        "--evader-updates-per-frame",
        "0.01",
        *rates,
        experiments=[RATES.RoleRates],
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
    _, second = resume(
        uavsim_server.address,
        out,
        "--max-frames",
        "3500",
        "--algo",
        "td3",
        "--scenario",
        "intercept",
        "--self-play",
        "single",
        "--evader-updates-per-frame",
        "0",
        *rates,
        experiments=[RATES.RoleRates],
    )
    assert "resume changes the evader's gradient steps per frame from 0.01 to 0.0" in capsys.readouterr().out
    new_frames = second["frames"] - first["frames"]
    assert new_frames > 0 and second["updates"]["evader"] == first["updates"]["evader"]
    assert second["updates"]["interceptor"] == first["updates"]["interceptor"] + math.floor(new_frames * 0.04 + 1e-9)
    assert second["episodes"]["evader"] > first["episodes"]["evader"]
    assert set(second["losses"]) == {"interceptor"}


def test_per_role_update_rates_unit():
    """floor(frames x rate) steps, none at rate 0; a role without its own rate
    takes --updates-per-frame."""
    assert algorithms.updates_due(10**6, 0.0) == 0
    assert algorithms.updates_due(127, 1 / 128) == 0 and algorithms.updates_due(128, 1 / 128) == 1
    assert algorithms.updates_due(90, 0.7) == 63  # 90 x 0.7 is 62.99999999999999 in floats
    args = parse(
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
        ],
        [RATES.RoleRates],
    )
    assert RATES.role_updates_per_frame(args, Role.EVADER) == 0.5
    assert RATES.role_updates_per_frame(args, Role.INTERCEPTOR) == 0.0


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
    serves nothing); the two experiments compose."""
    with pytest.raises(SystemExit, match=message):
        run(["--algo", "td3", "--address", "127.0.0.1:9", "--out", str(tmp_path / "run"), *extra], BOTH)
    assert not (tmp_path / "run").exists()


def test_the_pilot_worlds_interceptor_flies_as_the_server_pilot(uavsim_server):  # noqa: F811
    """Pilot.act_as(interceptor), what flies the pilot worlds, ends the episodes of
    24 worlds as the server's own pilot interceptor does against the same pilot
    evader; the target-terms flight (Pilot.act) does not."""
    p = Pilot()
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

    learner = TensorDictModule(
        lambda o: torch.full(o.shape[:-1] + (2,), 0.5), in_keys=["observation"], out_keys=["action"]
    )
    scale = np.arange(1, 14, dtype=np.float64)
    seen = []

    def pilot(raw):
        seen.append(raw)
        return np.stack([raw[:, 0] / 100.0, raw[:, 12] / 100.0], axis=1)

    worlds = np.array([True, False, True, False, False])
    policy = PILOT.StandInPolicy(learner, pilot, worlds, scale)
    obs = torch.rand(5, 1, 13)
    td = policy(TensorDict({"observation": obs}, batch_size=[5, 1]))
    act = td.get("action").reshape(5, 2).numpy()
    np.testing.assert_allclose(seen[0], obs.reshape(5, 13).double().numpy()[worlds] * scale)
    np.testing.assert_allclose(act[~worlds], 0.5)
    raw = obs.reshape(5, 13).double().numpy() * scale
    np.testing.assert_allclose(act[worlds], np.stack([raw[worlds, 0], raw[worlds, 12]], axis=1) / 100.0, rtol=1e-6)
    assert PILOT.pilot_worlds(6, 2, 3)[Role.EVADER].tolist() == [False] * 4 + [True] * 2
    assert PILOT.pilot_worlds(6, 2, 3)[Role.INTERCEPTOR].tolist() == [True] * 3 + [False] * 3


def test_self_play_with_pilot_worlds(tmp_path, uavsim_server, monkeypatch, capsys):  # noqa: F811
    """--interceptor-pilot-worlds / --evader-pilot-worlds: the pilot flies that
    role in its worlds, the learner's buffer gets the pilot's actions there,
    and those worlds' episodes are logged apart from the learned-vs-learned
    ones; a resume keeps the worlds and continues both logs."""
    fed = []
    extend = algorithms.Learner.extend
    monkeypatch.setattr(algorithms.Learner, "extend", lambda self, td: (fed.append(td.clone()), extend(self, td))[1])
    out, summary = train_small(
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
        "--save-critics",
        "--interceptor-pilot-worlds",
        "4",
        "--evader-pilot-worlds",
        "2",
        "--bc-weight",
        "0.4",
        experiments=[PILOT.PilotWorlds],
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
    p = Pilot()
    for k, td in enumerate(fed):
        role = (Role.EVADER, Role.INTERCEPTOR)[k % 2]
        worlds = PILOT.pilot_worlds(16, 2, 4)[role]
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
    _, again = resume(
        uavsim_server.address,
        out,
        "--max-frames",
        "3000",
        "--algo",
        "td3",
        "--scenario",
        "intercept",
        "--self-play",
        "single",
        "--bc-weight",
        "0.4",
        experiments=[PILOT.PilotWorlds],
    )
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
    runs = capture_runs(monkeypatch)
    _, plain = train_small(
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
        experiments=[PILOT.PilotWorlds],
    )
    learners = runs[-1].learners
    assert learners[Role.EVADER].actor_loss is None and learners[Role.INTERCEPTOR].actor_loss.weight == 0.4
    assert "loss_bc" in plain["losses"]["interceptor"] and "loss_bc" not in plain["losses"]["evader"]
    # A run made with the experiment is resumed with it, not by the plain trainer.
    with pytest.raises(SystemExit, match="experiments/pilot_worlds.py"):
        resume(uavsim_server.address, out, "--algo", "td3", "--scenario", "intercept", "--self-play", "single")


def capture_runs(monkeypatch):
    """The Run objects PilotWorlds sets up from now on (their learners, say)."""
    runs = []
    setup = PILOT.PilotWorlds.setup
    monkeypatch.setattr(PILOT.PilotWorlds, "setup", lambda self, run: (runs.append(run), setup(self, run))[1])
    return runs


def test_bc_states_all_labels_with_the_pilot(tmp_path, uavsim_server, monkeypatch):  # noqa: F811
    """--bc-states all: the flown role's learner gets the pilot as its expert,
    which labels NORMALIZED observations with the pilot's action for the raw
    ones; the other role gets none, and the run's cloning loss is finite."""
    import torch

    runs = capture_runs(monkeypatch)
    _, summary = train_small(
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
        experiments=[PILOT.PilotWorlds],
    )
    learners = runs[-1].learners
    assert learners[Role.EVADER].actor_loss is None
    cloning = learners[Role.INTERCEPTOR].actor_loss
    assert cloning.states == "all" and cloning.weight == 0.4
    in_expert = cloning.expert
    assert summary["losses_finite"] and np.isfinite(summary["losses"]["interceptor"]["loss_bc"])
    assert "loss_bc" not in summary["losses"]["evader"]
    scale = evaluate.obs_scale(uavsim_server.address, Scenario.INTERCEPT, Role.INTERCEPTOR)
    obs = torch.rand(32, 13, dtype=torch.float32) * 2 - 1
    got = in_expert(obs)
    assert got.dtype == torch.float32 and got.shape == (32, 2)
    want = Pilot().act_as(Role.INTERCEPTOR, obs.double().numpy() * scale)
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
        cloning = PILOT.BehaviourCloning(weight) if weight else None
        learner = algorithms.Learner(algo, algorithms.AlgoConfig(batch_size=64), actor_loss=cloning)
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
        cloning = PILOT.BehaviourCloning(10.0, states, expert=expert)
        learner = algorithms.Learner(algo, algorithms.AlgoConfig(batch_size=64), actor_loss=cloning)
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
        PILOT.BehaviourCloning(1.0, "all")
    with pytest.raises(ValueError, match="bc_states must be one of"):
        PILOT.BehaviourCloning(1.0, "some")


@pytest.mark.parametrize(
    "script, extra",
    [
        ("role_rates.py", ["--interceptor-updates-per-frame", "0"]),
        ("pilot_worlds.py", ["--interceptor-pilot-worlds", "4", "--bc-weight", "0.4", "--bc-states", "all"]),
    ],
)
def test_experiment_scripts_run(tmp_path, uavsim_server, script, extra):  # noqa: F811
    """Each experiment runs as the script it is, recorded in config.json for a resume to check."""
    import json

    out = tmp_path / "run"
    done = subprocess.run(
        [
            sys.executable,
            str(EXPERIMENTS / script),
            "--algo",
            "td3",
            "--scenario",
            "intercept",
            "--self-play",
            "single",
            "--address",
            uavsim_server.address,
            "--out",
            str(out),
            "--max-frames",
            "700",
            *SMALL,
            *SHORT,
            *extra,
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stderr[-2000:]
    summary = json.loads(done.stdout.strip().splitlines()[-1])
    assert summary["losses_finite"] and summary["frames"] >= 700
    assert json.loads((out / "config.json").read_text())["experiments"] == [script.removesuffix(".py")]
    if script == "role_rates.py":
        assert summary["updates"]["interceptor"] == 0 < summary["updates"]["evader"]
    else:
        assert summary["pilot_worlds"] == {"evader": 0, "interceptor": 4}
        assert np.isfinite(summary["losses"]["interceptor"]["loss_bc"])


def test_train_without_torch_says_what_to_install(tmp_path):
    """With torch unimportable, ``python -m uavsim.train`` exits 2 with the
    install command, not a bare ModuleNotFoundError traceback."""
    blocker = tmp_path / "torch"
    blocker.mkdir()
    (blocker / "__init__.py").write_text("raise ModuleNotFoundError('No module named torch', name='torch')\n")
    env = {**os.environ, "PYTHONPATH": f"{tmp_path}{os.pathsep}{os.environ.get('PYTHONPATH', '')}"}
    p = subprocess.run(
        [sys.executable, "-m", "uavsim.train", "--algo", "sac", "--scenario", "fly_to_point", "--spawn-server"],
        env=env,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert p.returncode == 2, p.stderr
    assert "pip install './clients/python[torch]'" in p.stderr and "Traceback" not in p.stderr


GHOST = experiment("ghost")


def test_ghost_pauses_one_role_and_swaps_snapshots(tmp_path, uavsim_server):  # noqa: F811
    """ghost.py: only the learning role takes gradient steps (the interceptor first), the
    roles change places every --ghost-team-change frames, and the ghost flies snapshots."""
    common = ["--algo", "td3", "--scenario", "intercept", "--self-play", "single", "--max-frames", "2500"]
    sched = ["--ghost-save", "128", "--ghost-swap", "128", "--ghost-window", "3", "--ghost-play-latest", "0"]
    out, never = train_small(
        tmp_path / "a",
        uavsim_server.address,
        *common,
        *sched,
        "--ghost-team-change",
        "100000",
        experiments=[GHOST.Ghost],
    )
    assert never["updates"]["evader"] == 0 and never["updates"]["interceptor"] > 0
    g = never["ghost"]
    assert g["team_changes"] == 0 and g["learning_at_end"] == "interceptor"
    assert g["pool_sizes"] == {"evader": 0, "interceptor": 3}  # (the window keeps 3)
    assert g["swaps_to_a_snapshot"] == 0  # the evader has no snapshot yet: it flies its latest
    out, changing = train_small(
        tmp_path / "b",
        uavsim_server.address,
        *common,
        *sched,
        "--ghost-team-change",
        "768",
        experiments=[GHOST.Ghost],
    )
    g = changing["ghost"]
    assert g["team_changes"] >= 2 and changing["updates"]["evader"] > 0
    # One role learns at a time, and a role coming back from a pause takes no catch-up burst:
    # together they take the rate (0.03) times the learning frames, no more (the batch of
    # 128 frames that reaches the warm-up of 512 is the first to learn).
    assert sum(changing["updates"].values()) <= 0.03 * (changing["frames"] - 384) + 2
    assert g["swaps_to_a_snapshot"] >= 1
    # Each phase's end is kept, both roles, named by the role that learned in it, and loads.
    phases = sorted(p.name for p in (out / "phases").iterdir())
    assert len(phases) == g["team_changes"]
    assert phases[:2] == ["01-interceptor", "02-evader"]
    for name in phases:
        for role in ("evader", "interceptor"):
            ck = torch.load(out / "phases" / name / f"policy_{role}.pt", weights_only=False)
            assert ck["role"] == role and ck["algo"] == "td3" and "actor" in ck


def test_ghost_needs_single_process_self_play():
    args = parse(["--algo", "td3", "--scenario", "fly_to_point", "--spawn-server"], [GHOST.Ghost])
    with pytest.raises(SystemExit, match="self-play single"):
        GHOST.Ghost.from_args(args).check(args)
