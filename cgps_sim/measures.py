"""The honest measures of a run, counted per 10 ms tick inside the simulator (the one home of these facts).

docs/design.md "The robot": a collision is the start of a contact, plus one more
for every further full second of unbroken contact (a robot pressed against a
wall for 120 s collides 120 times). Beside it: seconds in contact, the path
length of the body's centre, seconds in a dark area, and the wall band (the
body's edge within `band_mm` of the nearest wall or obstacle): how often the
robot leaves it and how far it travels inside it. All are cumulative since
the env's reset (lifting the robot or moving an obstacle keeps them).
"""
from __future__ import annotations

import math

from .arena import Arena, point_clearance_2d

# docs/design.md "The robot": every further full second of unbroken contact counts
# as one more collision.
COLLISION_REPEAT_S = 1.0
# The paper (section 4, wall following): "a narrow space (4 cm) between the robot
# and the wall". Measured from the body's edge to the nearest wall or obstacle.
DEFAULT_WALL_BAND_MM = 40.0
# Float slack on the band's distance bound (mm).
_BAND_EPS_MM = 1e-6

_STATE_FIELDS = ("collisions", "contact_ticks", "dark_ticks", "band_exits", "mm_travelled", "mm_in_band",
                 "contact_run", "in_band")


class Measures:
    """Cumulative counters, fed once per tick by the robot's loop.

    `tick(x, y, moved_mm, contact, dark)` after each tick: the pose reached, the
    path length of the centre in that tick, whether the body touches a solid and
    whether the centre is in a dark area. The band needs the distance to the
    solids; it is computed exactly (2D) only when it could have crossed the
    band's edge since it was last computed (the distance changes by at most the
    path length), so a robot far from the edge costs nothing.
    """

    def __init__(self, tick_s: float, body_radius_mm: float, band_mm: float = DEFAULT_WALL_BAND_MM):
        self.tick_s = float(tick_s)
        self.repeat_ticks = max(1, round(COLLISION_REPEAT_S / self.tick_s))
        self.radius = float(body_radius_mm)
        self.band_mm = float(band_mm)
        self.arena: Arena | None = None
        self.reset()

    def reset(self):
        self.collisions = 0
        self.contact_ticks = 0
        self.dark_ticks = 0
        self.band_exits = 0
        self.mm_travelled = 0.0
        self.mm_in_band = 0.0
        self.contact_run = 0  # ticks of the current unbroken contact
        self.in_band = False
        self.begin_step()
        self._forget_distance()

    def begin_step(self):
        """Zero the per-step counts (bumps and dark ticks of the step about to run)."""
        self.step_bumps = 0
        self.step_dark_ticks = 0

    def _forget_distance(self):
        self._d = 0.0  # exact distance (body edge to the nearest solid) at the last evaluation
        self._acc = math.inf  # path length since then (inf: unknown)

    def set_arena(self, arena: Arena):
        """The solids changed (a new arena, a moved obstacle): the cached distance is void."""
        self.arena = arena
        self._forget_distance()

    def distance(self, x: float, y: float) -> float:
        """Exact 2D distance from the body's edge at (x, y) to the nearest solid (0 on contact, inf if none)."""
        d = point_clearance_2d(self.arena, (x, y)) - self.radius
        self._d, self._acc = d, 0.0
        return d if d > 0.0 else 0.0

    def place(self, x: float, y: float):
        """The robot was put at (x, y) (reset, lift): a new contact and band state, nothing counted."""
        self.contact_run = 0
        self.in_band = self.distance(x, y) <= self.band_mm

    def tick(self, x: float, y: float, moved: float, contact: bool, dark: bool, d: float | None = None):
        """One tick ended at (x, y); `d`: the exact distance from the body's edge to the
        solids there (`point_clearance_2d - radius`) if the caller has it, else computed if needed."""
        if contact:
            r = self.contact_run + 1
            self.contact_run = r
            self.contact_ticks += 1
            if (r - 1) % self.repeat_ticks == 0:  # the start, then each further full second
                self.collisions += 1
                self.step_bumps += 1
        else:
            self.contact_run = 0
        if dark:
            self.dark_ticks += 1
            self.step_dark_ticks += 1
        self.mm_travelled += moved
        if d is not None:
            self._d, self._acc = d, 0.0
        else:
            acc = self._acc + moved
            d = self._d
            if acc + _BAND_EPS_MM >= abs(d - self.band_mm):
                d = point_clearance_2d(self.arena, (x, y)) - self.radius
                acc = 0.0
                self._d = d
            self._acc = acc
        inside = d <= self.band_mm
        if self.in_band and not inside:
            self.band_exits += 1
        self.in_band = inside
        if inside:
            self.mm_in_band += moved

    def band_settled(self, travel: float) -> bool:
        """Whether the band state cannot change while the centre moves `travel` mm more."""
        return self._acc + travel + _BAND_EPS_MM < abs(self._d - self.band_mm)

    def free_run(self, k: int, travel_per_tick: float) -> None:
        """k ticks without contact nor darkness, each `travel_per_tick` mm, during which
        the band state cannot change (check `band_settled` first)."""
        self.contact_run = 0
        moved = k * travel_per_tick
        self.mm_travelled += moved
        self._acc += moved
        if self.in_band:
            self.mm_in_band += moved

    def info(self) -> dict:
        """The cumulative measures, as the env's info reports them."""
        ts = self.tick_s
        return {"collisions": self.collisions, "contact_s": self.contact_ticks * ts,
                "mm_travelled": self.mm_travelled, "dark_s": self.dark_ticks * ts,
                "band_exits": self.band_exits, "mm_in_band": self.mm_in_band}

    def get_state(self) -> dict:
        st = {k: getattr(self, k) for k in _STATE_FIELDS}
        # the band's distance cache decides which ticks are summed one by one: kept so
        # that a resumed run adds the very same floating-point terms
        st["band_cache"] = [self._d, None if self._acc == math.inf else self._acc]
        return st

    def set_state(self, st: dict):
        for k in _STATE_FIELDS:
            v = st.get(k, getattr(self, k))
            setattr(self, k, bool(v) if k == "in_band" else (float(v) if k.startswith("mm_") else int(v)))
        self.begin_step()
        self._forget_distance()
        cache = st.get("band_cache")
        if cache is not None:
            self._d = float(cache[0])
            self._acc = math.inf if cache[1] is None else float(cache[1])
