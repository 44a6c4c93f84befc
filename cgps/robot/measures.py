"""Honest measures of a run, from the environment's own counters, and the rule that classes a run.

The sim counts what an observer would (docs/design.md, "The robot"): a collision is
the start of a contact plus one more per further full second of unbroken
contact, so a robot pressed against a wall collides 120 times in a 120 s
window.  Its ``info`` dict carries cumulative counters since reset
(``collisions``, ``contact_s``, ``mm_travelled``, ``dark_s``, ``band_exits``,
``mm_in_band``); a window's figure is the counter's increase over the window.
Where an environment lacks a counter (a stand-in robot, an older sim), the
per-step keys stand in: ``bumps``, ``in_contact``, ``dark_time``,
``wall_distance`` and the wheel encoders of the sensor frame.

Beside the env's counters, the counter derives ``mm_along_band`` from the poses
it is given: the progress along the walls (see MeasureCounter), which a robot
that shuttles to and fro in front of a wall, spins, or circles on one spot
inside the band does not collect (``mm_in_band`` counts the centre's path, and
those robots travel metres of it without going anywhere); and ``floor_cells``,
the number of FLOOR_CELL_MM floor cells the centre was in at the end of an
evaluation of the window: how much of the arena the robot went over (a robot
that circles on one spot travels metres and covers a few cells).

``classify`` names what a run does in its last window: ``learned`` (the task
done while moving), ``parked`` (a good metric, but standing still or pressed
against a wall) or ``not_learned``; the thresholds are fields of
``ClassRule`` and the rule is printed in results.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

#: The window measures every run records, in the order results.json lists them.
MEASURES = ("collisions", "contact_s", "mm_travelled", "dark_s", "band_exits", "mm_in_band",
            "mm_along_band", "floor_cells")

#: The names results.json's ``measures`` gives a window measure where the contract (docs/design.md,
#: "Results of an experiment") names it otherwise than the simulator does: the wall's ``exits``.
RESULT_NAMES = {"band_exits": "exits"}

#: Evaluations per span of ``mm_along_band``: 10 (3 s, one SELECT ACTION individual's time in
#: control, cgps.robot.controller.SLOW_FACTOR).  Long enough that a robot shuttling to and fro
#: (about 15 mm a span, measured) or circling on one spot gets little; short enough that a
#: robot following a wall around a corner or a round obstacle keeps most of its path.
ALONG_SPAN_EVALS = 10

#: Side (mm) of the floor cells ``floor_cells`` counts: about two body widths (the Khepera is 55 mm
#: across), so that a robot circling or spinning on one spot enters a handful of them in a window
#: and one that wanders enters dozens.
FLOOR_CELL_MM = 100.0

from cgps_sim.frame import DISTANCE_LEFT as _DIST_L, DISTANCE_RIGHT as _DIST_R
from cgps_sim.khepera import ENCODER_MM_PER_PULSE as MM_PER_PULSE  # 0.08 mm (Khepera manual, 2.2)


class MeasureCounter:
    """Accumulates the window measures of one robot, one evaluation at a time.

    ``update(info, before, after, eval_s, band_mm)`` adds one evaluation;
    ``take()`` returns the figures since the last ``take`` and starts a new
    window.  ``rebase(info)`` follows the env's counters after a reset or a
    lift (they may restart from 0).

    ``mm_along_band`` (no env counts it): the evaluations are cut into spans
    of ALONG_SPAN_EVALS; each span adds the straight-line distance between
    the body centre's positions at its start and its end (``info["pose"]``),
    times the share of its evaluations that end inside the band
    (``info["wall_distance"]`` <= band_mm).  A span counts in the window in
    which it ends.  Without poses it stays 0.

    ``floor_cells`` (from the poses too): the distinct FLOOR_CELL_MM cells of
    the floor the centre was in at the end of the window's evaluations (and at
    its start); 0 without poses.
    """

    def __init__(self):
        self._last: dict[str, float] = {}
        self._acc = dict.fromkeys(MEASURES, 0.0)
        self._inside = False  # the per-step band fallback's state
        self._span: list[float] | None = None  # [x0, y0, evaluations, of them in the band]
        self._cells: set[tuple[int, int]] = set()  # the floor cells entered in this window
        self._now: tuple[int, int] | None = None  # the cell the centre is in

    def rebase(self, info: Mapping[str, Any] | None) -> None:
        """Take the env's counters in ``info`` as the new origin (after reset or lift)."""
        self._last = {k: float(info[k]) for k in MEASURES if info is not None and k in info}
        self._inside = False
        self._span = None
        self._cells, self._now = set(), None
        if info is not None and "pose" in info:
            self._span = [float(info["pose"][0]), float(info["pose"][1]), 0, 0]
            self._acc["floor_cells"] += self._enter(info["pose"])

    def update(self, info: Mapping[str, Any], before: np.ndarray, after: np.ndarray,
               eval_s: float, band_mm: float) -> None:
        acc, last = self._acc, self._last
        for k in MEASURES:
            if k in info:
                v = float(info[k])
                prev = last.get(k, 0.0)
                acc[k] += v - prev if v >= prev else v  # a counter that restarted counts from 0
                last[k] = v
            else:
                acc[k] += self._fallback(k, info, before, after, eval_s, band_mm)

    def _fallback(self, k, info, before, after, eval_s, band_mm) -> float:
        if k == "mm_along_band":
            return self._along(info, band_mm)
        if k == "floor_cells":
            pose = info.get("pose")
            return 0.0 if pose is None else self._enter(pose)
        if k == "collisions":
            return float(info.get("bumps", 0))
        if k == "contact_s":
            return eval_s * bool(info.get("in_contact", False))
        if k in ("mm_travelled", "mm_in_band"):
            mm = 0.5 * (abs(int(after[_DIST_L]) - int(before[_DIST_L]))
                        + abs(int(after[_DIST_R]) - int(before[_DIST_R]))) * MM_PER_PULSE
            if k == "mm_travelled":
                return mm
            d = info.get("wall_distance")
            return mm if d is not None and float(d) <= band_mm else 0.0
        if k == "dark_s":
            return float(info.get("dark_time", 0.0))
        if k == "band_exits":
            d = info.get("wall_distance")
            inside = d is not None and float(d) <= band_mm
            exited = self._inside and not inside
            self._inside = inside
            return float(exited)
        raise KeyError(k)  # pragma: no cover

    def value(self, key: str) -> float:
        """The measure ``key`` counted so far in this window."""
        return self._acc[key]

    def _along(self, info, band_mm) -> float:
        """This evaluation's contribution to ``mm_along_band`` (non-zero when it ends a span)."""
        pose = info.get("pose")
        if pose is None:
            return 0.0
        x, y = float(pose[0]), float(pose[1])
        sp = self._span
        if sp is None:  # no start known (an env that gave no pose at reset): this one starts
            self._span = [x, y, 0, 0]
            return 0.0
        d = info.get("wall_distance")
        sp[2] += 1
        sp[3] += d is not None and float(d) <= band_mm
        if sp[2] < ALONG_SPAN_EVALS:
            return 0.0
        out = float(np.hypot(x - sp[0], y - sp[1])) * sp[3] / sp[2]
        self._span = [x, y, 0, 0]
        return out

    def _enter(self, pose) -> float:
        """1.0 if ``pose``'s centre is in a floor cell not yet entered in this window (it now is)."""
        cell = (math.floor(float(pose[0]) / FLOOR_CELL_MM), math.floor(float(pose[1]) / FLOOR_CELL_MM))
        self._now = cell
        if cell in self._cells:
            return 0.0
        self._cells.add(cell)
        return 1.0

    def take(self) -> dict[str, float]:
        out = {k: round(v, 6) for k, v in self._acc.items()}
        self._acc = dict.fromkeys(MEASURES, 0.0)
        self._cells = set()
        if self._now is not None:  # the new window starts in the cell the robot is in
            self._cells.add(self._now)
            self._acc["floor_cells"] = 1.0
        return out

    def state_dict(self) -> dict[str, Any]:
        return {"last": dict(self._last), "acc": dict(self._acc), "inside": self._inside,
                "span": None if self._span is None else list(self._span),
                "cells": sorted([int(a), int(b)] for a, b in self._cells),
                "now": None if self._now is None else list(self._now)}

    def load_state_dict(self, d: Mapping[str, Any]) -> None:
        self._last = {k: float(v) for k, v in d["last"].items()}
        self._acc = {k: float(d["acc"].get(k, 0.0)) for k in MEASURES}
        self._inside = bool(d["inside"])
        sp = d.get("span")
        self._span = None if sp is None else [float(sp[0]), float(sp[1]), int(sp[2]), int(sp[3])]
        self._cells = {(int(a), int(b)) for a, b in d.get("cells", ())}
        now = d.get("now")
        self._now = None if now is None else (int(now[0]), int(now[1]))


@dataclass(frozen=True)
class ClassRule:
    """The written rule that names a run's last window learned, parked or not_learned.

    A window of 100 cycles is 120 s of robot time.  ``moving``: at least
    ``min_mm`` travelled and at most ``max_contact_share`` of the time in
    contact with a wall.  ``learned``: the task's figure is good (below) and
    the robot is moving (in the dark task: not pressed against a wall, since
    standing still in the dark is the task); ``parked``: good but not moving;
    else ``not_learned``.
    """

    min_mm: float = 2000.0
    """Least mm travelled in the window to count as moving (the robot at full speed covers 19,200 mm;
    2,000 is 10 % of that, a robot that creeps or turns on the spot stays below it)."""
    max_contact_share: float = 0.2
    """Largest share of the window's time in contact with a wall for a moving robot."""
    min_floor_cells: float = 16.0
    """Fewest floor cells (``floor_cells``, FLOOR_CELL_MM a side) a moving robot goes over in the
    window (but in the dark task).  Without it, a robot driving a constant circle on one spot counted
    as having learned to avoid: wheels (10, 5) or (20, 12), scripted, were classed learned on the
    default, open_round and grey arenas, covering 4-13 cells; learned avoid runs (seeds 1000-1011,
    default, grey, corridors, gen:101) cover 20-73, and in the cluttered arena 3 of the 7 runs the
    rule without it named learned were spinning on one spot (1-2 cells).  A window of an env that
    gives no poses has 0 cells and is not judged by them."""
    avoid_max_collisions: float = 10.0
    """avoid: at most this many collisions in the window (Table 2's worst rate at 800-1000 is 8-11)."""
    dark_min_s: float = 60.0
    """dark: at least this many seconds in the dark out of 120 (half the window)."""
    wall_max_exit_ratio: float = 0.5
    """wall: band exits in the window at most this share of those in the first window."""
    wall_min_mm_in_band: float = 1000.0
    """wall: at least this many mm travelled inside the band (following, not sitting)."""
    wall_min_mm_along_band: float = 1500.0
    """wall: at least this much progress along the walls (``mm_along_band``; 12.5 mm/s, 8 % of full
    speed).  Without it, robots that shuttle to and fro in front of one wall (no exits, 6,000 mm in
    the band, about 600 along it; default arena, seeds 1000-1011: 5 of the 6 runs the rule without it
    named learned) counted as following it."""

    def describe(self) -> str:
        return (f"moving: <= {100 * self.max_contact_share:g} % of the time in contact and (but in the "
                f"dark task, where staying still in the dark is the task) >= {self.min_mm:g} mm travelled over "
                f">= {self.min_floor_cells:g} floor cells of {FLOOR_CELL_MM:g} mm; good: avoid <= {self.avoid_max_collisions:g} collisions, "
                f"dark >= {self.dark_min_s:g} s in the dark, wall exits <= "
                f"{self.wall_max_exit_ratio:g} x those of the first window with >= "
                f"{self.wall_min_mm_in_band:g} mm in the band and >= {self.wall_min_mm_along_band:g} mm "
                f"of progress along it (3 s spans); learned = good and moving, "
                f"parked = good but not moving, else not_learned (the last window)")


def is_moving(m: Mapping[str, float], window_s: float, rule: ClassRule, task: str = "avoid") -> bool:
    """Not parked: not pressed against a wall and (but in the dark task, where staying still in
    the dark is the task) travelling at least ``min_mm`` over at least ``min_floor_cells`` cells
    of the floor."""
    free = m["contact_s"] <= rule.max_contact_share * window_s
    if task == "dark":
        return free
    cells = m.get("floor_cells", 0.0)
    return free and m["mm_travelled"] >= rule.min_mm and not 0.0 < cells < rule.min_floor_cells


def is_good(task: str, m: Mapping[str, float], first: Mapping[str, float], rule: ClassRule) -> bool:
    if task == "avoid":
        return m["collisions"] <= rule.avoid_max_collisions
    if task == "dark":
        return m["dark_s"] >= rule.dark_min_s
    if task == "wall":
        return (m["band_exits"] <= rule.wall_max_exit_ratio * max(first["band_exits"], 1.0)
                and m["mm_in_band"] >= rule.wall_min_mm_in_band
                and m.get("mm_along_band", 0.0) >= rule.wall_min_mm_along_band)
    raise ValueError(f"no class rule for task {task!r}")


def classify(task: str, windows: list[Mapping[str, float]], window_s: float,
             rule: ClassRule = ClassRule()) -> str:
    """learned / parked / not_learned for a run's last window (``windows``: its measures per window)."""
    last, first = windows[-1], windows[0]
    if not is_good(task, last, first, rule):
        return "not_learned"
    return "learned" if is_moving(last, window_s, rule, task) else "parked"


#: Grid step (mm) of the floor sampled for the dark chance level.
CHANCE_GRID_MM = 10.0


def dark_share(env) -> float:
    """The dark share of the floor the robot can reach in ``env``'s arena.

    The reachable floor: the centres at least a body radius clear of every
    solid and of the floor's edge, connected to the start pose (4-neighbour
    flood fill on a CHANCE_GRID_MM grid, `cgps_sim.arena.reachable_floor`).
    A robot that wandered at random over it would be in the dark this share
    of the time: the chance level of the dark task.
    """
    from cgps_sim.arena import reachable_floor  # the arena's geometry and flood fill, the sim's own

    u = env.unwrapped
    arena = u.arena
    radius = float(getattr(getattr(u, "spec_robot", None), "body_radius_mm", 27.5))
    cells = reachable_floor(arena, radius, CHANCE_GRID_MM, start=(u.pose[0], u.pose[1]))
    return float(arena.in_dark_points(cells).mean()) if len(cells) else 0.0


class CycleMeasures:
    """A task's window measure per tournament cycle (``per_cycle``), counted by the windows' own
    MeasureCounter, so that the cycles of a window sum to its measure: what the comparison's finer
    time to learn is counted on (cgps.bench.compare)."""

    def __init__(self, key: str):
        self.key = key
        self.per_cycle: list[float] = []
        self._done = 0.0  # the measure counted up to the last cycle recorded

    def record(self, windows, counter: MeasureCounter) -> None:
        """End a tournament cycle: ``windows`` the windows closed so far (their ``measure``),
        ``counter`` the open window's."""
        cum = sum(w.measure for w in windows) + float(counter.value(self.key))
        self.per_cycle.append(round(cum - self._done, 6))
        self._done = cum
