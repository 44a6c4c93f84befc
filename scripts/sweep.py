"""Tune on seeds and arenas that are not reported: one line of honest figures per configuration.

    python scripts/sweep.py avoid --seeds 1000-1011 --arena default \
        --try "evals_per_contestant=1" --try "evals_per_contestant=3 gp.size=12"

Each ``--try`` is one configuration: space-separated ``field=value`` settings
of cgps.robot.controller.ControllerConfig (``gp.size``, ``select_gp.size``
reach the nested GP settings) or ``module.NAME=value`` for a constant of
cgps.robot.behaviours / cgps.robot.tasks (set in the worker before the run).
Per configuration it prints the metric over the last three windows (mean and
median over runs), how many runs end ``learned``/``parked``, the mm travelled
and the contact share of the last window.  The reported seeds (0-11) are
refused unless ``--allow-reported`` is given, and so are the generated arenas kept
for reporting (``gen:9000`` to ``gen:9099``, cgps_sim.arenagen.RESERVED_SEEDS).
"""

from __future__ import annotations

import argparse
import concurrent.futures as cf
import dataclasses
import json
import multiprocessing as mp
import sys

import numpy as np

from cgps.robot import behaviours, tasks
from cgps.robot.controller import ControllerConfig
from cgps.robot.experiments import RunSpec, run_one
from cgps.robot.measures import classify

#: The seeds the README and docs/results.md report: never tuned on.
REPORTED_SEEDS = range(0, 12)
MODULES = {"behaviours": behaviours, "tasks": tasks}


def parse_try(text: str) -> tuple[dict, dict]:
    """(ControllerConfig overrides, module constants) from 'a=1 b.c=2 behaviours.X=3'."""
    cfg, consts = {}, {}
    for item in text.split():
        key, _, val = item.partition("=")
        v = json.loads(val) if val[:1] in "[{\"" or val in ("true", "false") else _num(val)
        head = key.split(".")[0]
        (consts if head in MODULES else cfg)[key] = v
    return cfg, consts


def _num(v: str):
    try:
        return int(v)
    except ValueError:
        return float(v)


def build_config(over: dict) -> ControllerConfig:
    c = ControllerConfig()
    nested: dict[str, dict] = {}
    flat = {}
    for k, v in over.items():
        if "." in k:
            a, b = k.split(".", 1)
            nested.setdefault(a, {})[b] = v
        else:
            flat[k] = tuple(v) if isinstance(v, list) else v
    for a, d in nested.items():
        base = getattr(c, a) or c.gp
        flat[a] = dataclasses.replace(base, **d)
    return dataclasses.replace(c, **flat)


def _work(args):
    spec, consts = args
    for k, v in consts.items():
        mod, name = k.split(".", 1)
        if not hasattr(MODULES[mod], name):
            raise SystemExit(f"unknown constant {k}")
        setattr(MODULES[mod], name, v)
    return run_one(spec)


def seeds_of(text: str) -> list[int]:
    out = []
    for part in text.split(","):
        a, _, b = part.partition("-")
        out += list(range(int(a), int(b or a) + 1))
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("task", choices=tuple(tasks.TASKS))
    ap.add_argument("--seeds", default="1000-1007")
    ap.add_argument("--arena", default="default")
    ap.add_argument("--cycles", type=int, default=1000)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--try", dest="tries", action="append", default=[])
    ap.add_argument("--allow-reported", action="store_true")
    a = ap.parse_args(argv)
    seeds = seeds_of(a.seeds)
    if not a.allow_reported and set(seeds) & set(REPORTED_SEEDS):
        ap.error("seeds 0-11 are the reported ones: tune on others (or --allow-reported)")
    from cgps_sim.arenagen import RESERVED_SEEDS, is_reserved

    if not a.allow_reported and is_reserved(a.arena):
        ap.error(f"generated arenas of seeds {RESERVED_SEEDS.start}-{RESERVED_SEEDS.stop - 1} are kept for "
                 f"reporting (scripts/held_out.py): tune on others (or --allow-reported)")
    tries = a.tries or [""]
    jobs = []
    for t in tries:
        over, consts = parse_try(t)
        cfg = ControllerConfig.for_task(a.task, build_config(over)).to_dict()
        jobs += [(RunSpec(a.task, s, a.cycles, a.arena, cfg), consts) for s in seeds]
    ctx = mp.get_context("spawn")
    with cf.ProcessPoolExecutor(max_workers=a.jobs, mp_context=ctx) as pool:
        raw = list(pool.map(_work, jobs))
    n = len(seeds)
    print(f"{a.task} on {a.arena}, seeds {a.seeds}, {a.cycles} cycles; metric over the last 3 windows")
    for i, t in enumerate(tries):
        runs = raw[i * n:(i + 1) * n]
        last3 = [float(np.mean(r["measures"][-3:])) for r in runs]
        cls = [classify(a.task, r["window_measures"], r["window_s"]) for r in runs]
        mm = np.median([r["window_measures"][-1]["mm_travelled"] for r in runs])
        cs = np.median([r["window_measures"][-1]["contact_s"] / r["window_s"] for r in runs])
        first = np.median([r["measures"][0] for r in runs])
        print(f"{t or '(defaults)':60s} first {first:6.1f}  last3 mean {np.mean(last3):6.1f} "
              f"median {np.median(last3):6.1f}  learned {cls.count('learned'):2d} parked "
              f"{cls.count('parked'):2d}/{n}  mm {mm:6.0f}  contact {100 * cs:4.1f} %", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
