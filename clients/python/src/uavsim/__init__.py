"""uavsim: Python client of the uavsim gRPC server (the quadrotor RL world, in 2-D or 3-D).

* :class:`Client` - sessions, agents, stepping (unary, futures, stream);
  see :mod:`uavsim.client`.
* gymnasium ids ``uavsim/FlyToPoint-v0``, ``uavsim/Evade-v0`` and
  ``uavsim/Intercept-v0``, and their ``...3D-v0`` twins in the 3-D world,
  registered on import; see :mod:`uavsim.envs` and :mod:`uavsim.envs3d`.
* PettingZoo: :func:`uavsim.pettingzoo.parallel_env`.
* torchrl (extra ``uavsim-client[torch]``): :class:`uavsim.torchrl.UavEnv` and
  :class:`uavsim.torchrl.UavMultiAgentEnv`.
* :mod:`uavsim.testing` - start and stop a server binary for tests and notebooks.

Server errors are raised as :class:`UavsimError` subclasses carrying ``.code``
(a :class:`grpc.StatusCode`) and ``.details`` (the server's message).
"""

from .client import (
    Agent,
    ArraySpec,
    Client,
    Limits,
    ResetResult,
    RoleSpec,
    ServerInfo,
    Session,
    SessionInfo,
    SessionSpec,
    ShardedAgent,
    StepFuture,
    StepResult,
    StepStream,
    TlsConfig,
    WorldStates,
    parse_join_ticket,
    reset_together,
    step_together,
)
from .enums import AutoresetMode, ObservationScaling, Outcome, Role, Scenario
from .envs import register_envs as _register_envs
from .errors import (
    Aborted,
    AlreadyExists,
    Cancelled,
    DataLoss,
    DeadlineExceeded,
    FailedPrecondition,
    Internal,
    InvalidArgument,
    NotFound,
    OutOfRange,
    PermissionDenied,
    ResourceExhausted,
    UavsimError,
    Unauthenticated,
    Unavailable,
    Unimplemented,
    UnknownError,
)

#: The protocol version this client speaks.
PROTOCOL_VERSION = "uavsim.v1"

__version__ = "0.1.0"

__all__ = [
    "PROTOCOL_VERSION",
    "Agent",
    "ArraySpec",
    "AutoresetMode",
    "Client",
    "Limits",
    "ObservationScaling",
    "Outcome",
    "ResetResult",
    "WorldStates",
    "TlsConfig",
    "Role",
    "RoleSpec",
    "Scenario",
    "ServerInfo",
    "Session",
    "SessionInfo",
    "SessionSpec",
    "ShardedAgent",
    "StepFuture",
    "StepResult",
    "StepStream",
    "parse_join_ticket",
    "reset_together",
    "step_together",
    "UavsimError",
    "Aborted",
    "AlreadyExists",
    "Cancelled",
    "DataLoss",
    "DeadlineExceeded",
    "FailedPrecondition",
    "Internal",
    "InvalidArgument",
    "NotFound",
    "OutOfRange",
    "PermissionDenied",
    "ResourceExhausted",
    "Unauthenticated",
    "Unavailable",
    "Unimplemented",
    "UnknownError",
]

_register_envs()
