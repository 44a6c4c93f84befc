"""The ``cgps`` command: one sub-command per job, each in a module of its own.

A command module defines ``register(subparsers)``, which adds its parser and
sets ``func`` (taking the parsed args, returning an exit code).  Adding a
command means importing its module here and adding it to COMMANDS.

What every sub-command shares comes from here, once: the options of
``COMMON`` (``-v``/``--verbose``, ``-q``/``--quiet``) through a parent
parser, defaults shown in ``--help``, argparse's errors as one line, and
``args.progress`` (a progress bar only on a terminal, unless ``-v``).

Conventions (docs in ``cgps COMMAND --help``):

- exit 0 on success, 2 on bad input (one line on stderr, no traceback),
  130 after Ctrl-C, 143 after SIGTERM, 129 after SIGHUP (a run saves its
  checkpoint first, see cgps.cli.signals);
- one resume rule: a budget (``run --cycles``, ``fit --tournaments``) is a
  total counted from the start of the run, resumptions included; settings
  that a checkpoint fixes (``--seed``, ``--arena``, ``--set``) are refused
  on resume when they differ from it.
"""

from __future__ import annotations

import argparse
import os
import sys

from .. import __version__
from ..common import ConfigError
from . import arenas, bench, compare, demo, export, fit, replay, reproduce, run, serve_sim, show
from .errors import UsageError
from .signals import Stopped

#: The modules that define the sub-commands, in the order of ``cgps --help``.
COMMANDS = (demo, fit, run, replay, reproduce, compare, show, arenas, bench, serve_sim, export)


class HelpFormatter(argparse.ArgumentDefaultsHelpFormatter):
    """Defaults appended to every option's help, except where there is none to show."""

    def _get_help_string(self, action):
        h = action.help or ""
        d = action.default
        if "%(default)" in h or "(default" in h or d is None or d is False or d == [] \
                or d is argparse.SUPPRESS \
                or isinstance(action, (argparse._StoreTrueAction, argparse._CountAction,
                                       argparse._HelpAction, argparse._VersionAction)):
            return h
        return super()._get_help_string(action)


def _common() -> argparse.ArgumentParser:
    c = argparse.ArgumentParser(add_help=False)
    g = c.add_argument_group("output")
    g.add_argument("-v", "--verbose", action="count", default=0,
                   help="more detail; a progress bar even when stderr is not a terminal")
    g.add_argument("-q", "--quiet", action="store_true", help="no progress bar or progress lines")
    return c


#: The options every sub-command takes (a parent parser of each).
COMMON = _common()


class CommandParser(argparse.ArgumentParser):
    """Every sub-command's parser: COMMON's options, defaults in --help, one-line errors."""

    def __init__(self, *a, **kw):
        kw.setdefault("formatter_class", HelpFormatter)
        if kw.pop("_top", False):
            kw.setdefault("parents", [])
        else:
            kw["parents"] = [COMMON] + list(kw.get("parents", ()))
        super().__init__(*a, **kw)

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {one_line(message)} (see {self.prog} --help)\n")


def one_line(message: str) -> str:
    """``message`` with its control characters escaped: an error stays one line whatever it quotes."""
    return "".join(c if c.isprintable() else repr(c)[1:-1] for c in str(message))


def build_parser() -> argparse.ArgumentParser:
    p = CommandParser(
        prog="cgps", _top=True,
        description="Compiling genetic programming for on-line robot behaviour "
                    "(Olmer, Nordin and Banzhaf).")
    p.add_argument("--version", action="version", version=f"cgps {__version__}")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND",
                           parser_class=CommandParser)
    for command in COMMANDS:
        command.register(sub)
    return p


def progress_wanted(args: argparse.Namespace, stream=None) -> bool:
    """A progress bar: not with -q, with -v, else only when the stream is a terminal."""
    if getattr(args, "quiet", False):
        return False
    if getattr(args, "verbose", 0):
        return True
    stream = sys.stderr if stream is None else stream
    try:
        return stream.isatty()
    except (AttributeError, ValueError):
        return False


def main(argv: list[str] | None = None) -> int:
    try:
        args = build_parser().parse_args(argv)
    except SystemExit as e:  # --help, --version, or a usage error (already printed, one line)
        return e.code if isinstance(e.code, int) else 2
    if args.quiet and args.verbose:
        print(f"cgps {args.command}: error: -q and -v contradict each other", file=sys.stderr)
        return 2
    args.progress = progress_wanted(args)
    try:
        return int(args.func(args) or 0)
    except (UsageError, ConfigError) as e:
        print(f"cgps {args.command}: error: {one_line(e)}", file=sys.stderr)
        return 2
    except Stopped as e:
        print(f"cgps {args.command}: stopped by {e.name}", file=sys.stderr)
        return e.exit_code
    except KeyboardInterrupt:
        print(f"cgps {args.command}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        # the reader went away (``cgps show | head``): nothing more to say, and
        # Python must not complain again when it flushes stdout at exit
        try:
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, sys.stdout.fileno())
        except (OSError, ValueError):
            pass
        return 141  # 128 + SIGPIPE, as a shell reports a pipe's writer that the reader left


if __name__ == "__main__":
    sys.exit(main())
