"""The paper's three tasks: what SELECT ACTION is rewarded for, and how a run is measured.

"Performance of the system": collision avoidance (collisions per 100
tournament cycles, Table 2), hiding in the dark (seconds in a dark area per
100 cycles, out of 120, Table 3) and wall following (the number of times the
robot exits a 4 cm band between itself and the wall).

A task sees each evaluation (cgps.robot.behaviours.Evaluation) once, in order, and
returns two numbers: the reward of SELECT ACTION for it (higher is better),
and its contribution to the task's measure over the current window.  Each
task also reports a secondary figure, so that trivial solutions show (a
robot that stands still has no collisions and never leaves the wall band).
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np

from .behaviours import (_total, AMB, AMB_BRIGHT, BUMP_PAIN, DIST_L, DIST_R, DEFAULT_PRIMITIVES, PROX, Evaluation,
                         forward_straight, speed_straight)

#: Width of the wall-following band: "the number of times when the robot exits
#: a narrow space (4 cm) between the robot and the wall" (paper, Performance).
WALL_BAND_MM = 40.0
#: Khepera speed unit: 8 mm/s per unit of motor command (Khepera manual).
MM_PER_S_PER_UNIT = 8.0
#: Encoder resolution: 0.08 mm per pulse (Khepera manual).
MM_PER_PULSE = 0.08


class Task:
    """A task: SELECT ACTION's reward and the window measure."""

    name: ClassVar[str] = ""
    #: The measure, as it is named in results.json.
    metric: ClassVar[str] = ""
    #: Whether a lower measure is better (collisions, exits) or a higher one.
    lower_is_better: ClassVar[bool] = True
    #: The secondary figure reported beside the measure.
    secondary: ClassVar[str] = "mm travelled"
    #: The honest measures (cgps.robot.measures.MEASURES) that are the metric and the secondary figure.
    measure_key: ClassVar[str] = "collisions"
    secondary_key: ClassVar[str] = "mm_travelled"
    #: The wall band's width (mm) for the band measures.
    band_mm: ClassVar[float] = WALL_BAND_MM
    #: The primitives SELECT ACTION chooses from in this task's experiment, by
    #: default (the controller's ``primitives`` overrides it; all four is
    #: cgps.robot.behaviours.DEFAULT_PRIMITIVES).  The paper's experiments each
    #: exercise a few: collision avoidance "and the action selection mechanism
    #: underlying it", wall following "a combination of obstacle avoiding and
    #: obstacle seeking behavior".
    primitives: ClassVar[tuple[str, ...]] = DEFAULT_PRIMITIVES
    #: Whether SELECT ACTION picks the primitive at every evaluation (True) or
    #: once per 10-evaluation period (the controller's ``repick`` overrides it).
    repick: ClassVar[bool] = False
    #: Share of an evaluation's bump pain also charged to the primitive
    #: individual in control just before it (the controller's ``carry_pain``
    #: overrides it; see cgps.robot.controller.CARRY_PAIN).
    carry_pain: ClassVar[float] = 0.0

    def reset(self) -> None:
        """Forget the state carried between evaluations (a new run or a new arena)."""

    def observe(self, ev: Evaluation) -> tuple[float, float, float]:
        """(reward for SELECT ACTION, contribution to the measure, to the secondary figure)."""
        raise NotImplementedError  # pragma: no cover

    def state_dict(self) -> dict[str, Any]:
        return {}

    def load_state_dict(self, d: dict[str, Any]) -> None:
        pass

    @staticmethod
    def travelled_mm(ev: Evaluation) -> float:
        """Distance the wheels rolled during the evaluation, from the encoders."""
        dl = abs(int(ev.after[DIST_L]) - int(ev.before[DIST_L]))
        dr = abs(int(ev.after[DIST_R]) - int(ev.before[DIST_R]))
        return 0.5 * (dl + dr) * MM_PER_PULSE


#: SELECT ACTION's rewards are in units of one evaluation at full forward
#: speed; a bump costs this many of them, being pressed against a wall three.
#: (Measured 100, avoid task, collisions in the last 3 windows: seeds 200-215
#: 7.7 -> 6.1, seeds 300-315 11.0 -> 9.2, but seeds 0-5 13.7 -> about 25: no
#: better over the 38 seeds, so not taken.)
SELECT_BUMP_COST = 30.0
SELECT_CONTACT_COST = 3.0
#: ... and standing (pleasure below IDLE_BELOW, out of 40) this much (off:
#: measured with 2 and a bump cost of 100, more collisions than without).
SELECT_IDLE_COST = 0.0
IDLE_BELOW = 4.0


class CollisionAvoidance(Task):
    """Collision avoidance (Table 2): the measure is the bumps in the window.

    SELECT ACTION's reward per evaluation: straight motion (0..1, 1 = both
    wheels at full speed, ahead or back), minus SELECT_BUMP_COST per bump and
    SELECT_CONTACT_COST while touching, minus the summed proximity / 8000.
    Moving counts, so standing still is not the answer.
    """

    name = "avoid"
    metric = "collisions"
    lower_is_better = True
    primitives = ("go_ahead", "avoid_obstacle")
    #: The fast individual that drives the robot into a wall it cannot see in
    #: time shares the bump with its successor (measured, population 20, seeds
    #: 0-5: collisions from cycle 800 on 12.75, 6, 8.75 -> 5.5, 3.75, 5.5 per
    #: 100 cycles; in the dark and wall tasks it made things worse: 70 -> 29 s
    #: in the dark, 15 -> 28 exits, so there it is off).
    carry_pain = 1.0

    def observe(self, ev):
        pleasure = speed_straight(ev.speeds)  # 0..40; / 40: straight motion, ahead or back, 0..1
        idle = pleasure < IDLE_BELOW
        reward = pleasure / 40.0 - SELECT_BUMP_COST * ev.bumps - SELECT_IDLE_COST * idle \
            - SELECT_CONTACT_COST * bool(ev.info.get("in_contact", False)) \
            - _total(ev.after[PROX]) / 8000.0
        return reward, float(ev.bumps), self.travelled_mm(ev)


#: SELECT ACTION's pay per second in the dark (dark task).
SELECT_DARK_PAY = 10.0
#: Whether SELECT ACTION is paid for the change of the time in the dark (True) or for the time itself.
SELECT_DARK_CHANGE = True


class HideInDark(Task):
    """Hiding in the dark (Table 3): seconds spent in a dark area in the window.

    One point per second in the dark (info["dark_time"]); 100 cycles are 120 s,
    so 120 is the maximum.  SELECT ACTION's reward: 10 per second in the dark
    plus the mean ambient reading / 50 (a gradient before it gets there),
    minus a bump penalty.
    """

    name = "dark"
    metric = "seconds in the dark"
    measure_key = "dark_s"
    lower_is_better = False
    primitives = ("avoid_obstacle", "find_dark")

    def __init__(self):
        self.was_dark = 0.0

    def reset(self):
        self.was_dark = 0.0

    def observe(self, ev):
        dark = float(ev.info.get("dark_time", 0.0))
        amb_gain = ((_total(ev.after[AMB]) - _total(ev.before[AMB])) / 8.0) / AMB_BRIGHT
        if SELECT_DARK_CHANGE:
            # the change of the time in the dark from the evaluation before: entering pays,
            # leaving costs, staying (in the dark or the light) is 0, whoever brought it there
            reward = SELECT_DARK_PAY * (dark - self.was_dark) + amb_gain
        else:
            reward = SELECT_DARK_PAY * dark + (_total(ev.after[AMB]) / 8.0) / AMB_BRIGHT
        self.was_dark = dark
        reward -= BUMP_PAIN / 4 * ev.bumps
        return reward, dark, self.travelled_mm(ev)

    def state_dict(self):
        return {"was_dark": self.was_dark}

    def load_state_dict(self, d):
        self.was_dark = float(d.get("was_dark", 0.0))


class WallFollowing(Task):
    """Wall following: exits from the 4 cm band between robot and wall.

    The band is info["wall_distance"] <= 40 mm (body edge to the nearest wall
    or obstacle), sampled at the end of each evaluation; an exit is a step
    from inside to outside.  The secondary figure is mm travelled inside the
    band, which a robot that parks or wanders in the open does not collect.
    SELECT ACTION's reward: forward motion while inside the band, minus
    BUMP_PAIN per bump and per exit.
    """

    name = "wall"
    metric = "exits from the wall band"
    lower_is_better = True
    secondary = "mm travelled in the band"
    measure_key = "band_exits"
    secondary_key = "mm_in_band"
    primitives = ("avoid_obstacle", "seek_obstacle")
    #: "Wall following would be an oscillating task switching between obstacle
    #: avoidance and obstacle seeking" (paper): the choice is made at every
    #: evaluation (measured: exits fall 23 -> 15 per 100 cycles, against a flat
    #: 28 -> 13 with one choice per period).
    repick = True

    def __init__(self):
        self.inside = False

    def reset(self):
        self.inside = False

    def observe(self, ev):
        d = ev.info.get("wall_distance")
        inside = d is not None and float(d) <= WALL_BAND_MM
        exited = self.inside and not inside
        self.inside = inside
        moved = forward_straight(ev.speeds)
        reward = (moved if inside else 0.1 * moved) - BUMP_PAIN * (ev.bumps + exited)
        return reward, float(exited), self.travelled_mm(ev) if inside else 0.0

    def state_dict(self):
        return {"inside": self.inside}

    def load_state_dict(self, d):
        self.inside = bool(d["inside"])


TASKS: dict[str, type[Task]] = {t.name: t for t in (CollisionAvoidance, HideInDark, WallFollowing)}


def get_task(name: str | Task) -> Task:
    if isinstance(name, Task):
        return name
    try:
        return TASKS[name]()
    except KeyError:
        raise ValueError(f"unknown task {name!r}; choose from {', '.join(TASKS)}") from None
