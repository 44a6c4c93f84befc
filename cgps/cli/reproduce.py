"""``cgps reproduce TASK``: the paper's protocol, its tables beside ours, plots."""

from __future__ import annotations

import argparse
import os
from pathlib import Path

from ..robot import paper
from ..robot.learners import LEARNERS

TASK_CHOICES = ("avoid", "dark", "wall", "all", "adapt")


def run(args: argparse.Namespace) -> int:
    from .errors import UsageError
    from ..robot.experiments import reproduce
    from ..robot.report import write_report

    if args.runs < 1:
        raise UsageError(f"--runs must be at least 1, got {args.runs}")
    if args.cycles < 0:
        raise UsageError(f"--cycles must be >= 0, got {args.cycles}")
    if args.executor == "dask" and not args.scheduler:
        raise UsageError("--executor dask needs --scheduler ADDRESS (e.g. tcp://host:8786)")
    if args.jobs < 1:
        raise UsageError(f"--jobs must be at least 1, got {args.jobs}")
    if not (args.arena in _arena_names() or os.path.exists(args.arena)):
        raise UsageError(f"unknown arena {args.arena!r}; choose from "
                         f"{', '.join(_arena_names())} or give an arena JSON file")
    out = Path(args.out)
    try:
        done = reproduce(args.task, runs=args.runs, cycles=args.cycles, seed=args.seed,
                         arena=args.arena, jobs=args.jobs, executor=args.executor,
                         scheduler=args.scheduler, show_progress=not args.quiet,
                         learner=args.learner)
    except (ValueError, RuntimeError) as e:
        raise UsageError(str(e)) from None
    several = len(done) > 1
    summary = []
    for task, (results, raw) in done.items():
        d = out / task if several else out
        paths = write_report(d, results, raw, walls=_walls(args.arena))
        summary.append(paths["md"].read_text())
        print(paths["md"].read_text())
        print("written: " + ", ".join(str(p) for p in paths.values()) + "\n")
    if several:
        (out / "results.md").write_text("\n".join(summary))
        print(f"all tables: {out / 'results.md'}")
    return 0


def _arena_names() -> list[str]:
    try:
        import cgps_sim

        return list(cgps_sim.list_arenas())
    except Exception:  # the sim decides; a bad name fails there with its own message
        return ["default", "empty", "cluttered"]


def _walls(arena: str):
    """The arena's drawing for the trajectory plots (None if the sim cannot give it)."""
    from ..robot.report import arena_drawing

    try:
        return arena_drawing(arena)
    except Exception:
        return None


def register(sub) -> None:
    d = sub.add_parser("reproduce", help="run the paper's experiments and compare with its tables",
                       description="The paper's protocol: RUNS runs of CYCLES tournament cycles "
                                   "with different seeds, the best and the worst not counted; "
                                   "writes results.json, results.md and PNG plots.")
    d.add_argument("task", choices=TASK_CHOICES, help="the task (all: avoid, dark and wall)")
    d.add_argument("--out", default="runs", help="output directory (default: runs)")
    d.add_argument("--runs", type=int, default=paper.RUNS, help="runs per task (default 6)")
    d.add_argument("--cycles", type=int, default=paper.CYCLES,
                   help="tournament cycles learned (default 1000; one more window is measured)")
    d.add_argument("--seed", type=int, default=0, help="seed of the first run (then +1, +2, ...)")
    d.add_argument("--arena", default="default", help="arena name or JSON file (default: default)")
    d.add_argument("--jobs", type=int, default=os.cpu_count() or 2,
                   help="local worker processes (default: the number of cores)")
    d.add_argument("--executor", choices=("local", "dask"), default="local",
                   help="local processes, or a Dask distributed cluster")
    d.add_argument("--scheduler", default=None, help="Dask scheduler address (with --executor dask)")
    d.add_argument("--quiet", action="store_true", help="no progress bar")
    d.add_argument("--learner", choices=LEARNERS, default="online",
                   help="online: the paper's GP; memory: world models evolved on remembered events")
    d.set_defaults(func=run)
