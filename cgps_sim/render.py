"""Top-view pictures and videos of an arena, the robot and its path, rasterised with numpy.

The arena (floor, dark areas with their light gradient, the wall band, the
start spot, walls and obstacles, lamps) is drawn once into a background;
the path and the collision marks are added to a copy of it as they come
(only the new segments each frame), and every frame is that canvas with the
robot drawn on top.  No matplotlib is involved, so a frame costs a copy of
the image and a few thousand pixel writes (``benchmarks/bench_render.py``
measures it).

``python -m cgps_sim.render [ARENA] [OUT.png] [STEPS]`` draws an arena after
a short scripted drive; `VideoWriter` writes frames to a GIF or MP4 file
(imageio, the ``video`` extra).
"""
from __future__ import annotations

import math
import struct
import zlib
from pathlib import Path

import numpy as np

from .arena import Arena

# Colours, 0..1 RGB.
FLOOR = (0.08, 0.08, 0.08)
BORDER = (0.3, 0.3, 0.3)
WALL = (0.96, 0.96, 0.96)
OBSTACLE = (0.85, 0.85, 0.75)
SOLID_EDGE = (0.5, 0.5, 0.5)
DARK = (0.25, 0.2, 0.45)
DARK_EDGE = (0.6, 0.5, 1.0)
BAND = (0.12, 0.2, 0.14)
LAMP = (1.0, 0.85, 0.1)
ROBOT = (0.1, 0.6, 0.25)
ROBOT_EDGE = (1.0, 1.0, 1.0)
HEADING = (1.0, 1.0, 1.0)
SENSOR = (1.0, 0.15, 0.15)
COLLISION = (1.0, 0.1, 0.1)
START = (0.9, 0.3, 0.2)
DEFAULT_TRAIL = (0.2, 0.7, 1.0)

#: Margin drawn around the floor (mm).
MARGIN_MM = 10.0
#: Darkness (0..1) shown at full strength as this much of DARK over the floor.
DARK_OPACITY = 0.85
#: Lamp: a bright disc and a translucent halo (mm).
LAMP_RADIUS_MM = 12.0
LAMP_HALO_MM = 40.0
LAMP_HALO_OPACITY = 0.25
START_OPACITY = 0.6
#: The background is computed at this many samples per pixel side and averaged
#: (smooth edges; it is drawn once).
SUPERSAMPLE = 2
#: A collision is marked by a ring this far outside the body (mm), around where the robot was.
COLLISION_MARK_MM = 4.0


def _rgb8(c) -> np.ndarray:
    return np.array([round(255 * v) for v in c], dtype=np.uint8)


def _solid_fields(arena: Arena, xs: np.ndarray, ys: np.ndarray, reach: float):
    """On the grid of columns xs and rows ys (mm, increasing / decreasing): the distance to
    the nearest solid (0 inside one; inf beyond `reach` of all), the index of that solid
    (-1: none), and inside a solid the distance to its edge (inf outside).  Each solid is
    computed only over its bounding box grown by `reach`."""
    shape = (len(ys), len(xs))
    dist = np.full(shape, np.inf)
    which = np.full(shape, -1, dtype=np.int32)
    inner = np.full(shape, np.inf)
    for k, s in enumerate(arena.solids):
        ext = s.radius if s.shape == "cylinder" else 0.5 * math.hypot(*s.size)
        c0, c1 = np.searchsorted(xs, [s.center[0] - ext - reach, s.center[0] + ext + reach])
        r0, r1 = np.searchsorted(-ys, [-(s.center[1] + ext + reach), -(s.center[1] - ext - reach)])
        if c0 >= c1 or r0 >= r1:
            continue
        X, Y = xs[None, c0:c1], ys[r0:r1, None]
        if s.shape == "cylinder":
            r = np.hypot(X - s.center[0], Y - s.center[1])
            d, d_in = np.maximum(r - s.radius, 0.0), np.where(r <= s.radius, s.radius - r, np.inf)
        else:
            c, sn = math.cos(s.angle), math.sin(s.angle)
            dx, dy = X - s.center[0], Y - s.center[1]
            lx, ly = np.abs(c * dx + sn * dy) - s.size[0] / 2, np.abs(-sn * dx + c * dy) - s.size[1] / 2
            d = np.hypot(np.maximum(lx, 0.0), np.maximum(ly, 0.0))
            d_in = np.where((lx <= 0) & (ly <= 0), np.minimum(-lx, -ly), np.inf)
        sub, sw = dist[r0:r1, c0:c1], which[r0:r1, c0:c1]
        closer = d < sub
        sub[closer] = d[closer]
        sw[closer] = k
        np.minimum(inner[r0:r1, c0:c1], d_in, out=inner[r0:r1, c0:c1])
    return dist, which, inner


def _disc_offsets(r_px: float, ring: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Pixel offsets (rows, cols) of a disc of radius r_px (or of a ring of width `ring` at its edge)."""
    n = int(math.ceil(r_px)) + 1
    dy, dx = np.mgrid[-n:n + 1, -n:n + 1]
    d = np.hypot(dx, dy)
    m = d <= r_px if ring is None else (d <= r_px) & (d > r_px - ring)
    return dy[m].astype(np.intp), dx[m].astype(np.intp)


class TopView:
    """A top-view renderer for one arena: `frame(pose, ...)` gives an RGB uint8 image (H, W, 3).

    The image is `width_px` wide and as high as the arena's aspect asks, with
    MARGIN_MM around the floor.  `band_mm` (None: not drawn) shades where the
    robot's centre is within that distance (body edge to solid) of a wall or
    obstacle: the wall-following band.  The path and collision marks
    accumulate on an internal canvas between frames; `clear()` starts a new one.
    """

    def __init__(self, arena: Arena, width_px: int = 600, body_radius_mm: float = 27.5,
                 sensor_dirs=None, band_mm: float | None = None):
        if not isinstance(width_px, (int, np.integer)) or width_px < 32:
            raise ValueError(f"width_px must be an integer >= 32, got {width_px!r}")
        self.arena = arena
        self.body_radius_mm = float(body_radius_mm)
        self.sensor_dirs = None if sensor_dirs is None else [float(a) for a in sensor_dirs]
        self.band_mm = band_mm
        w, h = arena.size
        self.width = int(width_px)
        self.height = max(1, int(round(width_px * h / w)))
        self.scale = min(self.width / (w + 2 * MARGIN_MM), self.height / (h + 2 * MARGIN_MM))  # px per mm
        self.x0 = (self.width - w * self.scale) / 2   # pixel column of x = 0
        self.y0 = (self.height + h * self.scale) / 2  # pixel row of y = 0 (rows grow downwards)
        self.background = self._draw_background()
        self._line_px = max(1, int(round(self.width / 500)))
        r = self.body_radius_mm * self.scale
        self._body = _disc_offsets(r)
        self._body_edge = _disc_offsets(r, ring=max(1.0, self.width / 600))
        self._mark = _disc_offsets((self.body_radius_mm + COLLISION_MARK_MM) * self.scale, ring=max(1.5, self.width / 400))
        self.clear()

    # ------------------------------------------------------------ geometry
    def to_px(self, pts) -> np.ndarray:
        """(n, 2) mm points -> (n, 2) float pixel (col, row) coordinates."""
        p = np.asarray(pts, dtype=float).reshape(-1, 2)
        return np.stack([self.x0 + p[:, 0] * self.scale, self.y0 - p[:, 1] * self.scale], axis=1)

    def _pixel_grid_mm(self, ss: int):
        cols = (np.arange(self.width * ss) + 0.5) / ss
        rows = (np.arange(self.height * ss) + 0.5) / ss
        return np.meshgrid((cols - self.x0) / self.scale, (self.y0 - rows) / self.scale)

    # ---------------------------------------------------------- background
    def _draw_background(self) -> np.ndarray:
        a, ss = self.arena, SUPERSAMPLE
        X, Y = self._pixel_grid_mm(ss)
        w, h = a.size
        img = np.empty(X.shape + (3,))
        img[:] = BORDER
        floor = (X >= 0) & (X <= w) & (Y >= 0) & (Y <= h)
        img[floor] = FLOOR

        def blend(mask, colour, alpha=1.0):
            img[mask] = (1 - alpha) * img[mask] + alpha * np.asarray(colour)

        px_mm = 1.0 / (self.scale * ss)  # one sample in mm
        reach = (self.body_radius_mm + self.band_mm if self.band_mm is not None else 0.0) + 2 * px_mm
        dist, which, inner = _solid_fields(a, X[0], Y[:, 0], reach)
        if self.band_mm is not None:
            R = self.body_radius_mm
            blend(floor & (dist > R) & (dist <= R + self.band_mm), BAND)
        if a.dark_areas:
            # smooth: computed once per pixel (not per sample), over each area's reach only
            xs, ys = X[0, ::ss], Y[::ss, 0]
            dk = np.zeros((self.height, self.width))
            line = np.zeros(dk.shape, dtype=bool)
            for d in a.dark_areas:
                x0, y0, x1, y1 = d._bbox
                r = 0.5 * a.dark_gradient_mm + 2.0 / self.scale
                c0, c1 = np.searchsorted(xs, [x0 - r, x1 + r])
                r0, r1 = np.searchsorted(-ys, [-(y1 + r), -(y0 - r)])
                if c0 >= c1 or r0 >= r1:
                    continue
                Xw, Yw = np.meshgrid(xs[c0:c1], ys[r0:r1])
                P = np.stack([Xw.ravel(), Yw.ravel()], axis=1)
                np.maximum(dk[r0:r1, c0:c1], a.darkness(P).reshape(Xw.shape), out=dk[r0:r1, c0:c1])
                # dashed outline (dashes along the diagonal of the pixel grid), one pixel wide
                on = np.abs(d.signed_distance(P).reshape(Xw.shape)) <= 0.6 / self.scale
                line[r0:r1, c0:c1] |= on & (((np.floor(Xw / 8.0) + np.floor(Yw / 8.0)) % 2) == 0)
            dk = np.repeat(np.repeat(dk, ss, axis=0), ss, axis=1) * floor
            img[:] = img * (1 - DARK_OPACITY * dk[..., None]) + DARK_OPACITY * dk[..., None] * np.asarray(DARK)
            blend(np.repeat(np.repeat(line, ss, axis=0), ss, axis=1) & floor, DARK_EDGE)
        sx, sy = a.start_position
        blend(np.hypot(X - sx, Y - sy) <= a.start_radius, START, START_OPACITY)
        inside = dist <= 0.0
        kinds = np.array([s.kind == "wall" for s in a.solids] + [False])
        wall = inside & kinds[which]
        blend(inside & ~wall, OBSTACLE)
        blend(wall, WALL)
        # a thin grey edge just inside every solid
        blend(inside & (inner <= 0.6 * ss * px_mm), SOLID_EDGE)
        for lamp in a.lamps:
            r = np.hypot(X - lamp.position[0], Y - lamp.position[1])
            blend(r <= LAMP_HALO_MM, LAMP, LAMP_HALO_OPACITY)
            blend(r <= LAMP_RADIUS_MM, LAMP)
        img = img.reshape(self.height, ss, self.width, ss, 3).mean(axis=(1, 3))
        return np.clip(np.rint(img * 255), 0, 255).astype(np.uint8)

    # ------------------------------------------------------------ drawing
    def clear(self) -> None:
        """Forget the path and collision marks drawn so far."""
        self.canvas = self.background.copy()
        self._trail = None       # the trail object last drawn from (kept so its id is not reused)
        self._last_pt = None     # the last trail point drawn
        self._n_drawn = 0

    def _put(self, img, rows, cols, colour) -> None:
        ok = (rows >= 0) & (rows < self.height) & (cols >= 0) & (cols < self.width)
        img[rows[ok], cols[ok]] = colour

    def draw_segments(self, pts_mm, colours=None, img=None) -> None:
        """Draw the polyline through pts_mm ((n, 2) mm) onto `img` (default: the canvas);
        colours: n-1 RGB colours (0..1) for its segments, or None for DEFAULT_TRAIL."""
        img = self.canvas if img is None else img
        p = self.to_px(pts_mm)
        if len(p) < 2:
            return
        a, b = p[:-1], p[1:]
        n = np.maximum(np.ceil(np.abs(b - a).max(axis=1)).astype(np.intp), 1) + 1
        seg = np.repeat(np.arange(len(a)), n)
        t = (np.arange(n.sum()) - np.repeat(np.cumsum(n) - n, n)) / np.repeat(n - 1, n)
        q = a[seg] + (b - a)[seg] * t[:, None]
        cols, rows = np.floor(q[:, 0]).astype(np.intp), np.floor(q[:, 1]).astype(np.intp)
        if colours is None:
            cs = np.broadcast_to(_rgb8(DEFAULT_TRAIL), (len(seg), 3))
        else:
            pal = np.asarray(colours, dtype=float).reshape(-1, 3)
            cs = np.clip(np.rint(pal * 255), 0, 255).astype(np.uint8)[seg]
        lw = self._line_px
        for dr in range(lw):
            for dc in range(lw):
                r, c = rows + dr - lw // 2, cols + dc - lw // 2
                ok = (r >= 0) & (r < self.height) & (c >= 0) & (c < self.width)
                img[r[ok], c[ok]] = cs[ok]

    def mark_collision(self, x_mm: float, y_mm: float) -> None:
        """A red ring on the canvas where a collision happened."""
        (c, r), = self.to_px([(x_mm, y_mm)])
        self._put(self.canvas, self._mark[0] + int(round(r)), self._mark[1] + int(round(c)), _rgb8(COLLISION))

    def add_trail(self, trail, trail_colors=None) -> None:
        """Bring the canvas's path up to `trail` (a sequence of (x, y) mm, as the env keeps it),
        drawing only the segments added since the last call with the same trail object."""
        n = len(trail)
        if self._trail is not trail or self._last_pt is None:
            if self._trail is not None:
                self.canvas = self.background.copy()  # a new trail (a reset): a new path
            new = 0 if n == 0 else n - 1
        else:
            # the trail only grows at its end (and may drop points at its start, when full):
            # find the last point drawn among its last points
            new = None
            for k in range(0, min(n, max(1, n - self._n_drawn + 1) + 64)):
                if tuple(trail[n - 1 - k]) == self._last_pt:
                    new = k
                    break
            if new is None:  # not found: redraw it whole
                self.canvas = self.background.copy()
                new = n - 1
        if new > 0:
            pts = [trail[i] for i in range(n - 1 - new, n)]
            cols = None
            if trail_colors is not None and len(trail_colors) >= new:
                m = len(trail_colors)
                cols = [trail_colors[i] for i in range(m - new, m)]
            self.draw_segments(pts, cols)
        self._trail = trail
        self._last_pt = tuple(trail[-1]) if n else None
        self._n_drawn = n

    def frame(self, pose=None, trail=None, trail_colors=None, collisions=()) -> np.ndarray:
        """The canvas (path so far, collision marks) with the robot at pose (x, y, theta) on top.

        trail: the whole path so far (see `add_trail`); collisions: (x, y) points to
        mark from now on."""
        if trail is not None:
            self.add_trail(trail, trail_colors)
        for x, y in collisions:
            self.mark_collision(x, y)
        img = self.canvas.copy()
        if pose is not None:
            self.draw_robot(img, pose)
        return img

    def draw_robot(self, img, pose) -> None:
        x, y, th = (float(v) for v in pose)
        (c, r), = self.to_px([(x, y)])
        ri, ci = int(round(r)), int(round(c))
        self._put(img, self._body[0] + ri, self._body[1] + ci, _rgb8(ROBOT))
        self._put(img, self._body_edge[0] + ri, self._body_edge[1] + ci, _rgb8(ROBOT_EDGE))
        R = self.body_radius_mm
        self._ray(img, x, y, th, 0.0, R, HEADING, width=2)
        if self.sensor_dirs is not None:
            for a in self.sensor_dirs:
                self._ray(img, x, y, th + a, 0.7 * R, R, SENSOR, width=1)

    def _ray(self, img, x, y, th, r0, r1, colour, width=1):
        c, s = math.cos(th), math.sin(th)
        n = max(2, int(math.ceil((r1 - r0) * self.scale)) + 1)
        t = np.linspace(r0, r1, n)
        p = self.to_px(np.stack([x + c * t, y + s * t], axis=1))
        cols, rows = np.floor(p[:, 0]).astype(np.intp), np.floor(p[:, 1]).astype(np.intp)
        for d in range(width):
            self._put(img, rows + d, cols, _rgb8(colour))
            self._put(img, rows, cols + d, _rgb8(colour))


def render_top_view(arena: Arena, pose=None, trail=None, trail_colors=None, body_radius_mm=27.5,
                    width_px: int = 600, sensor_dirs=None, band_mm: float | None = None,
                    collisions=()) -> np.ndarray:
    """One RGB uint8 image (H, W, 3) of the arena from above (a fresh `TopView`; to draw many
    frames of one run, keep a TopView and call its `frame`).

    pose: (x, y, theta) of the robot or None; trail: (n, 2) points, trail_colors:
    n-1 RGB tuples (0..1) for its segments (None: one colour); sensor_dirs: the
    sensor angles in the robot frame, drawn as ticks on the body; collisions:
    (x, y) points marked with a ring.
    """
    view = TopView(arena, width_px, body_radius_mm, sensor_dirs, band_mm)
    return view.frame(pose, trail, trail_colors, collisions)


def env_frame(env, width_px: int = 600, show_band: bool = True) -> np.ndarray:
    """The top view of a KheperaEnv now: its arena (with its wall band, `wall_band_mm`, if
    show_band), trail, the robot, and a ring where each collision counted since the last
    frame happened (at the robot's pose now; rendered every step, that is where it
    touched).  The renderer is kept on the env between calls and made anew when its
    arena, size or band changes."""
    u = getattr(env, "unwrapped", env)
    spec = u.spec_robot
    band = float(u.wall_band_mm) if show_band else None
    view = getattr(u, "_top_view", None)
    key = (id(u.arena), u.arena, width_px, band)
    if view is None or view[0] != key:
        view = (key, TopView(u.arena, width_px, spec.body_radius_mm, spec.sensor_angle_rad, band), u.collisions)
        u._top_view = view
    _, tv, seen = view
    marks = [(u.x, u.y)] if u.collisions > seen else []
    if u.collisions != seen:
        u._top_view = (key, tv, u.collisions)
    return tv.frame((u.x, u.y, u.th), u._trail, u._trail_colors, marks)


def save_png(path, img: np.ndarray) -> None:
    """Write an RGB uint8 image (H, W, 3) as a PNG file (zlib only, no imaging library)."""
    img = np.ascontiguousarray(img, dtype=np.uint8)
    if img.ndim != 3 or img.shape[2] != 3:
        raise ValueError(f"an RGB image is (H, W, 3), got shape {img.shape}")
    h, w, _ = img.shape
    raw = np.concatenate([np.zeros((h, 1), np.uint8), img.reshape(h, w * 3)], axis=1).tobytes()

    def chunk(tag: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + tag + data + struct.pack(">I", zlib.crc32(tag + data) & 0xFFFFFFFF)

    png = b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0)) \
        + chunk(b"IDAT", zlib.compress(raw, 6)) + chunk(b"IEND", b"")
    Path(path).write_bytes(png)


VIDEO_SUFFIXES = (".gif", ".mp4")


class VideoWriter:
    """Frames to a .gif or .mp4 file (imageio; MP4 also needs imageio-ffmpeg): ``pip install 'cgps[video]'``.

    Use as a context manager: ``with VideoWriter("out.gif", fps=10) as v: v.append(img)``.
    A missing imageio, or an unknown suffix, is a RuntimeError / ValueError saying what to do,
    raised when the writer is made (before any work is done).
    """

    def __init__(self, path, fps: float = 10.0):
        self.path = Path(path)
        suffix = self.path.suffix.lower()
        if suffix not in VIDEO_SUFFIXES:
            raise ValueError(f"video file must end in {' or '.join(VIDEO_SUFFIXES)}, got {str(path)!r}")
        if not fps > 0:
            raise ValueError(f"fps must be > 0, got {fps!r}")
        try:
            import imageio.v2 as imageio
        except ImportError:
            raise RuntimeError("writing a video needs imageio: pip install 'cgps[video]'") from None
        if suffix == ".mp4":
            try:
                import imageio_ffmpeg  # noqa: F401
            except ImportError:
                raise RuntimeError("writing an MP4 needs imageio-ffmpeg: pip install 'cgps[video]' "
                                   "(or write a .gif)") from None
            self._w = imageio.get_writer(self.path, fps=fps, macro_block_size=1)
        else:
            # GIF frame durations are in ms, in steps of 10 ms
            self._w = imageio.get_writer(self.path, mode="I", duration=1000.0 / fps, loop=0)
        self.frames = 0

    def append(self, img: np.ndarray) -> None:
        self._w.append_data(np.asarray(img, dtype=np.uint8))
        self.frames += 1

    def close(self) -> None:
        if self._w is not None:
            self._w.close()
            self._w = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


#: A recorded video plays this many times faster than the robot's time (one frame per step).
VIDEO_SPEEDUP = 4.0


class EnvRecorder:
    """Record a KheperaEnv as a video: `capture()` after each step adds its top view as a frame.

    path: a .gif or .mp4 file; fps: frames per second of the video (default: one step
    of robot time per frame, played VIDEO_SPEEDUP times faster); width_px: frame width.
    `capture(colour)` may colour the path segment of the step just taken (r, g, b in
    0..1, or '#rrggbb'), e.g. by the primitive that drove it.  Errors (no imageio, a
    bad suffix) come when the recorder is made, before the run.
    """

    def __init__(self, env, path, fps: float | None = None, width_px: int = 480):
        self.env = getattr(env, "unwrapped", env)
        step_s = self.env.ticks_per_step * self.env.spec_robot.tick_s
        self.fps = float(fps) if fps is not None else VIDEO_SPEEDUP / step_s
        self.width_px = int(width_px)
        self.writer = VideoWriter(path, self.fps)
        self.path = self.writer.path

    @property
    def frames(self) -> int:
        return self.writer.frames

    def capture(self, colour=None) -> None:
        u = self.env
        if colour is not None and len(u._trail_colors):
            u._trail_colors[-1] = _colour(colour)
        self.writer.append(env_frame(u, self.width_px))

    def close(self) -> None:
        self.writer.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def _colour(c) -> tuple[float, float, float]:
    if isinstance(c, str):
        h = c.lstrip("#")
        if len(h) != 6:
            raise ValueError(f"a colour is '#rrggbb' or (r, g, b), got {c!r}")
        return tuple(int(h[i:i + 2], 16) / 255.0 for i in (0, 2, 4))
    t = tuple(float(v) for v in c)
    return tuple(v / 255.0 for v in t) if max(t) > 1.0 else t


#: pybullet's GUI camera: its vertical field of view (degrees) and the share of the
#: window the arena may fill.
GUI_FOV_DEG = 60.0
GUI_FILL = 0.9


def gui_camera(arena: Arena, aspect: float = 4 / 3) -> dict:
    """Keyword arguments for pybullet's resetDebugVisualizerCamera that frame `arena` from
    straight above (x to the right, y up), for a window of width/height `aspect`."""
    w, h = (v / 1000.0 for v in arena.size)
    t = math.tan(math.radians(GUI_FOV_DEG) / 2)
    dist = max(h / 2 / t, w / 2 / t / aspect) / GUI_FILL
    return {"cameraDistance": dist, "cameraYaw": 0.0, "cameraPitch": -89.999,
            "cameraTargetPosition": [w / 2, h / 2, 0.0]}


def frame_gui(client, arena: Arena) -> None:
    """Point a pybullet GUI client's camera down at the whole arena (the side panels hidden)."""
    from ._pybullet import pybullet as p
    client.configureDebugVisualizer(p.COV_ENABLE_GUI, 0)
    client.resetDebugVisualizerCamera(**gui_camera(arena))


def _demo_drive(env, steps: int, seed: int = 0, on_step=None):
    """Drive a simple obstacle avoider (trail coloured by what it does) for the picture."""
    from . import khepera as K
    rng = np.random.default_rng(seed)
    obs, _ = env.reset(seed=seed)
    u = env.unwrapped
    for _ in range(steps):
        prox = obs[K.PROXIMITY].astype(float) / 1023.0
        left, right = prox[0:3].sum(), prox[3:6].sum()
        if max(left, right) > 0.15:
            u.set_trail_color((1.0, 0.45, 0.1))  # avoiding
            act = [12 + 30 * left, 12 - 30 * left] if left > right else [12 - 30 * right, 12 + 30 * right]
        else:
            u.set_trail_color((0.2, 0.75, 1.0))  # going ahead
            act = [16 + rng.normal(0, 3), 16 + rng.normal(0, 3)]
        obs, *_ = env.step(np.clip(act, -20, 20))
        if on_step is not None:
            on_step(env)


def main(argv=None):
    """python -m cgps_sim.render [ARENA] [OUT.png|OUT.gif] [STEPS]: a top view after a short scripted drive
    (a .gif: one frame per step)."""
    import sys

    from .env import KheperaEnv
    args = list(sys.argv[1:] if argv is None else argv)
    arena = args[0] if args else "default"
    out = args[1] if len(args) > 1 else f"arena_{arena}.png"
    steps = int(args[2]) if len(args) > 2 else 400
    env = KheperaEnv(arena=arena, ticks_per_step=30, render_mode="rgb_array")
    if Path(out).suffix.lower() in VIDEO_SUFFIXES:
        with VideoWriter(out, fps=1.0 / (env.ticks_per_step * env.spec_robot.tick_s)) as video:
            _demo_drive(env, steps, on_step=lambda e: video.append(e.render()))
    else:
        _demo_drive(env, steps, on_step=lambda e: e.render())  # each step: collisions marked where they happen
        save_png(out, env.render())
    print(out)


if __name__ == "__main__":
    main()
