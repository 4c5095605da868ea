"""gymnasium environments backed by a uavsim server.

Registered on ``import uavsim``:

=========================  ==================  =======================================
id                         scenario            notes
=========================  ==================  =======================================
``uavsim/FlyToPoint-v0``   ``fly_to_point``    the evader alone
``uavsim/Evade-v0``        ``evade``           the evader against a scripted interceptor
``uavsim/Intercept-v0``    ``intercept``       ``role="evader"|"interceptor"``
=========================  ==================  =======================================

Every id takes ``address="host:port"`` (or the ``UAVSIM_ADDRESS`` environment
variable). ``gymnasium.make(id, address=...)`` gives a :class:`UavEnv` (one
world); ``gymnasium.make_vec(id, num_envs=N, vectorization_mode="vector_entry_point",
address=...)`` gives a :class:`UavVectorEnv`, one server session of N worlds.

Observations are the 13 raw SI values of the paper (unless
``observation_scaling="normalized"``), float64 by default (``dtype=`` picks
another float type). Actions are (a1, a2) in [0, 1]; an action outside [0, 1]
or not finite raises :class:`ValueError` unless ``clip_actions=True``, which
clips finite values into [0, 1] before sending. ``info`` carries ``dt_min``
(the Bezier time estimate), ``outcome`` (a :class:`uavsim.Outcome`) and
``episode_steps``.

Intercept across processes: one process creates the session with both roles
flown by agents (``opponent="agent"``) and hands ``env.unwrapped.join_ticket``
(``"<session_id>:<join_secret>"``) to the other, which passes
``session=<ticket>`` and its ``role``. Both then call ``reset`` with the same
seed (or both without one) and step in lockstep (the server's tick barrier
waits for both). The bare session id is no credential: a process without the
ticket cannot join (:class:`uavsim.PermissionDenied`), and the ticket cannot
close the session.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import gymnasium
import numpy as np
from gymnasium.vector import AutoresetMode as GymAutoresetMode
from gymnasium.vector.utils import batch_space

from .client import Agent, StepResult
from .client.shard import open_shards, resolve_address
from .enums import AutoresetMode, Outcome, Role, Scenario
from .render import RENDER_MODES, WorldViews, check_render_mode
from .spaces import boxes, to_unit

__all__ = [
    "UavEnv",
    "UavVectorEnv",
    "FlyToPointEnv",
    "EvadeEnv",
    "InterceptEnv",
    "make_fly_to_point_vec",
    "make_evade_vec",
    "make_intercept_vec",
    "ENV_IDS",
    "register_envs",
    "resolve_address",
]

#: gymnasium id -> scenario (the ``3D`` id in the 3-D world).
ENV_IDS = {
    "uavsim/FlyToPoint-v0": Scenario.FLY_TO_POINT,
    "uavsim/Evade-v0": Scenario.EVADE,
    "uavsim/Intercept-v0": Scenario.INTERCEPT,
    "uavsim/FlyToPoint3D-v0": Scenario.FLY_TO_POINT,
    "uavsim/Evade3D-v0": Scenario.EVADE,
    "uavsim/Intercept3D-v0": Scenario.INTERCEPT,
}

_GYM_AUTORESET = {
    AutoresetMode.NEXT_STEP: GymAutoresetMode.NEXT_STEP,
    AutoresetMode.SAME_STEP: GymAutoresetMode.SAME_STEP,
    AutoresetMode.DISABLED: GymAutoresetMode.DISABLED,
}


class UavEnv(gymnasium.Env):
    """One world of a uavsim session as a :class:`gymnasium.Env`.

    Args:
        address: ``"host:port"`` of the server (default ``$UAVSIM_ADDRESS``).
        scenario: ``"fly_to_point"``, ``"evade"`` or ``"intercept"``.
        role: the role this env plays (``"evader"``; ``"interceptor"`` in intercept).
        session: the join ticket (``"<session_id>:<join_secret>"``, another
            env's ``env.unwrapped.join_ticket``) of an existing session to
            join instead of creating one (the session must have one world
            and hand ``role`` to agents).
        opponent: intercept only, for a session this env creates:
            ``"baseline"`` (default) lets the server's baseline pilot fly the
            other role; ``"agent"`` leaves it to another env/process, which
            joins with ``session=env.unwrapped.join_ticket``.
        seed: the session seed when this env creates it (else random);
            ``reset(seed=...)`` re-seeds as usual.
        settings: simulation overrides by dotted path (see the proto).
        observation_scaling: ``"raw"`` (default) or ``"normalized"``.
        dtype: float dtype of the spaces and observations (default float64,
            since the physics is f64).
        clip_actions: clip finite actions into [0, 1] before sending instead
            of raising :class:`ValueError` (off by default: never silent).
        symmetric_actions: an action space of [-1, 1] (what Stable-Baselines3
            and other squashed-policy libraries expect), mapped linearly onto
            the rotors' [0, 1]; off by default.
        timeout: per-call deadline in seconds.
        partner_wait: in a session with two agent roles, seconds a reset or
            step keeps waiting for a late partner (retrying the server's
            barrier deadline, which advances nothing) before raising
            :class:`uavsim.DeadlineExceeded`.
        label: label of the created session.
        action_repeat: control periods each step holds the actions for (1 to 100; see :meth:`uavsim.Client.create_session`).
        dimensions: 2 (default) or 3, the quadrotor world (27 observations,
            4 actions; the ``...3D-v0`` ids of :mod:`uavsim.envs3d` set it).
        render_mode: ``None`` (default), ``"rgb_array"`` (:meth:`render`
            returns a 480x640x3 uint8 frame: arena, trail, UAV with its
            thrust, D with v_D, the opponent, the Bezier estimate; see
            :mod:`uavsim.render`) or ``"human"`` (a window, where a display
            exists).
        shared_memory: with the server on this host, step through its
            doorbell and take the results through shared memory
            (:meth:`uavsim.Agent.share_results`: the same results, about a
            third of a gRPC step's time). Default True; it falls back to the
            network by itself.

    Attributes:
        session_id: the server session's id (``env.unwrapped.session_id``).
        shares_results: True when steps go through shared memory (and, with
            ``env.unwrapped.agent.uses_doorbell``, the doorbell).
        join_ticket: what a partner env passes as ``session=`` to join this
            session (``env.unwrapped.join_ticket``).
        spec_info: the :class:`uavsim.SessionSpec` of the session.
    """

    metadata = {"render_modes": list(RENDER_MODES), "render_fps": 20}

    def __init__(
        self,
        address: str | None = None,
        scenario: Scenario | str = Scenario.FLY_TO_POINT,
        *,
        role: Role | str = Role.EVADER,
        session: str | None = None,
        opponent: str | None = None,
        seed: int | None = None,
        settings: Mapping[str, Any] | None = None,
        observation_scaling: str | None = None,
        dtype=np.float64,
        clip_actions: bool = False,
        symmetric_actions: bool = False,
        timeout: float = 30.0,
        partner_wait: float = 60.0,
        label: str = "",
        action_repeat: int = 1,
        dimensions: int = 2,
        render_mode: str | None = None,
        shared_memory: bool = True,
    ):
        """Connect, create or join the session and build the spaces."""
        check_render_mode(render_mode)  # before any session is opened
        self.render_mode = render_mode
        self._views: WorldViews | None = None
        address = resolve_address(address)
        if not isinstance(address, str):
            raise ValueError("UavEnv takes one address; use gymnasium.make_vec for several servers")
        self.role = Role.parse(role)
        scen = Scenario.parse(scenario)
        self._shards = open_shards(
            address,
            scen,
            1,
            [self.role],
            session=session,
            opponent=opponent,
            seed=seed,
            settings=settings,
            autoreset=AutoresetMode.DISABLED,
            observation_scaling=observation_scaling,
            clip=clip_actions,
            timeout=timeout,
            partner_wait=partner_wait,
            label=label or f"gymnasium {scen.short_name} {self.role.short_name}",
            action_repeat=action_repeat,
            dimensions=dimensions,
        )
        self._closed = False
        self._agent: Agent = self._shards.agent(self.role)
        spec = self._agent.spec
        if spec.num_worlds != 1:
            self.close()
            raise ValueError(
                f"session {self._agent.session_id} has {spec.num_worlds} worlds; UavEnv needs 1 (use make_vec)"
            )
        self.shares_results = bool(shared_memory and self._agent.share_results())
        self.session_id = self._agent.session_id
        self.join_ticket = self._shards.join_tickets[0]
        self.spec_info = spec
        self.scenario = spec.scenario
        self._dtype = np.dtype(dtype)
        self._symmetric, self._clip = bool(symmetric_actions), bool(clip_actions)
        self.observation_space, self.action_space = boxes(
            self._agent.role_spec, self._dtype, spec.observation_size, spec.action_size, self._symmetric
        )
        if render_mode is not None:
            self._views = WorldViews(render_mode, spec, self.role, 1)
            self.metadata = {**self.metadata, "render_fps": self._views.fps}

    def render(self):
        """The current frame in ``"rgb_array"`` mode (``None`` otherwise; ``"human"``
        mode draws on every reset and step)."""
        if self._views is None or self.render_mode != "rgb_array":
            return None
        return self._views.frames()[0]

    @property
    def agent(self) -> Agent:
        """The underlying :class:`uavsim.Agent`."""
        return self._agent

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Start a new episode; ``seed`` re-seeds the world (episode counter back to 0).

        In a two-agent intercept session both envs must reset with the same seed.
        Returns ``(observation, {"dt_min": float, "outcome": Outcome.RUNNING, "episode_steps": 0})``.
        """
        super().reset(seed=seed)
        obs, dt_min = self._agent.reset(seed=seed)
        info = {"dt_min": float(dt_min[0]), "outcome": Outcome.RUNNING, "episode_steps": 0}
        if self._views is not None:
            self._views.reset(obs, dt_min)
        return obs[0].astype(self._dtype), info

    def step(self, action):
        """Apply ``action`` = (a1, a2) for one control period.

        Returns ``(obs, reward, terminated, truncated, info)`` with ``info``
        holding ``dt_min``, ``outcome`` (:class:`uavsim.Outcome`) and
        ``episode_steps``.
        """
        action = to_unit(action, self._symmetric, self._clip).reshape(1, -1)
        res = self._agent.step(action)
        if self._views is not None:
            self._views.step(res.observations, action, res.dt_min, res.outcome, res.episode_steps)
        info = {
            "dt_min": float(res.dt_min[0]),
            "outcome": Outcome(int(res.outcome[0])),
            "episode_steps": int(res.episode_steps[0]),
        }
        return (
            res.observations[0].astype(self._dtype),
            float(res.rewards[0]),
            bool(res.terminated[0]),
            bool(res.truncated[0]),
            info,
        )

    def close(self):
        """Leave the role, close the session if this env created it, and disconnect (idempotent)."""
        if getattr(self, "_closed", True):
            return
        self._closed = True
        if self._views is not None:
            self._views.close()
        self._shards.close()


class FlyToPointEnv(UavEnv):
    """:class:`UavEnv` of the fly_to_point scenario (``uavsim/FlyToPoint-v0``)."""

    def __init__(self, address: str | None = None, **kwargs):
        """See :class:`UavEnv`."""
        super().__init__(address, Scenario.FLY_TO_POINT, **kwargs)


class EvadeEnv(UavEnv):
    """:class:`UavEnv` of the evade scenario (``uavsim/Evade-v0``)."""

    def __init__(self, address: str | None = None, **kwargs):
        """See :class:`UavEnv`."""
        super().__init__(address, Scenario.EVADE, **kwargs)


class InterceptEnv(UavEnv):
    """:class:`UavEnv` of the intercept scenario (``uavsim/Intercept-v0``); takes ``role``,
    ``session`` and ``opponent``."""

    def __init__(self, address: str | None = None, **kwargs):
        """See :class:`UavEnv`."""
        super().__init__(address, Scenario.INTERCEPT, **kwargs)


class UavVectorEnv(gymnasium.vector.VectorEnv):
    """N worlds of one server session as a :class:`gymnasium.vector.VectorEnv`.

    Args:
        num_envs: number of worlds N.
        address: ``"host:port"``, or a list of addresses to spread the worlds
            over several servers (replicas), one session per server, as evenly
            as possible; together they replay exactly what one server would.
        scenario, role, opponent, settings, observation_scaling, dtype,
        clip_actions, symmetric_actions, timeout, partner_wait, label, action_repeat: as
        for :class:`UavEnv`.
        session: the join ticket of an existing session to join (single
            address only).
        seed: session seed (else random).
        autoreset_mode: ``"next_step"`` (default, gymnasium's default),
            ``"same_step"`` or ``"disabled"``; declared as
            ``metadata["autoreset_mode"]`` (a :class:`gymnasium.vector.AutoresetMode`).
        render_mode: as for :class:`UavEnv`; :meth:`render` returns a tuple
            with one frame per drawn world (gymnasium's convention for vector
            envs), and ``"human"`` shows the first world.
        render_worlds: how many worlds (the first ones) are drawn; ``None``:
            all. Each drawn world costs its observations' bookkeeping on
            every step and about 2.5 ms per frame.
        shared_memory: with one server on this host, take the step results
            through shared memory instead of gRPC (:meth:`uavsim.Agent.share_results`;
            same results, less CPU on both sides), and step through the
            server's Unix-socket doorbell instead of a gRPC call. Default True;
            it falls back to the network by itself (another host, several
            addresses). ``shares_results`` tells which.

    ``reset(seed=s)`` re-seeds every world from ``s`` (world i's episodes derive
    from ``(s, i, k)``; a list of seeds is not supported). ``reset(options={"reset_mask": m})``
    resets only the worlds where ``m`` is true (for ``autoreset_mode="disabled"``).

    ``infos`` holds ``dt_min``, ``outcome`` and ``episode_steps`` arrays (with
    the ``_key`` masks of gymnasium's convention); in SAME_STEP mode also
    ``final_obs`` (object array, ``None`` where no episode ended) and
    ``final_info``.

    ``session_id``/``session_ids`` name the session(s); ``join_ticket``
    (``join_tickets``, one per shard) is what a partner process passes as
    ``session=`` to join the other role.
    """

    def __init__(
        self,
        num_envs: int = 1,
        address: str | Sequence[str] | None = None,
        scenario: Scenario | str = Scenario.FLY_TO_POINT,
        *,
        role: Role | str = Role.EVADER,
        session: str | None = None,
        opponent: str | None = None,
        seed: int | None = None,
        settings: Mapping[str, Any] | None = None,
        observation_scaling: str | None = None,
        autoreset_mode: str | AutoresetMode | GymAutoresetMode = AutoresetMode.NEXT_STEP,
        dtype=np.float64,
        clip_actions: bool = False,
        symmetric_actions: bool = False,
        timeout: float = 30.0,
        partner_wait: float = 60.0,
        label: str = "",
        action_repeat: int = 1,
        dimensions: int = 2,
        render_mode: str | None = None,
        render_worlds: int | None = None,
        shared_memory: bool = True,
    ):
        """Connect, create (or join) the session(s) and build the spaces."""
        check_render_mode(render_mode)  # before any session is opened
        self.render_mode = render_mode
        self._views: WorldViews | None = None
        if isinstance(autoreset_mode, GymAutoresetMode):
            autoreset_mode = {v: k for k, v in _GYM_AUTORESET.items()}[autoreset_mode]
        mode = AutoresetMode.parse(autoreset_mode)
        if mode == AutoresetMode.UNSPECIFIED:
            mode = AutoresetMode.NEXT_STEP
        num_envs = int(num_envs)
        self.role = Role.parse(role)
        scen = Scenario.parse(scenario)
        self._shards = open_shards(
            resolve_address(address),
            scen,
            num_envs,
            [self.role],
            session=session,
            opponent=opponent,
            seed=seed,
            settings=settings,
            autoreset=mode,
            observation_scaling=observation_scaling,
            clip=clip_actions,
            timeout=timeout,
            partner_wait=partner_wait,
            label=label or f"gymnasium vector {scen.short_name} {self.role.short_name}",
            action_repeat=action_repeat,
            dimensions=dimensions,
        )
        self._closed = False
        self._agent = self._shards.agent(self.role)
        # One session's unary steps only (shards step through futures).
        share = shared_memory and isinstance(self._agent, Agent)
        #: True when step results come through shared memory.
        self.shares_results = bool(share and self._agent.share_results())
        spec = self._agent.spec
        if session is not None and spec.num_worlds != num_envs:
            self.close_extras()
            raise ValueError(
                f"session {self._shards.session_ids[0]} has {spec.num_worlds} worlds, not num_envs={num_envs}"
            )
        self.spec_info = spec
        self.scenario = spec.scenario
        self.session_ids = self._shards.session_ids
        self.session_id = self.session_ids[0]
        self.join_tickets = self._shards.join_tickets
        self.join_ticket = self.join_tickets[0]
        self.autoreset = spec.autoreset
        self.num_envs = spec.num_worlds
        self._dtype = np.dtype(dtype)
        self._symmetric, self._clip = bool(symmetric_actions), bool(clip_actions)
        self.single_observation_space, self.single_action_space = boxes(
            self._agent.role_spec, self._dtype, spec.observation_size, spec.action_size, self._symmetric
        )
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.metadata = {"autoreset_mode": _GYM_AUTORESET[spec.autoreset], "render_modes": list(RENDER_MODES)}
        if render_mode is not None:
            drawn = self.num_envs if render_worlds is None else max(1, min(int(render_worlds), self.num_envs))
            self._views = WorldViews(render_mode, spec, self.role, drawn)
            self.metadata["render_fps"] = self._views.fps

    def render(self):
        """One frame per drawn world in ``"rgb_array"`` mode (``None`` otherwise)."""
        if self._views is None or self.render_mode != "rgb_array":
            return None
        return tuple(self._views.frames())

    @property
    def agent(self):
        """The underlying :class:`uavsim.Agent` (or :class:`uavsim.client.ShardedAgent`)."""
        return self._agent

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Reset every world (or ``options["reset_mask"]``); ``seed`` re-seeds them.

        Returns ``(observations [N, 13], infos)`` with ``dt_min`` in ``infos``.
        """
        if seed is not None and not isinstance(seed, (int, np.integer)):
            raise ValueError("UavVectorEnv.reset takes one int seed (world i derives its episodes from (seed, i, k))")
        super().reset(seed=None if seed is None else int(seed))
        mask = None
        if options and options.get("reset_mask") is not None:
            mask = np.asarray(options["reset_mask"], dtype=bool)
            if mask.shape != (self.num_envs,):
                raise ValueError(f"options['reset_mask'] must have shape ({self.num_envs},), got {mask.shape}")
        obs, dt_min = self._agent.reset(mask=mask, seed=seed)
        if self._views is not None:
            self._views.reset(obs, dt_min, mask)
        n = self.num_envs
        infos = {
            "dt_min": dt_min,
            "_dt_min": np.ones(n, dtype=bool),
        }
        return obs.astype(self._dtype), infos

    def step(self, actions):
        """Step every world; returns ``(obs, rewards, terminated, truncated, infos)`` arrays."""
        actions = to_unit(actions, self._symmetric, self._clip)
        res: StepResult = self._agent.step(actions)
        if self._views is not None:
            self._views.step(res.observations, actions, res.dt_min, res.outcome, res.episode_steps)
        n = self.num_envs
        every = np.ones(n, dtype=bool)
        infos: dict[str, Any] = {
            "dt_min": res.dt_min,
            "_dt_min": every,
            "outcome": res.outcome,
            "_outcome": every.copy(),
            "episode_steps": res.episode_steps,
            "_episode_steps": every.copy(),
        }
        if self.autoreset == AutoresetMode.SAME_STEP and res.final_observations is not None:
            done = res.done
            if done.any():
                final_obs = np.full(n, None, dtype=object)
                for i in np.flatnonzero(done):
                    final_obs[i] = res.final_observations[i].astype(self._dtype)
                infos["final_obs"] = final_obs
                infos["_final_obs"] = done.copy()
                infos["final_info"] = {
                    "dt_min": res.final_dt_min if res.final_dt_min is not None else np.zeros(n),
                    "_dt_min": done.copy(),
                    "outcome": res.outcome.copy(),
                    "_outcome": done.copy(),
                }
                infos["_final_info"] = done.copy()
        return (
            res.observations.astype(self._dtype),
            res.rewards,
            res.terminated,
            res.truncated,
            infos,
        )

    def close_extras(self, **kwargs):
        """Leave the roles, close the sessions this env created, disconnect (idempotent)."""
        if getattr(self, "_closed", True):
            return
        self._closed = True
        if self._views is not None:
            self._views.close()
        self._shards.close()


def _vec_factory(scenario: Scenario):
    def make_vec(num_envs: int = 1, address=None, **kwargs) -> UavVectorEnv:
        return UavVectorEnv(num_envs=num_envs, address=address, scenario=scenario, **kwargs)

    make_vec.__name__ = f"make_{scenario.short_name}_vec"
    make_vec.__doc__ = f"Vector entry point of the {scenario.short_name} scenario (see :class:`UavVectorEnv`)."
    return make_vec


make_fly_to_point_vec = _vec_factory(Scenario.FLY_TO_POINT)
make_evade_vec = _vec_factory(Scenario.EVADE)
make_intercept_vec = _vec_factory(Scenario.INTERCEPT)


def register_envs() -> None:
    """Register the gymnasium ids: the three scenarios in 2-D and in 3-D (idempotent; done on ``import uavsim``)."""
    entries = {
        "uavsim/FlyToPoint-v0": ("uavsim.envs:FlyToPointEnv", "uavsim.envs:make_fly_to_point_vec"),
        "uavsim/Evade-v0": ("uavsim.envs:EvadeEnv", "uavsim.envs:make_evade_vec"),
        "uavsim/Intercept-v0": ("uavsim.envs:InterceptEnv", "uavsim.envs:make_intercept_vec"),
        "uavsim/FlyToPoint3D-v0": ("uavsim.envs3d:FlyToPoint3DEnv", "uavsim.envs3d:make_fly_to_point_3d_vec"),
        "uavsim/Evade3D-v0": ("uavsim.envs3d:Evade3DEnv", "uavsim.envs3d:make_evade_3d_vec"),
        "uavsim/Intercept3D-v0": ("uavsim.envs3d:Intercept3DEnv", "uavsim.envs3d:make_intercept_3d_vec"),
    }
    for env_id, (entry, vec_entry) in entries.items():
        if env_id in gymnasium.registry:
            continue
        gymnasium.register(
            id=env_id,
            entry_point=entry,
            vector_entry_point=vec_entry,
            nondeterministic=False,
            disable_env_checker=False,
        )
