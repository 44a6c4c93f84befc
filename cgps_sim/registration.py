"""The gymnasium ids of the simulated Khepera, registered by entry-point strings (nothing heavy imported).

`register_envs()` runs on ``import cgps_sim`` and on ``import cgps``; the
environment's module (and pybullet) is imported by ``gym.make``, not before.
"""
from __future__ import annotations

#: docs/design.md "Time model": one evaluation is 0.3 s, 30 ticks of 10 ms.
EVAL_TICKS = 30
#: 100 tournament cycles of 4 evaluations: the 120 s window of the paper's Tables 2 and 3.
EPISODE_STEPS = 400

#: id -> (entry point, default keyword arguments).  ``cgps/Khepera-v0`` steps one
#: 10 ms tick; ``cgps/KheperaEval-v0`` one evaluation (30 ticks, 0.3 s), as the
#: on-line GP system uses it; the task ids are cgps_sim.tasks (a reward, EPISODE_STEPS an episode).
ENV_IDS: dict[str, tuple[str, dict]] = {
    "cgps/Khepera-v0": ("cgps_sim.env:KheperaEnv", {}),
    "cgps/KheperaPhysics-v0": ("cgps_sim.env:KheperaEnv", {"mode": "physics"}),
    "cgps/KheperaEval-v0": ("cgps_sim.env:KheperaEnv", {"ticks_per_step": EVAL_TICKS}),
    "cgps/KheperaAvoid-v0": ("cgps_sim.tasks:KheperaAvoidEnv", {}),
    "cgps/KheperaDark-v0": ("cgps_sim.tasks:KheperaDarkEnv", {}),
    "cgps/KheperaWall-v0": ("cgps_sim.tasks:KheperaWallEnv", {}),
}


def register_envs() -> None:
    """Register every id of ENV_IDS with gymnasium (an id already registered is left alone)."""
    import gymnasium as gym

    for env_id, (entry_point, kwargs) in ENV_IDS.items():
        if env_id not in gym.registry:
            gym.register(id=env_id, entry_point=entry_point, kwargs=dict(kwargs))
