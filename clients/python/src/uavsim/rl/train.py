"""The training loop of ``python -m uavsim.train``: the paper's method, top to bottom.

A torchrl ``SyncDataCollector`` over the batched remote :class:`uavsim.torchrl.UavEnv`
(``--num-worlds`` worlds in one session; in ``--self-play single`` the
:class:`uavsim.torchrl.UavMultiAgentEnv`, a learner per role), one
:class:`~uavsim.rl.algorithms.Learner` per trained role, an episode log per
role, checkpoints every ``--checkpoint-minutes``. Observations use the
server's NORMALIZED scaling; rewards are the server's, unscaled.

Gradient steps: after F frames collected while learning (past
``--init-random-frames``, with a batch in the buffer) a role has taken
floor(F x its rate) steps in the segment, a batch's worth at a time, so that
a small rate is kept on average instead of rounded per batch.

What is not the paper's method comes in as :class:`~uavsim.rl.hooks.Hook`
objects (the periodic evaluations, the experiments of ``clients/python/experiments/``).
Reproducible from ``--seed`` (torch, numpy and the session; ``--threads 1`` on the CPU).
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import sys
import time
import uuid
from collections.abc import Sequence
from dataclasses import asdict
from pathlib import Path

import numpy as np
import torch

from ..enums import Role, Scenario
from ..errors import UavsimError
from ..testing import running_server
from ..torchrl import UavEnv, UavMultiAgentEnv
from . import buffer as rb
from .algorithms import OBS_SCALING, Learner, finite, resolve_device, updates_due
from .checkpoint import CARRIED_OPTIONS, carry_options, clear_outputs, load_resume, save_full, save_policy
from .hooks import Hook, Run
from .logs import EpisodeLog
from .options import AlgoConfig, parse_settings
from .periodic_eval import PeriodicEval, restore_evaluations
from .policies import GroupPolicy

try:  # torchrl < 0.15 name; 0.15 calls the single-process collector Collector
    from torchrl.collectors import SyncDataCollector
except ImportError:  # pragma: no cover - depends on the torchrl version
    from torchrl.collectors import Collector as SyncDataCollector

#: Session-seed offset of resumed segment k (a prime, far from any seed a user would pick next).
RESUME_SEED_STRIDE = 1_000_003


def check_args(args) -> None:
    """Refuse (SystemExit) options that do not go together, before any server is contacted."""
    if not (math.isfinite(args.updates_per_frame) and args.updates_per_frame >= 0):
        raise SystemExit(f"--updates-per-frame must be a finite number >= 0, not {args.updates_per_frame}")
    if not 1 <= args.action_repeat <= 100:
        raise SystemExit(f"--action-repeat must be within 1-100 control periods, not {args.action_repeat}")
    single = args.self_play == "single"
    if (single or args.create_session or args.session) and args.scenario != "intercept":
        raise SystemExit("--self-play/--create-session/--session apply to --scenario intercept only")
    if single and (args.create_session or args.session):
        raise SystemExit("--self-play single trains both roles here; it takes no --create-session/--session")
    if args.eval_every_episodes < 0 or args.eval_episodes <= 0:
        raise SystemExit("--eval-every-episodes must be >= 0 and --eval-episodes > 0")
    if args.save_buffer and not args.save_critics:
        raise SystemExit("--save-buffer is for --resume, which needs --save-critics too")
    if args.resume and args.out and args.out.resolve() != args.resume.resolve():
        raise SystemExit("--resume writes into the resumed run's folder; leave --out out or give the same folder")


@contextlib.contextmanager
def _environment(name: str, value: str | None):
    """Set an environment variable for the block (None: leave it), then restore it."""
    old = os.environ.get(name)
    if value is not None:
        os.environ[name] = value
    try:
        yield
    finally:
        if old is None:
            os.environ.pop(name, None)
        else:
            os.environ[name] = old


def make_env(args, address, settings: dict):
    """The run's torchrl env: both roles (self-play), a joined session, or one role against the
    server's pilot (intercept) or a partner to come (``--create-session``)."""
    scenario, role = Scenario.parse(args.scenario), Role.parse(args.role)
    common = dict(
        address=address,
        seed=args.seed,
        observation_scaling=OBS_SCALING,
        settings=settings or None,
        action_repeat=args.action_repeat,
    )
    if args.self_play == "single":
        return UavMultiAgentEnv(num_envs=args.num_worlds, dimensions=args.dimensions, **common)
    if args.session:
        env = UavEnv(address=address, session=args.session, role=role, partner_wait=600.0)
        if env.spec_info.dimensions != args.dimensions:
            env.close()
            raise SystemExit(
                f"the session is {env.spec_info.dimensions}-D: give --dimensions {env.spec_info.dimensions}"
            )
        if env.spec_info.action_repeat != args.action_repeat:
            env.close()
            raise SystemExit(
                f"the session decides every {env.spec_info.action_repeat} control periods: "
                f"give its creator's --action-repeat {env.spec_info.action_repeat}"
            )
        return env
    opponent = ("agent" if args.create_session else "baseline") if scenario == Scenario.INTERCEPT else None
    return UavEnv(
        scenario=scenario,
        num_envs=args.num_worlds,
        role=role,
        opponent=opponent,
        partner_wait=600.0,
        dimensions=args.dimensions,
        **common,
    )


def restore_learners(run: Run) -> dict[str, int]:
    """Load the resumed training states, and each replay buffer saved with that checkpoint;
    returns the buffers' lengths by role."""
    restored = {}
    want = {"run_id": run.resumed["run_id"], "segment": run.segment - 1, "frames": run.resumed["frames"]}
    for r in run.roles:
        run.learners[r].load_state_dict(run.resumed["roles"][r.short_name]["train_state"])
        folder = run.out / f"buffer_{r.short_name}"
        found, others = rb.find_buffer(folder, want)
        if found is not None:
            restored[r.short_name] = rb.load_buffer(found, run.learners[r].buffer)
            if found != folder:  # (killed between checkpoint and swap) the swap now
                rb.commit_buffer(folder)
        elif others:
            print(
                f"warning: {folder} was saved with another checkpoint ({others[0]}, this one is {want}); "
                "the replay buffer starts empty",
                file=sys.stderr,
                flush=True,
            )
    return restored


def save_checkpoints(run: Run, hooks: Sequence[Hook], passed_on: dict[str, dict | None]) -> None:
    """``policy_<role>.pt`` (the actor alone) and, with ``--save-critics``, ``checkpoint_<role>.pt``
    with its replay buffer (``--save-buffer``). ``passed_on``: the training state entries a
    resumed checkpoint had, carried through a segment whose hooks do not set them."""
    args = run.args
    for r in run.roles:
        m = run.role_meta(r)
        for h in hooks:
            m.update(h.checkpoint_meta(run, r))
        save_policy(run.out / f"policy_{r.short_name}.pt", run.learners[r], m)
        full, buf = run.out / f"checkpoint_{r.short_name}.pt", run.out / f"buffer_{r.short_name}"
        if not args.save_critics:
            # (a segment run with --no-save-critics) the old checkpoint would resume an earlier point.
            if full.exists():
                full.unlink()
                print(f"removed {full.name}: the run no longer saves its critics", flush=True)
        else:
            state = {"best_eval": passed_on.get(r.short_name)}
            for h in hooks:
                state.update(h.training_state(run, r))
            dumped = None
            if args.save_buffer:
                stamp = {"run_id": run.meta["run_id"], "segment": run.segment, "frames": run.frames}
                try:
                    dumped = rb.dump_buffer(buf, run.learners[r].buffer, stamp)
                except (OSError, RuntimeError) as exc:  # (disk full, say): the checkpoint still goes
                    print(f"warning: the replay buffer could not be saved: {exc}", file=sys.stderr, flush=True)
            save_full(full, run.learners[r], {**m, **state})
            if dumped:
                rb.commit_buffer(buf)
        if not args.save_buffer and rb.remove_buffer(buf):
            # An earlier segment's buffer matches no checkpoint from now on.
            print(f"removed {buf.name}: the run no longer saves its replay buffer", flush=True)


class Progress:
    """A tqdm bar of the lead role's episodes (or nothing, ``--no-progress``)."""

    def __init__(self, run: Run, tag: str):
        self.bar = None
        if not run.args.no_progress:
            from tqdm import tqdm

            desc = f"{run.args.algo} {run.scenario.short_name} {tag}"
            self.bar = tqdm(total=run.args.max_episodes, unit="ep", dynamic_ncols=True, desc=desc)

    def update(self, run: Run, losses: dict[str, dict[str, float]]) -> None:
        """Episodes, success rates, world-steps per second and the lead role's losses."""
        if self.bar is None:
            return
        lead = run.logs[run.lead]
        self.bar.n = min(lead.episodes, run.args.max_episodes)
        post = {"succ": f"{lead.rate('success'):.2f}"}
        post["wsps"] = f"{run.frames / max(time.monotonic() - run.t0, 1e-9):.0f}"
        if run.single:
            post["icpt"] = f"{run.logs[Role.INTERCEPTOR].rate('success'):.2f}"
        for k, v in losses.get(run.lead.short_name, {}).items():
            if k in ("loss_qvalue", "loss_value", "loss_actor"):
                post[k.replace("loss_", "L")] = f"{v:.3g}"
        self.bar.set_postfix(post, refresh=False)
        self.bar.refresh()

    def close(self) -> None:
        """Close the bar."""
        if self.bar is not None:
            self.bar.close()


def write_config(run: Run, hooks: Sequence[Hook]) -> None:
    """The segment's arguments: ``config.json`` (``config-resume-<k>.json`` for resumed segment k)."""
    args = run.args
    config = {k: (str(v) if isinstance(v, Path) else v) for k, v in vars(args).items()}
    # A --session join ticket carries the session's join secret: the files keep only its session id.
    argv = list(sys.argv)
    if args.session:
        config["session"] = run.env.session_id
        argv = [a.replace(args.session, run.env.session_id) for a in argv]
    config.update(
        session_id=run.env.session_id,
        num_worlds=run.env.num_envs,
        argv=argv,
        torch=torch.__version__,
        experiments=[h.name for h in hooks if h.name],
        # Whether the run had its cores to itself: a figure taken on a crowded
        # machine is a note, not a result.
        loadavg_start=[round(x, 2) for x in os.getloadavg()],
        cpus=os.cpu_count(),
    )
    name = f"config-resume-{run.segment}.json" if run.segment else "config.json"
    (run.out / name).write_text(json.dumps(config, indent=1))


def train(args, hooks: Sequence[Hook] = ()) -> dict:
    """Run one training job with ``hooks``; returns a summary dict (also written to ``summary.json``)."""
    hooks = list(hooks)
    resumed = load_resume(
        args, fixed={k: v for h in hooks for k, v in h.fixed.items()}, experiments=[h.name for h in hooks if h.name]
    )
    defaults = {**CARRIED_OPTIONS, **{k: v for h in hooks for k, v in h.carried.items()}}
    carried = carry_options(args, resumed["latest_config"] if resumed else {}, defaults)
    if carried:
        print(
            "resume keeps the run's " + ", ".join(f"--{k.replace('_', '-')} {v}" for k, v in carried.items()),
            flush=True,
        )
    check_args(args)
    for h in hooks:
        h.check(args)
    scenario, single = Scenario.parse(args.scenario), args.self_play == "single"
    roles = [Role.EVADER, Role.INTERCEPTOR] if single else [Role.parse(args.role)]
    tag = "selfplay" if single else roles[0].short_name
    if resumed and set(resumed["roles"]) != {r.short_name for r in roles}:
        raise SystemExit(
            f"{args.resume} holds checkpoints for {sorted(resumed['roles'])}; this run trains "
            f"{sorted(r.short_name for r in roles)}"
        )
    args.out = args.resume or args.out or Path("runs") / f"{scenario.short_name}-{args.algo}-{tag}-s{args.seed}"
    out = args.out
    if not resumed and list(out.glob("policy_*.pt")) and not args.overwrite:
        raise SystemExit(f"{out} holds a run: --resume {out} continues it, --overwrite starts a new one there")
    out.mkdir(parents=True, exist_ok=True)
    settings = parse_settings(args.settings)
    segment = resumed["segment"] if resumed else 0
    torch.manual_seed(args.seed + segment)
    np.random.seed(args.seed + segment)
    torch.set_num_threads(max(1, args.threads))
    device = resolve_device(args.device)

    with contextlib.ExitStack() as stack:
        for h in hooks:
            stack.callback(h.close)
        # Every Client the envs open reads it; restored when the run ends.
        stack.enter_context(_environment("UAVSIM_TRANSPORT", args.transport))
        address = args.address
        if args.spawn_server:
            address = stack.enter_context(running_server(binary=args.server_bin)).address
        env = make_env(args, address, settings)
        stack.callback(env.close)
        if not resumed:
            clear_outputs(out)  # (only now that the new run has started)
        if args.create_session:
            # The join ticket, not the bare id: the partner needs its secret.
            print(f"session: {env.join_ticket}", flush=True)
        n = env.num_envs
        cfg = AlgoConfig.from_args(args)
        dims = dict(obs_dim=env.spec_info.observation_size, act_dim=env.spec_info.action_size)
        learners = {r: Learner(args.algo, cfg, device=device, **dims) for r in roles}
        run = Run(
            args=args,
            out=out,
            env=env,
            scenario=scenario,
            roles=roles,
            single=single,
            learners=learners,
            policy=GroupPolicy({r.short_name: learners[r].explore for r in roles})
            if single
            else learners[roles[0]].explore,
            rates={r: args.updates_per_frame for r in roles},
            log_worlds=np.ones(n, dtype=bool),
            resumed=resumed,
            segment=segment,
            warm_up=0 if resumed else args.init_random_frames,  # (frames the collector acts at random)
        )
        for h in hooks:
            h.setup(run)
        restored_buffers = restore_learners(run) if resumed else {}
        best = restore_evaluations(run) if resumed else {}
        if args.eval_every_episodes:
            hooks.append(PeriodicEval.for_run(run, address, settings or None, best))
        env.set_seed(args.seed + segment * RESUME_SEED_STRIDE)
        collector = SyncDataCollector(
            env,
            run.policy,
            frames_per_batch=n * args.steps_per_batch,
            total_frames=-1,
            init_random_frames=run.warm_up,
            env_device="cpu",
            policy_device=device,
            storing_device="cpu",
        )
        stack.callback(collector.shutdown)
        t_start = time.monotonic()
        # Wall time and frames count the whole run, across resumed segments.
        run.t0 = t_start - (resumed["wall_time_s"] if resumed else 0.0)
        run.frames = resumed["frames"] if resumed else 0
        for r in roles:
            run.logs[r] = EpisodeLog(
                out / "episodes.csv" if len(roles) == 1 else out / f"episodes_{r.short_name}.csv",
                n,
                algo=args.algo,
                scenario=scenario.short_name,
                role=r,
                seed=args.seed,
                t0=run.t0,
                start_episode=resumed["roles"][r.short_name]["episodes"] if resumed else 0,
                worlds=run.log_worlds,
            )
            stack.callback(run.logs[r].close)
        run_id = resumed["run_id"] if resumed else uuid.uuid4().hex  # (the buffer stamps carry it)
        run.meta = {"scenario": scenario.short_name, "seed": args.seed, "config": asdict(cfg), "segment": segment}
        run.meta["action_repeat"] = args.action_repeat
        run.meta["dimensions"] = args.dimensions
        run.meta["run_id"] = run_id
        write_config(run, hooks)
        for h in hooks:
            h.start(run)

        progress = Progress(run, tag)
        learn_frames = {r: 0 for r in roles}  # frames collected while each role learns (this segment)
        taken = {r: 0 for r in roles}  # and its gradient steps
        losses: dict[str, dict[str, float]] = {}
        all_finite = True
        stop_reason = "max_episodes"
        last_ck = t_start
        batches = iter(collector)
        while True:
            try:
                batch = next(batches)
            except UavsimError as exc:
                # A partner process that ends first closes or leaves the shared
                # session: stop cleanly (and still write the checkpoints).
                if not (args.session or args.create_session):
                    raise
                stop_reason = f"session ended by the partner ({type(exc).__name__})"
                break
            # Batch of a [N]-batched env: [N, T], time last.
            run.frames += batch.numel()
            for r in roles:
                flat = rb.group_transitions(batch, r.short_name) if single else rb.transitions(batch)
                for h in hooks:
                    h.on_transitions(run, r, flat, batch)
                run.logs[r].add_batch(flat, batch, run.frames)
                learners[r].extend(flat)
                learning = run.rates[r] > 0  # (a hook may pause a role: its frames then do not count)
                if learning and run.frames >= args.init_random_frames and len(learners[r].buffer) >= cfg.batch_size:
                    learn_frames[r] += batch.numel()
                    k = updates_due(learn_frames[r], run.rates[r]) - taken[r]
                    if k > 0:
                        taken[r] += k
                        losses[r.short_name] = learners[r].update(k)
                        all_finite &= finite(losses[r.short_name])
            progress.update(run, losses)
            for h in hooks:
                h.after_batch(run)
            episodes = run.logs[run.lead].episodes
            if time.monotonic() - last_ck > args.checkpoint_minutes * 60:
                save_checkpoints(run, hooks, best)
                last_ck = time.monotonic()
                if args.no_progress:
                    print(
                        f"[{(last_ck - run.t0) / 60:.1f} min] frames={run.frames} episodes={episodes} "
                        f"success={run.logs[run.lead].rate('success'):.3f} losses={losses}",
                        flush=True,
                    )
            if episodes >= args.max_episodes:
                break
            if args.max_frames and run.frames >= args.max_frames:
                stop_reason = "max_frames"
                break
            if args.max_wall_minutes and time.monotonic() - t_start >= args.max_wall_minutes * 60:
                stop_reason = "max_wall_minutes"
                break
        progress.close()
        for h in hooks:
            h.finish(run)
        save_checkpoints(run, hooks, best)
        summary = {
            "stop_reason": stop_reason,
            "frames": run.frames,
            "wall_time_s": round(time.monotonic() - run.t0, 1),
            "loadavg_end": [round(x, 2) for x in os.getloadavg()],
            "segment": segment,
            "device": str(device),
            "restored_buffer": restored_buffers,
            "episodes": {r.short_name: run.logs[r].episodes for r in roles},
            "updates": {r.short_name: learners[r].num_updates for r in roles},
            "updates_per_frame": {r.short_name: run.rates[r] for r in roles},
            "success_last200": {r.short_name: run.logs[r].rate("success") for r in roles},
            "losses": losses,
            "losses_finite": bool(all_finite),
            "best_eval": None,
            "out": str(out),
        }
        for h in hooks:
            summary.update(h.summary(run))
        (out / "summary.json").write_text(json.dumps(summary, indent=1))
        return summary
