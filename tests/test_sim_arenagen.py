"""Generated arenas (cgps_sim.arenagen): the same spec gives the same arena, every one is valid, bad specs fail in one line."""
import json
import math
import os
import subprocess
import sys
from collections import deque

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

import cgps_sim
from cgps_sim import arenagen as G
from cgps_sim import khepera as K
from cgps_sim.arena import (Arena, ArenaError, clearances_2d, load_arena, point_clearance_2d, reachable_floor,
                            solid_at, solid_outline)

R = K.BODY_RADIUS_MM


def _reference_reachable(arena: Arena, radius: float, g: float, start=None) -> set:
    """Cell centres reachable from the start: a plain breadth-first flood fill, point by point."""
    W, H = arena.size
    nx, ny = int(W // g), int(H // g)

    def free(c):
        x, y = (c[0] + 0.5) * g, (c[1] + 0.5) * g
        return point_clearance_2d(arena, (x, y)) >= radius and min(x, W - x, y, H - y) >= radius

    sx, sy = arena.start_position if start is None else start
    s = (min(nx - 1, int(sx // g)), min(ny - 1, int(sy // g)))
    seen, todo = {s}, deque([s])
    while todo:
        c = todo.popleft()
        for d in ((1, 0), (-1, 0), (0, 1), (0, -1)):
            q = (c[0] + d[0], c[1] + d[1])
            if 0 <= q[0] < nx and 0 <= q[1] < ny and q not in seen and free(q):
                seen.add(q)
                todo.append(q)
    return {((c[0] + 0.5) * g, (c[1] + 0.5) * g) for c in seen}


@pytest.mark.parametrize("name", ["default", "corridors", "cluttered", "gen:3"])
def test_reachable_floor_is_the_breadth_first_flood_fill(name):
    a = load_arena(name)
    fast = reachable_floor(a, R, 10.0)
    ref = _reference_reachable(a, R, 10.0)
    assert {tuple(p) for p in fast.tolist()} == ref
    # and the vectorised dark test agrees with the per-point one the robot's loop uses
    assert a.in_dark_points(fast).tolist() == [a.in_dark(x, y) for x, y in fast]


def test_dark_chance_uses_the_same_flood_fill():
    from cgps.robot.controller import make_env
    from cgps.robot.measures import dark_share

    env = make_env("default")
    env.reset(seed=0)
    ref = _reference_reachable(env.unwrapped.arena, R, 10.0)
    want = sum(env.unwrapped.arena.in_dark(x, y) for x, y in ref) / len(ref)
    assert dark_share(env) == pytest.approx(want, abs=1e-12) and 0.1 < want < 0.3
    env.close()


def test_same_spec_same_arena_and_seeds_differ():
    a = G._generate(17, None, None)
    assert G._generate(17, None, None) == a
    assert load_arena("gen:17").data == a and load_arena("gen:17").name == "gen:17"
    assert G._generate(18, None, None) != a
    assert G._generate(17, "grey", None) != a
    assert load_arena("gen:grey:17").name == "gen:grey:17"


def test_same_arena_in_another_process_with_other_hash_seeds():
    env = dict(os.environ, PYTHONHASHSEED="12345")
    out = subprocess.run([sys.executable, "-m", "cgps_sim.arenagen", "corridors:5"], capture_output=True,
                         text=True, env=env, check=True).stdout
    assert json.loads(out) == G._generate(5, "corridors", None)


def test_families_differ_as_documented():
    grey = [load_arena(f"gen:grey:{s}") for s in range(3)]
    assert all(s.reflectivity <= 0.5 for a in grey for s in a.solids)
    opened = [load_arena(f"gen:open:{s}") for s in range(3)]
    assert all(sum(o.shape == "cylinder" for o in a.obstacles) >= 10 for a in opened)
    assert all(o.radius <= 20 for a in opened for o in a.obstacles if o.shape == "cylinder")
    corr = [load_arena(f"gen:corridors:{s}") for s in range(3)]
    assert all(sum(w.name.startswith("comb") for w in a.walls) >= 3 for a in corr)
    # the family of gen:SEED is drawn from the seed: several occur
    fams = {load_arena(f"gen:{s}").description.split("(")[1].split(" ")[0] for s in range(8)}
    assert len(fams) >= 3


def _outline_points(s, step=2.0) -> np.ndarray:
    """Points every `step` mm along a solid's outline."""
    poly = solid_outline(s, n_circle=max(12, int(2 * math.pi * s.radius / step)))
    pts = []
    for k in range(len(poly)):
        a, b = poly[k], poly[(k + 1) % len(poly)]
        n = max(1, int(np.hypot(*(b - a)) / step))
        pts.append(a + (b - a) * (np.arange(n) / n)[:, None])
    return np.concatenate(pts)


def _sampled_gap(a, b) -> float:
    """Distance between two solids from sampled outline points (independent of G.solid_gap)."""
    d = clearances_2d(Arena("b", (1.0, 1.0), (), (b,), (), (), (0.0, 0.0), 0.0), _outline_points(a))
    if solid_at(Arena("a", (1.0, 1.0), (), (a,), (), (), (0.0, 0.0), 0.0), b.center):
        return 0.0
    return float(d.min())


def _check_generated(a: Arena):
    W, H = a.size
    assert 600 <= W <= 1500 and 600 <= H <= 1500
    assert all(0.35 <= s.reflectivity <= 1.0 for s in a.solids)
    assert 1 <= len(a.dark_areas) <= 3
    # the env accepts the start (its own clearance check), in full light
    env = cgps_sim.KheperaEnv(arena=a, ticks_per_step=30)
    env.reset(seed=0)
    assert point_clearance_2d(a, a.start_position) >= R and a.darkness_at(*a.start_position) == 0.0
    # passages: two solids that are not joined walls leave two body diameters between them
    # (bounding circles farther apart than that are skipped)
    for i, s in enumerate(a.solids):
        for t in a.solids[i + 1:]:
            far = math.dist(s.center, t.center) - G._bound_radius(s) - G._bound_radius(t)
            if far >= 2 * K.BODY_DIAMETER_MM:
                continue
            gap = _sampled_gap(s, t)
            assert gap >= 2 * K.BODY_DIAMETER_MM - 1.0 or (gap == 0.0 and s.kind == t.kind == "wall"), \
                (a.name, s.name, t.name, gap)
    # every dark area holds floor the robot reaches from the start, 10-40 % of it in all
    cells = _reference_reachable(a, R, 20.0)
    dark = [p for p in cells if a.in_dark(*p)]
    for area in a.dark_areas:
        inside = [p for p in cells if area.contains(*p)]
        assert inside, (a.name, area.name)
    share = len(dark) / len(cells)
    assert 0.08 <= share <= 0.42, (a.name, share)
    # and the robot can be put down there
    x, y = dark[len(dark) // 2]
    _, info = env.reset(seed=0, options={"pose": (x, y, 0.0)})
    assert info["pose"][:2] == pytest.approx((x, y))
    env.close()


@settings(max_examples=12, deadline=None)
@given(seed=st.integers(0, G.MAX_SEED), family=st.sampled_from((None,) + G.FAMILY_NAMES))
def test_every_generated_arena_is_valid(seed, family):
    _check_generated(G.generate_arena(seed, family))


def test_arena_problems_finds_what_is_wrong():
    good = G.generate_arena_dict(3)

    def broken(mutate):
        d = json.loads(json.dumps(good))
        mutate(d)
        return G.arena_problems(cgps_sim.arena.arena_from_dict(d))

    assert "no dark area" in broken(lambda d: d.update(dark_areas=[]))
    x, y = good["start"]["position"]
    big = {"name": "all", "shape": "circle", "center": [x, y], "radius": 3000}
    assert any("not in full light" in p for p in broken(lambda d: d["dark_areas"].append(big)))
    assert any("cover" in p for p in broken(lambda d: d["dark_areas"].append(big)))
    post = {"name": "near", "shape": "cylinder", "center": [x + R + 60, y], "radius": 20}
    post2 = {"name": "nearer", "shape": "cylinder", "center": [x + R + 60 + 90, y], "radius": 20}
    assert any("passage of 50 mm" in p for p in broken(lambda d: d["obstacles"].extend([post, post2])))


@pytest.mark.parametrize("spec", ["gen:", "gen:abc", "gen:-1", "gen:1.5", "gen:bogus:1", "gen:grey:", "gen:grey:1:2",
                                  "gen: 1", "gen:GREY:1", f"gen:{2**63}"])
def test_bad_specs_fail_in_one_line(spec):
    with pytest.raises(ArenaError) as e:
        load_arena(spec)
    msg = str(e.value)
    assert "\n" not in msg and repr(spec) in msg
    assert any(k in msg for k in ("expected gen:SEED or gen:FAMILY:SEED", "no family", "0..2**63-1"))


def test_bad_seed_in_the_api():
    for bad in (-1, 1.5, True, "3", 2**63):
        with pytest.raises(ArenaError, match="seed"):
            G.generate_arena(bad)
    with pytest.raises(ArenaError, match="no family 'x'"):
        G.generate_arena(1, "x")


def test_cli_takes_gen_arenas_and_refuses_bad_ones(capsys):
    from cgps.cli import checks
    from cgps.cli.errors import UsageError

    checks.arena("gen:4")
    checks.arena("gen:open:4")
    for bad in ("gen:x", "gen:bogus:3"):
        with pytest.raises(UsageError, match="bad generated arena"):
            checks.arena(bad)
    with pytest.raises(UsageError, match=r"gen:SEED"):
        checks.arena("no_such_arena")


def test_module_writes_json_and_png(tmp_path, capsys):
    png = tmp_path / "a.png"
    assert G.main(["grey:2", "--png", str(png), "--width", "200"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d == load_arena("gen:grey:2").data
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # the JSON written is an ordinary arena file: it loads as the same arena
    f = tmp_path / "a.json"
    f.write_text(json.dumps(d))
    assert load_arena(str(f)).solids == load_arena("gen:grey:2").solids
    assert G.main(["nope"]) == 2
    assert "bad generated arena" in capsys.readouterr().err


def test_reserved_seeds_and_the_held_out_scripts_helpers():
    import importlib.util
    from pathlib import Path

    assert G.is_reserved("gen:9000") and G.is_reserved("gen:grey:9099")
    assert not G.is_reserved("gen:8999") and not G.is_reserved("gen:9100") and not G.is_reserved("default")
    assert not G.is_reserved("gen:x")
    path = Path(__file__).resolve().parent.parent / "scripts" / "held_out.py"
    spec = importlib.util.spec_from_file_location("held_out", path)
    H = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(H)
    assert H.arenas_of("gen:9000..9002,default, gen:grey:5..6") == [
        "gen:9000", "gen:9001", "gen:9002", "default", "gen:grey:5", "gen:grey:6"]
    with pytest.raises(ValueError, match="empty range"):
        H.arenas_of("gen:5..3")
    # the paper's protocol: the best and the worst run (by their mean) left out
    assert H._protocol_average([[1, 1], [5, 5], [9, 9], [3, 7]], lower_is_better=True) == [4.0, 6.0]


def test_cgps_arenas_lists_describes_writes_and_refuses(tmp_path, capsys):
    from cgps.cli import main

    assert main(["arenas"]) == 0
    out = capsys.readouterr().out
    assert "default" in out and "gen:SEED or gen:FAMILY:SEED" in out and all(f in out for f in G.FAMILY_NAMES)
    f, png = tmp_path / "a.json", tmp_path / "a.png"
    assert main(["arenas", "gen:open:3", "--json", str(f), "--png", str(png)]) == 0
    out = capsys.readouterr().out
    assert "dark share of the reachable floor" in out and f"written: {f}" in out
    assert load_arena(str(f)).solids == load_arena("gen:open:3").solids
    assert png.read_bytes()[:4] == b"\x89PNG"
    assert main(["arenas", "gen:open:3", "--json", "-"]) == 0
    assert json.loads(capsys.readouterr().out) == load_arena("gen:open:3").data
    assert main(["arenas", "gen:nope:3"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "no family 'nope'" in err
    assert main(["arenas", "--png", str(png)]) == 2


def test_sweep_refuses_the_reserved_generated_arenas(capsys):
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parent.parent / "scripts" / "sweep.py"
    spec = importlib.util.spec_from_file_location("sweep", path)
    S = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(S)
    with pytest.raises(SystemExit) as e:
        S.main(["avoid", "--seeds", "1000", "--arena", "gen:grey:9042", "--cycles", "0"])
    assert e.value.code == 2 and "kept for reporting" in capsys.readouterr().err
