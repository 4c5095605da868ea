"""The uavsim gRPC client: sessions, agents, stepping (unary, futures, stream).

A typical single-agent loop::

    import numpy as np
    import uavsim

    with uavsim.Client("127.0.0.1:50051") as client:
        with client.create_session("fly_to_point", num_worlds=64, seed=1) as session:
            agent = session.join("evader")
            obs, dt_min = agent.reset()
            for _ in range(100):
                res = agent.step(np.full((64, 2), 0.6))
                obs = res.observations

Arrays travel as packed little-endian bytes and are decoded with
:func:`numpy.frombuffer`. Server errors raise :class:`uavsim.UavsimError`
subclasses (see :mod:`uavsim.errors`); invalid actions are caught before
sending and raise :class:`ValueError`.

The modules, lowest layer first:

* :mod:`~uavsim.client.types` - plain-data views of the protocol messages.
* :mod:`~uavsim.client.tls` - :class:`TlsConfig`.
* :mod:`~uavsim.client.transport` - the channel (grpcio or native), deadlines, errors.
* :mod:`~uavsim.client.stream` - the ``StepStream`` RPC as a pipe, on either transport.
* :mod:`~uavsim.client.agent` - :class:`Agent`, :class:`StepFuture`, :class:`StepStream`.
* :mod:`~uavsim.client.credentials` - join tickets, owner tokens, join secrets.
* :mod:`~uavsim.client.client` - :class:`Client` and :class:`Session`.
* :mod:`~uavsim.client.shard` - several agents at once, :class:`ShardedAgent`,
  and :func:`~uavsim.client.shard.open_shards`, the sessions behind an environment.
"""

from .agent import Agent, StepFuture, StepStream
from .client import Client, Session
from .credentials import parse_join_ticket
from .shard import ShardedAgent, reset_together, step_together
from .tls import PemLike, TlsConfig
from .transport import TRANSPORTS
from .types import (
    ArraySpec,
    Limits,
    ResetResult,
    RoleLike,
    RoleSpec,
    ServerInfo,
    SessionInfo,
    SessionSpec,
    StepResult,
    WorldStates,
)

__all__ = [
    "Client",
    "TlsConfig",
    "Session",
    "Agent",
    "StepStream",
    "StepFuture",
    "ShardedAgent",
    "StepResult",
    "ResetResult",
    "WorldStates",
    "ArraySpec",
    "RoleSpec",
    "SessionSpec",
    "SessionInfo",
    "ServerInfo",
    "Limits",
    "step_together",
    "reset_together",
    "parse_join_ticket",
    "TRANSPORTS",
    "RoleLike",
    "PemLike",
]
