"""``cgps show [CHECKPOINT]``: the best program of each population, as text and as x86 code."""

from __future__ import annotations

import argparse


def listing_of(ind) -> str:
    """The x86-64 listing of an individual's compiled code, or why there is none."""
    try:
        lst = ind.fn.listing
    except Exception as e:  # the JIT may be missing on this machine or in this build
        return f"(no listing available: {e})"
    return lst if lst else "(no listing available: this backend runs no machine code)"


def show(ctrl) -> str:
    lines = []
    names = [p for p in ctrl.primitives] + [ctrl.selector]
    pops = list(ctrl.populations) + [ctrl.select_population]
    for beh, pop in zip(names, pops):
        ind = pop.best()
        if ind is None:  # no tournament settled yet: nothing is better than the rest
            ind = pop.individuals[0]
        inputs = ", ".join(f"r{i}={n}" for i, n in enumerate(beh.input_names))
        lines.append(f"## {beh.name}: best of {len(pop.individuals)} "
                     f"(fitness {'not measured yet' if ind.fitness is None else round(ind.fitness, 3)}, "
                     f"{len(ind.program)} instructions, "
                     f"{pop.tournaments} tournaments)")
        lines.append(f"# inputs: {inputs}")
        lines.append(f"# outputs: " + ("r0 = left motor, r1 = right motor" if beh.n_outputs == 2
                                        and beh is not ctrl.selector else
                                        ", ".join(f"r{i}: {p.name}" for i, p in
                                                  enumerate(ctrl.primitives)) + " (largest wins)"))
        lines.append(str(ind.program))
        eff = ind.program.effective_words(beh.n_outputs)
        lines.append(f"# {len(eff)} of {len(ind.program)} instructions are effective")
        lines.append("# x86-64:")
        lines.append(listing_of(ind))
        lines.append("")
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    from . import checks
    from .run import load_run
    from ..robot.controller import OnlineController, make_env

    checks.seed(args.seed)
    checks.at_least(args.cycles, 0, "--cycles")
    if args.checkpoint:
        ctrl, _ = load_run(args.checkpoint)
    else:
        print(f"# no checkpoint given: evolving {args.cycles} cycles of '{args.task}' "
              f"(seed {args.seed}) first")
        ctrl = OnlineController(make_env("default"), args.task, seed=args.seed)
        ctrl.run(args.cycles)
    print(f"# {ctrl.task.name} run, cycle {ctrl.cycle}, {ctrl.sim_seconds:.0f} simulated s\n")
    print(show(ctrl))
    ctrl.env.close()
    return 0


def register(sub) -> None:
    d = sub.add_parser("show", help="print the best evolved programs, as text and x86 assembly")
    d.add_argument("checkpoint", nargs="?", default=None,
                   help="a checkpoint of 'cgps run' (none: evolve a short run first)")
    d.add_argument("--task", choices=("avoid", "dark", "wall"), default="avoid",
                   help="without a checkpoint: the task of the short run")
    d.add_argument("--cycles", type=int, default=200,
                   help="without a checkpoint: the cycles of the short run")
    d.add_argument("--seed", type=int, default=0, help="without a checkpoint: the seed")
    d.set_defaults(func=run)
