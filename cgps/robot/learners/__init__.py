"""Learners that drive the robot: the paper's on-line GP (cgps.robot.controller) and the memory-based one.

``make_learner(name, env, task, config, seed)`` builds either by name, so that
the experiments, ``cgps run`` and ``cgps reproduce`` take ``--learner``.
"""

from __future__ import annotations

from typing import Any

#: The learners by name; "online" is the paper's and the default.
LEARNERS = ("online", "memory")


def default_config(name: str):
    """The default configuration object of learner ``name``."""
    if name == "online":
        from ..controller import ControllerConfig
        return ControllerConfig()
    if name == "memory":
        from .memory import MemoryConfig
        return MemoryConfig()
    raise ValueError(f"unknown learner {name!r}; choose from {', '.join(LEARNERS)}")


def config_from_dict(name: str, d: dict[str, Any] | None):
    """Learner ``name``'s configuration from its ``to_dict()`` (None: the default)."""
    if d is None:
        return default_config(name)
    if name == "online":
        from ..controller import ControllerConfig
        return ControllerConfig.from_dict(d)
    if name == "memory":
        from .memory import MemoryConfig
        return MemoryConfig.from_dict(d)
    raise ValueError(f"unknown learner {name!r}; choose from {', '.join(LEARNERS)}")


def make_learner(name: str, env, task, config=None, seed: int = 0):
    """A learner of kind ``name`` ("online" or "memory") driving ``env`` for ``task``."""
    if name == "online":
        from ..controller import OnlineController
        return OnlineController(env, task, config, seed=seed)
    if name == "memory":
        from .memory import MemoryLearner
        return MemoryLearner(env, task, config, seed=seed)
    raise ValueError(f"unknown learner {name!r}; choose from {', '.join(LEARNERS)}")


def learner_from_state_dict(env, d: dict[str, Any]):
    """A learner resumed from its ``state_dict()`` (its kind is recorded in it)."""
    if d.get("learner") == "memory":
        from .memory import MemoryLearner
        return MemoryLearner.from_state_dict(env, d)
    from ..controller import OnlineController
    return OnlineController.from_state_dict(env, d)


#: Under ``--realtime`` the memory learner learns until this share of the
#: evaluation period has gone by since the step began (the rest is left for
#: the pacing, the progress bar and the odd slow step: with 0.8 the worst of
#: 200 steps took 316 ms on a shared, loaded machine).
REALTIME_SHARE = 0.6


def pace_for_realtime(learner) -> None:
    """Let a learner fill each step's real-time budget (the memory learner; the on-line one has none)."""
    import dataclasses

    if getattr(learner, "config", None) is not None and hasattr(learner.config, "step_budget_s"):
        learner.config = dataclasses.replace(learner.config,
                                             step_budget_s=REALTIME_SHARE * learner.eval_period)


def config_class(name: str) -> type:
    """The configuration dataclass of learner ``name``."""
    return type(default_config(name))
