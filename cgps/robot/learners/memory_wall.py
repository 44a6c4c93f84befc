"""Wall following with the memory learner: a fixed forward drive, the turn planned from memory.

The memory learner replaces one primitive here, not the whole hierarchy: the paper's wall
following is "an oscillating task switching between obstacle avoidance and obstacle seeking",
both of which steer a robot that keeps moving.  With ``MemoryConfig.drive`` "turn" (wall's
default) the candidates are no longer the 81 speed pairs but ``turns`` arcs of one forward speed
(``drive_speed`` per wheel, the left wheel ``drive_speed - t``, the right ``drive_speed + t``):
the forward drive is fixed, what the memory learns is the turn (SEEK OBSTACLE's and AVOID
OBSTACLE's part, and SELECT ACTION's choice between them, made per control step).

Why (docs/results.md, "Wall following with the memory learner", sessions 6-8): with the 81 pairs
the planner was free to stand, pivot or back, and where nothing is seen (the band's outer part is
invisible, and the open floor) moving does not pay within the horizon, so the robots that lost
the wall stayed pivoting or standing in the blind part, and the few events of turning back toward
the lost side were ranked worst.  With the forward motion the same for every candidate, the pain
the model predicts (exits, bumps, contact, the band's pay lost where the wall is out of sight)
is all that ranks them, and in the open, where every turn is predicted alike, the tie goes to
driving straight on (the candidates are listed straight first), which finds a wall.
"""

from __future__ import annotations

import numpy as np

#: Per-wheel forward speed of the wall drive (MemoryConfig.drive_speed's default): 8 units, 64 mm/s
#: (a speed unit is 8 mm/s; SEEK OBSTACLE's identity follower drives at 6).
DRIVE_SPEED = 8
#: Candidate turns (MemoryConfig.turns's default), evenly from -MAX_TURN to +MAX_TURN.
TURNS = 9
#: The largest turn (MemoryConfig.max_turn's default): wheels (8 - 12, 8 + 12) = (-4, 20), an arc
#: of about 18 mm radius at 64 mm/s, tight enough to turn away from a wall seen ahead.
MAX_TURN = 12


def turn_candidates(speed: int, n: int, max_turn: int, escape: bool = False) -> np.ndarray:
    """The wall drive's candidate wheel speeds (n, 2) int32: (speed - t, speed + t) for n turns t
    evenly from -max_turn to +max_turn (rounded), straight first, then by |t|, right before left
    (the planner's ties go to the first: straight on); with ``escape`` then the pivots on the spot
    (speed, -speed) and (-speed, speed) and backing (-speed, -speed), the ways out of a wall that
    every forward arc presses into (MemoryConfig.turn_escape)."""
    t = np.unique(np.rint(np.linspace(-max_turn, max_turn, n)).astype(np.int64))
    t = t[np.lexsort((t, np.abs(t)))]
    c = np.stack([speed - t, speed + t], axis=1)
    if escape:
        c = np.concatenate([c, [[speed, -speed], [-speed, speed], [-speed, -speed]]])
    return c.astype(np.int32)
