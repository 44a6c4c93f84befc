"""``cgps export CHECKPOINT --population NAME --c out.c``: evolved programs as C99 for a robot's processor."""

from __future__ import annotations

import argparse
import sys


def run(args: argparse.Namespace) -> int:
    from .errors import UsageError
    from ..gp.checkpoint import CheckpointError, load_checkpoint
    from ..robot.drivers.export import controller_c, population_names

    try:
        d = load_checkpoint(args.checkpoint)
    except CheckpointError as e:
        raise UsageError(str(e)) from None
    state = d.get("controller") if isinstance(d, dict) else None
    if not isinstance(state, dict) or "populations" not in state:
        raise UsageError(f"{args.checkpoint}: not a 'cgps run' checkpoint (no controller in it)")
    if args.population is None:
        raise UsageError(f"--population is needed; this checkpoint has: {', '.join(population_names(state))}")
    try:
        text = controller_c(state, args.population, source=args.checkpoint)
    except (ValueError, KeyError, TypeError) as e:
        raise UsageError(f"{args.checkpoint}: cannot export: {e}") from None
    if args.c == "-":
        sys.stdout.write(text)
        return 0
    try:
        with open(args.c, "w") as f:
            f.write(text)
    except OSError as e:
        raise UsageError(f"cannot write {args.c}: {e.strerror or e}") from None
    print(f"{args.c}: the population {args.population} as C99")
    return 0


def register(sub) -> None:
    d = sub.add_parser("export", help="a population of a checkpoint as C99 (for a robot's processor)")
    d.add_argument("checkpoint", help="a 'cgps run' checkpoint")
    d.add_argument("--population", default=None, help="which population (e.g. avoid_obstacle, select_action)")
    d.add_argument("--c", required=True, metavar="FILE", help="the C file to write ('-': standard output)")
    d.set_defaults(func=run)
