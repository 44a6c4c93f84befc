"""The adaptation protocol: changes of the world, the controls, and a recovery rule that cannot be met for free."""

import copy

import numpy as np
import pytest

from cgps import available_backends
from cgps.cli.main import main
from cgps.gp.population import GPConfig
from cgps.robot import adapt as A, report
from cgps.robot.controller import ControllerConfig, OnlineController, make_env

BACKEND = "auto" if "jit" in available_backends() else "python"
TINY = ControllerConfig(gp=GPConfig(backend=BACKEND, size=8), window_cycles=5)


# ---- changes -------------------------------------------------------------------

def test_change_specs_parse():
    assert A.parse_change("lift:grey") == A.Change("lift", arena="grey")
    assert A.parse_change("move").moves == A.ADAPT_MOVES
    assert A.parse_change("move:0:0:120,b2:-5:7.5").moves == ((0, 0.0, 120.0), ("b2", -5.0, 7.5))
    assert A.parse_change("fault:ir2=dead,ir3=noisy").faults == {"ir2": "dead", "ir3": "noisy"}
    for c in A.as_changes(None):
        assert A.Change.from_dict(c.to_dict()) == c
    assert [c.label for c in A.as_changes(A.DEFAULT_CHANGES)] == ["lift to black", "lift to grey",
                                                                 A.parse_change("move").label]


@pytest.mark.parametrize("spec, word", [
    ("fly:grey", "unknown change"), ("lift", "arena"), ("lift:", "arena"), ("move:0:1", "I:DX:DY"),
    ("move:0:x:1", "I:DX:DY"), ("move:0:nan:1", "finite"), ("fault:ir2", "SENSOR=KIND"),
    ("fault:ir9=dead", "ir9"), ("fault:ir2=melted", "kind"), ("fault:ir2=dead,ir2=stuck", "already"), ("", "change"),
])
def test_bad_change_specs_are_refused_by_name(spec, word):
    with pytest.raises(ValueError, match=word):
        A.parse_change(spec)


def test_changes_are_checked_against_the_arenas():
    with pytest.raises(ValueError):
        A.parse_change("lift:no_such_arena").check("default")
    with pytest.raises(ValueError, match="obstacle"):
        A.parse_change("move:7:0:10").check("default")  # the default arena has 2 obstacles
    with pytest.raises(ValueError, match="twice"):
        A.as_changes(["lift:grey", "lift:grey"])
    with pytest.raises(ValueError, match="at least one"):
        A.as_changes([])
    A.parse_change("move").check("default")


def _learned(seed=3, cycles=10):
    env = make_env("default")
    ctrl = OnlineController(env, "avoid", ControllerConfig.for_task("avoid", TINY), seed=seed)
    ctrl.run(cycles)
    return env, ctrl.state_dict()


def test_each_change_changes_the_world_under_the_robot():
    env, state = _learned()
    try:
        c = A._restore(env, state)
        A.parse_change("lift:grey").apply(c)
        assert env.unwrapped.arena.name == "grey"
        c = A._restore(env, state)
        assert env.unwrapped.arena.name == "default"
        before = env.unwrapped.arena.obstacles[0].center
        A.parse_change("move:0:0:30").apply(c)
        after = env.unwrapped.arena.obstacles[0].center
        assert abs(after[1] - before[1]) == pytest.approx(30.0) and after[0] == before[0]
        c = A._restore(env, state)
        A.parse_change("fault:ir2=dead").apply(c)
        c.run(2)
        assert int(c.obs[_ir(2)]) == 0
    finally:
        env.close()


def _ir(i):
    from cgps_sim import frame

    return frame.NAMES.index(f"ir{i}")


def test_the_frozen_robot_never_breeds():
    env, state = _learned()
    try:
        c = A._restore(env, state, learn=False)
        before = [[ind.program.words.tobytes() for ind in p.individuals] for p in A._pops(c)]
        A.parse_change("lift:grey").apply(c)
        c.run(30)
        assert [[ind.program.words.tobytes() for ind in p.individuals] for p in A._pops(c)] == before
        live = A._restore(env, state)
        A.parse_change("lift:grey").apply(live)
        live.run(30)
        assert sum(p.tournaments for p in A._pops(live)) > sum(p.tournaments for p in A._pops(c))
    finally:
        env.close()


def _run_words(cfg, cycles=30, seed=3):
    env = make_env("default")
    try:
        c = OnlineController(env, "avoid", cfg, seed=seed)
        c.run(cycles)
        return c, [[ind.program.words.tobytes() for ind in p.individuals] for p in A._pops(c)]
    finally:
        env.close()


def test_the_pain_gate_learns_only_while_the_robot_bumps():
    import dataclasses

    plain, w_plain = _run_words(TINY)
    # gate 0 is the plain learner, step for step
    assert TINY.pain_gate == 0.0
    for bad in (-1.0, float("inf"), True):
        with pytest.raises(ValueError, match="pain_gate"):
            dataclasses.replace(TINY, pain_gate=bad)
    # a gate no robot reaches: the tournaments are run and scored, nobody is born
    high, w_high = _run_words(dataclasses.replace(TINY, pain_gate=1e9))
    assert all(ind.born == 0 for p in A._pops(high) for ind in p.individuals)
    assert sum(p.tournaments for p in A._pops(high)) == 0 and high.evaluations == plain.evaluations
    assert w_high != w_plain  # (the plain learner did breed)
    assert plain._bumps == []  # nothing kept without the gate
    # the bumps it counts are the last window's, and they survive a checkpoint
    assert len(high._bumps) == TINY.window_cycles * 4 and sum(high._bumps) >= 0
    env = make_env("default")
    try:
        back = OnlineController.from_state_dict(env, high.state_dict())
        assert back._bumps == high._bumps
    finally:
        env.close()


def test_the_pain_gate_holds_from_its_cycle_on():
    import dataclasses

    for bad in (-1, 2.5, True):
        with pytest.raises(ValueError, match="pain_gate_from"):
            dataclasses.replace(TINY, pain_gate_from=bad)
    plain, w_plain = _run_words(TINY, cycles=20)
    # before its cycle the gated robot learns as the plain one, program for program
    late, w_late = _run_words(dataclasses.replace(TINY, pain_gate=1e9, pain_gate_from=20), cycles=20)
    assert w_late == w_plain and [p.tournaments for p in A._pops(late)] == [p.tournaments for p in A._pops(plain)]
    # from it on nothing is born (a gate no robot reaches), where the plain robot goes on breeding
    env = make_env("default")
    try:
        g = OnlineController.from_state_dict(env, late.state_dict())
        n, t = [p.next_id for p in A._pops(g)], [p.tournaments for p in A._pops(g)]
        g.run(10)
        assert [p.next_id for p in A._pops(g)] == n and [p.tournaments for p in A._pops(g)] == t
        assert g.evaluations == late.evaluations + 40
        p = OnlineController.from_state_dict(env, plain.state_dict())
        n = [q.next_id for q in A._pops(p)]
        p.run(10)
        assert [q.next_id for q in A._pops(p)] != n
    finally:
        env.close()


def test_the_tally_counts_across_the_controllers_own_windows():
    env, state = _learned(cycles=12)  # 12 cycles: the change falls inside a 5-cycle window
    try:
        c = A._restore(env, state)
        A.parse_change("lift:grey").apply(c)
        ms: list = []
        pc = A._per_cycle(c, 20, window=5, measures=ms)
        assert len(pc) == 20 and len(ms) == 4
        assert A._windows(pc, 5) == [m["collisions"] for m in ms]
        # nothing lost where the controller closed its windows (cycles 15 and 20 after 12)
        again = A._restore(env, state)
        A.parse_change("lift:grey").apply(again)
        start = sum(w.measures["collisions"] for w in again.windows) + again.counter.state_dict()["acc"]["collisions"]
        again.run(20)
        end = sum(w.measures["collisions"] for w in again.windows) + again.counter.state_dict()["acc"]["collisions"]
        assert sum(pc) == pytest.approx(end - start)
    finally:
        env.close()


# ---- the recovery rule -----------------------------------------------------------

def test_recovery_needs_a_disruption():
    window, bound = 100, 10.0
    calm = [0.0] * 300
    # nothing went wrong for the frozen twin: nothing to recover from, however good the robot is
    assert A.recovery(calm, calm, window, bound) == {"disrupted": False, "cycles": None}
    bad = [0.5] * 300  # 50 per window
    # the twin is disrupted; the robot holds the bound from cycle 0: recovered at once
    assert A.recovery(calm, bad, window, bound) == {"disrupted": True, "cycles": 0}
    # one collision a cycle for 120 cycles, then calm: the window from 110 holds 10
    late = [1.0] * 120 + [0.0] * 180
    assert A.recovery(late, bad, window, bound)["cycles"] == 110
    # never good within the run
    assert A.recovery(bad, bad, window, bound) == {"disrupted": True, "cycles": None}


def test_the_first_window_over_the_disrupted_runs():
    arms = {"learning": {"per_run": [[3, 0], [20, 0], [8, 0], [50, 0]]},
            "frozen": {"per_run": [[2, 9], [30, 9], [40, 9], [50, 9]]},
            "fresh": {"per_run": [[40, 1], [41, 1], [42, 1], [43, 1]]}}
    assert A._first_window(arms, []) is None
    d = A._first_window(arms, [1, 2, 3])  # run 0 not disrupted: left out
    assert d == {"runs": 3, "learning": 20.0, "frozen": 40.0, "fresh": 42.0,
                 "fewer_than_frozen": 2, "more_than_frozen": 0}
    assert A._whole_run(arms) == {"learning": 20.25, "frozen": 39.5, "fresh": 42.5,
                                  "fewer_than_frozen": 4, "more_than_frozen": 0}


def test_fewer_and_more_than_the_other_robot_per_run_and_per_window():
    lrn = np.array([[1, 5], [4, 4], [9, 0]], dtype=float)
    oth = np.array([[2, 5], [3, 4], [9, 1]], dtype=float)
    fewer, more = A._fewer_more(lrn, oth)  # ties count in neither
    assert fewer.tolist() == [1, 1] and more.tolist() == [1, 0]
    f, m = A._fewer_more(lrn[:, 0], oth[:, 0])
    assert (int(f), int(m)) == (1, 1)


def test_the_class_rule_sees_a_robot_that_stops_touching_nothing():
    L, P, N = "learned", "parked", "not_learned"
    arms = {"learning": {"classes": [[L, L], [P, L], [N, N], [P, P]]},
            "frozen": {"classes": [[L, L], [P, P], [N, L], [L, P]]},
            "fresh": {"classes": [[N, N], [N, N], [N, L], [N, N]]}}
    c = A._class_recovery(arms, [0, 1, 2], 100)  # run 3 had not learned before the change: left out
    assert c["learned_runs"] == 3 and c["disrupted_runs"] == 2  # runs 1 (parked) and 2
    assert c["learning"] == {"recovered_runs": 1, "cycles": [100, None], "median_cycles": 100.0}
    assert c["frozen"]["cycles"] == [None, 100] and c["fresh"]["recovered_runs"] == 1
    assert A._class_recovery({"learning": {}, "frozen": {}, "fresh": {}}, [0], 100) is None


def test_reproduce_adapt_compares_the_robots_and_checks_its_rule(tmp_path):
    r, raw = A.reproduce_adapt(runs=2, cycles=10, seed=1, jobs=1, config=TINY, after_cycles=10,
                               changes=["lift:grey", "fault:ir2=dead"])
    assert r["task"] == "adapt" and [e["event"] for e in r["events"]] == ["lift to grey", "sensor fault ir2 dead"]
    for ev in r["events"]:
        assert set(ev["arms"]) == set(A.ARMS)
        for arm in A.ARMS:
            assert len(ev["arms"][arm]["per_run"]) == 2 and len(ev["arms"][arm]["median"]) == 2
        assert len(ev["beats_frozen_and_fresh"]) == 2
        pf = ev["paired_learning_vs"]["frozen"]
        assert all(a + b <= 2 for a, b in zip(pf["fewer"], pf["more"]))
        g = ev["gp"]
        assert g["populations"] == ["go_ahead", "avoid_obstacle", "select_action"]
        for name in g["populations"]:
            assert 1 <= g["diversity_at_change_median"][name]["behaviours"] <= 8
    # the references are shared by the changes: the same numbers in every panel
    assert r["events"][0]["arms"]["unchanged"] == r["events"][1]["arms"]["unchanged"]
    assert r["config"]["changes"] == [A.parse_change("lift:grey").to_dict(), A.parse_change("fault:ir2=dead").to_dict()]
    # the same seed gives the same figures
    again, _ = A.reproduce_adapt(runs=1, cycles=10, seed=1, jobs=1, config=TINY, after_cycles=10,
                                 changes=["lift:grey", "fault:ir2=dead"])
    assert again["events"][0]["arms"]["learning"]["per_run"][0] == r["events"][0]["arms"]["learning"]["per_run"][0]
    for row, ev in zip(A.summary_rows(r), r["events"]):  # the summary is the first window of the tables
        assert row["event"] == ev["event"]
        assert [row[a] for a in A.ARMS] == [ev["arms"][a]["median"][0] for a in A.ARMS]
        assert row["learned_first"] == {a: sum(run[0] == "learned" for run in ev["arms"][a]["classes"])
                                        for a in A.ARMS}
        assert row["disrupted_runs"] == len(ev["disrupted_seeds"]) <= row["learned_runs"] == r["learned_runs"]
        assert row["class_recovery"]["learned_runs"] == r["learned_runs"]
    md = report.markdown_table(r)
    assert "| lift to grey |" in md and "Summary" in md
    for word in ("frozen", "fresh", "no change", "disrupted", "nothing changed", "tournaments"):
        assert word in md
    paths = report.write_report(tmp_path, r, raw)
    assert paths["adapt"].stat().st_size > 1000


def test_reproduce_adapt_refuses_bad_settings():
    with pytest.raises(ValueError, match="after_cycles"):
        A.reproduce_adapt(runs=1, cycles=0, config=TINY, after_cycles=2, jobs=1)
    with pytest.raises(ValueError, match="obstacle"):
        A.reproduce_adapt(runs=1, cycles=0, config=TINY, changes=["move:9:0:1"], jobs=1)


# ---- the command line --------------------------------------------------------

def _cli(capsys, *argv):
    rc = main([str(a) for a in argv])
    return rc, capsys.readouterr()


@pytest.mark.parametrize("argv, word", [
    (["adapt", "--lift", "no_such_arena"], "no_such_arena"),
    (["adapt", "--move", "0:x:1"], "I:DX:DY"),
    (["adapt", "--move", "9:0:1"], "obstacle"),
    (["adapt", "--fault", "ir3=stuck@5"], "at the change"),
    (["adapt", "--after-cycles", "0"], "--after-cycles"),
    (["avoid", "--lift", "grey"], "adapt"),
    (["dark", "--after-cycles", "50"], "adapt"),
])
def test_cli_refuses_bad_adapt_options_in_one_line(argv, word, capsys, tmp_path):
    rc, (out, err) = _cli(capsys, "reproduce", *argv, "--runs", "1", "--cycles", "0", "--jobs", "1", "-q",
                          "--out", tmp_path)
    assert rc == 2, err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1 and "Traceback" not in err and word in lines[0], err


def test_cli_runs_the_changes_it_is_given(capsys, tmp_path):
    rc, (out, err) = _cli(capsys, "reproduce", "adapt", "--lift", "empty", "--fault", "ir0=dead",
                          "--runs", "1", "--cycles", "5", "--after-cycles", "5", "--jobs", "1", "-q",
                          "--set", "window_cycles=5", "--set", "gp.size=8", "--out", tmp_path)
    assert rc == 0, err
    assert "#### lift to empty" in out and "#### sensor fault ir0 dead" in out and "move obstacles" not in out
    # its results.json gives the same protocol back
    rc, (out2, err) = _cli(capsys, "reproduce", "--config", tmp_path / "results.json", "-q", "--jobs", "1",
                           "--out", tmp_path / "again")
    assert rc == 0, err
    assert (tmp_path / "again" / "results.md").read_text().split("Wall time")[0] == \
        (tmp_path / "results.md").read_text().split("Wall time")[0]
