"""The paper's three tasks as gymnasium environments: collision avoidance, hiding in the dark, wall following.

Each is a `KheperaEnv` whose step is one evaluation of the on-line system
(EVAL_TICKS = 30 ticks of 10 ms, 0.3 s) and whose reward and `info` say how
the task goes.  They are registered as ``cgps/KheperaAvoid-v0``,
``cgps/KheperaDark-v0`` and ``cgps/KheperaWall-v0`` (on ``import cgps_sim``
and on ``import cgps``)::

    import gymnasium as gym, cgps
    env = gym.make("cgps/KheperaAvoid-v0")          # actions in [-1, 1], 400 steps an episode
    obs, info = env.reset(seed=0)
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
    info["measure"], info["collisions"], info["reward_terms"]

The rewards are built on the simulator's own per-tick counters (the `info` of
`KheperaEnv`, see `cgps_sim.measures`): nothing is recounted here.  Per step,
with ``vl, vr`` the wheels' measured speeds at its end (the frame's
speed_left, speed_right) and ``V`` the top speed (``max_speed`` units), and a
``d`` prefix meaning "the change of this cumulative counter over the step":

- avoid: ``r = max(0, (vl + vr) / 2V) * (1 - |vl - vr| / 2V) - bump_cost * bumps
  - contact_cost * d contact_s / T`` (T = 0.3 s: the share of the step spent
  touching); forward speed and straightness pay, collisions and contact cost.
  Measure: ``collisions``.
- dark: ``r = d dark_s / T + shaping * (mean ambient - AMBIENT_BRIGHT) /
  (AMBIENT_DARK - AMBIENT_BRIGHT) - bump_cost * bumps``; the time in the dark
  pays, the ambient light read by the 8 sensors (about 50 bright .. 500 dark)
  guides the way there.  Measure: ``dark_s``.
- wall: ``r = d mm_in_band / (V * 8 mm/s * T) - exit_cost * d band_exits -
  bump_cost * bumps``; moving inside the band (body edge within
  ``wall_band_mm`` = 40 mm of a wall or obstacle) pays 1 per step at full
  speed, each exit from it and each collision costs.  Measure: ``band_exits``.

Episodes never terminate (the tasks go on) and are truncated after
``max_steps`` (EPISODE_STEPS = 400 steps: 100 tournament cycles of four
evaluations, 120 s, the window of the paper's Tables 2 and 3).

Besides the base env's, `info` holds ``task`` (its name), ``measure`` (the
task's measure since reset, as the paper counts it), and ``reward_terms``
(the reward's parts, which sum to it).

Options: ``normalize_actions`` (default True): actions in [-1, 1], scaled to
+-max_speed (then rounded to the integer speed units the motors take; False:
actions in speed units, as `KheperaEnv`). ``normalize_obs`` (default False):
a float32 observation of 18 values in [0, 1] or [-1, 1] (ambient / 1023,
proximity / 1023, measured speeds / max_speed) instead of the 20-int frame,
whose two encoder counts only grow.
"""
from __future__ import annotations

from typing import Any, ClassVar

import numpy as np
from gymnasium import spaces

from . import khepera as K
from .env import KheperaEnv
from .frame import AMBIENT, N_SENSORS, PROXIMITY, SPEED_LEFT, SPEED_RIGHT
from .registration import EPISODE_STEPS, EVAL_TICKS  # defined there, beside the ids that use them
from .sensors import AMBIENT_BRIGHT, AMBIENT_DARK


class KheperaTaskEnv(KheperaEnv):
    """A task on the simulated Khepera: one evaluation per step, a reward, the task's measure in info.

    Keyword arguments are those of `KheperaEnv` (arena, mode, noise, seed,
    render_mode, wall_band_mm, ...; ``ticks_per_step`` defaults to EVAL_TICKS and
    ``max_steps`` to EPISODE_STEPS), plus ``normalize_actions``, ``normalize_obs``
    and the task's reward weights (see the subclasses and the module docstring).
    """

    #: The task's name (as `cgps run TASK` calls it).
    task: ClassVar[str] = ""
    #: The cumulative info counter that is the task's measure.
    measure_key: ClassVar[str] = ""

    def __init__(self, *, normalize_actions: bool = True, normalize_obs: bool = False,
                 ticks_per_step: int = EVAL_TICKS, max_steps: int | None = EPISODE_STEPS, **kwargs):
        super().__init__(ticks_per_step=ticks_per_step, max_steps=max_steps, **kwargs)
        self.normalize_actions = bool(normalize_actions)
        self.normalize_obs = bool(normalize_obs)
        if self.normalize_actions:
            self.action_space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        if self.normalize_obs:
            low = np.array([0.0] * (2 * N_SENSORS) + [-1.0, -1.0], dtype=np.float32)
            self.observation_space = spaces.Box(low, np.ones(2 * N_SENSORS + 2, np.float32), dtype=np.float32)
        self._last: dict[str, float] = {}

    # -------------------------------------------------------------- gym API
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        obs, info = super().reset(seed=seed, options=options)
        self._last = self._counters(info)
        return self._observe(obs), self._task_info(info, {})

    def step(self, action):
        if self.normalize_actions:
            try:
                a = np.clip(np.asarray(action, dtype=float).reshape(2), -1.0, 1.0)
            except (TypeError, ValueError):
                raise ValueError(f"action must be two numbers in [-1, 1], got {action!r}") from None
            action = a * self.spec_robot.max_speed
        obs, _, terminated, truncated, info = super().step(action)
        now = self._counters(info)
        delta = {k: now[k] - self._last.get(k, 0.0) for k in now}
        self._last = now
        terms = self.reward_terms(obs, info, delta)
        reward = float(sum(terms.values()))
        return self._observe(obs), reward, terminated, truncated, self._task_info(info, terms)

    def set_state(self, state: dict):
        super().set_state(state)
        self._last = self._counters(self._info())

    # ------------------------------------------------------------ the task
    def reward_terms(self, obs: np.ndarray, info: dict[str, Any], delta: dict[str, float]) -> dict[str, float]:
        """The reward's parts for the step that gave `obs` and `info` (delta: the change of
        each cumulative counter over it)."""
        raise NotImplementedError  # pragma: no cover

    @property
    def step_s(self) -> float:
        """Seconds of robot time in one step (0.3 by default)."""
        return self.ticks_per_step * self.spec_robot.tick_s

    def _speeds(self, obs) -> tuple[float, float]:
        V = float(self.spec_robot.max_speed)
        return float(obs[SPEED_LEFT]) / V, float(obs[SPEED_RIGHT]) / V

    @staticmethod
    def _counters(info) -> dict[str, float]:
        return {k: float(info[k]) for k in ("collisions", "contact_s", "mm_travelled", "dark_s", "band_exits",
                                             "mm_in_band")}

    def _task_info(self, info: dict, terms: dict) -> dict:
        info["task"] = self.task
        info["measure"] = info[self.measure_key]
        info["reward_terms"] = dict(terms)
        return info

    def _observe(self, obs: np.ndarray) -> np.ndarray:
        if not self.normalize_obs:
            return obs
        out = np.empty(2 * N_SENSORS + 2, dtype=np.float32)
        out[AMBIENT] = obs[AMBIENT] / K.AMBIENT_MAX
        out[PROXIMITY] = obs[PROXIMITY] / K.PROXIMITY_MAX
        out[2 * N_SENSORS:] = np.clip(obs[[SPEED_LEFT, SPEED_RIGHT]] / self.spec_robot.max_speed, -1.0, 1.0)
        return out


class KheperaAvoidEnv(KheperaTaskEnv):
    """Collision avoidance (the paper's Table 2): drive fast and straight, touch nothing.

    ``r = max(0, (vl + vr) / 2V) * (1 - |vl - vr| / 2V) - bump_cost * bumps - contact_cost * d contact_s / T``
    (vl, vr the measured wheel speeds, V the top speed, T the step's 0.3 s).
    A step at full speed straight ahead earns 1. info["measure"]: ``collisions``
    (a contact's start plus one per further full second of it).

    bump_cost: cost of one collision, in steps at full speed (default 10).
    contact_cost: cost of a whole step in contact (default 1).
    """

    task = "avoid"
    measure_key = "collisions"

    def __init__(self, *, bump_cost: float = 10.0, contact_cost: float = 1.0, **kwargs):
        super().__init__(**kwargs)
        self.bump_cost, self.contact_cost = float(bump_cost), float(contact_cost)

    def reward_terms(self, obs, info, delta):
        l, r = self._speeds(obs)
        return {"forward": max(0.0, 0.5 * (l + r)) * (1.0 - 0.5 * abs(l - r)),
                "collisions": _cost(self.bump_cost, info["bumps"]),
                "contact": _cost(self.contact_cost, delta["contact_s"] / self.step_s)}


class KheperaDarkEnv(KheperaTaskEnv):
    """Hiding in the dark (the paper's Table 3): be in a dark area.

    ``r = d dark_s / T + shaping * clip((mean ambient - AMBIENT_BRIGHT) / (AMBIENT_DARK - AMBIENT_BRIGHT), 0, 1)
    - bump_cost * bumps``: a whole step in the dark earns 1, the ambient light the
    sensors read (about 50 bright .. 500 dark) a little on the way.
    info["measure"]: ``dark_s`` (seconds in a dark area since reset; 120 at most
    in an episode of 400 steps).

    shaping: weight of the ambient-light term (default 0.1).
    bump_cost: cost of one collision (default 1).
    """

    task = "dark"
    measure_key = "dark_s"

    def __init__(self, *, shaping: float = 0.1, bump_cost: float = 1.0, **kwargs):
        super().__init__(**kwargs)
        self.shaping, self.bump_cost = float(shaping), float(bump_cost)

    def reward_terms(self, obs, info, delta):
        amb = float(np.mean(obs[AMBIENT]))
        gloom = min(1.0, max(0.0, (amb - AMBIENT_BRIGHT) / (AMBIENT_DARK - AMBIENT_BRIGHT)))
        return {"dark": delta["dark_s"] / self.step_s, "ambient": self.shaping * gloom,
                "collisions": _cost(self.bump_cost, info["bumps"])}


class KheperaWallEnv(KheperaTaskEnv):
    """Wall following (the paper's exits from a 4 cm band): move along walls, inside the band.

    ``r = d mm_in_band / (V * 8 mm/s * T) - exit_cost * d band_exits - bump_cost * bumps``:
    a whole step at full speed inside the band (body edge within ``wall_band_mm``,
    40 mm, of a wall or obstacle) earns 1. info["measure"]: ``band_exits``.

    exit_cost: cost of leaving the band (default 5).
    bump_cost: cost of one collision (default 5).
    """

    task = "wall"
    measure_key = "band_exits"

    def __init__(self, *, exit_cost: float = 5.0, bump_cost: float = 5.0, **kwargs):
        super().__init__(**kwargs)
        self.exit_cost, self.bump_cost = float(exit_cost), float(bump_cost)

    def reward_terms(self, obs, info, delta):
        full = self.spec_robot.max_speed * self.speed_unit_mm_s * self.step_s  # mm in a step at full speed
        return {"band": delta["mm_in_band"] / full, "exits": _cost(self.exit_cost, delta["band_exits"]),
                "collisions": _cost(self.bump_cost, info["bumps"])}


def _cost(weight: float, amount: float) -> float:
    """A reward term of -weight * amount (0.0, not -0.0, when nothing happened)."""
    return -weight * amount if amount else 0.0


#: Task name -> its environment class.
TASK_ENVS: dict[str, type[KheperaTaskEnv]] = {c.task: c for c in (KheperaAvoidEnv, KheperaDarkEnv, KheperaWallEnv)}
