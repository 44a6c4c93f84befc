"""Why the memory learner's robots park: hook its planner on seeds 1000+ and measure.

python scripts/diag_memory.py [--arena default] [--seeds 1000-1003] [--cycles 1000] [--jobs 2]
                              [--set k=v ...] [--dump FILE]

Per run and window of 100 cycles: collisions, floor cells (measures), mm travelled, the share of
control steps that were in the open (every free-space aggregate clear, nearness <= 2), and in the
open: the share of pairs driven straight (l == r), as arcs (0 < |l - r| <= 10) and tight
(|l - r| > 10) and backwards, the pair chosen most often and its predicted utility against
straight full speed ahead's.  ``--dump``: every control step (pose, free space, chosen pair,
predicted utility of all 81 candidates every 10th step) as JSON lines.

``--summary``: instead, the figures of ``cgps reproduce avoid --learner memory`` for those runs
without the learning-off controls (half the time): collisions per window from cycle 200 on, the
classes of the last window (measures.classify), how many runs reach three windows running at <= 3
and the median robot time to get there (cgps.bench.compare), each run's floor cells and
collisions in the last window, and the contact (s) and mm travelled beside them (a drive that
pays for covering ground, MemoryConfig.roam, raises the floor cells the class rule counts: show
it with the collisions and contact).  Per window (not --summary) ``cells_odo`` counts the floor
cells of the robot's own dead-reckoned pose (``odo`` in the dump), ``cells_seen`` the true pose's.
"""
from __future__ import annotations

import argparse
import collections
import json
from multiprocessing import Pool

import numpy as np

from cgps import common
from cgps.robot.controller import make_env
from cgps.robot.learners import memory as M
from cgps.robot.measures import FLOOR_CELL_MM


def one(args):
    arena, seed, cycles, sets = args
    cfg = M.MemoryConfig()
    if sets:
        cfg = common.override(cfg, sets)
    env = make_env(arena)
    lr = M.MemoryLearner(env, "avoid", cfg, seed=seed)
    steps = []
    orig = lr._choose

    def choose(obs, u, positions):
        c, explored = orig(obs, u, positions)
        pred, pain = lr.last_plan     # what the planner ranked (credit and novelty included)
        fs = M.free_space(obs)
        odo = lr.odometry
        steps.append({"pose": [float(v) for v in env.unwrapped.pose], "free": list(map(int, fs)),
                      "odo": [odo.x, odo.y, odo.th],
                      "roam": lr.roam_gain() if lr.config.roam > 0 else None,
                      "pair": lr.candidates[c].tolist(), "explored": bool(explored),
                      "pred": pred, "pain": pain, "cycle": lr.cycle})
        return c, explored
    lr._choose = choose
    lr.run(cycles)
    env.close()
    cand = lr.candidates
    ahead = int(np.flatnonzero((cand[:, 0] == 20) & (cand[:, 1] == 20))[0])
    rows = []
    for w, win in enumerate(lr.windows):
        ss = [s for s in steps if w * 100 <= s["cycle"] < (w + 1) * 100]
        if not ss:
            continue
        cells = {(int(s["pose"][0] // FLOOR_CELL_MM), int(s["pose"][1] // FLOOR_CELL_MM)) for s in ss}
        odo_cells = {(int(s["odo"][0] // FLOOR_CELL_MM), int(s["odo"][1] // FLOOR_CELL_MM)) for s in ss}
        op = [s for s in ss if min(s["free"]) >= 61]
        pairs = np.array([s["pair"] for s in op]) if op else np.zeros((0, 2))
        d = np.abs(pairs[:, 0] - pairs[:, 1]) if len(op) else np.zeros(0)
        back = (pairs.sum(axis=1) < 0) if len(op) else np.zeros(0)
        top = collections.Counter(map(tuple, pairs.tolist())).most_common(2)
        if op:
            pred_top = np.mean([s["pred"][np.flatnonzero((cand == top[0][0]).all(axis=1))[0]] for s in op])
            pred_ahead = np.mean([s["pred"][ahead] for s in op])
            pain_spread = np.mean([s["pain"].max() - s["pain"].min() for s in op])
        else:
            pred_top = pred_ahead = pain_spread = float("nan")
        m = win.measures or {}
        rows.append({"w": w, "coll": win.measure, "cells": m.get("floor_cells"), "cells_seen": len(cells),
                     "cells_odo": len(odo_cells),
                     "mm": round(m.get("mm_travelled", 0)), "contact": round(m.get("contact_s", 0), 1),
                     "open": round(len(op) / len(ss), 2),
                     "straight": round(float((d == 0).mean()), 2) if len(op) else None,
                     "arc": round(float(((d > 0) & (d <= 10)).mean()), 2) if len(op) else None,
                     "tight": round(float((d > 10).mean()), 2) if len(op) else None,
                     "back": round(float(back.mean()), 2) if len(op) else None,
                     "top": [(list(t), n) for t, n in top], "pred_top": round(float(pred_top), 1),
                     "pred_ahead": round(float(pred_ahead), 1), "pain_spread": round(float(pain_spread), 1)})
    dump = [{"cycle": s["cycle"], "pose": [round(v, 1) for v in s["pose"]], "free": s["free"],
             "odo": [round(v, 2) for v in s["odo"]], "pair": s["pair"], "explored": s["explored"],
             **({"pred": np.round(s["pred"], 1).tolist(), "pain": np.round(s["pain"], 1).tolist(),
                 **({"roam": np.round(s["roam"], 1).tolist()} if s["roam"] is not None else {})}
                if i % 10 == 0 else {})}
            for i, s in enumerate(steps)]
    return seed, rows, dump


def summary(arena, seeds, cycles, sets, jobs):
    """One line of reproduce's figures (no controls) for the runs of ``seeds``."""
    from cgps.bench.compare import FROM_CYCLE, threshold, time_to_learn, _median_time
    from cgps.robot.experiments import RunSpec, run_specs
    from cgps.robot.measures import classify

    cfg = M.MemoryConfig()
    if sets:
        cfg = common.override(cfg, sets)
    specs = [RunSpec("avoid", s, cycles, arena, cfg.to_dict(), learner="memory") for s in seeds]
    res = run_specs(specs, jobs=jobs, show_progress=False)
    per = np.array([r["measures"] for r in res], dtype=float)
    classes = [classify("avoid", r["window_measures"], r["window_s"]) for r in res]
    times = [time_to_learn(p, r["window_s"], threshold("avoid", p)) for p, r in zip(per, res)]
    cells = [int(r["window_measures"][-1].get("floor_cells", 0)) for r in res]
    contact = [float(r["window_measures"][-1].get("contact_s", 0)) for r in res]
    mm = [float(r["window_measures"][-1].get("mm_travelled", 0)) for r in res]
    k = FROM_CYCLE // cfg.window_cycles
    t = _median_time(times)
    print(f"{arena} {' '.join(sets) or '(defaults)'}: from 200 {per[:, k:].mean():.2f}, "
          f"final {per[:, -1].mean():.2f}, learned/parked/not {classes.count('learned')}/"
          f"{classes.count('parked')}/{classes.count('not_learned')}, reached "
          f"{sum(x is not None for x in times)}, time {'never' if t is None else f'{t:.0f} s'}, "
          f"wall {np.median([r['wall_seconds'] for r in res]):.1f} s/run")
    print("  cells " + " ".join(map(str, cells)) + " | last " + " ".join(f"{v:g}" for v in per[:, -1])
          + " | " + " ".join(c[0] for c in classes))
    print(f"  last window: contact median {np.median(contact):.1f} s (max {max(contact):.1f}), "
          f"mm median {np.median(mm):.0f}, cells median {np.median(cells):.0f}; contact from 200 "
          f"{np.mean([[w.get('contact_s', 0) for w in r['window_measures'][k:]] for r in res]):.1f} s a window")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--arena", default="default")
    ap.add_argument("--seeds", default="1000-1003")
    ap.add_argument("--cycles", type=int, default=1000)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--set", action="append", default=[])
    ap.add_argument("--dump")
    ap.add_argument("--summary", action="store_true")
    a = ap.parse_args()
    from sweep import seeds_of

    seeds = seeds_of(a.seeds)
    if any(s < 1000 for s in seeds):
        raise SystemExit("tune on seeds >= 1000 only")
    sets = a.set
    if a.summary:
        return summary(a.arena, seeds, a.cycles, sets, a.jobs)
    with Pool(a.jobs) as p:
        res = p.map(one, [(a.arena, s, a.cycles, sets) for s in seeds])
    for seed, rows, dump in res:
        print(f"seed {seed}")
        for r in rows:
            print("  " + json.dumps(r))
        if a.dump:
            with open(f"{a.dump}.{seed}.jsonl", "w") as f:
                for d in dump:
                    f.write(json.dumps(d) + "\n")


if __name__ == "__main__":
    main()
