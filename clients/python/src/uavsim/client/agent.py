"""An agent: one role of a session, and its three ways of calling the
server: unary :meth:`Agent.step`/:meth:`Agent.reset`, futures
(:class:`StepFuture`) and the pipelined :class:`StepStream`.

Invalid actions are caught before sending and raise :class:`ValueError`.
"""

from __future__ import annotations

import collections
import time

import grpc
import numpy as np

from .. import _codec
from .._proto.uavsim.v1 import uavsim_pb2 as pb
from ..enums import Role
from ..errors import DeadlineExceeded, UavsimError, error_for_code, status_code_from_int
from .shared import Doorbell, SharedRegion
from .stream import END, open_pipe
from .transport import Connection
from .types import ResetResult, RoleSpec, SessionSpec, StepResult, WorldStates

__all__ = ["Agent", "StepFuture", "StepStream"]


class StepFuture:
    """A step or reset in flight; :meth:`result` returns the decoded result.

    Obtained from :meth:`Agent.step_async` / :meth:`Agent.reset_async`, it lets
    one thread have the requests of several agents in flight at once (the
    two-agent tick barrier needs both).
    """

    def __init__(self, future, decode, convert):
        """Wrap a gRPC future with a decoder and an error converter."""
        self._future = future
        self._decode = decode
        self._convert = convert

    def result(self, timeout: float | None = None):
        """Block until done; return the :class:`StepResult`/:class:`ResetResult`
        or raise the :class:`UavsimError`."""
        try:
            msg = self._future.result(timeout=timeout)
        except grpc.FutureTimeoutError:
            raise DeadlineExceeded(
                grpc.StatusCode.DEADLINE_EXCEEDED, f"no response within {timeout} s", "StepFuture.result"
            ) from None
        except grpc.RpcError as err:
            raise self._convert(err) from None
        return self._decode(msg)

    def done(self) -> bool:
        """True when the response (or error) has arrived."""
        return self._future.done()

    def cancel(self) -> bool:
        """Cancel the call."""
        return self._future.cancel()


class Agent:
    """One role of a session, as returned by :meth:`uavsim.Client.join`.

    Attributes:
        client, session_id, agent_id, role, spec: as named.
        clip: when True, finite actions outside [0, 1] are clipped before
            sending (instead of raising :class:`ValueError`). Clipping is
            never done silently by default.
        partner_wait: seconds :meth:`reset` and :meth:`step` keep retrying
            when the server's two-agent barrier deadline expires (the partner
            is late; nothing advanced, so a retry is safe). 0 (default)
            raises :class:`uavsim.DeadlineExceeded` at once.
    """

    def __init__(
        self, client: Connection, session_id: str, agent_id: str, role: Role, spec: SessionSpec, *, clip: bool = False
    ):
        """Wrap a joined agent handle."""
        self.partner_wait = 0.0
        self.client = client
        self.session_id = session_id
        self.agent_id = agent_id
        self.role = role
        self.spec = spec
        self.clip = clip
        self.last_tick = 0
        self._left = False
        self._shared: SharedRegion | None = None
        self._doorbell: Doorbell | None = None

    @property
    def num_worlds(self) -> int:
        """Number of worlds N."""
        return self.spec.num_worlds

    @property
    def role_spec(self) -> RoleSpec:
        """This agent's :class:`RoleSpec` (observation and action bounds)."""
        return self.spec.role(self.role)

    # -- requests ----------------------------------------------------------

    def _reset_request(self, mask, seed) -> pb.ResetRequest:
        req = pb.ResetRequest(
            session_id=self.session_id,
            agent_id=self.agent_id,
            mask=_codec.encode_mask(mask, self.num_worlds),
        )
        if seed is not None:
            req.seed = int(seed)
        return req

    def _actions_bytes(self, actions, clip: bool | None = None, validate: bool = True) -> bytes:
        clip = self.clip if clip is None else clip
        if validate:
            a = _codec.validate_actions(actions, self.num_worlds, self.spec.action_size, clip=clip)
        else:
            a = np.ascontiguousarray(actions, dtype="<f8")
        return a.tobytes()

    def _step_request(self, actions, clip: bool | None = None, validate: bool = True) -> pb.StepRequest:
        data = self._actions_bytes(actions, clip, validate)
        return pb.StepRequest(session_id=self.session_id, agent_id=self.agent_id, actions=data)

    def _decode_reset(self, msg) -> ResetResult:
        res = ResetResult.from_proto(msg, self.num_worlds, self.spec.observation_size)
        self.last_tick = res.tick
        return res

    def _decode_step(self, msg) -> StepResult:
        if msg.shared_results:
            return self._shared_step(msg.tick)
        res = StepResult.from_proto(msg, self.num_worlds, self.spec.observation_size)
        self.last_tick = res.tick
        return res

    def _shared_step(self, tick: int) -> StepResult:
        """The results of the step that completed ``tick``, from the region."""
        if self._shared is None:
            raise RuntimeError("the server wrote this step's results to shared memory this agent has not mapped")
        # One copy out of the region, no bytes in between.
        res = self._shared.step_result(tick, self.num_worlds, self.spec.observation_size)
        self.last_tick = tick
        return res

    # -- unary ---------------------------------------------------------------

    def reset(self, mask=None, seed: int | None = None, timeout: float | None = None) -> ResetResult:
        """Reset all worlds, or those where ``mask`` (N booleans) is true.

        Args:
            mask: ``None`` for every world, else a boolean array of length N.
            seed: a new seed for the reset worlds (their episode counters
                restart at 0); without it each reset world moves on to its
                next episode. In a two-agent session both agents must send
                the same mask and seed.
            timeout: deadline in seconds (default: :meth:`uavsim.Client.barrier_timeout`).

        Returns:
            ``(observations [N, 13], dt_min [N])`` as a :class:`ResetResult`.
        """
        t = self.client.barrier_timeout() if timeout is None else timeout
        req = self._reset_request(mask, seed)
        return self._decode_reset(self._retrying(lambda: self.client._call("Reset", req, t)))

    def step(
        self, actions, timeout: float | None = None, *, clip: bool | None = None, validate: bool = True
    ) -> StepResult:
        """Step all N worlds with ``actions`` (float [N, 2], each in [0, 1]).

        Args:
            actions: array-like of shape (N, 2) (or (2,) for one world).
            timeout: deadline in seconds (default: :meth:`uavsim.Client.barrier_timeout`).
            clip: override :attr:`clip` for this call.
            validate: check the actions on the client (default); ``False``
                sends them as they are (the server still rejects bad ones).

        Raises:
            ValueError: actions of the wrong shape, not finite, or outside
                [0, 1] (unless clipping).
        """
        t = self.client.barrier_timeout() if timeout is None else timeout
        bell = self._doorbell
        if bell is not None and not bell.closed:
            data = self._actions_bytes(actions, clip, validate)
            tick = self._retrying(lambda: bell.step(data, t))
            return self._shared_step(tick)
        req = self._step_request(actions, clip, validate)
        req.shared_results = self._shared is not None
        return self._decode_step(self._retrying(lambda: self.client._call("Step", req, t)))

    def share_results(self, timeout: float | None = None, *, doorbell: bool = True) -> bool:
        """Take unary :meth:`step` results through shared memory when the
        server runs on this host (``ShareStepResults``): the same results,
        without moving the arrays through gRPC (worth it from about a hundred
        worlds). With ``doorbell`` (default) and a server that has one, the
        steps themselves go through its Unix-socket doorbell instead of a gRPC
        call (:attr:`uses_doorbell`), with the same checks and errors. Resets,
        futures and streams stay on the network.

        Returns:
            True when the region is mapped; False when the server is not
            reachable that way (another host, container or OS, an older
            server, its cap of regions or this tenant's reached): steps then
            go over the network as before (an agent that already shares
            keeps its region).
        """
        req = pb.ShareStepResultsRequest(session_id=self.session_id, agent_id=self.agent_id)
        try:
            reply = self.client._call("ShareStepResults", req, timeout)
        except UavsimError as exc:
            # An older server or another OS, a failed memfd, the server's or
            # the tenant's cap on regions.
            if exc.code in (
                grpc.StatusCode.UNIMPLEMENTED,
                grpc.StatusCode.INTERNAL,
                grpc.StatusCode.RESOURCE_EXHAUSTED,
            ):
                return False
            raise
        try:
            region = SharedRegion(reply.path, int(reply.size), int(reply.token))
        except OSError:
            return False
        self._close_shared()
        self._shared = region
        if doorbell and reply.doorbell:
            try:
                self._doorbell = Doorbell(
                    reply.doorbell, int(reply.token), self.session_id, self.agent_id, timeout or 10.0
                )
            except (OSError, UavsimError):
                self._doorbell = None  # another network namespace: steps stay on gRPC
        return True

    @property
    def uses_doorbell(self) -> bool:
        """True while unary steps go through the server's step doorbell."""
        return self._doorbell is not None and not self._doorbell.closed

    def _close_shared(self) -> None:
        for res in (self._doorbell, self._shared):
            if res is not None:
                res.close()
        self._doorbell = self._shared = None

    @property
    def shares_results(self) -> bool:
        """True while unary steps take their results through shared memory."""
        return self._shared is not None

    def world_states(self, timeout: float | None = None) -> WorldStates:
        """Where each world's bodies are, in world coordinates (positions,
        velocities, the evader's attitude, D), after the last tick; changes
        nothing. See :class:`uavsim.WorldStates`."""
        req = pb.GetWorldStatesRequest(session_id=self.session_id, agent_id=self.agent_id)
        return WorldStates.from_proto(self.client._call("GetWorldStates", req, timeout), self.num_worlds)

    def _retrying(self, call):
        """Run ``call``, retrying server barrier deadlines for :attr:`partner_wait` seconds."""
        end = time.monotonic() + self.partner_wait
        while True:
            try:
                return call()
            except DeadlineExceeded as exc:
                if not exc.barrier or time.monotonic() >= end:
                    raise

    # -- futures ---------------------------------------------------------------

    def _future(self, name, req, decode, timeout=None) -> StepFuture:
        fut = self.client._future(name, req, timeout)
        return StepFuture(fut, decode, lambda err: self.client._convert(err, name))

    def reset_async(self, mask=None, seed: int | None = None, timeout: float | None = None) -> StepFuture:
        """Like :meth:`reset` but returns at once with a :class:`StepFuture`."""
        return self._future("Reset", self._reset_request(mask, seed), self._decode_reset, timeout)

    def step_async(self, actions, timeout: float | None = None, *, clip: bool | None = None) -> StepFuture:
        """Like :meth:`step` but returns at once with a :class:`StepFuture`
        (actions are validated before anything is sent)."""
        return self._future("Step", self._step_request(actions, clip), self._decode_step, timeout)

    # -- stream ----------------------------------------------------------------

    def stream(self, timeout: float | None = None) -> StepStream:
        """Open a pipelined :class:`StepStream` (the ``StepStream`` RPC) for this agent."""
        return StepStream(self, timeout=timeout)

    # -- lifetime ----------------------------------------------------------------

    def leave(self) -> None:
        """Give the role back (idempotent; a session already gone is fine)."""
        if self._left:
            return
        self._left = True
        self._close_shared()
        try:
            self.client.leave(self.session_id, self.agent_id)
        except UavsimError as exc:
            if exc.code not in (grpc.StatusCode.NOT_FOUND, grpc.StatusCode.UNAVAILABLE):
                raise

    def __repr__(self) -> str:
        """Role, session and size."""
        return f"Agent({self.role.short_name}, session={self.session_id!r}, num_worlds={self.num_worlds})"


class StepStream:
    """Pipelined stepping over one ``StepStream`` bidirectional stream.

    Requests are queued with :meth:`send_step` / :meth:`send_reset` (which
    return at once) and their responses are read, in order, with
    :meth:`recv`. Several requests may be in flight, which hides the network
    round trip, e.g.::

        with agent.stream() as s:
            s.send_reset(seed=0)
            s.recv()
            s.send_step(a0)
            for a in more_actions:
                s.send_step(a)        # queued while the previous is stepping
                res = s.recv()        # response of the previous request

    A request the server rejects gives an error response; :meth:`recv` raises
    it as a :class:`UavsimError` and the stream stays usable.
    Note that actions sent ahead cannot depend on observations not yet
    received; :meth:`step` (send then receive) is the non-pipelined form.
    """

    def __init__(self, agent: Agent, timeout: float | None = None):
        """Open the stream for ``agent``; ``timeout`` bounds each :meth:`recv`."""
        self.agent = agent
        self.timeout = timeout
        self._pending: collections.deque[int] = collections.deque()
        self._next_id = 1
        self._closed = False
        self._broken: UavsimError | None = None
        self._pipe = open_pipe(agent.client)

    @property
    def in_flight(self) -> int:
        """Requests sent whose responses were not received yet."""
        return len(self._pending)

    def _send(self, **fields) -> int:
        if self._closed:
            raise ValueError("this StepStream is closed")
        if self._broken is not None:
            raise self._broken
        rid = self._next_id
        self._next_id += 1
        # A failed send (the stream has ended) does not mark it broken, so
        # that recv still gives the replies that arrived and then the
        # stream's own final status.
        self._pipe.send(pb.StreamRequest(request_id=rid, **fields))
        self._pending.append(rid)
        return rid

    def send_step(self, actions, *, clip: bool | None = None) -> int:
        """Queue a step of all worlds; returns its request id. Actions are validated first."""
        return self._send(step=self.agent._step_request(actions, clip))

    def send_reset(self, mask=None, seed: int | None = None) -> int:
        """Queue a reset (see :meth:`Agent.reset`); returns its request id."""
        return self._send(reset=self.agent._reset_request(mask, seed))

    def recv(self, timeout: float | None = None) -> StepResult | ResetResult:
        """Receive the oldest outstanding response.

        Returns:
            a :class:`StepResult` or :class:`ResetResult`.

        Raises:
            UavsimError: the server rejected that request (stream stays open),
                or the stream broke (then every later call raises too).
            DeadlineExceeded: nothing arrived within ``timeout`` seconds.
            RuntimeError: nothing is in flight.
        """
        if not self._pending:
            raise RuntimeError("StepStream.recv: no request in flight")
        if self._broken is not None:
            raise self._broken
        t = self.timeout if timeout is None else timeout
        if t is None:
            t = self.agent.client.barrier_timeout()
        try:
            resp = self._pipe.get(t)
        except TimeoutError:
            raise DeadlineExceeded(
                grpc.StatusCode.DEADLINE_EXCEEDED, f"no stream response within {t} s", "StepStream"
            ) from None
        if resp is END or isinstance(resp, UavsimError):
            if resp is END:
                resp = error_for_code(grpc.StatusCode.ABORTED, "the server closed the step stream", "StepStream")
            self._broken = resp
            raise resp
        rid = self._pending.popleft()
        if resp.request_id != rid:
            err = error_for_code(
                grpc.StatusCode.INTERNAL,
                f"stream response for request {resp.request_id} while {rid} was expected",
                "StepStream",
            )
            self._broken = err
            raise err
        which = resp.WhichOneof("kind")
        if which == "error":
            raise error_for_code(
                status_code_from_int(resp.error.code), resp.error.message, "StepStream", resp.error.reason
            )
        if which == "step":
            return self.agent._decode_step(resp.step)
        if which == "reset":
            return self.agent._decode_reset(resp.reset)
        raise error_for_code(grpc.StatusCode.INTERNAL, f"empty stream response to request {rid}", "StepStream")

    def step(self, actions, *, clip: bool | None = None) -> StepResult:
        """Send a step and wait for its response (all earlier responses must be received)."""
        if self._pending:
            raise RuntimeError("StepStream.step: receive the outstanding responses first")
        self.send_step(actions, clip=clip)
        return self.recv()

    def reset(self, mask=None, seed: int | None = None) -> ResetResult:
        """Send a reset and wait for its response (nothing may be in flight)."""
        if self._pending:
            raise RuntimeError("StepStream.reset: receive the outstanding responses first")
        self.send_reset(mask, seed)
        return self.recv()

    def close(self) -> None:
        """Half-close the stream and stop the reader (idempotent)."""
        if self._closed:
            return
        self._closed = True
        self._pipe.close()

    def __enter__(self) -> StepStream:
        """Return self."""
        return self

    def __exit__(self, *exc) -> None:
        """Close the stream."""
        self.close()
