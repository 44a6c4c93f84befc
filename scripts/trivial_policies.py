"""Trivial behaviours against the class rule: scripted constant wheel speeds, no learning.

    python scripts/trivial_policies.py default open_round grey --windows 2

Each policy (standing, straight, spinning, circles of several radii) drives the
robot for ``--windows`` windows of 100 cycles; the last window's honest measures
and the class each task's rule gives it are printed.  A policy this simple that
the rule calls ``learned`` is a defect of the rule (cgps/robot/measures.py,
ClassRule), which is how ``floor_cells`` came to be part of it.
"""
from __future__ import annotations

import argparse
import sys

import numpy as np

from cgps.robot.controller import TOURNAMENT_SIZE, make_env
from cgps.robot.measures import MeasureCounter, classify

WINDOW = 100 * TOURNAMENT_SIZE  # evaluations per window
POLICIES = {"stand": (0, 0), "straight 20": (20, 20), "straight 5": (5, 5), "spin": (-6, 6),
            "circle (10, 5)": (10, 5), "circle (20, 12)": (20, 12), "circle (6, 4)": (6, 4),
            "circle (20, 16)": (20, 16)}


def run(arena: str, seed: int, wheels, windows: int) -> list[dict]:
    env = make_env(arena)
    obs, info = env.reset(seed=seed)
    counter = MeasureCounter()
    counter.rebase(info)
    out = []
    for i in range(windows * WINDOW):
        after, _, _, _, info = env.step(np.array(wheels, dtype=np.float32))
        counter.update(info, obs, after, 0.3, float(env.unwrapped.wall_band_mm))
        obs = after
        if (i + 1) % WINDOW == 0:
            out.append(counter.take())
    env.close()
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("arenas", nargs="+")
    ap.add_argument("--seed", type=int, default=1000)
    ap.add_argument("--windows", type=int, default=2)
    a = ap.parse_args(argv)
    print("| arena | policy | collisions | contact s | mm | cells | dark s | exits | along | avoid | dark | wall |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for arena in a.arenas:
        for name, wheels in POLICIES.items():
            ws = run(arena, a.seed, wheels, a.windows)
            m = ws[-1]
            cls = [classify(t, ws, 120.0) for t in ("avoid", "dark", "wall")]
            print(f"| {arena} | {name} | {m['collisions']:.0f} | {m['contact_s']:.1f} | {m['mm_travelled']:.0f} "
                  f"| {m['floor_cells']:.0f} | {m['dark_s']:.1f} | {m['band_exits']:.0f} | {m['mm_along_band']:.0f} | "
                  + " | ".join(cls) + " |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
