# Regenerate with clients/python/tools/gen_stubs.py (imports rewritten to be package-relative).
from google.protobuf.internal import containers as _containers
from google.protobuf.internal import enum_type_wrapper as _enum_type_wrapper
from google.protobuf import descriptor as _descriptor
from google.protobuf import message as _message
from collections.abc import Iterable as _Iterable, Mapping as _Mapping
from typing import ClassVar as _ClassVar, Optional as _Optional, Union as _Union

DESCRIPTOR: _descriptor.FileDescriptor

class Scenario(int, metaclass=_enum_type_wrapper.EnumTypeWrapper):
    __slots__ = ()
    SCENARIO_UNSPECIFIED: _ClassVar[Scenario]
    SCENARIO_FLY_TO_POINT: _ClassVar[Scenario]
    SCENARIO_EVADE: _ClassVar[Scenario]
    SCENARIO_INTERCEPT: _ClassVar[Scenario]

class Role(int, metaclass=_enum_type_wrapper.EnumTypeWrapper):
    __slots__ = ()
    ROLE_UNSPECIFIED: _ClassVar[Role]
    ROLE_EVADER: _ClassVar[Role]
    ROLE_INTERCEPTOR: _ClassVar[Role]

class AutoresetMode(int, metaclass=_enum_type_wrapper.EnumTypeWrapper):
    __slots__ = ()
    AUTORESET_MODE_UNSPECIFIED: _ClassVar[AutoresetMode]
    AUTORESET_MODE_NEXT_STEP: _ClassVar[AutoresetMode]
    AUTORESET_MODE_SAME_STEP: _ClassVar[AutoresetMode]
    AUTORESET_MODE_DISABLED: _ClassVar[AutoresetMode]

class ObservationScaling(int, metaclass=_enum_type_wrapper.EnumTypeWrapper):
    __slots__ = ()
    OBSERVATION_SCALING_UNSPECIFIED: _ClassVar[ObservationScaling]
    OBSERVATION_SCALING_RAW: _ClassVar[ObservationScaling]
    OBSERVATION_SCALING_NORMALIZED: _ClassVar[ObservationScaling]

class Outcome(int, metaclass=_enum_type_wrapper.EnumTypeWrapper):
    __slots__ = ()
    OUTCOME_RUNNING: _ClassVar[Outcome]
    OUTCOME_REACHED: _ClassVar[Outcome]
    OUTCOME_INTERCEPTED: _ClassVar[Outcome]
    OUTCOME_EVADER_OUT_OF_BOUNDS: _ClassVar[Outcome]
    OUTCOME_EVADER_SPIN: _ClassVar[Outcome]
    OUTCOME_INTERCEPTOR_OUT_OF_BOUNDS: _ClassVar[Outcome]
    OUTCOME_INTERCEPTOR_SPIN: _ClassVar[Outcome]
    OUTCOME_TIME_LIMIT: _ClassVar[Outcome]
SCENARIO_UNSPECIFIED: Scenario
SCENARIO_FLY_TO_POINT: Scenario
SCENARIO_EVADE: Scenario
SCENARIO_INTERCEPT: Scenario
ROLE_UNSPECIFIED: Role
ROLE_EVADER: Role
ROLE_INTERCEPTOR: Role
AUTORESET_MODE_UNSPECIFIED: AutoresetMode
AUTORESET_MODE_NEXT_STEP: AutoresetMode
AUTORESET_MODE_SAME_STEP: AutoresetMode
AUTORESET_MODE_DISABLED: AutoresetMode
OBSERVATION_SCALING_UNSPECIFIED: ObservationScaling
OBSERVATION_SCALING_RAW: ObservationScaling
OBSERVATION_SCALING_NORMALIZED: ObservationScaling
OUTCOME_RUNNING: Outcome
OUTCOME_REACHED: Outcome
OUTCOME_INTERCEPTED: Outcome
OUTCOME_EVADER_OUT_OF_BOUNDS: Outcome
OUTCOME_EVADER_SPIN: Outcome
OUTCOME_INTERCEPTOR_OUT_OF_BOUNDS: Outcome
OUTCOME_INTERCEPTOR_SPIN: Outcome
OUTCOME_TIME_LIMIT: Outcome

class GetServerInfoRequest(_message.Message):
    __slots__ = ()
    def __init__(self) -> None: ...

class ServerInfo(_message.Message):
    __slots__ = ("protocol_version", "server_version", "capabilities", "limits", "scenarios", "default_config_json")
    PROTOCOL_VERSION_FIELD_NUMBER: _ClassVar[int]
    SERVER_VERSION_FIELD_NUMBER: _ClassVar[int]
    CAPABILITIES_FIELD_NUMBER: _ClassVar[int]
    LIMITS_FIELD_NUMBER: _ClassVar[int]
    SCENARIOS_FIELD_NUMBER: _ClassVar[int]
    DEFAULT_CONFIG_JSON_FIELD_NUMBER: _ClassVar[int]
    protocol_version: str
    server_version: str
    capabilities: _containers.RepeatedScalarFieldContainer[str]
    limits: Limits
    scenarios: _containers.RepeatedScalarFieldContainer[Scenario]
    default_config_json: str
    def __init__(self, protocol_version: _Optional[str] = ..., server_version: _Optional[str] = ..., capabilities: _Optional[_Iterable[str]] = ..., limits: _Optional[_Union[Limits, _Mapping]] = ..., scenarios: _Optional[_Iterable[_Union[Scenario, str]]] = ..., default_config_json: _Optional[str] = ...) -> None: ...

class Limits(_message.Message):
    __slots__ = ("max_sessions", "max_worlds_per_session", "max_message_bytes", "barrier_deadline_ms", "session_idle_ttl_ms")
    MAX_SESSIONS_FIELD_NUMBER: _ClassVar[int]
    MAX_WORLDS_PER_SESSION_FIELD_NUMBER: _ClassVar[int]
    MAX_MESSAGE_BYTES_FIELD_NUMBER: _ClassVar[int]
    BARRIER_DEADLINE_MS_FIELD_NUMBER: _ClassVar[int]
    SESSION_IDLE_TTL_MS_FIELD_NUMBER: _ClassVar[int]
    max_sessions: int
    max_worlds_per_session: int
    max_message_bytes: int
    barrier_deadline_ms: int
    session_idle_ttl_ms: int
    def __init__(self, max_sessions: _Optional[int] = ..., max_worlds_per_session: _Optional[int] = ..., max_message_bytes: _Optional[int] = ..., barrier_deadline_ms: _Optional[int] = ..., session_idle_ttl_ms: _Optional[int] = ...) -> None: ...

class CreateSessionRequest(_message.Message):
    __slots__ = ("scenario", "num_worlds", "seed", "settings", "autoreset", "observation_scaling", "agent_roles", "label", "first_world_index", "action_repeat", "dimensions")
    class SettingsEntry(_message.Message):
        __slots__ = ("key", "value")
        KEY_FIELD_NUMBER: _ClassVar[int]
        VALUE_FIELD_NUMBER: _ClassVar[int]
        key: str
        value: str
        def __init__(self, key: _Optional[str] = ..., value: _Optional[str] = ...) -> None: ...
    SCENARIO_FIELD_NUMBER: _ClassVar[int]
    NUM_WORLDS_FIELD_NUMBER: _ClassVar[int]
    SEED_FIELD_NUMBER: _ClassVar[int]
    SETTINGS_FIELD_NUMBER: _ClassVar[int]
    AUTORESET_FIELD_NUMBER: _ClassVar[int]
    OBSERVATION_SCALING_FIELD_NUMBER: _ClassVar[int]
    AGENT_ROLES_FIELD_NUMBER: _ClassVar[int]
    LABEL_FIELD_NUMBER: _ClassVar[int]
    FIRST_WORLD_INDEX_FIELD_NUMBER: _ClassVar[int]
    ACTION_REPEAT_FIELD_NUMBER: _ClassVar[int]
    DIMENSIONS_FIELD_NUMBER: _ClassVar[int]
    scenario: Scenario
    num_worlds: int
    seed: int
    settings: _containers.ScalarMap[str, str]
    autoreset: AutoresetMode
    observation_scaling: ObservationScaling
    agent_roles: _containers.RepeatedScalarFieldContainer[Role]
    label: str
    first_world_index: int
    action_repeat: int
    dimensions: int
    def __init__(self, scenario: _Optional[_Union[Scenario, str]] = ..., num_worlds: _Optional[int] = ..., seed: _Optional[int] = ..., settings: _Optional[_Mapping[str, str]] = ..., autoreset: _Optional[_Union[AutoresetMode, str]] = ..., observation_scaling: _Optional[_Union[ObservationScaling, str]] = ..., agent_roles: _Optional[_Iterable[_Union[Role, str]]] = ..., label: _Optional[str] = ..., first_world_index: _Optional[int] = ..., action_repeat: _Optional[int] = ..., dimensions: _Optional[int] = ...) -> None: ...

class CreateSessionResponse(_message.Message):
    __slots__ = ("session_id", "spec", "owner_token", "join_secret")
    SESSION_ID_FIELD_NUMBER: _ClassVar[int]
    SPEC_FIELD_NUMBER: _ClassVar[int]
    OWNER_TOKEN_FIELD_NUMBER: _ClassVar[int]
    JOIN_SECRET_FIELD_NUMBER: _ClassVar[int]
    session_id: str
    spec: SessionSpec
    owner_token: str
    join_secret: str
    def __init__(self, session_id: _Optional[str] = ..., spec: _Optional[_Union[SessionSpec, _Mapping]] = ..., owner_token: _Optional[str] = ..., join_secret: _Optional[str] = ...) -> None: ...

class ArraySpec(_message.Message):
    __slots__ = ("names", "low", "high", "scale", "units")
    NAMES_FIELD_NUMBER: _ClassVar[int]
    LOW_FIELD_NUMBER: _ClassVar[int]
    HIGH_FIELD_NUMBER: _ClassVar[int]
    SCALE_FIELD_NUMBER: _ClassVar[int]
    UNITS_FIELD_NUMBER: _ClassVar[int]
    names: _containers.RepeatedScalarFieldContainer[str]
    low: _containers.RepeatedScalarFieldContainer[float]
    high: _containers.RepeatedScalarFieldContainer[float]
    scale: _containers.RepeatedScalarFieldContainer[float]
    units: _containers.RepeatedScalarFieldContainer[str]
    def __init__(self, names: _Optional[_Iterable[str]] = ..., low: _Optional[_Iterable[float]] = ..., high: _Optional[_Iterable[float]] = ..., scale: _Optional[_Iterable[float]] = ..., units: _Optional[_Iterable[str]] = ...) -> None: ...

class RoleSpec(_message.Message):
    __slots__ = ("role", "agent_controlled", "observation", "action")
    ROLE_FIELD_NUMBER: _ClassVar[int]
    AGENT_CONTROLLED_FIELD_NUMBER: _ClassVar[int]
    OBSERVATION_FIELD_NUMBER: _ClassVar[int]
    ACTION_FIELD_NUMBER: _ClassVar[int]
    role: Role
    agent_controlled: bool
    observation: ArraySpec
    action: ArraySpec
    def __init__(self, role: _Optional[_Union[Role, str]] = ..., agent_controlled: _Optional[bool] = ..., observation: _Optional[_Union[ArraySpec, _Mapping]] = ..., action: _Optional[_Union[ArraySpec, _Mapping]] = ...) -> None: ...

class SessionSpec(_message.Message):
    __slots__ = ("scenario", "num_worlds", "seed", "first_world_index", "autoreset", "observation_scaling", "control_period", "roles", "config_json", "observation_size", "action_size", "action_repeat", "dimensions")
    SCENARIO_FIELD_NUMBER: _ClassVar[int]
    NUM_WORLDS_FIELD_NUMBER: _ClassVar[int]
    SEED_FIELD_NUMBER: _ClassVar[int]
    FIRST_WORLD_INDEX_FIELD_NUMBER: _ClassVar[int]
    AUTORESET_FIELD_NUMBER: _ClassVar[int]
    OBSERVATION_SCALING_FIELD_NUMBER: _ClassVar[int]
    CONTROL_PERIOD_FIELD_NUMBER: _ClassVar[int]
    ROLES_FIELD_NUMBER: _ClassVar[int]
    CONFIG_JSON_FIELD_NUMBER: _ClassVar[int]
    OBSERVATION_SIZE_FIELD_NUMBER: _ClassVar[int]
    ACTION_SIZE_FIELD_NUMBER: _ClassVar[int]
    ACTION_REPEAT_FIELD_NUMBER: _ClassVar[int]
    DIMENSIONS_FIELD_NUMBER: _ClassVar[int]
    scenario: Scenario
    num_worlds: int
    seed: int
    first_world_index: int
    autoreset: AutoresetMode
    observation_scaling: ObservationScaling
    control_period: float
    roles: _containers.RepeatedCompositeFieldContainer[RoleSpec]
    config_json: str
    observation_size: int
    action_size: int
    action_repeat: int
    dimensions: int
    def __init__(self, scenario: _Optional[_Union[Scenario, str]] = ..., num_worlds: _Optional[int] = ..., seed: _Optional[int] = ..., first_world_index: _Optional[int] = ..., autoreset: _Optional[_Union[AutoresetMode, str]] = ..., observation_scaling: _Optional[_Union[ObservationScaling, str]] = ..., control_period: _Optional[float] = ..., roles: _Optional[_Iterable[_Union[RoleSpec, _Mapping]]] = ..., config_json: _Optional[str] = ..., observation_size: _Optional[int] = ..., action_size: _Optional[int] = ..., action_repeat: _Optional[int] = ..., dimensions: _Optional[int] = ...) -> None: ...

class GetSessionRequest(_message.Message):
    __slots__ = ("session_id",)
    SESSION_ID_FIELD_NUMBER: _ClassVar[int]
    session_id: str
    def __init__(self, session_id: _Optional[str] = ...) -> None: ...

class SessionInfo(_message.Message):
    __slots__ = ("session_id", "spec", "joined_roles", "ticks", "label", "idle_ms")
    SESSION_ID_FIELD_NUMBER: _ClassVar[int]
    SPEC_FIELD_NUMBER: _ClassVar[int]
    JOINED_ROLES_FIELD_NUMBER: _ClassVar[int]
    TICKS_FIELD_NUMBER: _ClassVar[int]
    LABEL_FIELD_NUMBER: _ClassVar[int]
    IDLE_MS_FIELD_NUMBER: _ClassVar[int]
    session_id: str
    spec: SessionSpec
    joined_roles: _containers.RepeatedScalarFieldContainer[Role]
    ticks: int
    label: str
    idle_ms: int
    def __init__(self, session_id: _Optional[str] = ..., spec: _Optional[_Union[SessionSpec, _Mapping]] = ..., joined_roles: _Optional[_Iterable[_Union[Role, str]]] = ..., ticks: _Optional[int] = ..., label: _Optional[str] = ..., idle_ms: _Optional[int] = ...) -> None: ...

class ListSessionsRequest(_message.Message):
    __slots__ = ("page_size", "page_token")
    PAGE_SIZE_FIELD_NUMBER: _ClassVar[int]
    PAGE_TOKEN_FIELD_NUMBER: _ClassVar[int]
    page_size: int
    page_token: str
    def __init__(self, page_size: _Optional[int] = ..., page_token: _Optional[str] = ...) -> None: ...

class ListSessionsResponse(_message.Message):
    __slots__ = ("sessions", "next_page_token")
    SESSIONS_FIELD_NUMBER: _ClassVar[int]
    NEXT_PAGE_TOKEN_FIELD_NUMBER: _ClassVar[int]
    sessions: _containers.RepeatedCompositeFieldContainer[SessionInfo]
    next_page_token: str
    def __init__(self, sessions: _Optional[_Iterable[_Union[SessionInfo, _Mapping]]] = ..., next_page_token: _Optional[str] = ...) -> None: ...

class CloseSessionRequest(_message.Message):
    __slots__ = ("session_id", "owner_token")
    SESSION_ID_FIELD_NUMBER: _ClassVar[int]
    OWNER_TOKEN_FIELD_NUMBER: _ClassVar[int]
    session_id: str
    owner_token: str
    def __init__(self, session_id: _Optional[str] = ..., owner_token: _Optional[str] = ...) -> None: ...

class CloseSessionResponse(_message.Message):
    __slots__ = ()
    def __init__(self) -> None: ...

class JoinSessionRequest(_message.Message):
    __slots__ = ("session_id", "role", "credential")
    SESSION_ID_FIELD_NUMBER: _ClassVar[int]
    ROLE_FIELD_NUMBER: _ClassVar[int]
    CREDENTIAL_FIELD_NUMBER: _ClassVar[int]
    session_id: str
    role: Role
    credential: str
    def __init__(self, session_id: _Optional[str] = ..., role: _Optional[_Union[Role, str]] = ..., credential: _Optional[str] = ...) -> None: ...

class JoinSessionResponse(_message.Message):
    __slots__ = ("agent_id", "spec")
    AGENT_ID_FIELD_NUMBER: _ClassVar[int]
    SPEC_FIELD_NUMBER: _ClassVar[int]
    agent_id: str
    spec: SessionSpec
    def __init__(self, agent_id: _Optional[str] = ..., spec: _Optional[_Union[SessionSpec, _Mapping]] = ...) -> None: ...

class LeaveSessionRequest(_message.Message):
    __slots__ = ("session_id", "agent_id")
    SESSION_ID_FIELD_NUMBER: _ClassVar[int]
    AGENT_ID_FIELD_NUMBER: _ClassVar[int]
    session_id: str
    agent_id: str
    def __init__(self, session_id: _Optional[str] = ..., agent_id: _Optional[str] = ...) -> None: ...

class LeaveSessionResponse(_message.Message):
    __slots__ = ()
    def __init__(self) -> None: ...

class ResetRequest(_message.Message):
    __slots__ = ("session_id", "agent_id", "mask", "seed")
    SESSION_ID_FIELD_NUMBER: _ClassVar[int]
    AGENT_ID_FIELD_NUMBER: _ClassVar[int]
    MASK_FIELD_NUMBER: _ClassVar[int]
    SEED_FIELD_NUMBER: _ClassVar[int]
    session_id: str
    agent_id: str
    mask: bytes
    seed: int
    def __init__(self, session_id: _Optional[str] = ..., agent_id: _Optional[str] = ..., mask: _Optional[bytes] = ..., seed: _Optional[int] = ...) -> None: ...

class ResetResponse(_message.Message):
    __slots__ = ("observations", "dt_min", "tick")
    OBSERVATIONS_FIELD_NUMBER: _ClassVar[int]
    DT_MIN_FIELD_NUMBER: _ClassVar[int]
    TICK_FIELD_NUMBER: _ClassVar[int]
    observations: bytes
    dt_min: bytes
    tick: int
    def __init__(self, observations: _Optional[bytes] = ..., dt_min: _Optional[bytes] = ..., tick: _Optional[int] = ...) -> None: ...

class StepRequest(_message.Message):
    __slots__ = ("session_id", "agent_id", "actions", "shared_results")
    SESSION_ID_FIELD_NUMBER: _ClassVar[int]
    AGENT_ID_FIELD_NUMBER: _ClassVar[int]
    ACTIONS_FIELD_NUMBER: _ClassVar[int]
    SHARED_RESULTS_FIELD_NUMBER: _ClassVar[int]
    session_id: str
    agent_id: str
    actions: bytes
    shared_results: bool
    def __init__(self, session_id: _Optional[str] = ..., agent_id: _Optional[str] = ..., actions: _Optional[bytes] = ..., shared_results: _Optional[bool] = ...) -> None: ...

class StepResponse(_message.Message):
    __slots__ = ("observations", "rewards", "terminated", "truncated", "dt_min", "outcome", "final_observations", "final_dt_min", "reset", "tick", "episode_steps", "shared_results")
    OBSERVATIONS_FIELD_NUMBER: _ClassVar[int]
    REWARDS_FIELD_NUMBER: _ClassVar[int]
    TERMINATED_FIELD_NUMBER: _ClassVar[int]
    TRUNCATED_FIELD_NUMBER: _ClassVar[int]
    DT_MIN_FIELD_NUMBER: _ClassVar[int]
    OUTCOME_FIELD_NUMBER: _ClassVar[int]
    FINAL_OBSERVATIONS_FIELD_NUMBER: _ClassVar[int]
    FINAL_DT_MIN_FIELD_NUMBER: _ClassVar[int]
    RESET_FIELD_NUMBER: _ClassVar[int]
    TICK_FIELD_NUMBER: _ClassVar[int]
    EPISODE_STEPS_FIELD_NUMBER: _ClassVar[int]
    SHARED_RESULTS_FIELD_NUMBER: _ClassVar[int]
    observations: bytes
    rewards: bytes
    terminated: bytes
    truncated: bytes
    dt_min: bytes
    outcome: bytes
    final_observations: bytes
    final_dt_min: bytes
    reset: bytes
    tick: int
    episode_steps: bytes
    shared_results: bool
    def __init__(self, observations: _Optional[bytes] = ..., rewards: _Optional[bytes] = ..., terminated: _Optional[bytes] = ..., truncated: _Optional[bytes] = ..., dt_min: _Optional[bytes] = ..., outcome: _Optional[bytes] = ..., final_observations: _Optional[bytes] = ..., final_dt_min: _Optional[bytes] = ..., reset: _Optional[bytes] = ..., tick: _Optional[int] = ..., episode_steps: _Optional[bytes] = ..., shared_results: _Optional[bool] = ...) -> None: ...

class ShareStepResultsRequest(_message.Message):
    __slots__ = ("session_id", "agent_id")
    SESSION_ID_FIELD_NUMBER: _ClassVar[int]
    AGENT_ID_FIELD_NUMBER: _ClassVar[int]
    session_id: str
    agent_id: str
    def __init__(self, session_id: _Optional[str] = ..., agent_id: _Optional[str] = ...) -> None: ...

class ShareStepResultsResponse(_message.Message):
    __slots__ = ("path", "size", "token", "doorbell")
    PATH_FIELD_NUMBER: _ClassVar[int]
    SIZE_FIELD_NUMBER: _ClassVar[int]
    TOKEN_FIELD_NUMBER: _ClassVar[int]
    DOORBELL_FIELD_NUMBER: _ClassVar[int]
    path: str
    size: int
    token: int
    doorbell: str
    def __init__(self, path: _Optional[str] = ..., size: _Optional[int] = ..., token: _Optional[int] = ..., doorbell: _Optional[str] = ...) -> None: ...

class GetWorldStatesRequest(_message.Message):
    __slots__ = ("session_id", "agent_id")
    SESSION_ID_FIELD_NUMBER: _ClassVar[int]
    AGENT_ID_FIELD_NUMBER: _ClassVar[int]
    session_id: str
    agent_id: str
    def __init__(self, session_id: _Optional[str] = ..., agent_id: _Optional[str] = ...) -> None: ...

class WorldStates(_message.Message):
    __slots__ = ("tick", "names", "states")
    TICK_FIELD_NUMBER: _ClassVar[int]
    NAMES_FIELD_NUMBER: _ClassVar[int]
    STATES_FIELD_NUMBER: _ClassVar[int]
    tick: int
    names: _containers.RepeatedScalarFieldContainer[str]
    states: bytes
    def __init__(self, tick: _Optional[int] = ..., names: _Optional[_Iterable[str]] = ..., states: _Optional[bytes] = ...) -> None: ...

class StreamRequest(_message.Message):
    __slots__ = ("request_id", "step", "reset")
    REQUEST_ID_FIELD_NUMBER: _ClassVar[int]
    STEP_FIELD_NUMBER: _ClassVar[int]
    RESET_FIELD_NUMBER: _ClassVar[int]
    request_id: int
    step: StepRequest
    reset: ResetRequest
    def __init__(self, request_id: _Optional[int] = ..., step: _Optional[_Union[StepRequest, _Mapping]] = ..., reset: _Optional[_Union[ResetRequest, _Mapping]] = ...) -> None: ...

class StreamError(_message.Message):
    __slots__ = ("code", "message", "reason")
    CODE_FIELD_NUMBER: _ClassVar[int]
    MESSAGE_FIELD_NUMBER: _ClassVar[int]
    REASON_FIELD_NUMBER: _ClassVar[int]
    code: int
    message: str
    reason: str
    def __init__(self, code: _Optional[int] = ..., message: _Optional[str] = ..., reason: _Optional[str] = ...) -> None: ...

class StreamResponse(_message.Message):
    __slots__ = ("request_id", "step", "reset", "error")
    REQUEST_ID_FIELD_NUMBER: _ClassVar[int]
    STEP_FIELD_NUMBER: _ClassVar[int]
    RESET_FIELD_NUMBER: _ClassVar[int]
    ERROR_FIELD_NUMBER: _ClassVar[int]
    request_id: int
    step: StepResponse
    reset: ResetResponse
    error: StreamError
    def __init__(self, request_id: _Optional[int] = ..., step: _Optional[_Union[StepResponse, _Mapping]] = ..., reset: _Optional[_Union[ResetResponse, _Mapping]] = ..., error: _Optional[_Union[StreamError, _Mapping]] = ...) -> None: ...
