"""``cgps fit``: evolve a program that maps the integer columns of a CSV file to a target column."""

from __future__ import annotations

import argparse
import csv
import sys
from pathlib import Path

import numpy as np

from .errors import UsageError
from .signals import GracefulStop

INT32_MIN, INT32_MAX = -(2**31), 2**31 - 1


def read_csv(path: str, target: str, inputs: list[str] | None = None
             ) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """(X, y, input names) from a CSV file with a header row; UsageError on any problem."""
    from ..gp.fit import MAX_INPUTS

    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8-sig")
    except FileNotFoundError:
        raise UsageError(f"cannot read {path}: no such file") from None
    except (OSError, UnicodeDecodeError) as e:
        raise UsageError(f"cannot read {path}: {getattr(e, 'strerror', None) or e}") from None
    rows = [r for r in csv.reader(text.splitlines()) if any(f.strip() for f in r)]
    if not rows:
        raise UsageError(f"{path} is empty: expected a header row and data rows")
    header = [h.strip() for h in rows[0]]
    body = rows[1:]
    if not body:
        raise UsageError(f"{path} has a header but no data rows")
    if target not in header:
        raise UsageError(f"{path} has no column {target!r} (columns: {', '.join(header)})")
    if inputs is None:
        names = [h for h in header if h != target]
    else:
        missing = [n for n in inputs if n not in header]
        if missing:
            raise UsageError(f"{path} has no column {missing[0]!r} (columns: {', '.join(header)})")
        names = list(inputs)
        if target in names:
            raise UsageError(f"the target {target!r} cannot also be an input")
    if not names:
        raise UsageError(f"{path} has no input columns beside the target {target!r}")
    if len(names) > MAX_INPUTS:
        raise UsageError(f"{path} has {len(names)} input columns; a program reads at most "
                         f"{MAX_INPUTS} (choose some with --inputs)")
    cols = [header.index(n) for n in names] + [header.index(target)]
    values = np.empty((len(body), len(cols)), dtype=np.int64)
    for i, row in enumerate(body):
        if len(row) != len(header):
            raise UsageError(f"{path} row {i + 2} has {len(row)} fields, the header has {len(header)}")
        for j, c in enumerate(cols):
            field = row[c].strip()
            try:
                v = int(field)
            except ValueError:
                raise UsageError(f"{path} row {i + 2}, column {header[c]!r}: {field!r} is not an integer") from None
            lo, hi = (INT32_MIN, INT32_MAX) if j < len(names) else (-(2**63), 2**63 - 1)
            if not lo <= v <= hi:
                kind = "32" if j < len(names) else "64"
                raise UsageError(f"{path} row {i + 2}, column {header[c]!r}: {v} does not fit in a "
                                 f"{kind}-bit signed integer")
            values[i, j] = v
    return values[:, :-1].astype(np.int32), values[:, -1], names


def run(args: argparse.Namespace) -> int:
    from .. import compile as compile_program
    from ..machine.backends import BACKENDS
    from ..gp.checkpoint import CheckpointError
    from ..gp.fit import ERRORS, fit
    from ..machine.native import BackendUnavailable

    from . import checks
    from ..common import dumps
    from ..gp.checkpoint import FITTER_STATE, load_checkpoint

    checks.seed(args.seed)
    if args.tournaments < 1:
        raise UsageError("--tournaments must be at least 1")
    if args.error not in ERRORS:
        raise UsageError(f"unknown --error {args.error!r}; choose from {', '.join(sorted(ERRORS))}")
    if args.backend not in BACKENDS + ("auto",):
        raise UsageError(f"unknown --backend {args.backend!r}; choose from {', '.join(BACKENDS + ('auto',))}")
    if args.resume and not args.checkpoint:
        raise UsageError("--resume needs --checkpoint PATH")
    checks.at_least(args.save_every, 1, "--save-every")
    checks.output_file(args.checkpoint, "--checkpoint")
    inputs = [s.strip() for s in args.inputs.split(",")] if args.inputs else None
    X, y, names = read_csv(args.data, args.target, inputs)
    seed = 0 if args.seed is None else args.seed
    if args.resume and Path(args.checkpoint).exists():
        try:  # the settings a checkpoint fixes: refused when the flags contradict them
            state = load_checkpoint(args.checkpoint, FITTER_STATE)
        except CheckpointError as e:
            raise UsageError(str(e)) from None
        if args.seed is not None and state["seed"] != args.seed:
            raise UsageError(f"{args.checkpoint} is a run of seed {state['seed']}: --seed {args.seed} "
                             f"contradicts it (leave --seed out to resume)")
        if state["error"] != args.error:
            raise UsageError(f"{args.checkpoint} minimises {state['error']!r}: --error {args.error} "
                             f"contradicts it")
        seed = state["seed"]
    elif not args.resume and args.checkpoint and Path(args.checkpoint).exists():
        raise UsageError(f"{args.checkpoint} exists: add --resume to go on from it, or remove it")
    with GracefulStop() as stop:
        try:
            res = fit(X, y, tournaments=args.tournaments, seed=seed, error=args.error,
                      backend=args.backend, progress=args.progress,
                      checkpoint=args.checkpoint, resume=args.resume,
                      checkpoint_every=args.save_every, stop=lambda: stop.requested)
        except (BackendUnavailable, CheckpointError) as e:
            raise UsageError(str(e)) from None
    if stop.requested:
        print(f"stopped after {res.tournaments} tournaments"
              + (f"; checkpoint: {args.checkpoint}" if args.checkpoint else ""), file=sys.stderr)
        raise stop.stopped()
    if args.json:
        print(dumps({"inputs": names, "target": args.target, "program": str(res.program).splitlines(),
                     "words": res.program.words, "effective": res.program.effective_mask(1),
                     "error_name": res.error_name, "error": res.error, "exact": res.found,
                     "cases": len(y), "tournaments": res.tournaments, "evaluations": res.evaluations,
                     "seconds": res.seconds, "seed": seed}, indent=1))
        return 0
    prog = res.program
    mask = prog.effective_mask(1)
    print(f"# inputs: {', '.join(f'r{i} = {n}' for i, n in enumerate(names))}; output: r0 -> {args.target}")
    hidden = not args.full and not mask.all()
    print(f"# {int(mask.sum())} effective of {len(prog)} instructions"
          f"{' (the others are not shown: --full shows them)' if hidden else ''}")
    if not mask.any():
        print(f"# (no effective instruction: the output is r0 = {names[0]} as given)")
    for ins, eff in zip(prog, mask):
        if eff:
            print(str(ins))
        elif args.full:
            print(f"{ins}    # not effective")
    print(f"# error ({res.error_name}): {res.error:g} over {len(y)} cases"
          f"{' (exact)' if res.found else ''}; {res.tournaments} tournaments, "
          f"{res.evaluations} evaluations, {res.seconds:.1f} s, seed {seed}")
    if args.show_machine_code:
        try:
            fn = compile_program(prog, len(names), 1, backend="jit", effective=True)
        except BackendUnavailable as e:
            print(f"cgps fit: no machine code to show: {e}", file=sys.stderr)
            return 2
        print("# x86-64 machine code (jit backend, effective instructions)")
        if fn.listing:
            print(fn.listing)
        print(f"# {len(fn.machine_code)} bytes: {fn.machine_code.hex()}")
    return 0


def register(sub) -> None:
    d = sub.add_parser("fit", help="evolve a program mapping integer CSV columns to a target column",
                       description="Evolve a program mapping the integer input columns of a CSV file "
                                   "(with a header row) to the target column.")
    d.add_argument("data", help="CSV file with a header row and integer values")
    d.add_argument("--target", required=True, metavar="COLUMN", help="the column to predict")
    d.add_argument("--inputs", metavar="A,B,...",
                   help="the input columns, at most 8 (default: every column but the target)")
    d.add_argument("--tournaments", type=int, default=40000, metavar="N",
                   help="total budget in tournaments, resumptions included (stops early at error 0)")
    d.add_argument("--seed", type=int, default=None, metavar="S",
                   help="random seed (default 0; on resume the checkpoint's)")
    d.add_argument("--error", default="sad", help="error to minimise: sad, sse, max, misses")
    d.add_argument("--backend", default="auto", help="backend to evaluate programs on")
    d.add_argument("--checkpoint", metavar="PATH", help="save the run's state there now and then")
    d.add_argument("--save-every", type=int, default=5000, metavar="N",
                   help="with --checkpoint: save every N tournaments (and on exit)")
    d.add_argument("--resume", action="store_true", help="go on from --checkpoint if it exists")
    d.add_argument("--json", action="store_true", help="print the result as JSON")
    d.add_argument("--full", action="store_true", help="list the non-effective instructions too")
    d.add_argument("--show-machine-code", action="store_true",
                   help="print the x86-64 machine code of the best program")
    d.set_defaults(func=run)
