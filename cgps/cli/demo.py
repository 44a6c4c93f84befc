"""``cgps demo``: compile a random program and run it on every backend."""

from __future__ import annotations

import argparse

import numpy as np


def run(args: argparse.Namespace) -> int:
    from .. import Program, available_backends, compile
    from ..machine import isa
    from . import checks

    checks.seed(args.seed)
    checks.at_least(args.length, 1, "--length", isa.MAX_LENGTH)
    rng = np.random.default_rng(args.seed)
    prog = Program.random(rng, length=args.length)
    print(f"# a random program of {len(prog)} instructions (seed {args.seed})")
    print(prog)
    x = rng.integers(-1000, 1000, size=(4, 3), dtype=np.int32)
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
