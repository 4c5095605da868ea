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

import mmap
import os
import socket
import struct
from collections.abc import Callable
from types import SimpleNamespace
from typing import TypeVar

import grpc

from ..errors import UavsimError, error_for_code, status_code_from_int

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
T = TypeVar("T")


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

    def decode(self, tick: int, decode: Callable[[SimpleNamespace], T]) -> T:
        """``decode(msg)`` on the arrays of the step that completed ``tick``,
        read in place: ``msg`` is message-like (for ``StepResult.from_proto``)
        with one memoryview of the region per array, released when ``decode``
        returns, so whatever it keeps must be a copy: a view would change
        under the next step (and keep the region from being unmapped).

        Raises:
            RuntimeError: the region holds another step's results.
        """
        head = _HEADER.unpack_from(self._map, 0)
        if head[1] != tick:
            raise RuntimeError(f"shared region holds tick {head[1]}, expected {tick}")
        region = memoryview(self._map)
        fields: dict[str, memoryview] = {}
        try:
            for i, name in enumerate(FIELDS):
                off, length = head[2 + 2 * i], head[3 + 2 * i]
                if off + length > self.size:
                    raise RuntimeError(f"shared region: {name} runs past its end")
                fields[name] = region[off : off + length]
            return decode(SimpleNamespace(tick=tick, **fields))
        finally:
            for view in fields.values():
                view.release()
            region.release()

    def close(self) -> None:
        """Unmap (idempotent)."""
        m, self._map = getattr(self, "_map", None), None
        if m is not None:
            m.close()


_STEP_HEAD = struct.Struct("<BII")
#: Extra seconds the socket waits beyond a step's own deadline (the server's answer).
_GRACE_S = 5.0


class Doorbell:
    """A Unix socket to the server's step doorbell, bound to one agent.

    The frames are those of ``ShareStepResultsResponse.doorbell`` in the
    proto. Steps are checked and run as Step RPCs with ``shared_results``;
    the server's refusals are raised as the same :class:`uavsim.UavsimError`
    subclasses. A step that times out or loses the socket closes it
    (:attr:`closed`), since its answer may still be on the way.

    Raises:
        OSError: the socket cannot be reached from here.
        UavsimError: the server refused the hello (a wrong token, the agent gone).
    """

    def __init__(self, address: str, token: int, session_id: str, agent_id: str, timeout: float = 10.0):
        """Connect to ``address`` (``@name``: an abstract socket) and say hello as the agent."""
        where = "\0" + address[1:] if address.startswith("@") else address
        sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        self._sock: socket.socket | None = sock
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
        ms = 0 if timeout is None else max(1, min(int(timeout * 1000), 0xFFFFFFFF))
        try:
            sock.settimeout(None if timeout is None else timeout + _GRACE_S)
            sock.sendall(_STEP_HEAD.pack(1, ms, len(actions)) + actions)
            return self._answer("Step")
        except TimeoutError as exc:
            self.close()
            raise error_for_code(grpc.StatusCode.DEADLINE_EXCEEDED, "no answer from the step doorbell", "Step") from exc
        except OSError as exc:
            self.close()
            raise error_for_code(grpc.StatusCode.UNAVAILABLE, f"the step doorbell closed: {exc}", "Step") from exc

    def _answer(self, rpc: str) -> int:
        head = self._read(9)
        if head[0] == 0:
            return struct.unpack_from("<Q", head, 1)[0]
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
