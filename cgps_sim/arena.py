"""Arenas: the validated JSON format of walls, obstacles, lamps, dark areas and start pose, and its 2D geometry.

An arena file is a JSON object (all lengths in mm, the floor is the plane
z=0, x to the right, y up, angles in degrees counter-clockwise from +x)::

    {
      "name": "default",                      # required, a short identifier
      "description": "...",                   # optional text
      "size": [1000, 1000],                   # required: the floor is [0, W] x [0, H]
      "ambient_light": 0.9,                   # optional 0..1: room light outside dark areas
      "dark_gradient_mm": 120,                # optional > 0: width of the light ramp at a dark area's edge
      "walls": [                              # thick segments; boxes extended by half
        {"from": [x, y], "to": [x, y],        #   their thickness at both ends so that
         "thickness": 10, "height": 50,       #   walls meeting at a corner close it
         "reflectivity": 1.0, "name": "w1"}   #   (thickness, height, reflectivity, name optional)
      ],
      "obstacles": [                          # movable things
        {"name": "box1", "shape": "box", "center": [x, y], "size": [w, h], "angle": 0,
         "height": 50, "reflectivity": 1.0},
        {"name": "post", "shape": "cylinder", "center": [x, y], "radius": 20}
      ],
      "lamps": [{"position": [x, y], "intensity": 1.0, "name": "lamp"}],
      "dark_areas": [
        {"name": "cave", "shape": "circle", "center": [x, y], "radius": 120},
        {"name": "den", "shape": "polygon", "points": [[x, y], ...]}   # convex or not, >= 3 points
      ],
      "start": {"position": [x, y], "heading": 90, "radius": 40}   # radius: the drawn start spot
    }

A bad file raises `ArenaError` naming the file, the field and the problem.
Reflectivity 1.0 is the paper's white walls; the floor is black (reflects nothing).
"""
from __future__ import annotations

import copy
import json
import math
import os
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

import numpy as np

ARENA_DIR = Path(__file__).resolve().parent / "arenas"

DEFAULT_WALL_THICKNESS_MM = 10.0
DEFAULT_HEIGHT_MM = 50.0
# Walls must be thick enough that a robot moving at most a few mm per tick
# cannot skip over one between two overlap tests.
MIN_THICKNESS_MM = 2.0
# Solids must stand above the robot's collision height and its sensors (15 mm).
MIN_HEIGHT_MM = 20.0
DEFAULT_AMBIENT_LIGHT = 0.9
# An arena file larger than this is refused unread (the built-in ones are a few kB).
MAX_FILE_BYTES = 16 * 1024 * 1024
DEFAULT_DARK_GRADIENT_MM = 120.0


class ArenaError(ValueError):
    """An arena description is invalid; the message names where and why."""


@dataclass(frozen=True)
class Solid:
    """A wall or an obstacle, as a box or an upright cylinder."""

    name: str
    kind: str  # "wall" or "obstacle"
    shape: str  # "box" or "cylinder"
    center: tuple[float, float]
    size: tuple[float, float] = (0.0, 0.0)  # box: extent along its own x, y
    angle: float = 0.0  # radians
    radius: float = 0.0  # cylinder
    height: float = DEFAULT_HEIGHT_MM
    reflectivity: float = 1.0

    def moved(self, dx: float, dy: float) -> "Solid":
        return Solid(self.name, self.kind, self.shape, (self.center[0] + dx, self.center[1] + dy),
                     self.size, self.angle, self.radius, self.height, self.reflectivity)

    def corners(self) -> np.ndarray:
        """A box's four corners (counter-clockwise), (4, 2)."""
        hx, hy = self.size[0] / 2.0, self.size[1] / 2.0
        c, s = math.cos(self.angle), math.sin(self.angle)
        loc = np.array([[-hx, -hy], [hx, -hy], [hx, hy], [-hx, hy]])
        rot = np.array([[c, -s], [s, c]])
        return loc @ rot.T + np.array(self.center)


@dataclass(frozen=True)
class Lamp:
    name: str
    position: tuple[float, float]
    intensity: float = 1.0


@dataclass(frozen=True)
class DarkArea:
    name: str
    shape: str  # "circle" or "polygon"
    center: tuple[float, float] = (0.0, 0.0)
    radius: float = 0.0
    points: tuple[tuple[float, float], ...] = ()

    def moved(self, dx, dy):
        return DarkArea(self.name, self.shape, (self.center[0] + dx, self.center[1] + dy), self.radius,
                        tuple((px + dx, py + dy) for px, py in self.points))

    def signed_distance(self, pts: np.ndarray) -> np.ndarray:
        """Signed distance (mm, negative inside) of points (n, 2) to the area's edge."""
        pts = np.asarray(pts, dtype=float).reshape(-1, 2)
        if self.shape == "circle":
            return np.hypot(pts[:, 0] - self.center[0], pts[:, 1] - self.center[1]) - self.radius
        a, ab, ab2 = self._edge_arrays
        ap = pts[:, None, :] - a[None, :, :]  # (n, m, 2)
        t = np.clip((ap[..., 0] * ab[:, 0] + ap[..., 1] * ab[:, 1]) / ab2, 0.0, 1.0)
        ex = ap[..., 0] - t * ab[:, 0]
        ey = ap[..., 1] - t * ab[:, 1]
        d = np.sqrt((ex * ex + ey * ey).min(axis=1))
        inside = _points_in_polygon(pts, a)
        return np.where(inside, -d, d)

    @cached_property
    def _edge_arrays(self):
        poly = np.asarray(self.points, dtype=float)
        ab = np.roll(poly, -1, axis=0) - poly
        return poly, ab, (ab * ab).sum(-1)

    @cached_property
    def _bbox(self):
        if self.shape == "circle":
            cx, cy = self.center
            return (cx - self.radius, cy - self.radius, cx + self.radius, cy + self.radius)
        xs = [p[0] for p in self.points]
        ys = [p[1] for p in self.points]
        return (min(xs), min(ys), max(xs), max(ys))

    @cached_property
    def _edges(self):
        pts = self.points
        return tuple((pts[i - 1][0], pts[i - 1][1], pts[i][0], pts[i][1]) for i in range(len(pts)))

    @cached_property
    def _rect(self):
        """(cx, cy, hx, hy) if the polygon is an axis-aligned rectangle, else None."""
        if self.shape != "polygon" or len(self.points) != 4:
            return None
        xs = sorted({p[0] for p in self.points})
        ys = sorted({p[1] for p in self.points})
        if len(xs) != 2 or len(ys) != 2 or {(p[0], p[1]) for p in self.points} != {(a, b) for a in xs for b in ys}:
            return None
        return ((xs[0] + xs[1]) / 2, (ys[0] + ys[1]) / 2, (xs[1] - xs[0]) / 2, (ys[1] - ys[0]) / 2)

    def signed_distance_at(self, x: float, y: float) -> float:
        """`signed_distance` for one point, in plain Python (used on every sensor reading)."""
        if self.shape == "circle":
            return math.hypot(x - self.center[0], y - self.center[1]) - self.radius
        rect = self._rect
        if rect is not None:
            qx = abs(x - rect[0]) - rect[2]
            qy = abs(y - rect[1]) - rect[3]
            if qx > 0.0 and qy > 0.0:
                return math.sqrt(qx * qx + qy * qy)
            return qx if qx > qy else qy
        best = math.inf
        for ax, ay, bx, by in self._edges:
            ex, ey = bx - ax, by - ay
            px, py = x - ax, y - ay
            t = (px * ex + py * ey) / (ex * ex + ey * ey)
            t = 0.0 if t < 0.0 else (1.0 if t > 1.0 else t)
            dx, dy = px - t * ex, py - t * ey
            d2 = dx * dx + dy * dy
            if d2 < best:
                best = d2
        d = math.sqrt(best)
        return -d if self.contains(x, y) else d

    def contains(self, x: float, y: float) -> bool:
        """Whether the point is inside (pure Python: called every tick)."""
        x0, y0, x1, y1 = self._bbox
        if x < x0 or x > x1 or y < y0 or y > y1:
            return False
        if self.shape == "circle":
            dx, dy = x - self.center[0], y - self.center[1]
            return dx * dx + dy * dy < self.radius * self.radius
        inside = False
        for ax, ay, bx, by in self._edges:
            if (ay > y) != (by > y) and x < ax + (y - ay) * (bx - ax) / (by - ay):
                inside = not inside
        return inside


def _points_in_polygon(pts: np.ndarray, poly: np.ndarray) -> np.ndarray:
    """Even-odd rule, vectorised over points."""
    x, y = pts[:, 0:1], pts[:, 1:2]
    ax, ay = poly[:, 0], poly[:, 1]
    bx, by = np.concatenate([ax[1:], ax[:1]]), np.concatenate([ay[1:], ay[:1]])
    crosses = (ay > y) != (by > y)
    with np.errstate(divide="ignore", invalid="ignore"):
        xint = ax + (y - ay) * (bx - ax) / (by - ay)
    return (crosses & (x < xint)).sum(axis=1) % 2 == 1


@dataclass(frozen=True)
class Arena:
    """A validated arena (see the module docstring for the file format)."""

    name: str
    size: tuple[float, float]
    walls: tuple[Solid, ...]
    obstacles: tuple[Solid, ...]
    lamps: tuple[Lamp, ...]
    dark_areas: tuple[DarkArea, ...]
    start_position: tuple[float, float]
    start_heading: float  # radians
    start_radius: float = 40.0
    ambient_light: float = DEFAULT_AMBIENT_LIGHT
    dark_gradient_mm: float = DEFAULT_DARK_GRADIENT_MM
    description: str = ""
    source: str = ""  # the file it came from, if any
    data: dict = field(default_factory=dict, compare=False, repr=False)  # the JSON it was built from

    @property
    def solids(self) -> tuple[Solid, ...]:
        return self.walls + self.obstacles

    @cached_property
    def _solid_params(self):
        """Per solid (is_cylinder, cx, cy, cos, sin, half-size x or radius, half-size y)."""
        return tuple((s.shape == "cylinder", s.center[0], s.center[1], math.cos(s.angle), math.sin(s.angle),
                      s.radius if s.shape == "cylinder" else s.size[0] / 2.0, s.size[1] / 2.0) for s in self.solids)

    def solid_index(self, name_or_index) -> int:
        """Index into `obstacles` by name or position; walls by name (offset by len(obstacles))."""
        if isinstance(name_or_index, (int, np.integer)) and not isinstance(name_or_index, bool):
            i = int(name_or_index)
            if not 0 <= i < len(self.obstacles):
                raise IndexError(f"arena {self.name!r} has {len(self.obstacles)} obstacles, no index {i}")
            return i
        for i, o in enumerate(self.obstacles):
            if o.name == name_or_index:
                return i
        for i, w in enumerate(self.walls):
            if w.name == name_or_index:
                return len(self.obstacles) + i
        raise KeyError(f"arena {self.name!r} has no obstacle or wall named {name_or_index!r}")

    def with_offsets(self, offsets: dict[str, tuple[float, float]]) -> "Arena":
        """This arena with some obstacles/walls (by name) moved by (dx, dy)."""
        obs = list(self.obstacles)
        walls = list(self.walls)
        for name, (dx, dy) in offsets.items():
            i = self.solid_index(name)
            if i < len(obs):
                obs[i] = obs[i].moved(dx, dy)
            else:
                j = i - len(obs)
                walls[j] = walls[j].moved(dx, dy)
        return Arena(self.name, self.size, tuple(walls), tuple(obs), self.lamps, self.dark_areas,
                     self.start_position, self.start_heading, self.start_radius, self.ambient_light,
                     self.dark_gradient_mm, self.description, self.source, self.data)

    def darkness(self, pts: np.ndarray) -> np.ndarray:
        """0 (room light) .. 1 (fully dark) at points (n, 2): a smooth ramp
        `dark_gradient_mm` wide centred on each dark area's edge."""
        pts = np.asarray(pts, dtype=float).reshape(-1, 2)
        out = np.zeros(len(pts))
        g = self.dark_gradient_mm
        half = 0.5 * g
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        for area in self.dark_areas:
            x0, y0, x1, y1 = area._bbox
            if lo[0] > x1 + half or hi[0] < x0 - half or lo[1] > y1 + half or hi[1] < y0 - half:
                continue  # every point is farther than the ramp
            u = np.clip(0.5 - area.signed_distance(pts) / g, 0.0, 1.0)
            out = np.maximum(out, u * u * (3.0 - 2.0 * u))  # smoothstep
        return out

    def dark_area_near(self, x: float, y: float, r: float) -> bool:
        """Whether a dark area's bounding box comes within r of (x, y): if not, no point
        within r of it is in the dark."""
        for area in self.dark_areas:
            x0, y0, x1, y1 = area._bbox
            if x0 - r <= x <= x1 + r and y0 - r <= y <= y1 + r:
                return True
        return False

    def darkness_may_reach(self, x: float, y: float, r: float) -> bool:
        """Whether some point within r of (x, y) may be darkened at all (bounding boxes)."""
        return self.dark_area_near(x, y, 0.5 * self.dark_gradient_mm + r)

    def darkness_at(self, x: float, y: float) -> float:
        """`darkness` for one point, in plain Python."""
        g = self.dark_gradient_mm
        half = 0.5 * g
        out = 0.0
        for area in self.dark_areas:
            x0, y0, x1, y1 = area._bbox
            if x > x1 + half or x < x0 - half or y > y1 + half or y < y0 - half:
                continue
            u = 0.5 - area.signed_distance_at(x, y) / g
            if u <= 0.0:
                continue
            u = 1.0 if u > 1.0 else u
            u = u * u * (3.0 - 2.0 * u)
            if u > out:
                out = u
        return out

    def in_dark(self, x: float, y: float) -> bool:
        for area in self.dark_areas:
            if area.contains(x, y):
                return True
        return False

    def in_dark_points(self, pts: np.ndarray) -> np.ndarray:
        """`in_dark` for points (n, 2) at once (the same even-odd and strict-circle rules)."""
        pts = np.asarray(pts, dtype=float).reshape(-1, 2)
        out = np.zeros(len(pts), dtype=bool)
        for area in self.dark_areas:
            rect = area._rect
            if area.shape == "circle":
                dx, dy = pts[:, 0] - area.center[0], pts[:, 1] - area.center[1]
                out |= dx * dx + dy * dy < area.radius * area.radius
            elif rect is not None:  # the even-odd rule on an axis-aligned rectangle: half-open
                cx, cy, hx, hy = rect
                out |= ((pts[:, 0] >= cx - hx) & (pts[:, 0] < cx + hx)
                        & (pts[:, 1] >= cy - hy) & (pts[:, 1] < cy + hy))
            else:
                out |= _points_in_polygon(pts, np.asarray(area.points, dtype=float))
        return out


# --- loading and validation ----------------------------------------------------

#: The prefix of a generated arena's name (``gen:SEED``, ``gen:FAMILY:SEED``; see cgps_sim.arenagen).
GENERATED_PREFIX = "gen:"


def list_arenas() -> list[str]:
    """Names of the built-in arenas (generated ones, ``gen:SEED``, are not listed: there is one per seed)."""
    return sorted(p.stem for p in ARENA_DIR.glob("*.json"))


def load_arena(arena) -> Arena:
    """An `Arena` from a built-in name, a generated arena's name (``gen:SEED`` or
    ``gen:FAMILY:SEED``, see `cgps_sim.arenagen`), a path to a JSON file, a dict, or an `Arena`."""
    if isinstance(arena, Arena):
        return arena
    if isinstance(arena, dict):
        return arena_from_dict(arena, source="<dict>")
    if not isinstance(arena, (str, os.PathLike)):
        raise TypeError(f"arena must be a name, a path, a dict or an Arena, not {type(arena).__name__}")
    s = os.fspath(arena)
    if isinstance(arena, str) and s.startswith(GENERATED_PREFIX):
        from .arenagen import arena_from_spec  # the generator needs this module: imported on use

        return arena_from_spec(s)
    builtin = ARENA_DIR / f"{s}.json"
    path = builtin if (os.sep not in s and not s.endswith(".json") and builtin.exists()) else Path(s)
    if not path.exists():
        raise ArenaError(f"no arena {s!r}: not a built-in ({', '.join(list_arenas())}), "
                         f"a generated one ({GENERATED_PREFIX}SEED) nor a file")
    if not path.is_file():
        raise ArenaError(f"{path}: not a regular file")
    try:
        size = path.stat().st_size
        if size > MAX_FILE_BYTES:
            raise ArenaError(f"{path}: {size} bytes, more than an arena file may have ({MAX_FILE_BYTES})")
        text = path.read_text(encoding="utf-8")
    except OSError as e:
        raise ArenaError(f"{path}: cannot read it: {e.strerror or e}") from None
    except UnicodeDecodeError:
        raise ArenaError(f"{path}: not UTF-8 text") from None
    try:
        data = json.loads(text)
    except json.JSONDecodeError as e:
        raise ArenaError(f"{path}: not valid JSON: {e}") from None
    except RecursionError:
        raise ArenaError(f"{path}: nested too deeply to be an arena") from None
    return arena_from_dict(data, source=str(path))


def _fail(src, where, msg):
    raise ArenaError(f"{src}: {where}: {msg}")


def _num(src, where, v, lo=None, hi=None, lo_open=False):
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        _fail(src, where, f"expected a finite number, got {v!r}")
    v = float(v)
    if lo is not None and (v < lo or (lo_open and v <= lo)):
        _fail(src, where, f"must be {'>' if lo_open else '>='} {lo}, got {v}")
    if hi is not None and v > hi:
        _fail(src, where, f"must be <= {hi}, got {v}")
    return v


def _point(src, where, v):
    if not isinstance(v, (list, tuple)) or len(v) != 2:
        _fail(src, where, f"expected [x, y], got {v!r}")
    return (_num(src, where + "[0]", v[0]), _num(src, where + "[1]", v[1]))


def _keys(src, where, obj, required, optional):
    if not isinstance(obj, dict):
        _fail(src, where, f"expected an object, got {type(obj).__name__}")
    missing = [k for k in required if k not in obj]
    if missing:
        _fail(src, where, f"missing field {missing[0]!r}")
    unknown = sorted(set(obj) - set(required) - set(optional))
    if unknown:
        _fail(src, where, f"unknown field {unknown[0]!r} (allowed: {', '.join(list(required) + list(optional))})")


def _list(src, where, v):
    if not isinstance(v, list):
        _fail(src, where, f"expected a list, got {type(v).__name__}")
    return v


def arena_from_dict(data: dict, source: str = "<dict>") -> Arena:
    """Validate a parsed arena description and build the `Arena`."""
    try:
        return _arena_from_dict(data, source)
    except RecursionError:
        raise ArenaError(f"{source}: nested too deeply to be an arena") from None


def _arena_from_dict(data: dict, source: str) -> Arena:
    src = source
    _keys(src, "arena", data, ["name", "size", "start"],
          ["description", "ambient_light", "dark_gradient_mm", "walls", "obstacles", "lamps", "dark_areas"])
    name = data["name"]
    if not isinstance(name, str) or not name:
        _fail(src, "name", "expected a non-empty string")
    size = _point(src, "size", data["size"])
    if size[0] <= 0 or size[1] <= 0:
        _fail(src, "size", f"must be positive, got {list(size)}")
    names: set[str] = set()

    def _name(where, obj, default):
        n = obj.get("name", default)
        if not isinstance(n, str) or not n:
            _fail(src, where + ".name", "expected a non-empty string")
        if n in names:
            _fail(src, where + ".name", f"duplicate name {n!r}")
        names.add(n)
        return n

    walls = []
    for i, w in enumerate(_list(src, "walls", data.get("walls", []))):
        where = f"walls[{i}]"
        _keys(src, where, w, ["from", "to"], ["thickness", "height", "reflectivity", "name"])
        a, b = _point(src, where + ".from", w["from"]), _point(src, where + ".to", w["to"])
        t = _num(src, where + ".thickness", w.get("thickness", DEFAULT_WALL_THICKNESS_MM), MIN_THICKNESS_MM)
        h = _num(src, where + ".height", w.get("height", DEFAULT_HEIGHT_MM), MIN_HEIGHT_MM)
        r = _num(src, where + ".reflectivity", w.get("reflectivity", 1.0), 0.0, 1.0)
        length = math.hypot(b[0] - a[0], b[1] - a[1])
        if length <= 0:
            _fail(src, where, "'from' and 'to' are the same point")
        walls.append(Solid(_name(where, w, f"wall{i}"), "wall", "box", ((a[0] + b[0]) / 2, (a[1] + b[1]) / 2),
                           (length + t, t), math.atan2(b[1] - a[1], b[0] - a[0]), 0.0, h, r))
    obstacles = []
    for i, o in enumerate(_list(src, "obstacles", data.get("obstacles", []))):
        where = f"obstacles[{i}]"
        if not isinstance(o, dict) or o.get("shape") not in ("box", "cylinder"):
            _fail(src, where + ".shape", f"expected 'box' or 'cylinder', got {o.get('shape') if isinstance(o, dict) else o!r}")
        common = ["height", "reflectivity", "name"]
        if o["shape"] == "box":
            _keys(src, where, o, ["shape", "center", "size"], ["angle"] + common)
            sz = _point(src, where + ".size", o["size"])
            if min(sz) < MIN_THICKNESS_MM:
                _fail(src, where + ".size", f"each side must be >= {MIN_THICKNESS_MM} mm, got {list(sz)}")
            solid_kw = dict(size=sz, angle=math.radians(_num(src, where + ".angle", o.get("angle", 0.0))))
        else:
            _keys(src, where, o, ["shape", "center", "radius"], common)
            solid_kw = dict(radius=_num(src, where + ".radius", o["radius"], MIN_THICKNESS_MM))
        obstacles.append(Solid(_name(where, o, f"obstacle{i}"), "obstacle", o["shape"],
                               _point(src, where + ".center", o["center"]),
                               height=_num(src, where + ".height", o.get("height", DEFAULT_HEIGHT_MM), MIN_HEIGHT_MM),
                               reflectivity=_num(src, where + ".reflectivity", o.get("reflectivity", 1.0), 0.0, 1.0),
                               **solid_kw))
    lamps = []
    for i, l in enumerate(_list(src, "lamps", data.get("lamps", []))):
        where = f"lamps[{i}]"
        _keys(src, where, l, ["position"], ["intensity", "name"])
        lamps.append(Lamp(_name(where, l, f"lamp{i}"), _point(src, where + ".position", l["position"]),
                          _num(src, where + ".intensity", l.get("intensity", 1.0), 0.0)))
    darks = []
    for i, d in enumerate(_list(src, "dark_areas", data.get("dark_areas", []))):
        where = f"dark_areas[{i}]"
        if not isinstance(d, dict) or d.get("shape") not in ("circle", "polygon"):
            _fail(src, where + ".shape", "expected 'circle' or 'polygon'")
        if d["shape"] == "circle":
            _keys(src, where, d, ["shape", "center", "radius"], ["name"])
            darks.append(DarkArea(_name(where, d, f"dark{i}"), "circle", _point(src, where + ".center", d["center"]),
                                  _num(src, where + ".radius", d["radius"], 0.0, lo_open=True)))
        else:
            _keys(src, where, d, ["shape", "points"], ["name"])
            pts = _list(src, where + ".points", d["points"])
            if len(pts) < 3:
                _fail(src, where + ".points", f"a polygon needs at least 3 points, got {len(pts)}")
            pts = tuple(_point(src, f"{where}.points[{j}]", p) for j, p in enumerate(pts))
            area2 = sum(pts[j][0] * pts[j - 1][1] - pts[j - 1][0] * pts[j][1] for j in range(len(pts)))
            if abs(area2) < 1e-9:
                _fail(src, where + ".points", "the polygon has no area")
            darks.append(DarkArea(_name(where, d, f"dark{i}"), "polygon", points=pts))
    st = data["start"]
    _keys(src, "start", st, ["position"], ["heading", "radius"])
    spos = _point(src, "start.position", st["position"])
    if not (0 <= spos[0] <= size[0] and 0 <= spos[1] <= size[1]):
        _fail(src, "start.position", f"{list(spos)} is outside the floor [0, {size[0]}] x [0, {size[1]}]")
    heading = math.radians(_num(src, "start.heading", st.get("heading", 90.0)))
    srad = _num(src, "start.radius", st.get("radius", 40.0), 0.0)
    amb = _num(src, "ambient_light", data.get("ambient_light", DEFAULT_AMBIENT_LIGHT), 0.0, 1.0)
    grad = _num(src, "dark_gradient_mm", data.get("dark_gradient_mm", DEFAULT_DARK_GRADIENT_MM), 0.0, lo_open=True)
    desc = data.get("description", "")
    if not isinstance(desc, str):
        _fail(src, "description", "expected a string")
    arena = Arena(name, size, tuple(walls), tuple(obstacles), tuple(lamps), tuple(darks), spos, heading,
                  srad, amb, grad, desc, source, copy.deepcopy(data))
    inside = solid_at(arena, spos)
    if inside is not None:
        _fail(src, "start.position", f"{list(spos)} is inside {inside!r}")
    return arena


def arena_to_dict(arena: Arena) -> dict:
    """The JSON description an arena was built from (a deep copy)."""
    if not arena.data:
        raise ValueError(f"arena {arena.name!r} was not built from a description (use load_arena or arena_from_dict)")
    return copy.deepcopy(arena.data)


# --- exact 2D geometry (references for tests, rendering) ------------------------

def solid_outline(s: Solid, n_circle: int = 48) -> np.ndarray:
    """The solid's outline as a closed polygon (n, 2)."""
    if s.shape == "box":
        return s.corners()
    t = np.linspace(0.0, 2.0 * math.pi, n_circle, endpoint=False)
    return np.stack([s.center[0] + s.radius * np.cos(t), s.center[1] + s.radius * np.sin(t)], axis=1)


def ray_distance_2d(arena: Arena, origin, direction, max_dist: float) -> float:
    """Exact 2D distance along a ray to the first solid (inf if none within max_dist)."""
    ox, oy = float(origin[0]), float(origin[1])
    dx, dy = float(direction[0]), float(direction[1])
    n = math.hypot(dx, dy)
    dx, dy = dx / n, dy / n
    best = math.inf
    for s in arena.solids:
        if s.shape == "cylinder":
            fx, fy = ox - s.center[0], oy - s.center[1]
            b = fx * dx + fy * dy
            c = fx * fx + fy * fy - s.radius ** 2
            disc = b * b - c
            if disc >= 0:
                for t in (-b - math.sqrt(disc), -b + math.sqrt(disc)):
                    if t >= 0:
                        best = min(best, t)
                        break
        else:
            cs = s.corners()
            for k in range(4):
                ax, ay = cs[k]
                bx, by = cs[(k + 1) % 4]
                ex, ey = bx - ax, by - ay
                den = dx * ey - dy * ex
                if abs(den) < 1e-15:
                    continue
                t = ((ax - ox) * ey - (ay - oy) * ex) / den
                u = ((ax - ox) * dy - (ay - oy) * dx) / den
                if t >= 0 and 0 <= u <= 1:
                    best = min(best, t)
    return best if best <= max_dist else math.inf


def solid_at(arena: Arena, p) -> str | None:
    """The name of the first solid whose inside (or edge) holds the point, or None."""
    for s, d in zip(arena.solids, _solid_distances(arena, p)):
        if d <= 0.0:
            return s.name
    return None


def _solid_distances(arena: Arena, p):
    px, py = float(p[0]), float(p[1])
    for cyl, cx, cy, c, sn, hx, hy in arena._solid_params:
        dx, dy = px - cx, py - cy
        if cyl:
            yield math.sqrt(dx * dx + dy * dy) - hx
        else:
            qx = abs(c * dx + sn * dy) - hx
            qy = abs(c * dy - sn * dx) - hy
            yield math.sqrt(qx * qx + qy * qy) if qx > 0.0 and qy > 0.0 else (qx if qx > qy else qy)


def point_clearance_2d(arena: Arena, p) -> float:
    """Exact 2D distance from a point to the nearest solid (0 inside one)."""
    px, py = float(p[0]), float(p[1])
    best = math.inf
    for cyl, cx, cy, c, sn, hx, hy in arena._solid_params:
        dx, dy = px - cx, py - cy
        if cyl:
            d = math.sqrt(dx * dx + dy * dy) - hx
        else:
            qx = abs(c * dx + sn * dy) - hx
            qy = abs(c * dy - sn * dx) - hy
            if qx > 0.0 and qy > 0.0:
                d = math.sqrt(qx * qx + qy * qy)
            else:
                d = qx if qx > qy else qy
        if d < best:
            best = d
    return best if best > 0.0 else 0.0


def clearances_2d(arena: Arena, pts) -> np.ndarray:
    """`point_clearance_2d` for points (n, 2) at once (0 inside a solid; inf with no solids)."""
    pts = np.asarray(pts, dtype=float).reshape(-1, 2)
    best = np.full(len(pts), np.inf)
    for cyl, cx, cy, c, sn, hx, hy in arena._solid_params:
        dx, dy = pts[:, 0] - cx, pts[:, 1] - cy
        if cyl:
            d = np.hypot(dx, dy) - hx
        else:
            qx = np.abs(c * dx + sn * dy) - hx
            qy = np.abs(c * dy - sn * dx) - hy
            d = np.where((qx > 0.0) & (qy > 0.0), np.hypot(np.maximum(qx, 0.0), np.maximum(qy, 0.0)),
                         np.maximum(qx, qy))
        np.minimum(best, d, out=best)
    return np.maximum(best, 0.0)


def _fill_runs(free: np.ndarray, reached: np.ndarray) -> np.ndarray:
    """Every run of free cells along a row that holds a reached cell, reached."""
    prev = np.zeros_like(free)
    prev[:, 1:] = free[:, :-1]
    ids = np.where(free, np.cumsum((free & ~prev).ravel()).reshape(free.shape), 0)
    hit = np.zeros(int(ids.max()) + 1, dtype=bool)
    hit[ids[reached & free]] = True
    hit[0] = False
    return hit[ids]


def reachable_floor(arena: Arena, radius: float, grid_mm: float = 10.0, start=None) -> np.ndarray:
    """Centres (n, 2) of the grid cells the robot's body (``radius``) can reach from ``start``.

    The floor is cut into ``grid_mm`` cells; a cell is free when its centre is at
    least ``radius`` clear of every solid and of the floor's edge. The reachable
    floor is the start's cell and the free cells 4-connected to it (a flood fill,
    done as alternate row and column fills of free runs until nothing changes).
    ``start``: (x, y), by default the arena's start position.
    """
    W, H = arena.size
    g = float(grid_mm)
    nx, ny = max(1, int(W // g)), max(1, int(H // g))
    xs = (np.arange(nx) + 0.5) * g
    ys = (np.arange(ny) + 0.5) * g
    gx, gy = np.meshgrid(xs, ys)  # (ny, nx): row = y
    pts = np.stack([gx.ravel(), gy.ravel()], axis=1)
    edge = np.minimum(np.minimum(pts[:, 0], W - pts[:, 0]), np.minimum(pts[:, 1], H - pts[:, 1]))
    free = ((clearances_2d(arena, pts) >= radius) & (edge >= radius)).reshape(ny, nx)
    sx, sy = arena.start_position if start is None else start
    i, j = min(ny - 1, max(0, int(sy // g))), min(nx - 1, max(0, int(sx // g)))
    free[i, j] = True  # the start's own cell counts, as the robot stands there
    reached = np.zeros_like(free)
    reached[i, j] = True
    while True:
        nxt = _fill_runs(free, reached)
        nxt = _fill_runs(free.T, nxt.T).T
        if (nxt == reached).all():
            break
        reached = nxt
    return pts[reached.ravel()]
