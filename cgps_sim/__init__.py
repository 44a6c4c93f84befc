"""sim: a Khepera robot in pybullet (never imports cgps)."""
import gymnasium as _gym

from .arena import Arena, ArenaError, list_arenas, load_arena
from .env import KheperaEnv
from .khepera import RobotSpec
from .sensors import SensorModel

__all__ = ["Arena", "ArenaError", "KheperaEnv", "RobotSpec", "SensorModel", "list_arenas", "load_arena"]

_IDS = {
    "cgps/Khepera-v0": {},
    "cgps/KheperaPhysics-v0": {"mode": "physics"},
    "cgps/KheperaEval-v0": {"ticks_per_step": 30},
}
for _id, _kw in _IDS.items():
    if _id not in _gym.registry:
        _gym.register(id=_id, entry_point="cgps_sim.env:KheperaEnv", kwargs=_kw)
