"""Why a parked avoid run ranks its program well: what is in charge, and what else would score there.

python scripts/diag_parked.py ARENA [--seeds 1000-1011] [--cycles 1100] [--jobs 2] [--set k=v ...]
    [--every] [--evals N]

Runs each seed (seeds 1000+ only), and for a run whose last window covers fewer than
``ClassRule.min_floor_cells`` floor cells (parked or spinning on one spot) replays, from the
robot's state at the end, one SELECT ACTION period (slow_factor evaluations) for each distinct
behaviour of each primitive population and for hand-written programs, each from the same state
(the env's state saved and restored). Printed per candidate: the primitive's fitness per
evaluation (what its tournaments compare), SELECT ACTION's reward over the period (what its
tournaments compare), the collisions and the mm the centre moved away from where it started.
``--every`` replays in every run (a run that breaks down while moving), ``--evals N`` replays N
evaluations instead of one period (the champion against the identity vehicle over a stretch).
"""
from __future__ import annotations

import argparse
import copy
import math
from multiprocessing import Pool

import numpy as np

from cgps.machine.program import Program
from cgps.robot.behaviours import Evaluation
from cgps.robot.controller import OnlineController
from cgps.robot.measures import ClassRule

#: Hand-written programs tried in the parked state, per primitive name (r0 left, r1 right).
HAND = {
    "go_ahead": {
        "front both": "r0 = r2 + 0\nr1 = r2 + 0\n",              # straight on while the front is clear
        "sides + front": "r0 = r0 + r2\nr1 = r1 + r2\n",        # the crossed vehicle pushed ahead
        "full ahead": "r0 = r0 | 4095\nr1 = r1 | 4095\n",
        "identity": "r0 = r0 + 0\nr1 = r1 + 0\n",             # the vehicle GO AHEAD's inputs make
    },
}


def replay(c, p, fn, n):
    """Drive primitive ``p`` with compiled program ``fn`` for ``n`` evaluations from the state now;
    restore the state after. Returns (mean fitness, SELECT reward, collisions, mm displaced)."""
    u = c.env.unwrapped
    state = copy.deepcopy(u.get_state())
    task_state = copy.deepcopy(c.task.state_dict())
    obs = c.obs
    prim = c.primitives[p]
    x0, y0 = float(u.pose[0]), float(u.pose[1])
    fit = rew = 0.0
    bumps = 0
    for _ in range(n):
        action = prim.action(fn(prim.inputs(obs)))
        after, _, _, _, info = c.env.step(action)
        after = np.asarray(after, dtype=np.int32)
        ev = Evaluation(obs, after, action, info)
        fit += prim.fitness(ev)
        rew += c.task.observe(ev)[0]
        bumps += ev.bumps
        obs = after
    moved = math.hypot(float(u.pose[0]) - x0, float(u.pose[1]) - y0)
    u.set_state(state)
    c.task.load_state_dict(task_state)
    return fit / n, rew, bumps, moved


def one(args):
    arena, seed, cycles, sets, every, evals = args
    c = OnlineController.on_arena(arena, "avoid", seed, sets)
    env = c.env
    c.run(cycles)
    last = c.windows[-1].measures
    out = {"seed": seed, "cells": last["floor_cells"], "collisions": last["collisions"],
           "share": c.windows[-1].primitive_share, "rows": []}
    if last["floor_cells"] >= ClassRule().min_floor_cells and not every:
        env.close()
        return out
    n = evals or c.config.slow_factor
    for p, (prim, pop) in enumerate(zip(c.primitives, c.populations)):
        seen = {}
        for ind in pop.individuals:
            key = str(ind.program)
            seen.setdefault(key, [ind, 0])[1] += 1
        for key, (ind, count) in seen.items():
            f, r, b, m = replay(c, p, ind.fn, n)
            out["rows"].append([prim.name, f"x{count} {key.strip()[:70]!r}", f, r, b, m])
        for name, text in HAND.get(prim.name, {}).items():
            fn = pop.compile(Program.from_text(text))
            f, r, b, m = replay(c, p, fn, n)
            out["rows"].append([prim.name, f"hand: {name}", f, r, b, m])
    out["pose"] = [round(float(v), 1) for v in env.unwrapped.pose]
    env.close()
    return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("arena")
    ap.add_argument("--seeds", default="1000-1011")
    ap.add_argument("--cycles", type=int, default=1100)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--set", action="append", default=[])
    ap.add_argument("--every", action="store_true",
                    help="replay in every run, not only in those that end on few floor cells")
    ap.add_argument("--evals", type=int, default=0,
                    help="evaluations per replay (default: one SELECT ACTION period, slow_factor)")
    a = ap.parse_args()
    from sweep import seeds_of

    seeds = seeds_of(a.seeds)
    if min(seeds) < 12:
        ap.error("seeds 0-11 are the reported ones: diagnose on others")
    with Pool(a.jobs) as pool:
        res = pool.map(one, [(a.arena, s, a.cycles, a.set, a.every, a.evals) for s in seeds])
    for r in res:
        print(r["seed"], "cells", r["cells"], "collisions", r["collisions"],
              "share", [round(s, 2) for s in r["share"]], "pose", r.get("pose"))
        for prim, what, f, rew, b, m in r["rows"]:
            print(f"   {prim:15s} {what:80s} fitness/eval {f:7.1f}  select reward {rew:7.2f}  "
                  f"bumps {b}  moved {m:5.0f} mm")


if __name__ == "__main__":
    main()
