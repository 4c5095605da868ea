"""The gymnasium envs of the 3-D quadrotor world: :class:`~uavsim.envs.UavEnv` and
:class:`~uavsim.envs.UavVectorEnv` with ``dimensions=3`` (27 observations, 4 rotor
commands; see docs/world3d.md), one class and one vector entry point per scenario."""

from __future__ import annotations

from .enums import Scenario
from .envs import UavEnv, UavVectorEnv

__all__ = [
    "FlyToPoint3DEnv",
    "Evade3DEnv",
    "Intercept3DEnv",
    "make_fly_to_point_3d_vec",
    "make_evade_3d_vec",
    "make_intercept_3d_vec",
]


class FlyToPoint3DEnv(UavEnv):
    """fly_to_point in the 3-D world (``uavsim/FlyToPoint3D-v0``)."""

    def __init__(self, address: str | None = None, **kwargs):
        """See :class:`~uavsim.envs.UavEnv`."""
        super().__init__(address, Scenario.FLY_TO_POINT, dimensions=3, **kwargs)


class Evade3DEnv(UavEnv):
    """evade in the 3-D world (``uavsim/Evade3D-v0``): the scripted interceptor chases in 3-D."""

    def __init__(self, address: str | None = None, **kwargs):
        """See :class:`~uavsim.envs.UavEnv`."""
        super().__init__(address, Scenario.EVADE, dimensions=3, **kwargs)


class Intercept3DEnv(UavEnv):
    """intercept in the 3-D world (``uavsim/Intercept3D-v0``): two quadrotors; takes
    ``role``, ``session`` and ``opponent`` as :class:`~uavsim.envs.InterceptEnv` does
    (by default the server's pilot flies the other role)."""

    def __init__(self, address: str | None = None, **kwargs):
        """See :class:`~uavsim.envs.UavEnv`."""
        super().__init__(address, Scenario.INTERCEPT, dimensions=3, **kwargs)


def _vec_3d(scenario: Scenario):
    def make_vec(num_envs: int = 1, address=None, **kwargs) -> UavVectorEnv:
        return UavVectorEnv(num_envs=num_envs, address=address, scenario=scenario, dimensions=3, **kwargs)

    make_vec.__name__ = f"make_{scenario.short_name}_3d_vec"
    make_vec.__doc__ = (
        f"Vector entry point of the 3-D {scenario.short_name} scenario (see :class:`~uavsim.envs.UavVectorEnv`)."
    )
    return make_vec


make_fly_to_point_3d_vec = _vec_3d(Scenario.FLY_TO_POINT)
make_evade_3d_vec = _vec_3d(Scenario.EVADE)
make_intercept_3d_vec = _vec_3d(Scenario.INTERCEPT)
