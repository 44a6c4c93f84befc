"""scripts/diag_dark.py's floor geometry (``--mode cover``): the distance along the floor to the dark."""
import importlib.util
import math
import sys
from pathlib import Path

import numpy as np
import pytest

SCRIPTS = Path(__file__).resolve().parent.parent / "scripts"


@pytest.fixture(scope="module")
def diag():
    sys.path.insert(0, str(SCRIPTS))  # diag_dark imports its neighbour sweep.py
    try:
        spec = importlib.util.spec_from_file_location("diag_dark", SCRIPTS / "diag_dark.py")
        mod = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(mod)
        yield mod
    finally:
        sys.path.remove(str(SCRIPTS))


def _env(arena):
    from cgps_sim import KheperaEnv

    return KheperaEnv(arena=arena)


def test_distance_along_the_floor_is_zero_in_the_dark_and_at_least_the_straight_line(diag):
    env = _env("default")
    try:
        env.reset(seed=1000)
        dist, pts = diag._geo_map(env)
        arena = env.unwrapped.arena
        assert len(dist) > 100
        g = diag.GEO_GRID_MM
        inside = [c for c in dist if arena.in_dark((c[0] + 0.5) * g, (c[1] + 0.5) * g)]
        assert inside and all(dist[c] == 0.0 for c in inside)
        x0, y0 = env.unwrapped.pose[0], env.unwrapped.pose[1]
        geo = diag._geo_at(dist, x0, y0)
        line = min(a.signed_distance(np.array([[x0, y0]]))[0] for a in arena.dark_areas)
        assert geo >= line - 2 * g * math.sqrt(2)  # a path along the floor is never shorter
        assert geo < 2000.0
    finally:
        env.close()


def test_the_corridors_serpentine_is_longer_than_the_straight_line(diag):
    env = _env("corridors")
    try:
        env.reset(seed=1000)
        dist, pts = diag._geo_map(env)
        x0, y0 = env.unwrapped.pose[0], env.unwrapped.pose[1]
        geo = diag._geo_at(dist, x0, y0)
        line = min(a.signed_distance(np.array([[x0, y0]]))[0] for a in env.unwrapped.arena.dark_areas)
        assert geo > 2.0 * line  # round the combs' ends, not through them
        prof = diag._amb_by_geo(env, dist, pts)
        far = [v[0] for k, v in prof.items() if float(k) >= 320.0]
        assert far and max(far) - min(far) < 5.0  # the room light is flat away from the dark
        assert prof["0.0"][0] > far[0] + 200.0    # and dark inside it
    finally:
        env.close()
