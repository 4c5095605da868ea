"""Python enums mirroring the protocol's enums (``proto/uavsim/v1/uavsim.proto``).

Each enum is an :class:`enum.IntEnum` whose values are the wire values, so an
enum member can be passed wherever the generated stubs expect the integer.
Every enum has a ``parse`` class method that accepts a member, its integer
value, its short lower-case name (``"fly_to_point"``, ``"evader"``) or the
proto name (``"SCENARIO_FLY_TO_POINT"``).
"""

from __future__ import annotations

import enum
import re

__all__ = ["Scenario", "Role", "AutoresetMode", "ObservationScaling", "Outcome"]


class _ParsableEnum(enum.IntEnum):
    """An IntEnum with a lenient :meth:`parse` (member, int or name)."""

    @classmethod
    def parse(cls, value: str | int | enum.IntEnum):
        """Return the member for ``value`` (member, int, short or proto name).

        Raises:
            ValueError: when ``value`` names no member; the message lists the
                valid names.
        """
        if isinstance(value, cls):
            return value
        if isinstance(value, str):
            key = value.strip().upper().replace("-", "_")
            prefix = re.sub(r"(?<!^)(?=[A-Z])", "_", cls.__name__).upper() + "_"
            if key.startswith(prefix):
                key = key[len(prefix) :]
            try:
                return cls[key]
            except KeyError:
                pass
        elif isinstance(value, int) and not isinstance(value, bool):
            try:
                return cls(int(value))
            except ValueError:
                pass
        names = ", ".join(repr(m.name.lower()) for m in cls if m.value != 0 or cls is Outcome)
        raise ValueError(f"{value!r} is not a valid {cls.__name__}; expected one of {names}")

    @property
    def short_name(self) -> str:
        """The member's lower-case name, e.g. ``"fly_to_point"``."""
        return self.name.lower()


class Scenario(_ParsableEnum):
    """The scenarios of the paper (proto ``Scenario``)."""

    UNSPECIFIED = 0
    #: Scenario 1: fly to a random fixed point with a required velocity.
    FLY_TO_POINT = 1
    #: Scenario 2: fly to the point while a scripted interceptor chases you.
    EVADE = 2
    #: Scenario 3: a second UAV, flown by its own agent, intercepts the first.
    INTERCEPT = 3


class Role(_ParsableEnum):
    """The roles an agent can take (proto ``Role``)."""

    UNSPECIFIED = 0
    #: The UAV that flies to its target point (every scenario).
    EVADER = 1
    #: The intercepting UAV of the intercept scenario.
    INTERCEPTOR = 2


class AutoresetMode(_ParsableEnum):
    """What happens to a world on the step after its episode ended (proto ``AutoresetMode``)."""

    UNSPECIFIED = 0
    #: gymnasium's default: the step after a terminal step resets the world.
    NEXT_STEP = 1
    #: The terminal step resets the world at once; final_* carry the last state.
    SAME_STEP = 2
    #: Worlds stay ended until the client resets them.
    DISABLED = 3


class ObservationScaling(_ParsableEnum):
    """How observations are reported (proto ``ObservationScaling``)."""

    UNSPECIFIED = 0
    #: SI units and radians, as the paper defines them (the default).
    RAW = 1
    #: Each value divided by the ``scale`` of its spec entry (roughly [-1, 1]).
    NORMALIZED = 2


class Outcome(_ParsableEnum):
    """Why an episode ended (proto ``Outcome``, one byte per world)."""

    #: The episode goes on.
    RUNNING = 0
    #: The evader came within L_stop of its target (terminated; the arrival
    #: bonus for the evader, ``-intercept.arrival_penalty`` for a defending or guarding
    #: interceptor).
    REACHED = 1
    #: The interceptor came within the interception radius (terminated).
    INTERCEPTED = 2
    #: The evader left the arena (terminated, -100 for the evader).
    EVADER_OUT_OF_BOUNDS = 3
    #: The evader's |omega| exceeded the spin limit (terminated, -100).
    EVADER_SPIN = 4
    #: The interceptor UAV left the arena (terminated, -100 for it).
    INTERCEPTOR_OUT_OF_BOUNDS = 5
    #: The interceptor UAV exceeded the spin limit (terminated, -100 for it).
    INTERCEPTOR_SPIN = 6
    #: The time limit was reached (truncated, not terminated).
    TIME_LIMIT = 7
