"""The learner a user would pick today, as a peer: PPO (stable-baselines3) on the robot's task.

PPO learns on the same simulated Khepera, the same task reward and the same
0.3 s control step as the GP learners, and is measured as they are: the
honest window measures (cgps.robot.measures.MeasureCounter) of the robot's
own life while it learns, one window per 400 steps (100 tournament cycles of
robot time, 120 s), and the same measure per tournament cycle (4 steps, 1.2 s;
``cycle_measures``, what the comparison's finer time to learn is counted on).
Its runs come out in the shape of cgps.robot.experiments.run_one's, so that
``summarize`` makes the same results.json (measures, classes) of them.
Its settings are a ``PPOConfig`` (``cgps compare --ppo-set NAME=VALUE``).

stable-baselines3 and torch are an optional extra (``pip install 'cgps[ppo]'``,
with the CPU build of torch); ``available()`` says whether they are there.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..robot.behaviours import AMB, MAX_SPEED, PROX, PROX_MAX, SPEED_L, SPEED_R, Evaluation
from ..robot.controller import TOURNAMENT_SIZE, WINDOW_CYCLES, Window, env_eval_period, make_env
from ..robot.measures import CycleMeasures, MeasureCounter
from ..robot.tasks import get_task
from .. import common

#: Largest ambient reading (10 bits, Khepera manual), to scale the ambient inputs.
AMB_MAX = 1023


@dataclass(frozen=True)
class PPOConfig:
    """PPO's settings (stable-baselines3's names and defaults but where a field says).

    Tuned for 1,100 cycles (4,400 steps) of robot time on seeds 1000-1011, arenas grey and
    cluttered (docs/results.md, "Time to learn at a finer grain, and the PPO peer"): with
    stable-baselines3's defaults but a 512-step rollout (the peer before: 8 updates in the whole
    run, actions drawn with a deviation of 1, half the action range), collisions a window from
    cycle 200 on, grey 19.6 and cluttered 27.8, no run at three windows running at <= 3; with
    these 5.8 and 5.0, and 10 and 7 of 12 runs there.  A shorter rollout alone changed nothing;
    with a larger step and a narrower deviation grey fell to 6.1 (2 runs there); normalising the
    reward brought 10 of 12 there.  Its robots learn to circle, few floor cells (parked).
    """

    n_steps: int = 128
    """Steps per rollout (stable-baselines3: 2048; 128: 35 updates in 4,400 steps, against 8 with
    512)."""
    batch_size: int = 32
    """Minibatch size of the updates (stable-baselines3: 64)."""
    learning_rate: float = 1e-3
    """Adam's step size (stable-baselines3: 3e-4)."""
    n_epochs: int = 10
    """Passes over each rollout."""
    gamma: float = 0.99
    gae_lambda: float = 0.95
    clip_range: float = 0.2
    ent_coef: float = 0.0
    log_std_init: float = -1.0
    """Log of the initial standard deviation of the actions (stable-baselines3: 0, a deviation of
    1, half the action range, so that half the actions drawn are clipped to full speed; -1: 0.37)."""
    net_arch: tuple[int, ...] = (64, 64)
    """Hidden layers of the policy's and the value function's networks."""
    normalize_reward: bool = True
    """Scale the rewards by a running estimate of the returns' deviation (VecNormalize) for
    learning (the task's reward runs from -34 for a bump to 1 for a step ahead); the measures and
    the reward the task pays are unchanged."""
    learn: bool = True
    """False: the control, learning off: the initial policy drives (its actions drawn as while
    learning) for the same robot time, never updated."""

    def __post_init__(self):
        for name in ("n_steps", "batch_size", "n_epochs"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")
        if self.batch_size > self.n_steps:
            raise ValueError(f"batch_size ({self.batch_size}) must be at most n_steps ({self.n_steps})")
        if not self.learning_rate > 0:
            raise ValueError(f"learning_rate must be > 0, got {self.learning_rate}")
        if not 0 < self.gamma <= 1 or not 0 <= self.gae_lambda <= 1:
            raise ValueError(f"gamma must be in (0, 1] and gae_lambda in [0, 1], got {self.gamma}, "
                             f"{self.gae_lambda}")
        if not self.net_arch or min(self.net_arch) < 1:
            raise ValueError(f"net_arch must be one or more layer sizes >= 1, got {self.net_arch}")

    def to_dict(self) -> dict[str, Any]:
        return common.to_dict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> "PPOConfig":
        return common.from_dict(cls, d)


def available() -> bool:
    """Whether stable-baselines3 (and torch) can be imported."""
    try:
        import stable_baselines3  # noqa: F401
        import torch  # noqa: F401
    except ImportError:
        return False
    return True


def _make_wrapper_class():
    import gymnasium as gym
    from gymnasium import spaces

    class TaskEnv(gym.Wrapper):
        """The Khepera env with the task's reward, scaled observations and actions, and window measures.

        Observation: ambient / 1023 (8), proximity / 1023 (8), measured wheel
        speeds / 20 (2), float32.  Action: two numbers in [-1, 1], times
        MAX_SPEED.  Reward: the task's (cgps.robot.tasks, Task.observe), the
        one SELECT ACTION is paid and the memory learner's utility comes from.
        """

        def __init__(self, env, task: str, window_steps: int):
            super().__init__(env)
            self.task = get_task(task)
            self.window_steps = int(window_steps)
            self.observation_space = spaces.Box(-1.0, 1.0, shape=(18,), dtype=np.float32)
            self.action_space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
            self.counter = MeasureCounter()
            self.windows: list[Window] = []
            self.cycles = CycleMeasures(self.task.measure_key)  # the measure per tournament cycle (4 steps)
            self.cycle_measures = self.cycles.per_cycle
            self.steps = 0
            self._frame = None

        @staticmethod
        def scale(frame: np.ndarray) -> np.ndarray:
            f = np.asarray(frame, dtype=np.float32)
            return np.concatenate([f[AMB] / AMB_MAX, f[PROX] / PROX_MAX,
                                   f[[SPEED_L, SPEED_R]] / MAX_SPEED]).clip(-1.0, 1.0)

        def reset(self, *, seed=None, options=None):
            frame, info = self.env.reset(seed=seed, options=options)
            self._frame = np.asarray(frame, dtype=np.int32)
            self.counter.rebase(info)
            self.task.reset()
            return self.scale(self._frame), info

        def step(self, action):
            a = np.clip(np.asarray(action, dtype=np.float32), -1.0, 1.0) * MAX_SPEED
            frame, _, terminated, truncated, info = self.env.step(a)
            frame = np.asarray(frame, dtype=np.int32)
            ev = Evaluation(self._frame, frame, a, info)
            reward, _, _ = self.task.observe(ev)
            self.counter.update(info, self._frame, frame, env_eval_period(self.env), self.task.band_mm)
            self._frame = frame
            self.steps += 1
            if self.steps % self.window_steps == 0:
                m = self.counter.take()
                start = (self.steps - self.window_steps) // TOURNAMENT_SIZE
                self.windows.append(Window(start, m[self.task.measure_key], m[self.task.secondary_key],
                                           [1.0], m))
            if self.steps % TOURNAMENT_SIZE == 0:
                self.cycles.record(self.windows, self.counter)
            return self.scale(frame), float(reward), terminated, truncated, info

    return TaskEnv


def task_env(task: str = "avoid", arena: str = "default", window_cycles: int = WINDOW_CYCLES):
    """The gymnasium env PPO learns on: the simulated Khepera with ``task``'s reward."""
    return _make_wrapper_class()(make_env(arena), task, window_cycles * TOURNAMENT_SIZE)


def run_ppo(task: str = "avoid", seed: int = 0, cycles: int = 1000, arena: str = "default",
            window_cycles: int = WINDOW_CYCLES, threads: int = 1,
            config: PPOConfig | None = None) -> dict[str, Any]:
    """One PPO run for ``cycles`` + one window of robot time; a run record as experiments.run_one's."""
    config = config or PPOConfig()
    if not available():
        raise RuntimeError("the PPO peer needs the 'ppo' extra: pip install 'cgps[ppo]' "
                           "(stable-baselines3 and the CPU build of torch)")
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    torch.set_num_threads(threads)
    t0 = time.perf_counter()
    env = task_env(task, arena, window_cycles)
    try:
        env.reset(seed=seed)
        c = config
        learn_env = env
        if c.normalize_reward:
            learn_env = VecNormalize(DummyVecEnv([lambda: env]), norm_obs=False, norm_reward=True,
                                     gamma=c.gamma)
        model = PPO("MlpPolicy", learn_env, n_steps=c.n_steps, batch_size=c.batch_size,
                    learning_rate=c.learning_rate, n_epochs=c.n_epochs, gamma=c.gamma,
                    gae_lambda=c.gae_lambda, clip_range=c.clip_range, ent_coef=c.ent_coef,
                    policy_kwargs={"net_arch": list(c.net_arch), "log_std_init": c.log_std_init},
                    seed=seed, verbose=0, device="cpu")
        steps = (cycles + window_cycles) * TOURNAMENT_SIZE
        if c.learn:
            model.learn(total_timesteps=steps)
        else:  # the control: the same policy, sampled as PPO samples it, never updated
            obs, _ = env.reset(seed=seed)
            for _ in range(steps):
                action, _ = model.predict(obs, deterministic=False)
                obs, _, terminated, truncated, _ = env.step(action)
                if terminated or truncated:
                    obs, _ = env.reset()
        # PPO stops at a multiple of its rollout: windows past the budget are not counted
        n_win = steps // (window_cycles * TOURNAMENT_SIZE)
        wins = env.windows[:n_win]
        return {
            "seed": seed,
            "measures": [w.measure for w in wins],
            "window_measures": [w.measures for w in wins],
            "cycle_measures": env.cycle_measures[:n_win * window_cycles],
            "window_s": window_cycles * TOURNAMENT_SIZE * env_eval_period(env.env),
            "secondary": [w.secondary for w in wins],
            "primitive_share": [[1.0] for _ in wins],
            "primitives": ["ppo"],
            "sim_seconds": env.steps * env_eval_period(env.env),
            "wall_seconds": time.perf_counter() - t0,
            "trace": None,
        }
    finally:
        env.close()
