"""The ``cgps`` command: one sub-command per job, each in a module of its own.

A command module defines ``register(subparsers)``, which adds its parser and
sets ``func`` (taking the parsed args, returning an exit code).  Adding a
command means importing its module here and adding it to COMMANDS.
"""

from __future__ import annotations

import argparse
import sys

from . import bench, demo, export, fit, reproduce, run, serve_sim, show
from .errors import UsageError

#: The modules that define the sub-commands, in the order of ``cgps --help``.
COMMANDS = (demo, fit, run, reproduce, show, bench, serve_sim, export)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="cgps",
        description="Compiling genetic programming for on-line robot behaviour "
                    "(Olmer, Nordin and Banzhaf).")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for command in COMMANDS:
        command.register(sub)
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except UsageError as e:
        print(f"cgps {args.command}: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"cgps {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
