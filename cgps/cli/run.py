"""``cgps run TASK``: one robot learning on-line, with a progress bar and live figures."""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

#: What a ``cgps run`` checkpoint holds besides the controller's state.
CHECKPOINT_KIND = "cgps-run"


def _save(path: str, ctrl, arena: str) -> None:
    from ..gp.checkpoint import save_checkpoint

    save_checkpoint(path, {"kind": CHECKPOINT_KIND, "arena": arena,
                           "controller": ctrl.state_dict()})


def load_run(path: str, render_mode=None, robot: str | None = None):
    """(controller, arena) resumed from a ``cgps run`` checkpoint, env included (``robot``: its URL)."""
    from ..gp.checkpoint import CheckpointError, load_checkpoint
    from .errors import UsageError
    from ..robot.controller import OnlineController, make_env

    try:
        d = load_checkpoint(path)
    except CheckpointError as e:
        raise UsageError(str(e)) from None
    if not isinstance(d, dict) or d.get("kind") != CHECKPOINT_KIND:
        raise UsageError(f"{path}: not a 'cgps run' checkpoint")
    env = _robot_env(robot) if robot else make_env(d["arena"], render_mode=render_mode)
    try:
        return OnlineController.from_state_dict(env, d["controller"]), d["arena"]
    except (KeyError, ValueError, TypeError) as e:
        raise UsageError(f"{path}: cannot resume this checkpoint: {e}") from None


def _robot_env(url: str):
    """The robot on ``url`` (cgps.robot.drivers), or a one-line UsageError."""
    from .errors import UsageError
    from ..robot.drivers import RobotError, make_robot_env

    try:
        return make_robot_env(url)
    except (ValueError, RobotError) as e:
        raise UsageError(f"--robot {url}: {e}") from None


def _live_figure(ctrl, path: Path) -> None:
    """Rewrite a PNG: the measure per window so far and the last window's path."""
    from ..robot.report import _mpl, PRIMITIVE_COLOURS
    import numpy as np

    plt = _mpl()
    fig, (a, b) = plt.subplots(1, 2, figsize=(8, 3.4), dpi=72)
    m = ctrl.measures()
    a.plot([w.start_cycle for w in ctrl.windows], m, marker="o")
    a.set_xlabel("tournament cycles")
    a.set_ylabel(ctrl.task.metric)
    a.grid(alpha=0.3)
    tr = np.asarray(ctrl.trace[-4 * ctrl.config.window_cycles:] if ctrl.trace else [], float)
    if tr.size:
        for k, p in enumerate(ctrl.primitives):
            s = tr[tr[:, 2] == k]
            b.scatter(s[:, 0], s[:, 1], s=3, color=PRIMITIVE_COLOURS[k % 6], label=p.name)
        b.legend(fontsize=6, markerscale=3)
        b.set_aspect("equal")
    b.set_title(f"cycle {ctrl.cycle}: the last 100 cycles", fontsize=8)
    fig.tight_layout()
    tmp = path.with_suffix(".tmp.png")
    fig.savefig(tmp)
    plt.close(fig)
    os.replace(tmp, path)


def run(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from .errors import UsageError
    from ..robot.controller import OnlineController, make_env

    if args.cycles < 0:
        raise UsageError(f"--cycles must be >= 0 (0: forever), got {args.cycles}")
    render_mode = None
    if args.gui:
        if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
            raise UsageError("--gui needs a display (DISPLAY is not set); "
                             "use --live DIR for figures written as PNG files")
        render_mode = "human"
    if args.checkpoint and os.path.exists(args.checkpoint):
        ctrl, arena = load_run(args.checkpoint, render_mode, args.robot)
        if args.task != ctrl.task.name:
            raise UsageError(f"{args.checkpoint} holds a '{ctrl.task.name}' run, not '{args.task}'")
        print(f"resumed {args.checkpoint} at cycle {ctrl.cycle}")
    else:
        arena = args.arena
        try:
            env = _robot_env(args.robot) if args.robot else make_env(arena, render_mode=render_mode)
        except (ValueError, FileNotFoundError, KeyError) as e:
            raise UsageError(f"cannot make the robot's world: {e}") from None
        ctrl = OnlineController(env, args.task, seed=args.seed)
    live = Path(args.live) if args.live else None
    if live is not None:
        live.mkdir(parents=True, exist_ok=True)
        ctrl.trace = []
    t0 = time.perf_counter()
    sim0 = ctrl.sim_seconds
    start = ctrl.cycle
    bar = tqdm(total=args.cycles or None, desc=f"{args.task}", unit="cycle", disable=args.quiet)
    shown = {"windows": len(ctrl.windows)}

    def each_cycle(c):
        bar.update(1)
        if args.realtime:  # pace simulated time at wall-clock speed
            ahead = (c.sim_seconds - sim0) - (time.perf_counter() - t0)
            if ahead > 0:
                time.sleep(ahead)
        if len(c.windows) > shown["windows"]:
            shown["windows"] = len(c.windows)
            w = c.windows[-1]
            bar.set_postfix({c.task.metric: round(w.measure, 2)})
            if live is not None:
                _live_figure(c, live / "live.png")
        if args.checkpoint and args.save_every and (c.cycle - start) % args.save_every == 0:
            _save(args.checkpoint, c, arena)

    from ..robot.drivers.khepera import RobotError

    code = 0
    try:
        ctrl.run(args.cycles or None, callback=each_cycle)
    except KeyboardInterrupt:
        bar.close()
        print(f"\nstopped at cycle {ctrl.cycle}")
    except RobotError as e:  # the robot stopped answering: stop with the checkpoint saved
        bar.close()
        print(f"cgps run: error: the robot failed at cycle {ctrl.cycle}: {e}", file=sys.stderr)
        code = 2
    finally:
        bar.close()
        if args.checkpoint:
            _save(args.checkpoint, ctrl, arena)
            print(f"checkpoint: {args.checkpoint} (cycle {ctrl.cycle})")
    for w in ctrl.windows:
        print(f"cycles {w.start_cycle:5d}-{w.start_cycle + ctrl.config.window_cycles - 1:5d}: "
              f"{ctrl.task.metric} {w.measure:g}, {ctrl.task.secondary} {w.secondary:.0f}")
    print(f"{ctrl.cycle} cycles, {ctrl.sim_seconds:.1f} simulated s, "
          f"{time.perf_counter() - t0:.1f} s wall")
    ctrl.env.close()
    return code


def register(sub) -> None:
    d = sub.add_parser("run", help="one robot learning on-line (progress bar, live figures)")
    d.add_argument("task", choices=("avoid", "dark", "wall"), help="the task it is rewarded for")
    d.add_argument("--cycles", type=int, default=1000,
                   help="tournament cycles to run (0: forever, until Ctrl-C)")
    d.add_argument("--seed", type=int, default=0, help="the run's seed")
    d.add_argument("--arena", default="default", help="arena name or JSON file")
    d.add_argument("--checkpoint", default=None,
                   help="resume from this file if it exists; save to it on exit")
    d.add_argument("--save-every", type=int, default=0, metavar="N",
                   help="also save the checkpoint every N cycles")
    d.add_argument("--realtime", action="store_true", help="pace the robot at wall-clock speed")
    d.add_argument("--gui", action="store_true", help="show pybullet's window (needs a display)")
    d.add_argument("--live", default=None, metavar="DIR",
                   help="rewrite DIR/live.png after every window (measure, last path)")
    d.add_argument("--quiet", action="store_true", help="no progress bar")
    d.add_argument("--robot", default=None, metavar="URL",
                   help="learn on a Khepera: serial:///dev/ttyUSB0?baud=38400 or tcp://HOST:PORT "
                        "(cgps serve-sim); see README, Real robot")
    d.set_defaults(func=run)
