"""The simulated ball room (paper VI.A): physics, the robot's behaviours, a Gymnasium env.

Importing this package registers ``bayesteach/BallRoom-v0`` with Gymnasium (when
Gymnasium is installed; it is the optional ``sim`` dependency, so the pure physics and the
controller work without it)::

    import gymnasium
    import bayesteach.world

    env = gymnasium.make("bayesteach/BallRoom-v0")
"""

from bayesteach.world.physics import (
    Action,
    WorldParams,
    WorldState,
    bearings,
    distances,
    initial,
    observe,
    ring_point,
    transition,
    wrap_angle,
)

__all__ = [
    "ENV_ID",
    "Action",
    "WorldParams",
    "WorldState",
    "bearings",
    "distances",
    "initial",
    "observe",
    "register_env",
    "ring_point",
    "transition",
    "wrap_angle",
]

ENV_ID = "bayesteach/BallRoom-v0"
MAX_EPISODE_STEPS = 2400  # 120 s of simulated time at dt = 0.05 s


def register_env() -> bool:
    """Register :class:`~bayesteach.world.env.BallRoomEnv` as ``ENV_ID`` (idempotent).

    Returns
    -------
    bool
        True if this call registered it, False if it was registered already.
    """
    from gymnasium.envs.registration import register, registry

    if ENV_ID in registry:
        return False
    register(
        id=ENV_ID,
        entry_point="bayesteach.world.env:BallRoomEnv",
        max_episode_steps=MAX_EPISODE_STEPS,
    )
    return True


try:
    import gymnasium  # noqa: F401  (optional dependency: the `sim` extra)
except ModuleNotFoundError:  # pragma: no cover - physics and controller still work
    pass
else:
    register_env()
