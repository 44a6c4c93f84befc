"""cgps_sim: a Khepera robot in pybullet (never imports cgps).

The environment classes (`KheperaEnv`, the task envs of `cgps_sim.tasks`) are
imported when first used, so that ``import cgps_sim`` (and ``import cgps``,
which registers the same gymnasium ids) does not load pybullet.
"""
from .arena import Arena, ArenaError, list_arenas, load_arena
from .khepera import RobotSpec
from .registration import ENV_IDS, register_envs
from .sensors import SensorModel

# (and, loaded on first use: KheperaEnv from cgps_sim.env, the task envs from cgps_sim.tasks)
__all__ = ["Arena", "ArenaError", "RobotSpec", "SensorModel", "ENV_IDS", "list_arenas", "load_arena",
           "register_envs"]

_LAZY = {"KheperaEnv": "env", "KheperaTaskEnv": "tasks", "KheperaAvoidEnv": "tasks", "KheperaDarkEnv": "tasks",
         "KheperaWallEnv": "tasks"}


def __getattr__(name):
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(f".{_LAZY[name]}", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


register_envs()
