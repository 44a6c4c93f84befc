"""The reproduce protocol: results format, counting, executors (local processes, Dask)."""

import json

import numpy as np
import pytest

from cgps import available_backends

from cgps.robot import experiments as X, paper, report
from cgps.robot.controller import ControllerConfig
from cgps.gp.population import GPConfig

BACKEND = "auto" if "jit" in available_backends() else "python"
TINY = ControllerConfig(gp=GPConfig(backend=BACKEND, size=8), window_cycles=5)

KEYS = {"task", "metric", "runs", "counted_runs", "cycles", "average", "best", "worst",
        "per_run", "config"}


def fake_runs(measures):
    return [{"seed": i, "measures": m, "secondary": [1.0] * len(m),
             "primitive_share": [[0.5, 0.5]] * len(m), "primitives": ["a", "b"]}
            for i, m in enumerate(measures)]


def test_counted_drops_best_and_worst():
    assert X.counted([5, 1, 9, 3, 7, 4], lower_is_better=True) == [0, 3, 4, 5]
    assert X.counted([5, 1, 9, 3, 7, 4], lower_is_better=False) == [0, 3, 4, 5]
    assert X.counted([2, 1], True) == [0, 1]
    assert X.counted([3, 3, 3], True) == [1]


def test_summary_mirrors_the_paper_tables():
    per = [[30, 10, 5], [20, 8, 2], [40, 30, 20], [25, 6, 1], [10, 2, 0], [28, 9, 4]]
    cfg = {"controller": ControllerConfig().to_dict()}
    r = X.summarize("avoid", fake_runs(per), 200, cfg)
    assert KEYS <= set(r)
    assert r["runs"] == 6 and r["counted_runs"] == 4
    assert r["cycles"] == [0, 100, 200]
    assert r["per_run"] == per
    kept = [per[i] for i in (0, 1, 3, 5)]   # run 4 is best, run 2 worst
    assert r["average"] == pytest.approx(np.mean(kept, axis=0).tolist())
    assert r["best"] == np.min(kept, axis=0).tolist()
    assert r["worst"] == np.max(kept, axis=0).tolist()
    # higher is better for the dark task: best is the max
    d = X.summarize("dark", fake_runs(per), 200, cfg)
    assert d["best"][0] >= d["average"][0] >= d["worst"][0]
    json.dumps(r)


def test_markdown_table_puts_the_paper_beside_ours():
    per = [[30.0] * 11] * 6
    r = X.summarize("avoid", fake_runs(per), 1000, {"controller": ControllerConfig().to_dict()})
    md = report.markdown_table(r)
    rows = [l for l in md.splitlines() if l.startswith("| 800 ")]
    assert rows and "| 6 |" in rows[0]  # the paper's 6.00 collisions at cycle 800
    assert "Paper average" in md


def test_reproduce_in_process_and_report(tmp_path):
    out = X.reproduce("avoid", runs=3, cycles=5, seed=7, arena="empty", jobs=1, config=TINY,
                      show_progress=False)
    results, raw = out["avoid"]
    assert KEYS <= set(results)
    assert results["runs"] == 3 and results["counted_runs"] == 1
    assert results["cycles"] == [0, 5]
    assert results["config"]["seeds"] == [7, 8, 9]
    assert len(raw[0]["trace"]) == 4 * 10
    paths = report.write_report(tmp_path, results, raw, walls=report.arena_drawing("empty"))
    assert json.loads(paths["json"].read_text())["task"] == "avoid"
    for k in ("curve", "trajectory"):
        assert paths[k].stat().st_size > 1000
    # the same seeds give the same figures, run in worker processes
    again = X.reproduce("avoid", runs=3, cycles=5, seed=7, arena="empty", jobs=2, config=TINY,
                        show_progress=False)
    assert again["avoid"][0]["per_run"] == results["per_run"]


def test_results_carry_honest_measures_classes_and_controls():
    out = X.reproduce("dark", runs=3, cycles=5, seed=7, arena="default", jobs=1, config=TINY,
                      show_progress=False, trace=False)
    r, raw = out["dark"]
    assert set(r["measures"]) >= {"dark_s", "mm_travelled", "collisions", "contact_s"}
    assert len(r["measures"]["dark_s"]["per_run"]) == 3
    assert r["per_run"] == r["measures"]["dark_s"]["per_run"]  # the metric is the honest measure
    assert all(c in ("learned", "parked", "not_learned") for c in r["classes"])
    assert r["controls"]["seeds"] == [7, 8, 9] and len(r["controls"]["per_run"]) == 3
    assert 0 < r["controls"]["chance_s"] < 60   # the default arena's dark places: under half the floor
    assert len(r["stats"]["median"]) == len(r["cycles"])
    assert None not in r["config"]["controller"].values()
    assert r["config"]["controller"]["primitives"] == ["find_dark", "avoid_obstacle"]
    md = report.markdown_table(r)
    assert "learning off" in md and "Chance level" in md and "Rule:" in md


def test_wall_results_name_the_measures_as_the_contract_does():
    # docs/design.md, "Results of an experiment": wall: exits, mm_in_band, contact_s, collisions
    out = X.reproduce("wall", runs=3, cycles=5, seed=7, arena="default", jobs=1, config=TINY,
                      show_progress=False, trace=False)
    r, _ = out["wall"]
    assert set(r["measures"]) >= {"exits", "mm_in_band", "contact_s", "collisions"}
    assert "band_exits" not in r["measures"]
    assert r["per_run"] == r["measures"]["exits"]["per_run"]  # the metric is the honest measure
    assert set(r["controls"]["measures"]) >= {"exits", "mm_in_band"}
    assert "exits (median)" in report.markdown_table(r)


def test_median_ci_brackets_the_median():
    m, lo, hi = X.median_ci([1, 2, 3, 4, 100])
    assert m == 3 and lo <= 3 <= hi and hi <= 100


def test_reproduce_rejects_bad_input():
    with pytest.raises(ValueError, match="unknown task"):
        X.reproduce("fly", runs=1, cycles=1)
    with pytest.raises(ValueError):
        X.reproduce("avoid", runs=0, cycles=1)


def test_dask_executor_on_a_local_cluster():
    distributed = pytest.importorskip("dask.distributed")
    with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=False,
                                  dashboard_address=None) as cluster:
        out = X.reproduce("wall", runs=2, cycles=0, seed=3, arena="empty", executor="dask",
                          scheduler=cluster.scheduler_address, config=TINY, show_progress=False)
    local = X.reproduce("wall", runs=2, cycles=0, seed=3, arena="empty", jobs=1, config=TINY,
                        show_progress=False)
    assert out["wall"][0]["per_run"] == local["wall"][0]["per_run"]


def test_class_rule_names_parked_robots():
    from cgps.robot.measures import classify

    def w(**kw):
        base = dict(collisions=0.0, contact_s=0.0, mm_travelled=6000.0, dark_s=0.0, band_exits=10.0,
                    mm_in_band=3000.0, mm_along_band=2500.0)
        base.update(kw)
        return base

    assert classify("avoid", [w(collisions=30), w(collisions=3)], 120.0) == "learned"
    assert classify("avoid", [w(), w(collisions=0, mm_travelled=50)], 120.0) == "parked"       # standing
    assert classify("avoid", [w(), w(collisions=9, contact_s=100, mm_travelled=0)], 120.0) == "parked"
    assert classify("avoid", [w(), w(collisions=120, contact_s=120, mm_travelled=0)], 120.0) == "not_learned"
    # hiding in the dark is standing still there, but not pressed against a wall
    assert classify("dark", [w(), w(dark_s=110, mm_travelled=30)], 120.0) == "learned"
    assert classify("dark", [w(), w(dark_s=110, contact_s=110, mm_travelled=0)], 120.0) == "parked"
    assert classify("wall", [w(band_exits=20), w(band_exits=4)], 120.0) == "learned"
    assert classify("wall", [w(band_exits=20), w(band_exits=4, mm_in_band=0)], 120.0) == "not_learned"
    # shuttling to and fro in front of one wall: metres in the band, no progress along it
    assert classify("wall", [w(band_exits=20), w(band_exits=0, mm_in_band=6000, mm_along_band=600)],
                    120.0) == "not_learned"
    # circling on one spot: metres travelled over a few floor cells is not moving; staying in the
    # dark is (the dark task); an env without poses (0 cells) is not judged by them
    assert classify("avoid", [w(), w(floor_cells=40)], 120.0) == "learned"
    assert classify("avoid", [w(), w(floor_cells=6)], 120.0) == "parked"
    assert classify("wall", [w(band_exits=20), w(band_exits=4, floor_cells=6)], 120.0) == "parked"
    assert classify("dark", [w(), w(dark_s=110, floor_cells=1)], 120.0) == "learned"
    assert classify("avoid", [w(), w(floor_cells=0)], 120.0) == "learned"


@pytest.mark.parametrize("wheels", [(10, 5), (20, 12)])
def test_a_scripted_circle_is_not_learned_avoidance(wheels):
    """Driving one constant circle avoids every wall of the default arena; the rule must not call it
    learned (it covers a few floor cells), while a wanderer's path covers dozens."""
    import numpy as np
    from cgps.robot.controller import TOURNAMENT_SIZE, make_env
    from cgps.robot.measures import MeasureCounter, classify

    env = make_env("default")
    obs, info = env.reset(seed=1000)
    c = MeasureCounter()
    c.rebase(info)
    windows = []
    for i in range(2 * 100 * TOURNAMENT_SIZE):
        after, _, _, _, info = env.step(np.array(wheels, dtype=np.float32))
        c.update(info, obs, after, 0.3, float(env.unwrapped.wall_band_mm))
        obs = after
        if (i + 1) % (100 * TOURNAMENT_SIZE) == 0:
            windows.append(c.take())
    env.close()
    last = windows[-1]
    assert last["collisions"] <= 10 and last["mm_travelled"] > 5000  # it does avoid, and travels
    assert 1 <= last["floor_cells"] < 16
    assert classify("avoid", windows, 120.0) == "parked"


def test_floor_cells_count_distinct_cells_and_resume():
    import numpy as np
    from cgps.robot.measures import FLOOR_CELL_MM, MeasureCounter

    frame = np.zeros(20, dtype=np.int32)
    c = MeasureCounter()
    c.rebase({"pose": (50.0, 50.0)})
    path = [(50.0 + 0.5 * FLOOR_CELL_MM * i, 50.0) for i in range(1, 9)]  # 4.5 cells further east
    back = list(reversed(path))
    for p in path[:4]:
        c.update({"pose": p}, frame, frame, 0.3, 40.0)
    twin = MeasureCounter()
    twin.load_state_dict(c.state_dict())
    for m in (c, twin):
        for p in path[4:] + back:
            m.update({"pose": p}, frame, frame, 0.3, 40.0)
    a, b = c.take(), twin.take()
    assert a["floor_cells"] == b["floor_cells"] == 5  # cells 0..4, the way back adds none
    assert c.take()["floor_cells"] == 1  # a new window starts in the cell the robot is in


def test_mm_along_band_counts_progress_not_path():
    """A robot that follows a wall collects its progress; one that shuttles in front of it, none."""
    import numpy as np
    from cgps.robot.measures import ALONG_SPAN_EVALS, MeasureCounter

    frame = np.zeros(20, dtype=np.int32)

    def run(poses, dist):
        c = MeasureCounter()
        c.rebase({"pose": poses[0]})
        for p in poses[1:]:
            c.update({"pose": p, "wall_distance": dist}, frame, frame, 0.3, 40.0)
        return c.take()["mm_along_band"]

    n = 2 * ALONG_SPAN_EVALS
    along = [(100.0 + 10.0 * i, 50.0) for i in range(n + 1)]
    shuttle = [(100.0, 50.0 + 15.0 * (i % 2)) for i in range(n + 1)]
    assert run(along, 20.0) == pytest.approx(10.0 * n)
    assert run(along, 60.0) == 0.0                       # outside the band
    assert run(shuttle, 20.0) <= 2 * 15.0
    # a span half in the band counts half
    half = MeasureCounter()
    half.rebase({"pose": along[0]})
    for i, p in enumerate(along[1:ALONG_SPAN_EVALS + 1]):
        half.update({"pose": p, "wall_distance": 20.0 if i % 2 else 60.0}, frame, frame, 0.3, 40.0)
    assert half.take()["mm_along_band"] == pytest.approx(0.5 * 10.0 * ALONG_SPAN_EVALS)
