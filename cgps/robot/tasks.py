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

from dataclasses import dataclass

import numpy as np

from .behaviours import (_total, AMB, AMB_BRIGHT, DIST_L, DIST_R, DEFAULT_PRIMITIVES, PROX, Evaluation,
                         follow_pay, forward_motion, forward_straight, lightness, own_config, speed_straight,
                         stillness)
from .measures import MM_PER_PULSE

#: Width of the wall-following band: "the number of times when the robot exits
#: a narrow space (4 cm) between the robot and the wall" (paper, Performance).
WALL_BAND_MM = 40.0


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
    #: The wall band's width (mm); the controller sets it from the env (its wall_band_mm).
    band_mm: float = WALL_BAND_MM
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
    #: Whether SELECT ACTION's programs see the primitives' last fitness values (the controller's
    #: ``select_fitness`` overrides it; False: those inputs read 0).
    select_fitness: ClassVar[bool] = True
    #: The frozen dataclass of the task's reward-shaping numbers; an instance's are ``self.config``.
    Config: ClassVar[type | None] = None

    def __init__(self, config=None):
        self.config = own_config(self, config)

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


@dataclass(frozen=True)
class AvoidTaskConfig:
    """SELECT ACTION's reward in the avoid task, in units of one evaluation at full forward speed."""

    bump_cost: float = 30.0
    """Cost per collision (measured 100: no better over 38 seeds, docs/results.md)."""
    contact_cost: float = 3.0
    """Cost per evaluation that ends pressed against a wall."""
    idle_cost: float = 0.0
    """Cost per evaluation standing (pleasure below ``idle_below``; off: measured with 2 and a bump
    cost of 100, more collisions than without)."""
    idle_below: float = 4.0
    """Pleasure (out of 40) below which the robot counts as standing."""
    proximity_cost: float = 1.0 / 8000.0
    """Cost per unit of the summed proximity after the evaluation (0..8184)."""
    backing_pay: float = 1.0
    """Share of its straight motion (speed_straight) that backing (measured l + r < 0) is paid:
    1: as much as driving ahead; 0: nothing; -1: it costs what driving ahead pays."""
    straight_pay: float = 1.0
    """Weight of the straight motion (speed_straight / 40, 0..1 an evaluation) in the reward
    (1: the old reward; 0: with ``net_pay``, net displacement rather than wheel speed)."""
    net_pay: float = 0.0
    """Pay per mm of the net displacement the robot makes over the period of SELECT ACTION's
    individual in control (Evaluation.period_away_mm, by the robot's own wheel encoders: each
    evaluation is paid for how much farther it took the robot from where the period began).
    The straight motion pays a shuttle straight at a wall and back as much as a run across the
    room; net displacement pays it about nothing.  1/48 pays a straight run at full speed (48 mm
    an evaluation) as much again as the straight motion does.  0: off (the old reward)."""
    cell_pay: float = 0.0
    """Pay for an evaluation that enters a fresh floor cell of the robot's own map
    (Evaluation.new_cell): covering ground pays, shuttling or circling on a spot does not after its
    first pass.  At full speed about one cell every two evaluations: 1 pays half again what the
    straight motion does there.  0: off."""


class CollisionAvoidance(Task):
    """Collision avoidance (Table 2): the measure is the bumps in the window.

    SELECT ACTION's reward per evaluation: straight motion (0..1, 1 = both
    wheels at full speed, ahead or back), minus bump_cost per collision and
    contact_cost while touching, minus the summed proximity * proximity_cost
    (AvoidTaskConfig).  Moving counts, so standing still is not the answer.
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
    Config = AvoidTaskConfig

    def observe(self, ev):
        c = self.config
        pleasure = speed_straight(ev.speeds)  # 0..40; / 40: straight motion, ahead or back, 0..1
        idle = pleasure < c.idle_below
        if ev.speeds[0] + ev.speeds[1] < 0:
            pleasure *= c.backing_pay
        reward = c.straight_pay * pleasure / 40.0 + c.net_pay * ev.period_away_mm + c.cell_pay * ev.new_cell \
            - c.bump_cost * ev.bumps - c.idle_cost * idle \
            - c.contact_cost * bool(ev.info.get("in_contact", False)) \
            - _total(ev.after[PROX]) * c.proximity_cost
        return reward, float(ev.bumps), self.travelled_mm(ev)


@dataclass(frozen=True)
class DarkTaskConfig:
    """SELECT ACTION's reward in the dark task."""

    dark_pay: float = 10.0
    """Pay per second in the dark (or per second of its change, with ``pay_change``)."""
    pay_change: bool = True
    """Pay the change of the time in the dark from the evaluation before (entering pays, leaving
    costs, staying is 0, whoever brought the robot there) plus the darkness's increase / 50; else
    the time itself plus the darkness / 50.  Measured, seeds 1000-1015: 58 against 43 s in the
    dark over the last 3 windows (docs/results.md)."""
    bump_cost: float = 0.0
    """Cost per collision.  Off: the primitives feel their own bump pain.  With 50, SELECT ACTION
    learned to avoid FIND DARK, whose young programs bump (0.9 collisions per 3 s period against
    0.2 with AVOID; seeds 1000-1007), so FIND DARK ran 17-32 tournaments in 1,100 cycles and never
    learned.  With the light inputs and the choice at every evaluation, seeds 1000-1023: SELECT
    ACTION's programs choose FIND DARK at the end in 39 % of the cases against 25 % with 50; the
    seconds in the dark in the last window, 30.6 against 32.9, are equal within the noise
    (docs/results.md)."""
    still_pay: float = 30.0
    """Pay per second stood still in the dark (scaled by 1 - (|l| + |r|) / 40 of the measured wheels).
    The change of the time in the dark summed over a 3 s period is only where the robot ends up, so a
    choice that drives on inside a dark place earned as much as one that stands, and handed the next
    period a robot nearer the edge.  Measured, seeds 1000-1023 (default 1000-1047), last window,
    0 -> 30: default 36.2 -> 55.8 s (runs at 60 s or more 11 -> 22 of 48), grey 35.1 -> 55.2,
    dark_rooms 55.5 -> 77.3, open_round 19.7 -> 18.5, corridors 2.5 -> 3.9 (docs/results.md).
    With FIND DARK's pains off in the dark (FindDarkConfig.pain_in_dark 0), seeds 1000-1011 on
    gen:102, cluttered, grey, gen:rooms:110 and gen:open:111, 10 / 30 / 60: 60.4 / 57.0 / 50.0 s at
    cycle 1000, within the noise: kept (docs/results.md, "Hiding in the dark, session 5")."""
    select_margin: float = 1.0
    """SELECT ACTION's replace_margin in this task (cgps.gp.population.GPConfig; the controller's
    ``select_gp`` takes it when that is None): a match won by this much reward or less is a draw,
    its loser is kept (0: every loser replaced, the paper).  In the light both choices earn about
    nothing (a 3 s stint gets the robot about 20 mm nearer or farther from the dark, whoever
    drives): 75 % of SELECT ACTION's matches there were decided by less than 0.5, the contestant
    with more FIND DARK won 49 % of them, and its population drifted, in some runs to AVOID before
    the robot had found the dark once, never to come back.  Measured, 0 -> 1, seconds in the dark
    at cycle 1000 (paper's protocol), seeds 1000-1011 and 1012-1023 on default, dark_rooms,
    gen:111, gen:113, gen:115, gen:117, gen:118, gen:119 and open_round (216 runs): mean of the 18
    figures 61.3 -> 71.6 s, runs at 60 s or more 99 -> 122 (docs/results.md, "Hiding in the dark,
    session 6")."""
    follow_pay: float = 0.2
    """Pay per evaluation of SEEK OBSTACLE's "follow" pay (the forward motion along a wall near the
    follower's line, behaviours.follow_pay, up to 12) times how light it is (behaviours.lightness):
    in the light, where nothing else tells SELECT ACTION's choices apart (its matches there are
    draws under ``select_margin``), the one that covers the floor along the walls is paid (up to
    24 a 3 s stint, against about 90 for standing in the dark).  0: none.  Measured with
    FindDarkConfig.follow_gain 3, seconds in the dark at cycle 1000 (paper's protocol), 0 -> 0.2:
    seeds 1000-1011, nine far-start corridors-family arenas 68.7 -> 71.5 s, default, dark_rooms,
    cluttered, grey, gen:113, gen:128 97.5 -> 103.8; seeds 1012-1023, gen:corridors:105, 133,
    137, 139 52.8 -> 73.4, default 108.0 -> 87.6, cluttered 85.8 -> 100.5 (docs/results.md,
    "Hiding in the dark, session 8")."""


class HideInDark(Task):
    """Hiding in the dark (Table 3): seconds spent in a dark area in the window.

    One point per second in the dark (info["dark_time"]); 100 cycles are 120 s,
    so 120 is the maximum.  SELECT ACTION's reward (DarkTaskConfig): 10 per
    second of the change of the time in the dark plus the darkness's increase
    / 50 (or the time and the darkness themselves, ``pay_change`` False),
    plus ``still_pay`` per second stood still in the dark, plus ``follow_pay``
    times SEEK OBSTACLE's follow pay where it is light (driving along walls
    covers the floor where the light has no gradient), minus ``bump_cost``
    per collision (0 by default).
    """

    name = "dark"
    metric = "seconds in the dark"
    measure_key = "dark_s"
    lower_is_better = False
    #: FIND DARK first, so that SELECT ACTION's ties (the first of the largest outputs) go to it.
    #: SELECT ACTION earns about the same in the light whichever primitive it picks, so most of
    #: its tournaments are drift and a run ends with the primitive its population drifted to;
    #: under drift that happens about as often as the primitive's share at the start.  Random
    #: programs pick FIND DARK 33-40 % of the time when it is listed second, 60-67 % first (36 %
    #: of them tie).  Measured, seeds 1000-1023 (default 1000-1047), last window, second -> first:
    #: default 31.9 -> 36.2 s, open_round 9.0 -> 19.7, grey 30.9 -> 35.1, dark_rooms 39.3 -> 55.5,
    #: corridors 6.0 -> 2.5 (docs/results.md).
    primitives = ("find_dark", "avoid_obstacle")
    #: SELECT ACTION picks at every evaluation: with one choice per 3 s period a robot that
    #: enters a dark place with AVOID in control drives on through it (AVOID at 100 mm/s crosses
    #: the default arena's bay in 3 s).  Measured, seeds 1000-1023, last window: 24.6 s with one
    #: choice per period, 30.6 s with a choice per evaluation (docs/results.md).
    repick = True

    Config = DarkTaskConfig

    def __init__(self, config=None):
        super().__init__(config)
        self.was_dark = 0.0

    def reset(self):
        self.was_dark = 0.0

    def observe(self, ev):
        dark = float(ev.info.get("dark_time", 0.0))
        amb_gain = ((_total(ev.after[AMB]) - _total(ev.before[AMB])) / 8.0) / AMB_BRIGHT
        c = self.config
        if c.pay_change:
            # the change of the time in the dark from the evaluation before: entering pays,
            # leaving costs, staying (in the dark or the light) is 0, whoever brought it there
            reward = c.dark_pay * (dark - self.was_dark) + amb_gain
        else:
            reward = c.dark_pay * dark + (_total(ev.after[AMB]) / 8.0) / AMB_BRIGHT
        self.was_dark = dark
        if c.still_pay:
            reward += c.still_pay * dark * stillness(ev.speeds)
        if c.follow_pay:
            reward += c.follow_pay * lightness(ev.after) * follow_pay(ev)
        reward -= c.bump_cost * ev.bumps
        return reward, dark, self.travelled_mm(ev)

    def state_dict(self):
        return {"was_dark": self.was_dark}

    def load_state_dict(self, d):
        self.was_dark = float(d.get("was_dark", 0.0))


@dataclass(frozen=True)
class WallTaskConfig:
    """SELECT ACTION's reward in the wall task."""

    outside_share: float = 0.1
    """Share of the forward motion that pays outside the band (all of it pays inside)."""
    bump_cost: float = 200.0
    """Cost per collision."""
    exit_cost: float = 200.0
    """Cost per exit from the band (as a collision's)."""
    contact_cost: float = 0.0
    """Cost of an evaluation that ends pressed against a wall (0: the old reward)."""
    pay_ahead: bool = True
    """Pay the forward motion as l + r of the measured wheels (at least 0, turning or not) rather than
    forward_straight (2 x min(l, r)), which pays a proportional follower zig-zagging along a wall
    almost nothing: SELECT ACTION's tournaments then preferred AVOID OBSTACLE's straight runs across
    the band.  Measured with SEEK OBSTACLE's "follow" mode, seeds 1000-1011, default arena: learned
    1 -> 5 of 12, median mm along the band 1,865 -> 3,112 (docs/results.md, "Wall following,
    session 4")."""


class WallFollowing(Task):
    """Wall following: exits from the 4 cm band between robot and wall.

    The band is info["wall_distance"] <= 40 mm (body edge to the nearest wall
    or obstacle), sampled at the end of each evaluation; an exit is a step
    from inside to outside.  The secondary figure is mm travelled inside the
    band, which a robot that parks or wanders in the open does not collect.
    SELECT ACTION's reward: forward motion while inside the band (outside_share
    of it outside), minus bump_cost per collision, exit_cost per exit and contact_cost
    per evaluation ending in contact (WallTaskConfig).
    The band's width is the env's (its wall_band_mm, where it says).
    """

    name = "wall"
    metric = "exits from the wall band"
    lower_is_better = True
    secondary = "mm travelled in the band"
    measure_key = "band_exits"
    secondary_key = "mm_in_band"
    #: SEEK OBSTACLE first, so that SELECT ACTION's ties (the first of the largest outputs) go to it,
    #: as FIND DARK's do in the dark task: a SEEK population gets control, and with it tournaments,
    #: from the start, before SELECT ACTION can tell its choosers apart.  Measured with
    #: ``select_fitness`` off, seeds 1000-1011, runs learned of 12, AVOID first -> SEEK first:
    #: cluttered 2 -> 11, grey 1 -> 4, gen:110 3 -> 10, gen:130 1 -> 10 (docs/results.md, "Wall
    #: following, session 5").
    primitives = ("seek_obstacle", "avoid_obstacle")
    #: SELECT ACTION does not see the primitives' last fitness: the value of the primitive not in
    #: control is kept however old, so one bump (-210) or one fast AVOID evaluation (+15) decided the
    #: choice of the identity-like programs for the rest of a run (the other primitive never ran
    #: again to renew it): default arena, seeds 1000-1011, 4 of 12 runs ended so locked
    #: (docs/results.md, "Wall following, session 5").  Without it the choice is a trait of the
    #: program and of what the proximity sensors see.  Measured with SEEK first, seeds 1000-1011,
    #: learned of 12, shown -> not shown: cluttered 7 -> 11, grey 2 -> 4, gen:110 8 -> 10, gen:130
    #: 5 -> 10.
    select_fitness = False
    #: "Wall following would be an oscillating task switching between obstacle
    #: avoidance and obstacle seeking" (paper): the choice is made at every
    #: evaluation (measured: exits fall 23 -> 15 per 100 cycles, against a flat
    #: 28 -> 13 with one choice per period).
    repick = True
    Config = WallTaskConfig

    def __init__(self, config=None):
        super().__init__(config)
        self.inside = False

    def reset(self):
        self.inside = False

    def observe(self, ev):
        d = ev.info.get("wall_distance")
        inside = d is not None and float(d) <= self.band_mm
        exited = self.inside and not inside
        self.inside = inside
        c = self.config
        moved = forward_motion(ev.speeds) if c.pay_ahead else forward_straight(ev.speeds)
        reward = ((moved if inside else c.outside_share * moved) - c.bump_cost * ev.bumps - c.exit_cost * exited
                  - c.contact_cost * bool(ev.info.get("in_contact", False)))
        return reward, float(exited), self.travelled_mm(ev) if inside else 0.0

    def state_dict(self):
        return {"inside": self.inside}

    def load_state_dict(self, d):
        self.inside = bool(d["inside"])


TASKS: dict[str, type[Task]] = {t.name: t for t in (CollisionAvoidance, HideInDark, WallFollowing)}


def get_task(name: str | Task, config=None) -> Task:
    """A task instance from its name (or the instance itself), with ``config`` (its Config; None: defaults)."""
    if isinstance(name, Task):
        return name
    try:
        cls = TASKS[name]
    except KeyError:
        raise ValueError(f"unknown task {name!r}; choose from {', '.join(TASKS)}") from None
    return cls(config)
