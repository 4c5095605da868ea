"""Step results through shared memory, for a client on the server's host.

A 1,024-world step reply is about 130 kB; over gRPC both sides spend more CPU
moving it than the server spends stepping. :meth:`uavsim.Agent.share_results`
asks the server for a sealed memory region (``ShareStepResults``), opens it
read-only through ``/proc/<server pid>/fd/<fd>`` and checks its token; unary
steps then carry only the tick and the arrays are read from the region. A
server on another host, in another PID namespace or without Linux memfd
cannot be opened or fails the token check, and the agent stays on the network.
"""

from __future__ import annotations

import mmap
import os
import struct
from collections.abc import Callable
from types import SimpleNamespace
from typing import TypeVar

__all__ = ["SharedRegion"]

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
