"""Procedurally generated arenas: one valid, varied arena per seed, for learning checked on arenas nobody tuned on.

An arena name ``gen:SEED`` or ``gen:FAMILY:SEED`` (anywhere an arena name is taken:
``--arena gen:17``, ``load_arena("gen:grey:17")``) is the arena this module draws
from that seed. ``gen:SEED`` draws the family from the seed too. The families::

    rooms      bays in the corners, spurs from the walls, a few boxes and posts
    corridors  combs of parallel spurs: serpentine corridors 2-4 body widths wide
    open       a large open room with many small round posts
    cluttered  many boxes and posts of several sizes between a few spurs
    grey       like rooms, with every wall and obstacle grey (reflectivity 0.35-0.5)

What varies with the seed: the room's sides (0.6-1.5 m), the inner walls, the
boxes and posts (sizes, places, angles), the reflectivity of walls and obstacles
(grey 0.35 to the paper's white 1.0), one to three dark areas, the lamp and the
start pose. Every generated arena passes `arena_problems`: the start is well clear
of every solid and lit; any two solids are joined walls or leave a passage of at
least two body diameters; the robot can reach nearly all the free floor; every
dark area holds reachable floor, and together they cover 10-40 % of it.

The same spec gives the same arena on every machine (Python's `random.Random`
seeded by a string, whose stream Python keeps stable); a change to the drawing
bumps GENERATOR_VERSION, which is part of every generated arena's description.

    python -m cgps_sim.arenagen 17 > a.json             # the arena gen:17 as JSON
    python -m cgps_sim.arenagen grey:17 --png a.png     # and a top view
"""
from __future__ import annotations

import argparse
import copy
import functools
import math
import random
import re
import sys
from dataclasses import dataclass

import numpy as np

from . import khepera as K
from .arena import (DEFAULT_WALL_THICKNESS_MM, GENERATED_PREFIX, Arena, ArenaError, DarkArea, Solid,
                    arena_from_dict, clearances_2d, reachable_floor)

#: Bumped whenever the same spec would draw a different arena.
GENERATOR_VERSION = 1
#: Attempts at a valid arena before giving up (a failure is a bug in the generator).
MAX_ATTEMPTS = 60
#: Tries at placing one feature (a spur, a box, ...) before leaving it out.
PLACE_TRIES = 40
#: Solids closer than this are joined (walls only; mm).
JOIN_EPS_MM = 1e-6
#: Largest seed a spec may give.
MAX_SEED = 2**63 - 1
#: Generator seeds kept for reporting held-out results (scripts/held_out.py): tune on others
#: (scripts/sweep.py refuses them).
RESERVED_SEEDS = range(9000, 9100)


def is_reserved(arena) -> bool:
    """Whether ``arena`` names a generated arena of a reserved seed (any family)."""
    if not isinstance(arena, str) or not arena.startswith(GENERATED_PREFIX):
        return False
    try:
        return parse_spec(arena)[1] in RESERVED_SEEDS
    except ArenaError:
        return False

Range = tuple[float, float]
Count = tuple[int, int]


@dataclass(frozen=True)
class GenConfig:
    """What a family of generated arenas draws from (ranges are inclusive: (low, high))."""

    size_mm: Range = (600.0, 1500.0)
    """each side of the room (mm)"""
    wall_thickness_mm: float = DEFAULT_WALL_THICKNESS_MM
    """thickness of every wall (mm)"""
    min_passage_mm: float = 2.0 * K.BODY_DIAMETER_MM
    """the narrowest gap left between two solids that are not joined walls (mm)"""
    corridor_mm: Range = (1.05 * 2.0 * K.BODY_DIAMETER_MM, 4.0 * K.BODY_DIAMETER_MM)
    """width of a comb's corridors (mm)"""
    wall_reflectivity: Range = (0.35, 1.0)
    """the room's wall reflectivity (each wall within +-0.1 of the room's); 1.0 is the paper's white"""
    obstacle_reflectivity: Range = (0.35, 1.0)
    """each obstacle's reflectivity"""
    combs: Count = (0, 1)
    """groups of parallel spurs from two facing walls (serpentine corridors)"""
    comb_spurs: Count = (2, 4)
    """spurs per comb"""
    spurs: Count = (0, 3)
    """single spurs from a wall (some with a lintel at the end: an L)"""
    bays: Count = (0, 2)
    """corner bays (a side wall and a lintel, like the default arena's dark bay)"""
    dividers: Count = (0, 1)
    """free-standing wall pieces"""
    boxes: Count = (0, 4)
    """box obstacles"""
    box_side_mm: Range = (30.0, 150.0)
    """each side of a box (mm)"""
    posts: Count = (0, 6)
    """round posts (cylinders)"""
    post_radius_mm: Range = (10.0, 45.0)
    """a post's radius (mm)"""
    dark_areas: Count = (1, 3)
    """dark areas (circles or rectangles)"""
    dark_share: Range = (0.12, 0.35)
    """the share of the reachable floor the dark areas aim at (drawn per arena)"""
    dark_share_bounds: Range = (0.10, 0.40)
    """the share of the reachable floor in the dark that a valid arena has"""
    dark_min_share: float = 0.02
    """the least share of the reachable floor each dark area holds"""
    dark_gradient_mm: Range = (80.0, 120.0)
    """width of the light ramp at a dark area's edge (mm)"""
    start_margin_mm: float = 15.0
    """the start's clearance beyond the body's radius (mm)"""
    min_reachable: float = 0.9
    """the least share of the free floor the robot can reach from the start"""
    grid_mm: float = 10.0
    """grid step of the floor for the reachability checks (mm)"""


FAMILIES: dict[str, GenConfig] = {
    "rooms": GenConfig(),
    "corridors": GenConfig(size_mm=(800.0, 1500.0), combs=(1, 2), comb_spurs=(3, 5), spurs=(0, 1), bays=(0, 1),
                           dividers=(0, 0), boxes=(0, 1), posts=(0, 2)),
    "open": GenConfig(size_mm=(1000.0, 1500.0), combs=(0, 0), spurs=(0, 1), bays=(0, 0), dividers=(0, 0),
                      boxes=(0, 1), posts=(10, 24), post_radius_mm=(10.0, 20.0)),
    "cluttered": GenConfig(size_mm=(900.0, 1500.0), combs=(0, 0), spurs=(1, 3), bays=(0, 1), boxes=(4, 8),
                           posts=(4, 10)),
    "grey": GenConfig(wall_reflectivity=(0.35, 0.5), obstacle_reflectivity=(0.35, 0.5)),
}
FAMILY_NAMES = tuple(FAMILIES)
#: One line per family (the module docstring's list).
FAMILY_DESCRIPTIONS = {
    "rooms": "bays in the corners, spurs from the walls, a few boxes and posts",
    "corridors": "combs of parallel spurs: serpentine corridors 2-4 body widths wide",
    "open": "a large open room with many small round posts",
    "cluttered": "many boxes and posts of several sizes between a few spurs",
    "grey": "like rooms, with every wall and obstacle grey (reflectivity 0.35-0.5)",
}

_SPEC = re.compile(r"^(?:([a-z]+):)?([0-9]+)$")
SPEC_SYNTAX = f"{GENERATED_PREFIX}SEED or {GENERATED_PREFIX}FAMILY:SEED (SEED 0..2**63-1, FAMILY one of " \
              f"{', '.join(FAMILY_NAMES)})"


def parse_spec(spec: str) -> tuple[str | None, int]:
    """(family or None, seed) of ``gen:[FAMILY:]SEED``; an ArenaError of one line if it is not one."""
    body = spec[len(GENERATED_PREFIX):] if spec.startswith(GENERATED_PREFIX) else None
    m = _SPEC.match(body) if body is not None else None
    if m is None:
        raise ArenaError(f"bad generated arena {spec!r}: expected {SPEC_SYNTAX}")
    family, seed = m.group(1), int(m.group(2))
    if family is not None and family not in FAMILIES:
        raise ArenaError(f"bad generated arena {spec!r}: no family {family!r} (choose from {', '.join(FAMILY_NAMES)})")
    if seed > MAX_SEED:
        raise ArenaError(f"bad generated arena {spec!r}: seed must be 0..2**63-1")
    return family, seed


def spec_name(seed: int, family: str | None = None) -> str:
    return f"{GENERATED_PREFIX}{seed}" if family is None else f"{GENERATED_PREFIX}{family}:{seed}"


def arena_from_spec(spec: str) -> Arena:
    """The arena ``gen:[FAMILY:]SEED`` names (see the module docstring)."""
    family, seed = parse_spec(spec)
    return arena_from_dict(generate_arena_dict(seed, family), source=spec_name(seed, family))


def generate_arena(seed: int, family: str | None = None, config: GenConfig | None = None) -> Arena:
    """The valid arena drawn from ``seed`` (``family``: one of FAMILIES, None: drawn from the seed;
    ``config``: draw from these settings instead of the family's)."""
    d = generate_arena_dict(seed, family, config)
    return arena_from_dict(d, source=d["name"])


def generate_arena_dict(seed: int, family: str | None = None, config: GenConfig | None = None) -> dict:
    """`generate_arena`'s description, as an arena JSON object."""
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or not 0 <= int(seed) <= MAX_SEED:
        raise ArenaError(f"bad generated arena seed {seed!r}: expected an integer 0..2**63-1")
    if family is not None and family not in FAMILIES:
        raise ArenaError(f"no family {family!r} of generated arenas (choose from {', '.join(FAMILY_NAMES)})")
    if config is None:
        return copy.deepcopy(_cached_dict(int(seed), family))  # the cache's own copy stays untouched
    return _generate(int(seed), family, config)


@functools.lru_cache(maxsize=64)
def _cached_dict(seed: int, family: str | None) -> dict:
    return _generate(seed, family, None)


def _generate(seed: int, family: str | None, config: GenConfig | None) -> dict:
    name = spec_name(seed, family)
    rng = random.Random(f"cgps_sim.arenagen/{GENERATOR_VERSION}/{family or '*'}/{seed}")
    fam = family if family is not None else rng.choice(FAMILY_NAMES)
    cfg = config if config is not None else FAMILIES[fam]
    problems = ["nothing drawn"]
    for _ in range(MAX_ATTEMPTS):
        d = _Draw(rng, cfg, name, fam).arena_dict()
        if d is None:
            continue
        problems = arena_problems(arena_from_dict(copy.deepcopy(d), source=name), cfg)
        if not problems:
            return d
    raise ArenaError(f"{name}: no valid arena in {MAX_ATTEMPTS} attempts (last: {problems[0]})")


# --- geometry of solids ---------------------------------------------------------

def _box_distance(box: Solid, pts: np.ndarray) -> np.ndarray:
    """Signed distance of points (n, 2) to a box (negative inside)."""
    c, s = math.cos(box.angle), math.sin(box.angle)
    dx, dy = pts[:, 0] - box.center[0], pts[:, 1] - box.center[1]
    qx = np.abs(c * dx + s * dy) - box.size[0] / 2.0
    qy = np.abs(c * dy - s * dx) - box.size[1] / 2.0
    out = np.hypot(np.maximum(qx, 0.0), np.maximum(qy, 0.0))
    return np.where((qx > 0.0) & (qy > 0.0), out, np.maximum(qx, qy))


def _boxes_overlap(a: Solid, b: Solid) -> bool:
    """Separating-axis test of two boxes (touching counts as overlapping)."""
    ca, cb = a.corners(), b.corners()
    for ang in (a.angle, a.angle + math.pi / 2, b.angle, b.angle + math.pi / 2):
        ax = np.array([math.cos(ang), math.sin(ang)])
        pa, pb = ca @ ax, cb @ ax
        if pa.max() < pb.min() or pb.max() < pa.min():
            return False
    return True


def _bound_radius(s: Solid) -> float:
    return s.radius if s.shape == "cylinder" else 0.5 * math.hypot(s.size[0], s.size[1])


def solid_gap(a: Solid, b: Solid) -> float:
    """The shortest distance (mm) between two solids' outlines; 0 if they touch or overlap."""
    if a.shape == "cylinder" and b.shape == "cylinder":
        g = math.hypot(a.center[0] - b.center[0], a.center[1] - b.center[1]) - a.radius - b.radius
    elif a.shape == "cylinder" or b.shape == "cylinder":
        cyl, box = (a, b) if a.shape == "cylinder" else (b, a)
        g = float(_box_distance(box, np.array([cyl.center]))[0]) - cyl.radius
    elif _boxes_overlap(a, b):
        g = 0.0
    else:  # disjoint convex polygons: the closest pair is a corner of one and an edge of the other
        g = min(float(_box_distance(b, a.corners()).min()), float(_box_distance(a, b.corners()).min()))
    return max(g, 0.0)


def _off_floor(s: Solid, W: float, H: float) -> bool:
    """Whether a solid reaches beyond the floor [0, W] x [0, H]."""
    r = s.radius if s.shape == "cylinder" else 0.0
    pts = np.array([s.center]) if s.shape == "cylinder" else s.corners()
    eps = 1e-6
    return bool((pts - r < -eps).any() or (pts[:, 0] + r > W + eps).any() or (pts[:, 1] + r > H + eps).any())


def _gap_problem(a: Solid, b: Solid, min_passage: float) -> str | None:
    if math.hypot(a.center[0] - b.center[0], a.center[1] - b.center[1]) - _bound_radius(a) - _bound_radius(b) \
            >= min_passage:
        return None  # their bounding circles are that far apart already
    g = solid_gap(a, b)
    if g >= min_passage or (g <= JOIN_EPS_MM and a.kind == "wall" and b.kind == "wall"):
        return None
    what = "touch" if g <= JOIN_EPS_MM else f"leave a passage of {g:.0f} mm"
    return f"{a.name} and {b.name} {what} (a passage must be >= {min_passage:.0f} mm; only walls may join)"


# --- validity ---------------------------------------------------------------------

def arena_problems(arena: Arena, config: GenConfig = GenConfig(),
                   body_radius_mm: float = K.BODY_RADIUS_MM) -> list[str]:
    """What makes ``arena`` fall short of a generated arena's promises (empty: valid)."""
    cfg = config
    out = []
    R = body_radius_mm
    (x, y), (W, H) = arena.start_position, arena.size
    clear = min(float(clearances_2d(arena, [(x, y)])[0]), x, W - x, y, H - y)
    if clear < R + cfg.start_margin_mm:
        out.append(f"the start [{x:g}, {y:g}] is {clear:.0f} mm from a solid or the floor's edge "
                   f"(less than {R + cfg.start_margin_mm:g})")
    if arena.darkness_at(x, y) > 0.0:
        out.append(f"the start [{x:g}, {y:g}] is not in full light")
    solids = arena.solids
    for s in solids:
        if _off_floor(s, W, H):
            out.append(f"{s.name} reaches beyond the floor")
    for i in range(len(solids)):
        for j in range(i + 1, len(solids)):
            p = _gap_problem(solids[i], solids[j], cfg.min_passage_mm)
            if p:
                out.append(p)
    cells = reachable_floor(arena, R, cfg.grid_mm)
    free = _free_cells(arena, R, cfg.grid_mm)
    if len(cells) < cfg.min_reachable * free:
        out.append(f"the robot reaches {len(cells)} of {free} free floor cells from the start "
                   f"(less than {cfg.min_reachable:.0%})")
    if not arena.dark_areas:
        out.append("no dark area")
    for area in arena.dark_areas:
        share = float(_area_mask(area, cells).mean()) if len(cells) else 0.0
        if share < cfg.dark_min_share:
            out.append(f"dark area {area.name} holds {share:.1%} of the reachable floor "
                       f"(less than {cfg.dark_min_share:.0%})")
    share = dark_share_of(arena, cells)
    lo, hi = cfg.dark_share_bounds
    if not lo <= share <= hi:
        out.append(f"the dark areas cover {share:.1%} of the reachable floor (not {lo:.0%}-{hi:.0%})")
    return out


def dark_share_of(arena: Arena, cells: np.ndarray) -> float:
    """The share of the cells (reachable floor, (n, 2)) in a dark area."""
    return float(arena.in_dark_points(cells).mean()) if len(cells) else 0.0


def _free_cells(arena: Arena, radius: float, g: float) -> int:
    W, H = arena.size
    xs = (np.arange(max(1, int(W // g))) + 0.5) * g
    ys = (np.arange(max(1, int(H // g))) + 0.5) * g
    gx, gy = np.meshgrid(xs, ys)
    pts = np.stack([gx.ravel(), gy.ravel()], axis=1)
    edge = np.minimum(np.minimum(pts[:, 0], W - pts[:, 0]), np.minimum(pts[:, 1], H - pts[:, 1]))
    return int(((clearances_2d(arena, pts) >= radius) & (edge >= radius)).sum())


def _area_mask(area: DarkArea, pts: np.ndarray) -> np.ndarray:
    return Arena("_", (1.0, 1.0), (), (), (), (area,), (0.0, 0.0), 0.0).in_dark_points(pts)


# --- drawing -----------------------------------------------------------------------

class _Draw:
    """One attempt at an arena: walls, obstacles, start, dark areas, lamp, in that order."""

    def __init__(self, rng: random.Random, cfg: GenConfig, name: str, family: str):
        self.rng, self.cfg, self.name, self.family = rng, cfg, name, family
        self.W = 10.0 * round(rng.uniform(*cfg.size_mm) / 10.0)
        self.H = 10.0 * round(rng.uniform(*cfg.size_mm) / 10.0)
        t = cfg.wall_thickness_mm
        self.t = t
        self.lo = (t / 2.0 + t / 2.0, t / 2.0 + t / 2.0)  # the inner floor: the outer walls' centre lines at t/2
        self.hi = (self.W - t, self.H - t)
        self.wall_refl = rng.uniform(*cfg.wall_reflectivity)
        self.walls: list[dict] = []
        self.obstacles: list[dict] = []
        self.solids: list[Solid] = []
        self.pockets: list[tuple[float, float]] = []  # places that make good dark areas
        W, H, h = self.W, self.H, t / 2.0
        for nm, a, b in (("south", (h, h), (W - h, h)), ("east", (W - h, h), (W - h, H - h)),
                         ("north", (W - h, H - h), (h, H - h)), ("west", (h, H - h), (h, h))):
            self._add_walls([(nm, a, b)], check=False)

    # solids
    def _refl(self, rng_range=None) -> float:
        if rng_range is not None:
            return round(self.rng.uniform(*rng_range), 2)
        lo, hi = self.cfg.wall_reflectivity
        return round(min(hi, max(lo, self.wall_refl + self.rng.uniform(-0.1, 0.1))), 2)

    def _wall_solid(self, name, a, b) -> Solid:
        t = self.t
        length = math.hypot(b[0] - a[0], b[1] - a[1])
        return Solid(name, "wall", "box", ((a[0] + b[0]) / 2, (a[1] + b[1]) / 2), (length + t, t),
                     math.atan2(b[1] - a[1], b[0] - a[0]))

    def _fits(self, new: list[Solid], join: bool = True) -> bool:
        """Whether the new solids keep every passage wide and stay on the floor (``join``: new
        walls may join old ones)."""
        for s in new:
            for o in self.solids:
                if _gap_problem(s, o, self.cfg.min_passage_mm) or (not join and solid_gap(s, o) <= JOIN_EPS_MM):
                    return False
            if _off_floor(s, self.W, self.H):
                return False
        for i in range(len(new)):
            for j in range(i + 1, len(new)):
                if _gap_problem(new[i], new[j], self.cfg.min_passage_mm):
                    return False
        return True

    def _add_walls(self, segs, check=True, join=True) -> bool:
        segs = [(nm, (round(a[0]), round(a[1])), (round(b[0]), round(b[1]))) for nm, a, b in segs]
        if any(a == b for _, a, b in segs):
            return False
        new = [self._wall_solid(nm, a, b) for nm, a, b in segs]
        if check and not self._fits(new, join):
            return False
        for (nm, a, b), s in zip(segs, new):
            self.walls.append({"name": nm, "from": list(a), "to": list(b), "thickness": self.t,
                               "reflectivity": self._refl()})
            self.solids.append(s)
        return True

    def _add_obstacle(self, d: dict) -> bool:
        if d["shape"] == "box":
            s = Solid(d["name"], "obstacle", "box", tuple(d["center"]), tuple(d["size"]), math.radians(d["angle"]))
        else:
            s = Solid(d["name"], "obstacle", "cylinder", tuple(d["center"]), radius=d["radius"])
        if not self._fits([s]):
            return False
        d["reflectivity"] = self._refl(self.cfg.obstacle_reflectivity)
        self.obstacles.append(d)
        self.solids.append(s)
        return True

    def _place(self, make, n: int):
        k = 0
        for _ in range(n):
            for _ in range(PLACE_TRIES):
                if make(k):
                    k += 1
                    break

    def _count(self, c: Count) -> int:
        return self.rng.randint(c[0], c[1])

    def _comb(self, k: int) -> bool:
        rng, cfg, t = self.rng, self.cfg, self.t
        vertical = rng.random() < 0.5  # spurs along y, spaced along x
        across = 0 if vertical else 1
        lo, hi = self.lo[across], self.hi[across]
        along_lo, along_hi = self.lo[1 - across], self.hi[1 - across]
        n = self._count(cfg.comb_spurs)
        widths = [rng.uniform(*cfg.corridor_mm) for _ in range(n)]
        span = sum(widths) + n * t
        if span > hi - lo - cfg.min_passage_mm:
            return False
        p = rng.uniform(lo, hi - span - cfg.min_passage_mm)
        side = rng.random() < 0.5
        segs = []
        for i, w in enumerate(widths):
            p += w + t / 2.0
            end_gap = rng.uniform(*cfg.corridor_mm)
            if side:
                a, b = along_lo - t / 2.0, along_hi - end_gap - t / 2.0
            else:
                a, b = along_hi + t / 2.0, along_lo + end_gap + t / 2.0
            if vertical:
                segs.append((f"comb{k}_{i}", (p, a), (p, b)))
            else:
                segs.append((f"comb{k}_{i}", (a, p), (b, p)))
            p += t / 2.0
            side = not side
        if not self._add_walls(segs):
            return False
        # the corridor ends at the last spur's root: a dead end
        nm, a, b = segs[-1]
        self.pockets.append(((a[0] + b[0]) / 2, (a[1] + b[1]) / 2))
        return True

    def _wall_root(self):
        """A point on an outer wall's centre line and the inward unit vector."""
        side = self.rng.randrange(4)
        h = self.t / 2.0
        m = self.cfg.min_passage_mm + 1.5 * self.t
        if side in (0, 2):
            x = self.rng.uniform(self.lo[0] + m, self.hi[0] - m)
            return (x, h) if side == 0 else (x, self.H - h), (0.0, 1.0 if side == 0 else -1.0)
        y = self.rng.uniform(self.lo[1] + m, self.hi[1] - m)
        return (h, y) if side == 3 else (self.W - h, y), (1.0 if side == 3 else -1.0, 0.0)

    def _spur(self, k: int) -> bool:
        rng = self.rng
        (x, y), (ux, uy) = self._wall_root()
        inner = (self.hi[0] - self.lo[0]) if ux else (self.hi[1] - self.lo[1])
        length = rng.uniform(0.2, 0.6) * inner
        end = (x + ux * length, y + uy * length)
        segs = [(f"spur{k}", (x, y), end)]
        pocket = None
        if rng.random() < 0.35:  # an L: a lintel along the wall it grew from
            sgn = rng.choice((-1.0, 1.0))
            lin = rng.uniform(self.cfg.min_passage_mm, 0.35 * inner)
            segs.append((f"spur{k}_lintel", end, (end[0] + sgn * uy * lin, end[1] + sgn * ux * lin)))
            pocket = (end[0] + sgn * uy * lin / 2 - ux * length / 2, end[1] + sgn * ux * lin / 2 - uy * length / 2)
        if not self._add_walls(segs):
            return False
        if pocket is not None:
            self.pockets.append(pocket)
        return True

    def _bay(self, k: int) -> bool:
        rng, cfg = self.rng, self.cfg
        cx, cy = rng.choice(((0, 0), (1, 0), (0, 1), (1, 1)))  # which corner
        h = self.t / 2.0
        bw = rng.uniform(2.5 * cfg.min_passage_mm, 0.45 * self.W)
        bd = rng.uniform(2.0 * cfg.min_passage_mm, 0.45 * self.H)
        opening = rng.uniform(1.1 * cfg.min_passage_mm, 0.6 * bw)
        X = (lambda v: v) if cx == 0 else (lambda v: self.W - v)
        Y = (lambda v: v) if cy == 0 else (lambda v: self.H - v)
        side = ((X(bw), Y(h)), (X(bw), Y(bd)))
        lintel = ((X(bw), Y(bd)), (X(self.lo[0] + opening + self.t / 2.0), Y(bd)))
        if rng.random() < 0.5:  # mirrored: the side wall from the other wall of the corner
            side = ((X(h), Y(bd)), (X(bw), Y(bd)))
            lintel = ((X(bw), Y(bd)), (X(bw), Y(self.lo[1] + opening + self.t / 2.0)))
        if not self._add_walls([(f"bay{k}_side", *side), (f"bay{k}_lintel", *lintel)]):
            return False
        self.pockets.append((X(bw / 2.0), Y(bd / 2.0)))
        return True

    def _divider(self, k: int) -> bool:
        rng = self.rng
        length = rng.uniform(100.0, 300.0)
        ang = math.radians(rng.choice((0, 90, 45, 135)))
        x, y = rng.uniform(self.lo[0], self.hi[0]), rng.uniform(self.lo[1], self.hi[1])
        dx, dy = math.cos(ang) * length / 2, math.sin(ang) * length / 2
        return self._add_walls([(f"divider{k}", (x - dx, y - dy), (x + dx, y + dy))], join=False)

    def _box(self, k: int) -> bool:
        rng, cfg = self.rng, self.cfg
        sz = [round(rng.uniform(*cfg.box_side_mm)), round(rng.uniform(*cfg.box_side_mm))]
        c = [round(rng.uniform(self.lo[0], self.hi[0])), round(rng.uniform(self.lo[1], self.hi[1]))]
        return self._add_obstacle({"name": f"box{k}", "shape": "box", "center": c, "size": sz,
                                   "angle": rng.randrange(0, 180)})

    def _post(self, k: int) -> bool:
        rng, cfg = self.rng, self.cfg
        r = round(rng.uniform(*cfg.post_radius_mm))
        c = [round(rng.uniform(self.lo[0], self.hi[0])), round(rng.uniform(self.lo[1], self.hi[1]))]
        return self._add_obstacle({"name": f"post{k}", "shape": "cylinder", "center": c, "radius": r})

    # the rest
    def _proto(self, start=(0.0, 0.0), darks=()) -> Arena:
        return Arena(self.name, (self.W, self.H), tuple(s for s in self.solids if s.kind == "wall"),
                     tuple(s for s in self.solids if s.kind == "obstacle"), (), tuple(darks), start, 0.0)

    def _grid(self):
        g = self.cfg.grid_mm
        xs = (np.arange(int(self.W // g)) + 0.5) * g
        ys = (np.arange(int(self.H // g)) + 0.5) * g
        gx, gy = np.meshgrid(xs, ys)
        return np.stack([gx.ravel(), gy.ravel()], axis=1)

    def _dark_area(self, k: int, target: float, cells: np.ndarray, start, gradient: float):
        rng = self.rng
        R = K.BODY_RADIUS_MM
        if self.pockets and rng.random() < 0.5:
            cx, cy = rng.choice(self.pockets)
        elif rng.random() < 0.3:  # a corner of the room
            cx = self.lo[0] + 40.0 if rng.random() < 0.5 else self.hi[0] - 40.0
            cy = self.lo[1] + 40.0 if rng.random() < 0.5 else self.hi[1] - 40.0
        else:
            cx, cy = cells[rng.randrange(len(cells))]
        circle = rng.random() < 0.4
        aspect = rng.uniform(0.6, 1.6)

        def make(s):
            if circle:
                return DarkArea(f"dark{k}", "circle", (round(cx), round(cy)), round(max(s, 20.0)))
            hx, hy = s * math.sqrt(aspect), s / math.sqrt(aspect)
            x0, x1 = max(self.lo[0], round(cx - hx)), min(self.hi[0], round(cx + hx))
            y0, y1 = max(self.lo[1], round(cy - hy)), min(self.hi[1], round(cy + hy))
            if x1 - x0 < 20 or y1 - y0 < 20:
                return None
            return DarkArea(f"dark{k}", "polygon", points=((x0, y0), (x1, y0), (x1, y1), (x0, y1)))

        lo_s, hi_s = 20.0, max(self.W, self.H)
        for _ in range(24):  # bisect the size to the target share of the reachable floor
            mid = 0.5 * (lo_s + hi_s)
            area = make(mid)
            share = float(_area_mask(area, cells).mean()) if area is not None else 0.0
            lo_s, hi_s = (mid, hi_s) if share < target else (lo_s, mid)
        area = make(hi_s)
        if area is None:
            return None
        # the start stays in full light: outside the area's ramp (half the gradient) by a body radius
        sd = float(area.signed_distance(np.array([start]))[0])
        if sd < gradient / 2.0 + R:
            return None
        return area

    def _dark_json(self, area: DarkArea) -> dict:
        if area.shape == "circle":
            return {"name": area.name, "shape": "circle", "center": list(area.center), "radius": area.radius}
        return {"name": area.name, "shape": "polygon", "points": [list(p) for p in area.points]}

    def arena_dict(self) -> dict | None:
        rng, cfg = self.rng, self.cfg
        features = ([self._comb] * self._count(cfg.combs) + [self._bay] * self._count(cfg.bays)
                    + [self._spur] * self._count(cfg.spurs) + [self._divider] * self._count(cfg.dividers))
        counters: dict = {}
        for f in features:  # walls first, in the drawn counts, then the obstacles around them
            k = counters.get(f.__name__, 0)
            for _ in range(PLACE_TRIES):
                if f(k):
                    counters[f.__name__] = k + 1
                    break
        self._place(self._box, self._count(cfg.boxes))
        self._place(self._post, self._count(cfg.posts))
        R = K.BODY_RADIUS_MM
        proto = self._proto()
        grid = self._grid()
        W, H = self.W, self.H
        edge = np.minimum(np.minimum(grid[:, 0], W - grid[:, 0]), np.minimum(grid[:, 1], H - grid[:, 1]))
        clear = np.minimum(clearances_2d(proto, grid), edge)
        cand = grid[clear >= R + cfg.start_margin_mm + 1.0]
        free = int((clear >= R).sum())
        if len(cand) == 0:
            return None
        for _ in range(5):
            start = tuple(float(round(v)) for v in cand[rng.randrange(len(cand))])
            cells = reachable_floor(self._proto(start), R, cfg.grid_mm)
            if len(cells) >= cfg.min_reachable * free:
                break
        else:
            return None
        gradient = float(round(rng.uniform(*cfg.dark_gradient_mm)))
        n_dark = self._count(cfg.dark_areas)
        total = rng.uniform(*cfg.dark_share)
        weights = [rng.uniform(0.5, 1.5) for _ in range(n_dark)]
        darks = []
        for k, wgt in enumerate(weights):
            for _ in range(PLACE_TRIES):
                area = self._dark_area(k, max(cfg.dark_min_share * 1.5, total * wgt / sum(weights)), cells, start,
                                       gradient)
                if area is not None:
                    darks.append(area)
                    break
        if not darks:
            return None
        lit = self._proto(start, darks)
        # the lamp over lit reachable floor, the farthest from the dark of a few tries
        tries = [cells[rng.randrange(len(cells))] for _ in range(12)]
        lamp = max(tries, key=lambda p: min(float(a.signed_distance(np.array([p]))[0]) for a in darks))
        share = dark_share_of(lit, cells)
        n_inner = len(self.walls) - 4
        boxes = sum(o["shape"] == "box" for o in self.obstacles)
        refl = [w["reflectivity"] for w in self.walls]
        desc = (f"Generated by cgps_sim.arenagen v{GENERATOR_VERSION} ({self.family} family): "
                f"{W:g} x {H:g} mm, {n_inner} inner walls, {boxes} boxes, {len(self.obstacles) - boxes} posts, "
                f"wall reflectivity {min(refl):.2f}-{max(refl):.2f}, {len(darks)} dark areas "
                f"({share:.0%} of the reachable floor).")
        return {
            "name": self.name, "description": desc, "size": [W, H], "ambient_light": 0.9,
            "dark_gradient_mm": gradient, "walls": self.walls, "obstacles": self.obstacles,
            "lamps": [{"name": "lamp", "position": [round(float(lamp[0])), round(float(lamp[1]))],
                       "intensity": round(rng.uniform(0.7, 1.0), 2)}],
            "dark_areas": [self._dark_json(a) for a in darks],
            "start": {"position": list(start), "heading": rng.randrange(0, 360), "radius": 40},
        }


# --- command line ---------------------------------------------------------------------

def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m cgps_sim.arenagen",
                                description="Print a generated arena as JSON (and optionally draw it).")
    p.add_argument("spec", help=f"SEED, FAMILY:SEED, or the full name ({SPEC_SYNTAX})")
    p.add_argument("--png", default=None, metavar="FILE", help="also write a top view of it to FILE")
    p.add_argument("--width", type=int, default=600, help="the top view's width in pixels")
    args = p.parse_args(argv)
    spec = args.spec if args.spec.startswith(GENERATED_PREFIX) else GENERATED_PREFIX + args.spec
    try:
        arena = arena_from_spec(spec)
    except ArenaError as e:
        print(f"{p.prog}: error: {e}", file=sys.stderr)
        return 2
    import json

    from .arena import arena_to_dict

    print(json.dumps(arena_to_dict(arena), indent=1))
    if args.png:
        from .render import render_top_view, save_png

        save_png(args.png, render_top_view(arena, width_px=args.width))
    return 0


if __name__ == "__main__":
    sys.exit(main())
