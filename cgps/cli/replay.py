"""``cgps replay CHECKPOINT``: the saved controller's best programs driving the robot, learning off.

SELECT ACTION's best program picks the primitive (every ``slow_factor``
evaluations, or at each one where the task repicks, as in the run) and that
primitive's best program drives for one evaluation; nothing is evolved.  The
robot starts at the arena's start spot (``--seed`` seeds the sensor noise),
in the checkpoint's arena unless ``--arena`` names another.  The figures are
the simulator's own counters over the replay; ``--video`` records it (a
frame per evaluation, the path coloured by the primitive in control).
"""

from __future__ import annotations

import argparse

from . import checks
from .errors import UsageError

#: The figures printed, from the env's cumulative info (cgps_sim: counted every tick).
FIGURES = ("collisions", "contact_s", "mm_travelled", "dark_s", "band_exits", "mm_in_band")


def replay_best(ctrl, evaluations: int, on_step=None) -> dict:
    """Drive ``ctrl.env`` for ``evaluations`` steps with each population's best program
    (learning off); ``on_step(info, primitive_index)`` after each step.  Returns the last info."""
    from ..robot.behaviours import Evaluation

    import numpy as np

    best = []
    for pop in list(ctrl.populations) + [ctrl.select_population]:
        ind = pop.best()
        best.append(ind if ind is not None else pop.individuals[0])  # nothing measured yet
    *prim_best, chooser = best
    sel, prims = ctrl.selector, ctrl.primitives
    last_fitness = list(ctrl.last_fitness)
    obs = np.asarray(ctrl.obs, dtype=np.int32)
    info: dict = {}
    choice, left = 0, 0
    for _ in range(evaluations):
        if left == 0 or ctrl.config.repick:
            choice = sel.choose(chooser.fn(sel.inputs(obs, last_fitness)))
            if left == 0:
                left = ctrl.config.slow_factor
        prim = prims[choice]
        action = prim.action(prim_best[choice].fn(prim.inputs(obs)))
        after, _, terminated, truncated, info = ctrl.env.step(action)
        after = np.asarray(after, dtype=np.int32)
        last_fitness[choice] = float(prim.fitness(Evaluation(obs, after, action, info)))
        obs = after
        left -= 1
        if on_step is not None:
            on_step(info, choice)
        if terminated or truncated:
            obs = np.asarray(ctrl.env.reset()[0], dtype=np.int32)
    return info


#: Width of a recorded video's frames (pixels), unless --width says otherwise.
VIDEO_WIDTH_PX = 480


def open_video(path, env, width_px: int = VIDEO_WIDTH_PX):
    """A cgps_sim.render.EnvRecorder on ``env`` writing ``path``; a UsageError (before any work)
    if it cannot be written: no imageio, a bad suffix, an unwritable path."""
    if path is None:
        return None
    from cgps_sim.render import EnvRecorder

    checks.output_file(path, "--video")
    try:
        return EnvRecorder(env, path, width_px=width_px)
    except (RuntimeError, ValueError, OSError) as e:
        raise UsageError(f"--video {path}: {checks._one_line(e)}") from None


def primitive_colour(k: int) -> str:
    from ..robot.report import PRIMITIVE_COLOURS

    return PRIMITIVE_COLOURS[k % len(PRIMITIVE_COLOURS)]


def path_picture(ctrl, evaluations: int, width_px: int = VIDEO_WIDTH_PX):
    """RGB image: the robot's arena from above with the path of its last ``evaluations``
    evaluations (``ctrl.trace``), coloured by the primitive in control, and the robot now."""
    import numpy as np

    from cgps_sim.render import TopView, _colour

    u = ctrl.env.unwrapped
    key = (id(u.arena), width_px)
    cached = getattr(ctrl, "_path_view", None)
    if cached is None or cached[0] != key:
        cached = (key, TopView(u.arena, width_px, u.spec_robot.body_radius_mm, u.spec_robot.sensor_angle_rad,
                               u.wall_band_mm))
        ctrl._path_view = cached
    view = cached[1]
    img = view.background.copy()
    tr = ctrl.trace[-evaluations:] if ctrl.trace else []
    if len(tr) > 1:
        pts = np.asarray(tr, dtype=float)
        view.draw_segments(pts[:, :2], [_colour(primitive_colour(int(k))) for k in pts[1:, 2]], img=img)
    view.draw_robot(img, u.pose)
    return img


def step_colour(step) -> str | None:
    """The path colour of a learner's step: its primitive's (None: the default colour)."""
    k = getattr(step, "primitive", None)
    return None if k is None else primitive_colour(int(k))


def run(args: argparse.Namespace) -> int:
    from ..common import dumps
    from .run import load_run

    checks.at_least(args.cycles, 1, "--cycles")
    checks.seed(args.seed)
    checks.at_least(args.width, 64, "--width", 4096)
    if args.arena is not None:
        checks.arena(args.arena)
    ctrl, arena = load_run(args.checkpoint)
    if not hasattr(ctrl, "select_population"):
        ctrl.env.close()
        raise UsageError(f"{args.checkpoint}: replay takes a checkpoint of the on-line GP learner "
                         f"(--learner online)")
    env = ctrl.env
    try:
        options = {"arena": args.arena} if args.arena is not None else None
        ctrl.obs = env.reset(seed=args.seed, options=options)[0]
        video = open_video(args.video, env, args.width)
        evaluations = 4 * args.cycles  # a tournament cycle is 4 evaluations
        shares = [0] * len(ctrl.primitives)

        def on_step(info, k):
            shares[k] += 1
            if video is not None:
                video.capture(primitive_colour(k))

        try:
            info = replay_best(ctrl, evaluations, on_step)
        finally:
            if video is not None:
                video.close()
    finally:
        env.close()
    out = {"checkpoint": args.checkpoint, "task": ctrl.task.name, "arena": args.arena or arena,
           "trained_cycles": ctrl.cycle, "cycles": args.cycles, "evaluations": evaluations,
           "sim_seconds": round(info.get("time", 0.0), 3),
           "figures": {k: info[k] for k in FIGURES if k in info},
           "primitive_share": {p.name: n / evaluations for p, n in zip(ctrl.primitives, shares)}}
    if video is not None:
        out["video"] = {"path": str(video.path), "frames": video.frames, "fps": video.fps}
    if args.json:
        print(dumps(out, indent=1))
        return 0
    print(f"# {ctrl.task.name} run of {ctrl.cycle} cycles, its best programs replayed for {args.cycles} "
          f"cycles ({out['sim_seconds']:.1f} simulated s) in arena {out['arena']!r}, learning off")
    for k, v in out["figures"].items():
        print(f"{k:>13}: {v:g}" if isinstance(v, (int, float)) else f"{k:>13}: {v}")
    print("in control: " + ", ".join(f"{n} {s:.0%}" for n, s in out["primitive_share"].items()))
    if video is not None:
        print(f"video: {video.path} ({video.frames} frames at {video.fps:g} fps)")
    return 0


def register(sub) -> None:
    d = sub.add_parser("replay", help="replay a checkpoint's best programs (learning off), as a video",
                       description=__doc__.split("\n\n", 1)[1])
    d.add_argument("checkpoint", help="a checkpoint of 'cgps run'")
    d.add_argument("--video", default=None, metavar="FILE",
                   help="write the replay as a .gif or .mp4 (needs the video extra: pip install 'cgps[video]')")
    d.add_argument("--cycles", type=int, default=100,
                   help="tournament cycles to replay (4 evaluations of 0.3 s each)")
    d.add_argument("--seed", type=int, default=0, help="seed of the sensor noise")
    d.add_argument("--arena", default=None,
                   help="replay in this arena (name or JSON file) instead of the checkpoint's")
    d.add_argument("--width", type=int, default=VIDEO_WIDTH_PX, help="video frame width in pixels")
    d.add_argument("--json", action="store_true", help="print the figures as JSON")
    d.set_defaults(func=run)
