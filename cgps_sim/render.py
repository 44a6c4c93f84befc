"""Top-view pictures of an arena, the robot and its trail (matplotlib, off-screen)."""
from __future__ import annotations

import math

import numpy as np

from .arena import Arena, solid_outline

FLOOR = (0.08, 0.08, 0.08)
WALL = (0.96, 0.96, 0.96)
OBSTACLE = (0.85, 0.85, 0.75)
DARK = (0.25, 0.2, 0.45)
LAMP = (1.0, 0.85, 0.1)
ROBOT = (0.1, 0.6, 0.25)
START = (0.9, 0.3, 0.2)
DEFAULT_TRAIL = (0.2, 0.7, 1.0)


def render_top_view(arena: Arena, pose=None, trail=None, trail_colors=None, body_radius_mm=27.5,
                    width_px: int = 600, sensor_dirs=None) -> np.ndarray:
    """An RGB uint8 image (H, W, 3) of the arena from above.

    pose: (x, y, theta) of the robot or None; trail: (n, 2) points, trail_colors:
    n-1 RGB tuples for its segments (None: one colour); sensor_dirs: (8,) sensor
    angles in the robot frame, drawn as ticks on the body.
    """
    import matplotlib
    matplotlib.use("Agg", force=False)
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.collections import LineCollection
    from matplotlib.figure import Figure
    from matplotlib.patches import Circle, Polygon

    w, h = arena.size
    dpi = 100
    fig = Figure(figsize=(width_px / dpi, width_px * h / w / dpi), dpi=dpi)
    canvas = FigureCanvasAgg(fig)
    ax = fig.add_axes([0, 0, 1, 1])
    ax.set_xlim(-10, w + 10)
    ax.set_ylim(-10, h + 10)
    ax.set_aspect("equal")
    ax.axis("off")
    fig.patch.set_facecolor((0.3, 0.3, 0.3))
    ax.add_patch(Polygon([[0, 0], [w, 0], [w, h], [0, h]], closed=True, color=FLOOR, zorder=0))
    # dark areas with their gradient (a few translucent rings outwards)
    res = max(w, h) / 300.0
    xs = np.arange(0, w, res) + res / 2
    ys = np.arange(0, h, res) + res / 2
    if arena.dark_areas:
        X, Y = np.meshgrid(xs, ys)
        dk = arena.darkness(np.stack([X.ravel(), Y.ravel()], axis=1)).reshape(X.shape)
        rgba = np.zeros(dk.shape + (4,))
        rgba[..., :3] = DARK
        rgba[..., 3] = 0.85 * dk
        ax.imshow(rgba, origin="lower", extent=(0, w, 0, h), zorder=1, interpolation="bilinear")
        for d in arena.dark_areas:
            if d.shape == "circle":
                ax.add_patch(Circle(d.center, d.radius, fill=False, ec=(0.6, 0.5, 1.0), lw=1, ls="--", zorder=2))
            else:
                ax.add_patch(Polygon(d.points, closed=True, fill=False, ec=(0.6, 0.5, 1.0), lw=1, ls="--", zorder=2))
    # start spot
    sx, sy = arena.start_position
    ax.add_patch(Circle((sx, sy), arena.start_radius, color=START, alpha=0.6, zorder=2))
    # solids
    for s in arena.solids:
        ax.add_patch(Polygon(solid_outline(s), closed=True, color=WALL if s.kind == "wall" else OBSTACLE,
                             ec=(0.5, 0.5, 0.5), lw=0.5, zorder=3))
    for lamp in arena.lamps:
        ax.add_patch(Circle(lamp.position, 12, color=LAMP, zorder=4))
        ax.add_patch(Circle(lamp.position, 40, color=LAMP, alpha=0.25, zorder=4))
    if trail is not None and len(trail) > 1:
        pts = np.asarray(trail, dtype=float)
        segs = np.stack([pts[:-1], pts[1:]], axis=1)
        cols = trail_colors if trail_colors is not None else [DEFAULT_TRAIL] * len(segs)
        ax.add_collection(LineCollection(segs, colors=cols, linewidths=1.2, zorder=5))
    if pose is not None:
        x, y, th = pose
        ax.add_patch(Circle((x, y), body_radius_mm, color=ROBOT, ec="white", lw=0.8, zorder=6))
        ax.plot([x, x + body_radius_mm * math.cos(th)], [y, y + body_radius_mm * math.sin(th)],
                color="white", lw=2, zorder=7)
        if sensor_dirs is not None:
            for a in sensor_dirs:
                c, s = math.cos(th + a), math.sin(th + a)
                ax.plot([x + 0.75 * body_radius_mm * c, x + body_radius_mm * c],
                        [y + 0.75 * body_radius_mm * s, y + body_radius_mm * s], color="red", lw=1, zorder=7)
    canvas.draw()
    img = np.asarray(canvas.buffer_rgba())[..., :3].copy()
    return img


def _demo_drive(env, steps: int, seed: int = 0):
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


def main(argv=None):
    """python -m cgps_sim.render [ARENA] [OUT.png] [STEPS]: a top view after a short scripted drive."""
    import sys

    import matplotlib.pyplot as plt

    from .env import KheperaEnv
    args = list(sys.argv[1:] if argv is None else argv)
    arena = args[0] if args else "default"
    out = args[1] if len(args) > 1 else f"arena_{arena}.png"
    steps = int(args[2]) if len(args) > 2 else 400
    env = KheperaEnv(arena=arena, ticks_per_step=30, render_mode="rgb_array")
    _demo_drive(env, steps)
    plt.imsave(out, env.render())
    print(out)


if __name__ == "__main__":
    main()
