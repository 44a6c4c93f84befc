"""``cgps bench``: every backend side by side, checked then timed; JSON, chart and a table."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def run(args: argparse.Namespace) -> int:
    from ..bench import harness as bench
    from .errors import UsageError

    if args.show:
        import json
        try:
            res = json.loads(Path(args.show).read_text())
            print(json.dumps(res, indent=1) if args.json else bench.format_report(res))
        except (OSError, ValueError, KeyError, TypeError) as e:
            raise UsageError(f"cannot show {args.show}: {type(e).__name__}: {e}") from None
        return 0
    from . import checks
    checks.seed(args.seed)
    checks.output_dir(args.out, "--out")
    cfg = bench.QUICK if args.quick else bench.FULL
    kw = {}
    if args.backends:
        from ..machine.backends import BACKENDS
        kw["backends"] = tuple(b.strip() for b in args.backends.split(",") if b.strip())
        unknown = [b for b in kw["backends"] if b not in BACKENDS]
        if unknown or not kw["backends"]:
            raise UsageError(f"--backends: {'unknown backend ' + repr(unknown[0]) if unknown else 'none given'}; "
                             f"choose from {', '.join(BACKENDS)}")
    if args.repeats is not None:
        if args.repeats < 1:
            raise UsageError(f"--repeats must be at least 1, got {args.repeats}")
        kw["repeats"] = args.repeats
    if args.programs is not None:
        if args.programs < 1:
            raise UsageError(f"--programs must be at least 1, got {args.programs}")
        kw["programs"] = args.programs
    if args.python_max_ops is not None:
        kw["python_max_ops"] = args.python_max_ops
    if args.seed is not None:
        kw["seed"] = args.seed
    if args.no_deap:
        kw["deap"] = False
    if args.no_sim:
        kw["sim"] = False
    if args.no_online:
        kw["online"] = False
    cfg = cfg.replace(**kw)
    progress = None if not args.progress else (lambda s: print(f"  ... {s}", file=sys.stderr, flush=True))
    if args.json:  # stdout is the JSON alone (what bench.json holds); the table is not printed
        from .. import common
        res = bench.main_run(cfg, Path(args.out), progress=progress, echo=lambda s: None)
        print(common.dumps(res, indent=1, fallback=repr))
    else:
        bench.main_run(cfg, Path(args.out), progress=progress)
    return 0


def register(sub) -> None:
    b = sub.add_parser("bench", help="benchmark every backend side by side (JSON, chart, table)",
                       description="Run every available backend on the same random programs and "
                                   "cases, check each against the reference, then time it, as a share of the "
                                   "machine's measured limit for its ISA; also "
                                   "prepared cases (cgps.Cases) and many programs per call (cgps.compile_many), "
                                   "compile time, call overhead, control-decision latency, the "
                                   "simulation and the on-line loop, and the DEAP peer.")
    b.add_argument("--quick", action="store_true", help="fewer repeats and programs (under a minute)")
    b.add_argument("--out", default="runs/bench", metavar="DIR",
                   help="where bench.json and bench.png go (default: runs/bench)")
    b.add_argument("--backends", metavar="LIST", help="comma-separated backends (default: all here)")
    b.add_argument("--repeats", type=int, help="timing samples per measurement")
    b.add_argument("--programs", type=int, help="random programs per length")
    b.add_argument("--python-max-ops", type=int, metavar="N",
                   help="time 'python' only where instructions x cases <= N (the rest is skipped, "
                        "never extrapolated)")
    b.add_argument("--seed", type=int, help="seed of the programs and cases")
    b.add_argument("--no-deap", action="store_true", help="leave out the DEAP peer")
    b.add_argument("--no-sim", action="store_true", help="leave out the simulation")
    b.add_argument("--no-online", action="store_true", help="leave out the on-line loop")
    b.add_argument("--show", metavar="JSON", help="print the report of a saved bench.json and stop")
    b.add_argument("--json", action="store_true",
                   help="print the result as JSON (what bench.json holds), not the table")
    b.set_defaults(func=run)
