"""``cgps demo``: compile a random program and run it on every backend."""

from __future__ import annotations

import argparse

import numpy as np


#: Random programs drawn at most, looking for one whose output is not a constant.
MAX_DRAWS = 100


def run(args: argparse.Namespace) -> int:
    from .. import Program, available_backends, compile
    from ..machine import isa
    from . import checks

    checks.seed(args.seed)
    checks.at_least(args.length, 1, "--length", isa.MAX_LENGTH)
    rng = np.random.default_rng(args.seed)
    x = rng.integers(-1000, 1000, size=(4, 3), dtype=np.int32)
    # most short random programs compute a constant (often 0); show the first one drawn
    # from the seed whose output varies over the inputs
    for draw in range(1, MAX_DRAWS + 1):
        prog = Program.random(rng, length=args.length)
        varies = len(set(compile(prog, 3, 1, backend="python")(x).ravel().tolist())) > 1
        if varies:
            break
    why = f", draw {draw}: the first whose output varies over the inputs" if varies else ""
    print(f"# a random program of {len(prog)} instructions (seed {args.seed}{why})")
    print(prog)
    print("\n# inputs: r0, r1, r2 of each case (r3..r7 start at 0); the output is r0")
    for row in x.tolist():
        print(f"  {row}")
    print(f"\n# backends here: {', '.join(available_backends())}")
    for b in available_backends():
        print(f"{b:>7}: {compile(prog, 3, 1, backend=b)(x).ravel().tolist()}")
    if "jit" in available_backends():
        fn = compile(prog, 3, 1, backend="jit")
        print("\n# x86-64 listing of the jit backend")
        print(fn.listing)
        print(f"# {len(fn.machine_code)} bytes: {fn.machine_code.hex()}")
    return 0


def register(sub) -> None:
    d = sub.add_parser("demo", help="compile a random program and show it on every backend")
    d.add_argument("--seed", type=int, default=1, help="seed of the program and its inputs")
    d.add_argument("--length", type=int, default=12, help="instructions in the program")
    d.set_defaults(func=run)
