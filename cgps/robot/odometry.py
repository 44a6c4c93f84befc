"""The robot's own idea of where it is, from its wheel encoders alone.

Used by the learners' exploration drives (the memory learner's ``turn_pay``,
``roam`` and ``cell_pay``); it never reads the simulator's pose.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from cgps_sim.frame import DISTANCE_LEFT as _DIST_L, DISTANCE_RIGHT as _DIST_R
from cgps_sim.khepera import ENCODER_MM_PER_PULSE, WHEEL_BASE_MM, arc_chord
from .measures import FLOOR_CELL_MM

#: MemoryConfig.cell_fresh_steps's default: a floor cell of the robot's own dead-reckoned map pays
#: ``cell_pay`` when entered if it was not visited in this many control steps (60 s at 3 substeps,
#: half of a measurement window).
CELL_FRESH_STEPS = 600


class Odometry:
    """The robot's own idea of where it is: its pose dead-reckoned from the wheel encoders of the
    sensor frames (the frame's distance counts, ENCODER_MM_PER_PULSE each, and the Khepera's
    WHEEL_BASE_MM), never the simulator's pose; and the track of its last ``span`` positions.

    What MemoryConfig.roam pays for: moving away from the track's centre (``gain``).  Wheels
    stalled against a wall count nothing, as on the real robot; the estimate drifts with wheel
    slip, which a span of a few seconds does not mind.
    """

    def __init__(self, span: int, cell_mm: float = FLOOR_CELL_MM, fresh_steps: int = CELL_FRESH_STEPS):
        self.span = int(span)
        self.cell_mm, self.fresh_steps = float(cell_mm), int(fresh_steps)
        self.x = self.y = self.th = 0.0
        self.track: list[tuple[float, float]] = []
        self.headings: list[float] = []                  # the track's headings
        self.steps = 0                                   # updates so far
        self.cell: tuple[int, int] | None = None         # the map cell the pose is in
        self.visits: dict[tuple[int, int], int] = {}     # cell -> the last update it was in
        self.fresh = False                               # whether the last update entered a fresh cell

    def update(self, before: np.ndarray, after: np.ndarray) -> None:
        """Advance the pose by the encoder counts from frame ``before`` to ``after``; add it to the track."""
        dl = (int(after[_DIST_L]) - int(before[_DIST_L])) * ENCODER_MM_PER_PULSE
        dr = (int(after[_DIST_R]) - int(before[_DIST_R])) * ENCODER_MM_PER_PULSE
        dx, dy, dth = arc_chord(dl, dr, WHEEL_BASE_MM)
        c, s = np.cos(self.th), np.sin(self.th)
        self.x += float(c * dx - s * dy)
        self.y += float(s * dx + c * dy)
        self.th = float((self.th + dth + np.pi) % (2 * np.pi) - np.pi)
        self.track.append((self.x, self.y))
        self.headings.append(self.th)
        if len(self.track) > self.span:
            del self.track[0]
            del self.headings[0]
        self.steps += 1
        cell = (int(np.floor(self.x / self.cell_mm)), int(np.floor(self.y / self.cell_mm)))
        last = self.visits.get(cell)
        self.fresh = cell != self.cell and (last is None or self.steps - last > self.fresh_steps)
        if cell != self.cell and len(self.visits) > 64:  # forget the cells that pay again anyway
            self.visits = {c: t for c, t in self.visits.items() if self.steps - t <= self.fresh_steps}
        self.cell = cell
        self.visits[cell] = self.steps

    def forget(self) -> None:
        """A new episode (the robot was put back): the track and the map no longer lead here."""
        self.track.clear()
        self.headings.clear()
        self.visits.clear()
        self.cell = None

    def centre(self) -> tuple[float, float]:
        """The mean of the track's positions (the pose itself while the track is empty)."""
        if not self.track:
            return self.x, self.y
        t = np.asarray(self.track)
        return float(t[:, 0].mean()), float(t[:, 1].mean())

    def gain(self, moves: np.ndarray) -> np.ndarray:
        """For displacements ``moves`` (n, 2) in the robot's own frame (x ahead, y left), how many
        mm each takes the body farther from the track's centre than it is now (< 0: nearer)."""
        cx, cy = self.centre()
        c, s = np.cos(self.th), np.sin(self.th)
        px = self.x + c * moves[:, 0] - s * moves[:, 1]
        py = self.y + s * moves[:, 0] + c * moves[:, 1]
        return np.hypot(px - cx, py - cy) - np.hypot(self.x - cx, self.y - cy)

    def bored(self, bored_mm: float) -> bool:
        """Whether the track is full and the robot got less than ``bored_mm`` from its start."""
        return len(self.track) >= self.span and np.hypot(self.x - self.track[0][0],
                                                         self.y - self.track[0][1]) < bored_mm

    def turn_gain(self, moves: np.ndarray, bored_mm: float) -> np.ndarray:
        """For displacements ``moves`` (n, 3: x, y, heading change), how many radians each turns the
        heading farther from the track's mean heading than it is now, times the headings' mean
        resultant length; all 0 unless the track is full and its net displacement under ``bored_mm``."""
        if not self.bored(bored_mm):
            return np.zeros(len(moves))
        h = np.asarray(self.headings)
        cx, sx = np.cos(h).mean(), np.sin(h).mean()
        steady, mean = float(np.hypot(cx, sx)), float(np.arctan2(sx, cx))

        def off(th):
            return np.abs((th - mean + np.pi) % (2 * np.pi) - np.pi)
        return steady * (off(self.th + moves[:, 2]) - off(self.th))

    def novel_turn_gain(self, moves: np.ndarray, bored_mm: float, sharpness: int) -> np.ndarray:
        """For displacements ``moves`` (n, 3: x, y, heading change), how much each turns the heading
        toward one the track has not held (``novelty``: 0 for a heading held all along .. 1 for one
        never near), times pi so that a shuttle's full escape counts about as ``turn_gain``'s
        radians, times how much the headings kept to one line (the larger of the mean resultant
        lengths of the headings and of the doubled headings: 1 for a shuttle and for a bounce
        between two facing walls, about 0.14 for a robot looping in the open, which the novelty
        alone would pay to keep looping); all 0 unless the track is full and its net displacement
        under ``bored_mm``.

        Unlike ``turn_gain`` (away from the track's mean heading, times its steadiness) it also acts
        on a robot bouncing between two facing walls (headings h and h + pi, whose mean is about
        nothing): there the headings not held are the two across, along the corridor."""
        if not self.bored(bored_mm):
            return np.zeros(len(moves))
        h = np.asarray(self.headings)
        line = max(abs(np.exp(1j * h).mean()), abs(np.exp(2j * h).mean()))
        return np.pi * line * (self.novelty(self.th + moves[:, 2], sharpness)
                               - self.novelty(self.th, sharpness))

    def novelty(self, th, sharpness: int) -> np.ndarray:
        """How far heading(s) ``th`` are from the track's headings: 1 - the mean over them of
        ((1 + cos(th - h)) / 2) ** sharpness (0: every heading held was th; at sharpness 4 a
        heading 90 degrees off one held counts 1/16 of it)."""
        d = np.subtract.outer(np.atleast_1d(np.asarray(th, dtype=np.float64)), np.asarray(self.headings))
        return 1.0 - (((1.0 + np.cos(d)) / 2.0) ** sharpness).mean(axis=1)

    def state_dict(self) -> dict[str, Any]:
        return {"pose": [self.x, self.y, self.th], "track": [list(p) for p in self.track],
                "headings": list(self.headings),
                "steps": self.steps, "cell": list(self.cell) if self.cell is not None else [],
                "visits": [[a, b, t] for (a, b), t in self.visits.items()]}

    def load_state_dict(self, d: dict[str, Any]) -> None:
        self.x, self.y, self.th = (float(v) for v in d["pose"])
        self.track = [(float(a), float(b)) for a, b in d.get("track", ())]
        self.headings = [float(v) for v in d.get("headings", [0.0] * len(self.track))]
        self.steps = int(d.get("steps", 0))
        self.cell = tuple(int(v) for v in d["cell"]) if d.get("cell") else None
        self.visits = {(int(a), int(b)): int(t) for a, b, t in d.get("visits", ())}


#: The fields of ``Odometry.state_dict`` that a state written before them may lack.
LATER_FIELDS = ("track", "headings", "steps", "cell", "visits")


def state_fields() -> dict[str, Any]:
    """The checkpoint schema (cgps.gp.checkpoint) of ``Odometry.state_dict``'s fields."""
    from ..gp import checkpoint as C
    cell = C.Int(-(2**62), 2**62)
    return {"pose": C.List(C.NUMBER, 3, 3), "track": C.List(C.List(C.NUMBER, 2, 2), 0, 1 << 20),
            "headings": C.List(C.NUMBER, 0, 1 << 20), "steps": C.COUNT, "cell": C.List(cell, 0, 2),
            "visits": C.List(C.List(cell, 3, 3), 0, 1 << 20)}
