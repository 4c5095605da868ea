"""Stepping a server on this host without moving arrays through gRPC.

A 1,024-world step reply is about 130 kB; over gRPC both sides spend more CPU
moving it than the server spends stepping. :meth:`uavsim.Agent.share_results`
asks the server for a sealed memory region (``ShareStepResults``), opens it
read-only through ``/proc/<server pid>/fd/<fd>`` and checks its token; unary
steps then carry only the tick and the arrays are read from the region. A
server on another host, in another PID namespace or without Linux memfd
cannot be opened or fails the token check, and the agent stays on the network.

With the region comes the server's step doorbell (:class:`Doorbell`), a Unix
socket: each step's actions go there as one frame and the answer is the tick,
so a step costs no HTTP/2 round trip either (a 1-world step about a fifth).
"""

from __future__ import annotations

import math
import mmap
import os
import socket
import struct

import grpc
import numpy as np

from ..errors import UavsimError, error_for_code, status_code_from_int
from .types import StepResult

__all__ = ["Doorbell", "SharedRegion"]

#: The StepResponse arrays, in the region's header order.
FIELDS = (
    "observations",
    "rewards",
    "terminated",
    "truncated",
    "dt_min",
    "outcome",
    "final_observations",
    "final_dt_min",
    "reset",
    "episode_steps",
)
_HEADER = struct.Struct(f"<QQ{2 * len(FIELDS)}Q")
_F8, _U1, _U4 = np.dtype("<f8"), np.dtype("u1"), np.dtype("<u4")
#: Each array's dtype, shape (in worlds n and observation width k), and
#: whether it may be empty (final_* outside SAME_STEP; reset and
#: episode_steps from an older server).
_ARRAYS = {
    "observations": (_F8, ("n", "k"), False),
    "rewards": (_F8, ("n",), False),
    "terminated": (_U1, ("n",), False),
    "truncated": (_U1, ("n",), False),
    "dt_min": (_F8, ("n",), False),
    "outcome": (_U1, ("n",), False),
    "final_observations": (_F8, ("n", "k"), True),
    "final_dt_min": (_F8, ("n",), True),
    "reset": (_U1, ("n",), True),
    "episode_steps": (_U4, ("n",), True),
}


class SharedRegion:
    """The server's region of one agent's step results, mapped read-only.

    Raises:
        OSError: the region cannot be opened from here (another host or
            PID namespace, no permission) or is not the server's (token).
    """

    def __init__(self, path: str, size: int, token: int):
        """Open and map the region at ``path`` of ``size`` bytes and check ``token``."""
        fd = os.open(path, os.O_RDONLY)
        try:
            if os.fstat(fd).st_size != size:
                raise OSError(f"{path} is not a {size}-byte step-results region")
            self._map = mmap.mmap(fd, size, flags=mmap.MAP_SHARED, prot=mmap.PROT_READ)
        finally:
            os.close(fd)
        if struct.unpack_from("<Q", self._map, 0)[0] != token:
            self.close()
            raise OSError(f"{path} is not this server's region (token mismatch)")
        self.size = size
        self._layout: tuple | None = None
        self._views: tuple | None = None

    def step_result(self, tick: int, num_worlds: int, obs_size: int) -> StepResult:
        """The :class:`StepResult` of the step that completed ``tick``, copied
        out of the region (the arrays own their memory: the next step
        rewrites the region). The region's layout is parsed once and kept as
        numpy views while it stays the same, so a step costs one copy per
        array and no per-step slicing.

        Raises:
            RuntimeError: the region holds another step's results, or an
                array that does not fit the session's shape.
        """
        head = _HEADER.unpack_from(self._map, 0)
        if head[1] != tick:
            raise RuntimeError(f"shared region holds tick {head[1]}, expected {tick}")
        if head[2:] != self._layout:
            self._views = None  # dropped before new views are made of the same map
            self._views = self._make_views(head[2:], num_worlds, obs_size)
            self._layout = head[2:]
        obs, rew, term, trunc, dt, outcome, final_obs, final_dt, reset, steps = self._views
        return StepResult(
            observations=obs.copy(),
            rewards=rew.copy(),
            terminated=term != 0,
            truncated=trunc != 0,
            dt_min=dt.copy(),
            outcome=outcome.copy(),
            final_observations=None if final_obs is None else final_obs.copy(),
            final_dt_min=None if final_dt is None else final_dt.copy(),
            reset=np.zeros(num_worlds, dtype=bool) if reset is None else reset != 0,
            tick=tick,
            episode_steps=np.zeros(num_worlds, dtype=np.uint32) if steps is None else steps.copy(),
        )

    def _make_views(self, layout: tuple, n: int, k: int) -> tuple:
        """One numpy view of the map per array (``None`` for an empty optional one)."""
        views = []
        for i, name in enumerate(FIELDS):
            off, length = layout[2 * i], layout[2 * i + 1]
            dtype, shape, optional = _ARRAYS[name]
            shape = tuple(n if d == "n" else k for d in shape)
            if off + length > self.size:
                raise RuntimeError(f"shared region: {name} runs past its end")
            if optional and length == 0:
                views.append(None)
                continue
            if length != math.prod(shape) * dtype.itemsize:
                raise RuntimeError(f"shared region: {name} holds {length} bytes, not {shape} of {dtype}")
            views.append(np.frombuffer(self._map, dtype=dtype, count=math.prod(shape), offset=off).reshape(shape))
        return tuple(views)

    def close(self) -> None:
        """Unmap (idempotent)."""
        self._views, self._layout = None, None  # the views must go before the map
        m, self._map = getattr(self, "_map", None), None
        if m is not None:
            m.close()


_STEP_HEAD = struct.Struct("<BII")
_TICK = struct.Struct("<Q")
#: Extra seconds the socket waits beyond a step's own deadline (the server's answer).
_GRACE_S = 5.0


class Doorbell:
    """A Unix socket to the server's step doorbell, bound to one agent.

    The frames are those of ``ShareStepResultsResponse.doorbell`` in the
    proto. Steps are checked and run as Step RPCs with ``shared_results``;
    the server's refusals are raised as the same :class:`uavsim.UavsimError`
    subclasses. A step that times out or loses the socket closes it
    (:attr:`closed`), since its answer may still be on the way. A process
    forked after it opened gets RuntimeError (the socket is the parent's).

    Raises:
        OSError: the socket cannot be reached from here.
        UavsimError: the server refused the hello (a wrong token, the agent gone).
    """

    def __init__(self, address: str, token: int, session_id: str, agent_id: str, timeout: float = 10.0):
        """Connect to ``address`` (``@name``: an abstract socket) and say hello as the agent."""
        where = "\0" + address[1:] if address.startswith("@") else address
        sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        self._sock: socket.socket | None = sock
        self._timeout: float | None = -1.0  # none set yet
        self._head = bytearray(9)
        self._pid = os.getpid()
        try:
            sock.settimeout(timeout)
            sock.connect(where)
            ids = b"".join(struct.pack("<H", len(i)) + i for i in (session_id.encode(), agent_id.encode()))
            sock.sendall(b"UAVSIMD1" + struct.pack("<Q", token) + ids)
            self._answer("ShareStepResults")
        except BaseException:
            self.close()
            raise

    @property
    def closed(self) -> bool:
        """True once the socket is closed (by :meth:`close` or a failed step)."""
        return self._sock is None

    def step(self, actions: bytes, timeout: float | None) -> int:
        """Step with ``actions`` (the StepRequest's bytes); returns the tick
        whose results are in the region.

        Raises:
            UavsimError: the server's refusal (nothing stepped), or
                DeadlineExceeded / Unavailable when the socket timed out or
                closed (the socket is closed then).
        """
        sock = self._sock
        if sock is None:
            raise error_for_code(grpc.StatusCode.UNAVAILABLE, "the step doorbell is closed", "Step")
        if os.getpid() != self._pid:
            # The socket is the parent's: a frame from here would land in its steps.
            raise RuntimeError("this agent's step doorbell was opened before os.fork(): open a client in the child")
        ms = 0 if timeout is None else max(1, min(int(timeout * 1000), 0xFFFFFFFF))
        try:
            if timeout != self._timeout:  # a syscall-free step when it stays the same
                sock.settimeout(None if timeout is None else timeout + _GRACE_S)
                self._timeout = timeout
            sock.sendall(_STEP_HEAD.pack(1, ms, len(actions)) + actions)
            return self._answer("Step")
        except TimeoutError as exc:
            self.close()
            raise error_for_code(grpc.StatusCode.DEADLINE_EXCEEDED, "no answer from the step doorbell", "Step") from exc
        except OSError as exc:
            self.close()
            raise error_for_code(grpc.StatusCode.UNAVAILABLE, f"the step doorbell closed: {exc}", "Step") from exc

    def _answer(self, rpc: str) -> int:
        head = self._head
        got = self._sock.recv_into(head) if self._sock is not None else 0
        if got < 9:  # rarely: the answer arrived in pieces
            head[got:] = self._read(9 - got)
        if head[0] == 0:
            return _TICK.unpack_from(head, 1)[0]
        # An error: code, u16 reason length, then the rest of the frame.
        code, n = head[0], struct.unpack_from("<H", head, 1)[0]
        rest = head[3:] + self._read(max(0, n + 4 - 6))
        reason = bytes(rest[:n]).decode(errors="replace")
        (m,) = struct.unpack_from("<I", rest, n)
        message = bytes(rest[n + 4 :] + self._read(m - len(rest[n + 4 :]))).decode(errors="replace")
        err: UavsimError = error_for_code(status_code_from_int(code), message, rpc, reason)
        raise err

    def _read(self, n: int) -> bytearray:
        buf = bytearray(n)
        view, got = memoryview(buf), 0
        while got < n:
            k = self._sock.recv_into(view[got:]) if self._sock is not None else 0
            if k == 0:
                raise ConnectionResetError("the server closed the step doorbell")
            got += k
        return buf

    def close(self) -> None:
        """Close the socket (idempotent)."""
        sock, self._sock = self._sock, None
        if sock is not None:
            sock.close()
