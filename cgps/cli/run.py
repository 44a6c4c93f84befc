"""``cgps run TASK``: one robot learning on-line, with a progress bar and live figures.

``--cycles`` is the run's total (resumptions included, as ``fit
--tournaments``); a resumed run keeps its seed, arena and settings, and
refuses flags that contradict them.  SIGINT, SIGTERM and SIGHUP stop it
between two evaluations, save the checkpoint and exit 128 + the signal.
"""

from __future__ import annotations

import argparse
import io
import os
import time
from pathlib import Path

from ..common import ConfigError, atomic_write, dumps, to_dict
from ..gp import checkpoint as C
from . import checks, config
from .errors import UsageError
from .signals import GracefulStop
from ..robot import odometry
from ..robot.learners import LEARNERS

#: What a ``cgps run`` checkpoint holds besides the controller's state.
CHECKPOINT_KIND = "cgps-run"
#: The tasks a run learns (cgps.robot.tasks).
TASKS = ("avoid", "dark", "wall")
#: Most primitives a controller may hold (the paper has four).
MAX_PRIMITIVES = 16


def _controller_config(d):
    from ..robot.controller import ControllerConfig

    from ..common import from_dict
    try:
        cfg = from_dict(ControllerConfig, d)
    except ConfigError as e:
        raise ValueError(str(e)) from None
    for g in (cfg.gp, cfg.select_gp):
        if g is not None and g.size > C.MAX_POPULATION:
            raise ValueError(f"gp.size {g.size} exceeds {C.MAX_POPULATION}")


#: A tournament under way (fewer than 4 fitness values so far) and one awaiting the carried pain (4).
#: ``acc``/``n``: the contestant in control's evaluations so far (ControllerConfig.evals_per_contestant).
_PENDING = C.Dict({"idx": C.List(C.Int(0, C.MAX_POPULATION), 4, 4), "fits": C.List(C.NUMBER, 0, 3),
                   "acc": C.NUMBER, "n": C.COUNT}, optional=("acc", "n"))
_FULL = C.Dict({"idx": C.List(C.Int(0, C.MAX_POPULATION), 4, 4), "fits": C.List(C.NUMBER, 4, 4),
                "acc": C.NUMBER, "n": C.COUNT}, optional=("acc", "n"))
_K = C.Int(0, MAX_PRIMITIVES - 1)


def _controller_rules(d: dict, where: str) -> None:
    k = len(d["populations"])
    for name in ("pending", "last_fitness"):
        if len(d[name]) != k:
            C.fail(f"{where}.{name}", f"{len(d[name])} items for {k} primitives")
    if len(d["window_acc"]["counts"]) != k:
        C.fail(f"{where}.window_acc.counts", f"{len(d['window_acc']['counts'])} items for {k} primitives")
    prims = d["config"].get("primitives")
    if prims is not None and len(prims) != k:
        C.fail(f"{where}.config.primitives", f"{len(prims)} primitives for {k} populations")
    for name, v in (("choice", d["choice"]), ("prev", d["prev"] and d["prev"][0]),
                    ("unsettled", d["unsettled"] and d["unsettled"][0])):
        if v is not None and v is not False and v >= k:
            C.fail(f"{where}.{name}", f"primitive {v} of {k}")

    def pending_ok(p, pop, at):
        if p is None:
            return
        size = len(pop["individuals"])
        if len(set(p["idx"])) != 4 or max(p["idx"]) >= size:
            C.fail(f"{at}.idx", f"4 distinct positions below {size} expected, got {p['idx']}")
    for i, p in enumerate(d["pending"]):
        pending_ok(p, d["populations"][i], f"{where}.pending[{i}]")
    pending_ok(d["select_pending"], d["select_population"], f"{where}.select_pending")
    if d["unsettled"] is not None:
        pending_ok(d["unsettled"][1], d["populations"][d["unsettled"][0]], f"{where}.unsettled[1]")


#: ``OnlineController.state_dict()`` (cgps.robot.controller): kept in step with it by
#: tests/test_cli_run.py, which checks a fresh state against this schema.
CONTROLLER_STATE = C.Dict({
    "version": C.Int(0, 1000),
    "task": C.Str(TASKS),
    "task_state": C.AnyDict(),
    "seed": C.Int(0, checks.MAX_SEED),
    "config": C.Custom(_controller_config),
    "populations": C.List(C.POPULATION_STATE, 1, MAX_PRIMITIVES),
    "select_population": C.POPULATION_STATE,
    "pending": C.List(C.Optional(_PENDING), 1, MAX_PRIMITIVES),
    "select_pending": C.Optional(_PENDING),
    "select_left": C.Int(0, 1 << 20),
    "select_reward": C.NUMBER,
    "choice": _K,
    "unsettled": C.Optional(C.Tuple(_K, _FULL)),
    "prev": C.Optional(C.Tuple(_K, C.Int(0, 3))),
    "last_fitness": C.List(C.Optional(C.NUMBER), 1, MAX_PRIMITIVES),
    "evaluations": C.COUNT,
    "windows": C.List(C.Dict({"start_cycle": C.Int(-(2**62), 2**62), "measure": C.NUMBER,
                              "secondary": C.NUMBER,
                              "primitive_share": C.List(C.Float(0.0, 1.0), 0, MAX_PRIMITIVES),
                              "measures": C.AnyDict()}, optional=("measures",))),
    "window_acc": C.Dict({"measure": C.NUMBER, "secondary": C.NUMBER,
                          "counts": C.List(C.COUNT, 1, MAX_PRIMITIVES),
                          "dark_counts": C.List(C.COUNT, 1, MAX_PRIMITIVES)}, optional=("dark_counts",)),
    "cycle_acc": C.NUMBER,
    "counter": C.AnyDict(),  # cgps.robot.measures.MeasureCounter: its load_state_dict checks it
    "obs": C.List(C.Int(-(2**31), 2**31 - 1), 1, 256),
    "rng": C.RNG_STATE,
    # the simulator checks its own state; its generator's name is checked here, as ours
    # (cgps_sim's set_state looks the name up on numpy.random)
    "env": C.Dict({"rng": C.RNG_STATE}, extra=True),
    "bumps": C.List(C.COUNT, 0, 1 << 20),  # with ControllerConfig.pain_gate only: the last window's bumps
    # the wheel-encoder pose and where the contests and SELECT ACTION's period began (older states: none)
    "odometry": C.Dict({**odometry.state_fields(),
                        "contest_from": C.List(C.List(C.NUMBER, 2, 2), 1, MAX_PRIMITIVES),
                        "period_from": C.List(C.NUMBER, 2, 2)}, optional=odometry.LATER_FIELDS),
}, optional=("bumps", "odometry"), then=_controller_rules)

#: A ``cgps run`` checkpoint file's state.
RUN_STATE = C.Dict({"kind": C.Const(CHECKPOINT_KIND), "arena": C.Str(max_len=4096),
                    "controller": CONTROLLER_STATE})


def _run_state(d) -> C.Schema:
    """The schema of a checkpoint's state: the on-line controller's, or the memory learner's."""
    c = d.get("controller")
    if isinstance(c, dict) and c.get("learner") == "memory":
        from ..robot.learners.memory import state_schema
        return C.Dict({"kind": C.Const(CHECKPOINT_KIND), "arena": C.Str(max_len=4096),
                       "controller": state_schema()})
    return RUN_STATE


def _save(path: str, ctrl, arena: str) -> None:
    C.save_checkpoint(path, {"kind": CHECKPOINT_KIND, "arena": arena,
                             "controller": ctrl.state_dict()})


def load_run(path: str, render_mode=None, robot: str | None = None):
    """(controller, arena) resumed from a ``cgps run`` checkpoint, env included (``robot``: the URL
    of a Khepera to go on with); UsageError if unsound."""
    from ..robot.controller import make_env
    from ..robot.learners import learner_from_state_dict

    try:
        d = C.load_checkpoint(path)
        if not isinstance(d, dict) or d.get("kind") != CHECKPOINT_KIND:
            raise UsageError(f"{path}: not a 'cgps run' checkpoint")
        C.validate(d, _run_state(d), f"checkpoint {path}")
    except C.CheckpointError as e:
        raise UsageError(str(e)) from None
    try:
        env = _robot_env(robot) if robot else make_env(d["arena"], render_mode=render_mode)
    except RecursionError:
        raise UsageError(f"{path}: its arena is nested too deeply") from None
    except (ValueError, TypeError, KeyError, OSError, OverflowError) as e:
        raise UsageError(f"{path}: its arena {d['arena']!r} cannot be made: {checks._one_line(e)}") from None
    try:
        return learner_from_state_dict(env, d["controller"]), d["arena"]
    except (KeyError, ValueError, TypeError, IndexError, AttributeError, OverflowError,
            C.CheckpointError) as e:
        env.close()
        raise UsageError(f"{path}: cannot resume this checkpoint: {checks._one_line(e)}") from None


def _robot_env(url: str):
    """The Khepera on ``url`` (cgps.robot.drivers), or a one-line UsageError."""
    from ..robot.drivers import RobotError, make_robot_env

    try:
        return make_robot_env(url)
    except (ValueError, RobotError) as e:
        raise UsageError(f"--robot {url}: {e}") from None


def _live_figure(ctrl, path: Path) -> None:
    """Rewrite a PNG: the measure per window so far and the last window's path."""
    from ..robot.report import _mpl, PRIMITIVE_COLOURS
    from .replay import path_picture

    plt = _mpl()
    fig, (a, b) = plt.subplots(1, 2, figsize=(8, 3.4), dpi=72)
    m = ctrl.measures()
    a.plot([w.start_cycle for w in ctrl.windows], m, marker="o")
    a.set_xlabel("tournament cycles")
    a.set_ylabel(ctrl.task.metric)
    a.grid(alpha=0.3)
    b.imshow(path_picture(ctrl, 4 * ctrl.config.window_cycles))
    b.axis("off")
    for k, p in enumerate(ctrl.primitives):
        b.plot([], [], color=PRIMITIVE_COLOURS[k % 6], label=p.name)
    b.legend(fontsize=6, loc="lower right")
    b.set_title(f"cycle {ctrl.cycle}: the last 100 cycles", fontsize=8)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    plt.close(fig)
    atomic_write(path, buf.getvalue())


def _check(args: argparse.Namespace) -> None:
    """Everything the run needs, checked before it starts (paths it writes included)."""
    checks.at_least(args.cycles, 0, "--cycles")
    checks.at_least(args.save_every, 0, "--save-every")
    checks.seed(args.seed)
    args.faults = checks.faults(args.faults)
    if args.save_every and not args.checkpoint:
        raise UsageError("--save-every needs --checkpoint PATH")
    checks.output_file(args.checkpoint, "--checkpoint")
    checks.output_dir(args.live, "--live")
    checks.output_file(args.video, "--video")
    if args.live and os.path.exists(os.path.join(args.live, "live.png")) \
            and not os.path.isfile(os.path.join(args.live, "live.png")):
        raise UsageError(f"--live {args.live}: live.png there is not a regular file")
    if args.gui and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        raise UsageError("--gui needs a display (DISPLAY is not set); "
                         "use --live DIR for figures written as PNG files")


def _resume_conflicts(args, ctrl, arena: str) -> None:
    """Flags that contradict the checkpoint: refused, never silently ignored."""
    if args.task != ctrl.task.name:
        raise UsageError(f"{args.checkpoint} holds a '{ctrl.task.name}' run, not '{args.task}'")
    if args.seed is not None and args.seed != ctrl.seed:
        raise UsageError(f"{args.checkpoint} is a run of seed {ctrl.seed}: --seed {args.seed} "
                         f"contradicts it (leave --seed out to resume)")
    if args.arena is not None and args.arena != arena:
        raise UsageError(f"{args.checkpoint} is a run in arena {arena!r}: --arena {args.arena} "
                         f"contradicts it (leave --arena out to resume)")
    if args.faults and args.faults != getattr(ctrl.env, "faults", {}):
        raise UsageError(f"{args.checkpoint} keeps its run's sensor faults: --fault changes them "
                         f"(leave --fault out to resume)")
    if config.given(args):
        wanted = config.resolve(args, base=ctrl.config)
        if wanted != ctrl.config:
            raise UsageError(f"{args.checkpoint} fixes the run's settings: --config/--set change them "
                             f"(leave them out to resume)")


def run(args: argparse.Namespace) -> int:
    from ..robot.controller import TOURNAMENT_SIZE, make_env
    from ..robot.learners import config_class, make_learner, pace_for_realtime

    _check(args)
    render_mode = "human" if args.gui else None
    resumed = bool(args.checkpoint and os.path.exists(args.checkpoint))
    if resumed:
        ctrl, arena = load_run(args.checkpoint, render_mode, args.robot)
        _resume_conflicts(args, ctrl, arena)
        print(f"resumed {args.checkpoint} at cycle {ctrl.cycle}")
    else:
        arena = args.arena if args.arena is not None else "default"
        checks.arena(arena)
        cfg = config.resolve(args, cls=config_class(args.learner))
        try:
            if args.robot and args.faults:
                raise UsageError("--fault simulates broken sensors: it cannot be used with --robot")
            env = _robot_env(args.robot) if args.robot else make_env(arena, render_mode=render_mode,
                                                                     faults=args.faults or None)
        except (ValueError, OSError, KeyError, TypeError, OverflowError) as e:
            raise UsageError(f"cannot make the robot's world: {checks._one_line(e)}") from None
        try:
            ctrl = make_learner(args.learner, env, args.task, cfg, seed=args.seed or 0)
        except (ValueError, TypeError, KeyError) as e:
            env.close()
            raise UsageError(f"cannot make the controller: {checks._one_line(e)}") from None
    from .replay import open_video, step_colour
    video = open_video(args.video, ctrl.env)  # checked (imageio, the path) before the run
    if args.realtime:
        pace_for_realtime(ctrl)
    live = Path(args.live) if args.live else None
    if live is not None:
        live.mkdir(parents=True, exist_ok=True)
        ctrl.trace = []
    t0 = time.perf_counter()
    sim0 = ctrl.sim_seconds
    total = args.cycles or None
    bar = None
    if args.progress:
        from tqdm import tqdm
        bar = tqdm(total=total, initial=ctrl.cycle, desc=args.task, unit="cycle")
    shown = len(ctrl.windows)

    def each_cycle(c):
        nonlocal shown
        if bar is not None:
            bar.update(1)
        if args.realtime:  # pace simulated time at wall-clock speed
            ahead = (c.sim_seconds - sim0) - (time.perf_counter() - t0)
            if ahead > 0:
                time.sleep(ahead)
        if len(c.windows) > shown:
            shown = len(c.windows)
            if bar is not None:
                bar.set_postfix({c.task.metric: round(c.windows[-1].measure, 2)})
            if live is not None:
                _live_figure(c, live / "live.png")
        if args.save_every and c.cycle % args.save_every == 0:
            _save(args.checkpoint, c, arena)

    from ..robot.drivers.khepera import RobotError

    failed = None
    with GracefulStop() as stop:
        try:
            # one evaluation at a time, so that a signal stops the run between two of them
            while (total is None or ctrl.cycle < total) and not stop.requested:
                st = ctrl.step()
                if video is not None:
                    video.capture(step_colour(st))
                if ctrl.evaluations % TOURNAMENT_SIZE == 0:
                    each_cycle(ctrl)
        except RobotError as e:  # the robot stopped answering: stop, the checkpoint saved
            failed = e
        finally:
            if bar is not None:
                bar.close()
            if video is not None:
                video.close()
                print(f"video: {video.path} ({video.frames} frames)")
        if args.checkpoint:
            _save(args.checkpoint, ctrl, arena)
            print(f"checkpoint: {args.checkpoint} (cycle {ctrl.cycle}, "
                  f"evaluation {ctrl.evaluations})")
    if stop.requested:
        print(f"stopped at cycle {ctrl.cycle} (evaluation {ctrl.evaluations})")
    if args.json:
        print(dumps({"task": ctrl.task.name, "seed": ctrl.seed, "arena": arena,
                     "cycles": ctrl.cycle, "evaluations": ctrl.evaluations,
                     "sim_seconds": ctrl.sim_seconds, "metric": ctrl.task.metric,
                     "secondary_metric": ctrl.task.secondary,
                     "windows": [to_dict(w) for w in ctrl.windows],
                     "faults": getattr(ctrl.env, "faults", {}),
                     "config": to_dict(ctrl.config)}, indent=1))
    else:
        for w in ctrl.windows:
            print(f"cycles {w.start_cycle:5d}-{w.start_cycle + ctrl.config.window_cycles - 1:5d}: "
                  f"{ctrl.task.metric} {w.measure:g}, {ctrl.task.secondary} {w.secondary:.0f}")
        print(f"{ctrl.cycle} cycles, {ctrl.sim_seconds:.1f} simulated s, "
              f"{time.perf_counter() - t0:.1f} s wall")
        for line in getattr(ctrl, "report_lines", list)():
            print(line)
    ctrl.env.close()
    if failed is not None:
        raise UsageError(f"the robot failed at cycle {ctrl.cycle} (evaluation {ctrl.evaluations}): {failed}")
    if stop.requested:
        raise stop.stopped()
    return 0


def register(sub) -> None:
    d = sub.add_parser("run", help="one robot learning on-line (progress bar, live figures)",
                       description="One robot learning on-line.  --cycles is the run's total, "
                                   "counted from its start: resuming a checkpoint of 600 cycles "
                                   "with --cycles 1000 runs 400 more.  Ctrl-C, SIGTERM and SIGHUP "
                                   "stop it between two evaluations and save the checkpoint.")
    d.add_argument("task", choices=TASKS, help="the task it is rewarded for")
    d.add_argument("--cycles", type=int, default=1000,
                   help="total tournament cycles of the run (0: forever, until Ctrl-C)")
    d.add_argument("--seed", type=int, default=None,
                   help="the run's seed (default 0; on resume the checkpoint's)")
    d.add_argument("--arena", default=None,
                   help="arena name, gen:SEED (a generated arena) or JSON file (default: default; on resume the checkpoint's)")
    d.add_argument("--checkpoint", default=None, metavar="FILE",
                   help="resume from this file if it exists; save to it on exit")
    d.add_argument("--save-every", type=int, default=0, metavar="N",
                   help="also save the checkpoint every N cycles (0: only on exit)")
    d.add_argument("--realtime", action="store_true", help="pace the robot at wall-clock speed")
    d.add_argument("--gui", action="store_true", help="show pybullet's window (needs a display)")
    d.add_argument("--live", default=None, metavar="DIR",
                   help="rewrite DIR/live.png after every window (measure, last path)")
    d.add_argument("--video", default=None, metavar="FILE",
                   help="record the run as a .gif or .mp4, a frame per evaluation (pip install 'cgps[video]')")
    d.add_argument("--json", action="store_true", help="print the windows as JSON, not a table")
    d.add_argument("--learner", choices=LEARNERS, default="online",
                   help="online: the paper's GP; memory: world models evolved on remembered events")
    d.add_argument("--robot", default=None, metavar="URL",
                   help="learn on a Khepera: serial:///dev/ttyUSB0?baud=38400 or tcp://HOST:PORT "
                        "(cgps serve-sim); see the README, Real robot")
    d.add_argument("--fault", dest="faults", action="append", default=None, metavar="SPEC",
                   help=f"a sensor fault, repeatable: {checks.FAULT_SPEC} (kept on resume)")
    config.add_options(d)
    d.set_defaults(func=run)
