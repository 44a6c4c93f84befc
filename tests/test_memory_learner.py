"""The memory-based learner: its memory's replacement rule, the models' fitness, planning, exact resume."""

import json

import numpy as np
import pytest

from cgps.robot import experiments as X
from cgps.robot.controller import make_env
from cgps.robot.learners import make_learner, learner_from_state_dict
from cgps.robot.learners.memory import (Memory, MemoryConfig, MemoryLearner, model_errors)
from cgps.machine.program import Program

from fake_env import FakeKhepera
from helpers import BACKEND, memory_config

#: the memory learner's config for these tests (five tournaments per step)
config = memory_config


def test_memory_is_bounded_and_replaces_the_most_similar_painless_event():
    m = Memory(4, 2, pain_share=0.5)
    for i, x in enumerate(([0, 0], [10, 0], [0, 10], [10, 10])):
        assert m.add(np.array(x), i, painful=False) == i
    assert m.n == 4
    # full: a new painless event takes the place of the one nearest to it
    assert m.add(np.array([9, 1]), 7, painful=False) == 1
    assert m.y.tolist() == [0, 7, 2, 3] and m.n == 4


def test_painful_events_are_never_forgotten_for_painless_ones():
    m = Memory(4, 1, pain_share=0.5)
    m.add(np.array([0]), -1000, painful=True)
    for v in (1, 2, 3):
        m.add(np.array([v]), 5, painful=False)
    for v in range(20):  # a flood of painless events right on top of the painful one
        m.add(np.array([0]), 5, painful=False)
    assert m.painful.sum() == 1 and -1000 in m.y.tolist()
    # pain below its share goes in over a painless event ...
    m.add(np.array([2]), -900, painful=True)
    assert sorted(m.y.tolist())[:2] == [-1000, -900]
    # ... and past its share replaces the most similar pain, keeping the memory mixed
    m.add(np.array([0]), -800, painful=True)
    assert m.painful.sum() == 2 and sorted(m.y.tolist())[:2] == [-900, -800]


def test_model_error_is_over_the_whole_memory():
    prog = Program.from_text("r0 = r0 + r1")
    fn = __import__("cgps").compile(prog, 2, 1, backend=BACKEND)
    Xc = np.array([[1, 2], [3, 4], [5, 6]], dtype=np.int32)
    y = np.array([3, 7, 10], dtype=np.int64)  # exact, exact, one off
    assert model_errors([fn], Xc, y, "sad").tolist() == [1 / 3]
    assert model_errors([fn], Xc, y, "sse").tolist() == [1 / 3]
    y2 = np.array([0, 7, 11], dtype=np.int64)
    assert model_errors([fn, fn], Xc, y2, "sse").tolist() == [(9 + 0 + 0) / 3] * 2


def test_planning_drives_the_pair_the_model_predicts_best():
    env = FakeKhepera(seed=1)
    L = MemoryLearner(env, "avoid", config(explore=0.0), seed=0)
    # a model whose prediction is the candidate's left speed minus its right one
    prog = Program.from_text("r0 = r5 - r6")
    ind = L.population.individuals[0]
    ind.program, ind.fn = prog, L.population.compile(prog)
    pred = L.predict(L.obs, ind)
    c = int(np.argmax(pred))
    assert L.candidates[c].tolist() == [20, -20]
    assert len(L.candidates) == 81


def test_learning_runs_tournaments_and_fills_the_memory():
    L = MemoryLearner(FakeKhepera(seed=2), "avoid", config(memory_size=30, window_cycles=10, program_term=True), seed=1)
    L.run(20)
    assert L.cycle == 20 and L.evaluations == 80 and len(L.windows) == 2
    # one event per control step (substeps per evaluation), each once its horizon has passed
    cfg = L.config
    assert L.memory.n == 30 and L.memory.added == 80 * cfg.substeps - (cfg.horizon - 1)
    assert L.population.tournaments == L.tournaments == 5 * 80
    errs = L.errors()
    X_, y = L.memory.cases()
    best = L.best_model()
    assert model_errors([best.fn], X_, y, regress=L.config.regress, loo=L.config.loo,
                        features=L.features)[0] == pytest.approx(errs.min(), rel=1e-4)
    for w in L.windows:
        assert abs(sum(w.primitive_share) - 1) < 1e-9


def test_learning_off_control_runs_no_tournament():
    L = MemoryLearner(FakeKhepera(seed=2), "avoid", config(learn=False, window_cycles=10), seed=1)
    L.run(10)
    assert L.population.tournaments == 0 and L.memory.n > 0


def test_checkpoint_resumes_exactly_memory_included():
    def fresh():
        return make_learner("memory", make_env("default"), "wall", config(window_cycles=10), seed=4)

    full = fresh()
    full.run(40)
    first = fresh()
    first.run(17)
    state = json.loads(json.dumps(first.state_dict()))  # the checkpoint is JSON
    assert state["memory"]["n"] == first.memory.n > 0
    first.env.close()
    resumed = learner_from_state_dict(make_env("default"), state)
    assert isinstance(resumed, MemoryLearner)
    resumed.run(23)
    assert resumed.cycle == full.cycle == 40
    assert resumed.measures() == full.measures()
    assert resumed.obs.tolist() == full.obs.tolist()
    assert resumed.env.unwrapped.pose == full.env.unwrapped.pose
    assert resumed.memory.state_dict() == full.memory.state_dict()
    assert [i.program for i in resumed.population] == [i.program for i in full.population]
    full.env.close()
    resumed.env.close()


def test_same_seed_same_run():
    def run(seed):
        L = MemoryLearner(FakeKhepera(seed=0), "avoid", config(), seed=seed)
        L.run(15)
        return L.memory.state_dict(), L.obs.tolist()

    assert run(3) == run(3)
    assert run(3) != run(4)


def test_utility_can_be_one_primitive_fitness():
    L = MemoryLearner(FakeKhepera(seed=0), "avoid", config(utility="avoid_obstacle"), seed=0)
    L.run(3)
    assert L.memory.n == 12 * L.config.substeps - (L.config.horizon - 1)
    with pytest.raises(ValueError, match="utility"):
        MemoryConfig(utility="fly")


def test_bad_config():
    with pytest.raises(ValueError, match="memory_size"):
        MemoryConfig(memory_size=1)
    with pytest.raises(ValueError, match="error"):
        MemoryConfig(error="l7")
    with pytest.raises(ValueError, match="unknown setting nope; valid: memory_size, gp.size"):
        MemoryConfig.from_dict({"nope": 1})
    assert MemoryConfig.from_dict(MemoryConfig().to_dict()) == MemoryConfig()


def test_reproduce_with_the_memory_learner_writes_the_same_results():
    done = X.reproduce("avoid", runs=3, cycles=10, jobs=1, config=config(window_cycles=5),
                       show_progress=False, trace=False, learner="memory")
    results, raw = done["avoid"]
    assert results["runs"] == 3 and results["cycles"] == [0, 5, 10]
    assert results["config"]["learner"] == "memory"
    assert len(results["per_run"]) == 3 and all(len(r) == 3 for r in results["per_run"])
    assert results["primitive_share"]["primitives"] == ["planned", "explored"]
    assert set(results["measures"]) >= {"collisions", "contact_s", "mm_travelled"}
    assert len(results["classes"]) == 3
    assert set(results["classes"]) <= {"learned", "parked", "not_learned"}
    assert len(results["controls"]["per_run"]) == 3  # the same seeds with learning off


def test_cli_run_memory_learner_checkpoints_and_resumes(tmp_path, capsys):
    from cgps.cli.main import main

    ck = str(tmp_path / "run.ckpt")
    args = ["run", "avoid", "--learner", "memory", "--checkpoint", ck,
            "--set", "tournaments_per_step=3", "--set", "window_cycles=5"]
    assert main(args + ["--cycles", "6"]) == 0
    assert "memory learner" in capsys.readouterr().out
    assert main(["run", "avoid", "--learner", "memory", "--checkpoint", ck, "--cycles", "10"]) == 0
    out = capsys.readouterr().out
    assert "resumed" in out and "10 cycles" in out and "worst step" in out
    assert main(args[:3] + ["--set", "no_such_field=1"]) == 2


def test_time_to_learn_is_the_start_of_three_good_windows_running():
    from cgps.bench.compare import threshold, time_to_learn

    assert time_to_learn([30, 2, 1, 9, 3, 0, 1, 5], 120.0, 3) == 4 * 120.0
    assert time_to_learn([30, 2, 1, 9, 3, 0], 120.0, 3) is None
    assert time_to_learn([0, 0, 0], 120.0, 3) == 0.0
    assert threshold("avoid", [50]) == 3.0 and threshold("wall", [30]) == 10.0
    with pytest.raises(ValueError):
        threshold("dark", [1])


def test_ppo_peer_runs_on_the_task_env_and_reports_like_a_learner():
    pytest.importorskip("stable_baselines3")
    from gymnasium.utils.env_checker import check_env

    from cgps.bench import peer_ppo

    env = peer_ppo.task_env("avoid", window_cycles=2)
    check_env(env, skip_render_check=True)
    env.close()
    r = peer_ppo.run_ppo("avoid", seed=0, cycles=4, window_cycles=2)
    assert len(r["measures"]) == 3 and r["primitives"] == ["ppo"]
    assert set(r["window_measures"][0]) >= {"collisions", "mm_travelled"}
    res = X.summarize("avoid", [r, r, r], 4, {"controller": {"window_cycles": 2}})
    assert res["classes"] and res["cycles"] == [0, 2, 4]


def test_cli_compare_writes_one_table_and_plot(tmp_path, capsys):
    from cgps.cli.main import main

    out = tmp_path / "cmp"
    assert main(["compare", "avoid", "--learners", "online", "--runs", "1", "--cycles", "200",
                 "--jobs", "1", "--out", str(out)]) == 0
    md = (out / "compare.md").read_text()
    assert "| online | 1 |" in md and (out / "compare.png").exists()
    assert (out / "online" / "results.json").exists()
    assert main(["compare", "avoid", "--learners", "sarsa"]) == 2


def test_regression_is_least_squares_and_loo_is_leave_one_out():
    from cgps.robot.learners.memory import Regression
    rng = np.random.default_rng(0)
    Xr = rng.integers(-64, 64, (40, 3))
    p = rng.integers(-500, 500, (2, 40))
    p[1] = 7  # a constant output: the inputs' fit alone
    y = Xr @ np.array([3.0, -2.0, 0.5]) + 0.2 * p[0] + rng.normal(size=40)
    w, fitted = Regression(Xr, y).fit(p)
    for i in range(2):
        D = np.c_[np.ones(40), Xr, p[i]]
        wl, *_ = np.linalg.lstsq(D, y, rcond=None)
        assert np.allclose(fitted[i], D @ wl, atol=1e-2)
        assert np.allclose(D @ w[i], fitted[i])
    _, loo = Regression(Xr, y).fit(p[:1], loo=True)
    D = np.c_[np.ones(40), Xr, p[0]]
    for j in (0, 17, 39):
        keep = np.arange(40) != j
        wj, *_ = np.linalg.lstsq(D[keep], y[keep], rcond=None)
        assert loo[0, j] == pytest.approx(D[j] @ wj, abs=1e-2)


def test_substeps_plan_three_times_per_evaluation_and_keep_the_env_step():
    env = make_env("default")
    L = MemoryLearner(env, "avoid", config(), seed=0)
    calls = []
    orig = env.step

    def spy(a):
        calls.append(env.unwrapped.ticks_per_step)
        return orig(a)
    env.step = spy
    L.step()
    assert calls == [10, 10, 10] and env.unwrapped.ticks_per_step == 30
    assert L.eval_period == pytest.approx(0.3)
    env.close()


def test_interactions_rank_every_candidate_alike_where_nothing_is_near():
    from cgps.robot.learners.memory import VIEWS, interactions, motion_terms
    L = MemoryLearner(FakeKhepera(seed=0), "avoid", config(regress="interact"), seed=0)
    cases = L._cases.copy()
    cases[:, :4] = 63                       # free space all round
    cases[:, 4] = 0
    F = interactions(VIEWS["avoid"], cases)
    assert F.shape == (81, L.n_features) and L.n_features == 5 + 4 * 4
    assert np.ptp(F, axis=0).max() == 0     # no column tells the candidates apart
    cases[:, 2] = 0                         # something 3 cm ahead
    F = interactions(VIEWS["avoid"], cases)
    near = 63
    assert F[:, 5 + 2 * 4:5 + 3 * 4].tolist() == (near * motion_terms(cases[:, 5], cases[:, 6])).tolist()
    with_terms = interactions(VIEWS["avoid"], cases, action_terms=True)
    assert with_terms.shape[1] == F.shape[1] + 4


def test_interact_learner_fits_and_plans_with_its_columns():
    L = MemoryLearner(FakeKhepera(seed=2), "avoid", config(regress="interact", memory_size=30,
                                                          window_cycles=10, program_term=True), seed=1)
    L.run(10)
    X_, y = L.memory.cases()
    best = L.best_model()
    assert L.scales().shape == (16, L.n_features + 2)
    assert model_errors([best.fn], X_, y, regress="interact", loo=True,
                        features=L.features)[0] == pytest.approx(L.errors().min(), rel=1e-4)


def test_task_defaults_fill_what_the_config_leaves_open():
    from cgps.robot.learners.memory import TASK_DEFAULTS
    c = MemoryConfig()
    assert not c.resolved
    for task in ("avoid", "wall", "dark"):
        t = MemoryConfig.for_task(task, c)
        assert t.resolved and t.regress == TASK_DEFAULTS.get(task, TASK_DEFAULTS[None])["regress"]
    # what the user set stays
    a = MemoryConfig.for_task("avoid", MemoryConfig(tournaments_per_step=0, regress="interact"))
    assert a.resolved and a.tournaments_per_step == 0 and a.regress == "interact"


def test_no_tournament_means_none_even_against_a_deadline():
    import time
    L = MemoryLearner(FakeKhepera(seed=2), "avoid", config(tournaments_per_step=0), seed=1)
    L.run(3)
    assert L.learn(deadline=time.perf_counter() + 0.05) == 0 and L.population.tournaments == 0


def test_plan_pleasure_ahead_drives_forward_where_the_task_credit_backs():
    """Where the model predicts every pair the same pain, the task's credit ties full speed back
    and ahead (and the tie goes to the first pair, backing: the shuttling of issue 13); "ahead"
    credits backing at BACK_CREDIT and "forward" at minus its speed."""
    from cgps.robot.learners.memory import BACK_CREDIT
    prog = Program.from_text("r0 = r0 - r0")  # predicts 0 pain for every pair
    chosen, credit = {}, {}
    for pp in ("task", "ahead", "forward"):
        L = MemoryLearner(FakeKhepera(seed=1), "avoid",
                          config(explore=0.0, regress="none", pleasure_steps=2.0, plan_pleasure=pp),
                          seed=0)
        for ind in L.population.individuals:
            ind.program, ind.fn = prog, L.population.compile(prog)
        c, _ = L._choose(L.obs, [0.5, 0.0, 0.0], [0])
        chosen[pp] = L.candidates[c].tolist()
        credit[pp] = dict(zip(map(tuple, L.candidates.tolist()), L._plan_pleasure.tolist()))
    assert chosen == {"task": [-20, -20], "ahead": [20, 20], "forward": [20, 20]}
    assert credit["task"][(-20, -20)] == credit["task"][(20, 20)] == 80
    assert credit["ahead"][(-20, -20)] == 80 * BACK_CREDIT and credit["ahead"][(20, 20)] == 80
    assert credit["forward"][(-20, -20)] == -80 and credit["forward"][(20, 0)] == 0
    # the events' targets keep the task's pleasure whatever the planner credits
    assert L._cases[:, 7].tolist() == L._cand_pleasure.tolist()
    with pytest.raises(ValueError, match="plan_pleasure"):
        MemoryConfig(plan_pleasure="sideways")


def test_program_term_off_fits_the_designed_columns_alone():
    """program_term False: the program's weight is 0 and the prediction is the least-squares fit
    on the regression's columns (the same for every model); learning off still drives the raw
    outputs of the random programs."""
    from cgps.robot.learners.memory import Regression, predict_with
    L = MemoryLearner(FakeKhepera(seed=2), "avoid",
                      config(regress="interact", program_term=False, memory_size=30, window_cycles=10),
                      seed=1)
    L.run(10)
    X_, y = L.memory.cases()
    w = L.scales()
    assert np.all(w[:, -1] == 0) and np.allclose(w, w[0])
    F = L.features(X_)
    A = np.concatenate([np.ones((len(y), 1)), F], axis=1)
    lsq = np.linalg.lstsq(A, y.astype(float), rcond=None)[0]
    sse = ((predict_with(w[:1], F, np.zeros((1, len(y))))[0] - y) ** 2).sum()
    assert sse == pytest.approx(((A @ lsq - y) ** 2).sum(), rel=0.05)   # (the tiny ridge, 30 events)
    off = MemoryLearner(FakeKhepera(seed=2), "avoid",
                        config(regress="interact", program_term=False, learn=False), seed=1)
    prog = Program.from_text("r0 = r5 - r6\nr0 = r0 + r0\nr0 = r0 + r0")  # 4 (l - r): pivots right
    for ind in off.population.individuals:
        ind.program, ind.fn = prog, off.population.compile(prog)
    c, _ = off._choose(off.obs, [0.5, 0.0, 0.0], [0])
    assert off.candidates[c].tolist() == [20, -20]


def test_back_credit_is_what_ahead_credits_backing_with():
    for bc in (0.5, 0.0, -0.25):
        L = MemoryLearner(FakeKhepera(seed=1), "avoid",
                          config(pleasure_steps=2.0, plan_pleasure="ahead", back_credit=bc), seed=0)
        credit = dict(zip(map(tuple, L.candidates.tolist()), L._plan_pleasure.tolist()))
        assert credit[(-20, -20)] == 80 * bc and credit[(20, 20)] == 80 and credit[(20, 0)] == 0


def test_state_terms_add_each_sides_nearness_squared():
    from cgps.robot.learners.memory import VIEWS, interactions, nearness
    L = MemoryLearner(FakeKhepera(seed=0), "avoid", config(regress="interact", state_terms=True), seed=0)
    assert L.n_features == 5 + 4 + 4 * 4
    cases = L._cases.copy()
    cases[:, :4] = [63, 0, -64, 63]
    F = interactions(VIEWS["avoid"], cases, state_terms=True)
    near = nearness(VIEWS["avoid"], cases)
    assert F[:, 5:9].tolist() == (near * near / 127).tolist() and F[0, 5:9].tolist() == [0, 63 * 63 / 127, 1.0 * 127, 0]
    assert np.ptp(F[:, 5:9], axis=0).max() == 0     # the same for every candidate: a term of the state


def test_novelty_is_the_distance_to_the_nearest_event_and_prefers_untried_pairs():
    m = Memory(8, 2)
    assert m.novelty_of(np.array([[0, 0]]), 0.25).tolist() == [1.0]     # empty: all untried
    for x in ([0, 0], [10, 0], [0, 10], [10, 10]):
        m.add(np.array(x), 0, painful=False)
    # spread 10 per input: (1, 0) is 0.05 from (0, 0), (5, 5) 0.5 from every event
    assert m.novelty_of(np.array([[0, 0], [1, 0], [5, 5]]), 0.25).tolist() == pytest.approx([0, 0.2, 1])
    # a model predicting every pair the same: the pair least like the memory's events is driven
    prog = Program.from_text("r0 = r0 - r0")
    picks = {}
    for nov in (0.0, 500.0):
        L = MemoryLearner(FakeKhepera(seed=1), "avoid",
                          config(explore=0.0, regress="none", plan_pleasure="ahead", novelty=nov), seed=0)
        for ind in L.population.individuals:
            ind.program, ind.fn = prog, L.population.compile(prog)
        L.predict(L.obs)        # the candidates' inputs at this frame
        for _ in range(30):     # the memory: full speed ahead, here
            L.memory.add(L._cases[80].copy(), 0, painful=False)
        c, _ = L._choose(L.obs, [0.5, 0.0, 0.0], [0])
        picks[nov] = L.candidates[c].tolist()
        with pytest.raises(ValueError, match="novelty"):
            MemoryConfig(novelty=-1.0)
    assert picks[0.0] == [20, 20] and picks[500.0] != [20, 20]


def test_value_pleasure_puts_the_later_steps_credited_pleasure_in_the_target():
    from cgps.robot.learners.memory import BACK_CREDIT
    cfg = dict(plan_pleasure="ahead", pleasure_steps=1.0, horizon=3, discount=0.5)
    for vp in (0.0, 1.0):
        L = MemoryLearner(FakeKhepera(seed=1), "avoid", config(value_pleasure=vp, **cfg), seed=0)
        x_ahead, x_back = [0, 0, 0, 0, 0, 20, 20, 40], [0, 0, 0, 0, 0, -20, -20, 40]
        L._remember(list(x_ahead), -10, False)
        L._remember(list(x_back), -20, False)
        L._remember(list(x_ahead), -40, False)
        (x0, target, hurt), = L._ready
        assert x0 == x_ahead and not hurt
        # the pain of the three steps, plus (value) the credit of the pairs driven after the first
        assert target == round(-10 + 0.5 * -20 + 0.25 * -40
                               + vp * (0.5 * 40 * BACK_CREDIT + 0.25 * 40))
    with pytest.raises(ValueError, match="value_pleasure"):
        MemoryConfig(value_pleasure=1.0, predict="utility")


def test_follow_terms_turn_toward_the_nearer_wall_and_see_nothing_in_the_open():
    from cgps.robot.learners.memory import VIEWS, follow_terms
    view = VIEWS["wall"]
    # free left, right, front, lost; approach; speeds l, r; pleasure
    left = [40, 63, 63, 0, 0, 10, 20, 30]     # wall on the left, turning left (toward it)
    right = [63, 40, 63, 0, 0, 10, 20, 30]    # the same turn with the wall on the right: away
    open_ = [63, 63, 63, 0, 0, 10, 20, 30]
    lost_left = [63, 63, 63, 2, 0, 10, 20, 30]  # the wall was on the left two steps ago
    F = follow_terms(view, np.array([left, right, open_, lost_left]))
    assert F.shape[1] == 5 + 4 * 6 + 4 + 4
    hats = F[:, 5:29].reshape(4, 6, 4)         # per hat: forward, toward, toward^2, back
    assert hats[0, :, 1].sum() == pytest.approx(10) and hats[1, :, 1].sum() == pytest.approx(-10)
    assert hats[0, :, 0].sum() == pytest.approx(30) and hats[0, :, 3].sum() == 0
    # in the open only the clear hat's forward motion (and the sensors) differ between candidates
    assert hats[2, 0].tolist() == [30, 0, 0, 0] and not hats[2, 1:].any() and not F[2, 29:].any()
    # just lost: the turn counts toward the side last seen
    assert F[3, 29:33].tolist() == [0, 0, 0, 0] and F[3, 33:].tolist() == [1, 30, 10, 2.5]


def test_follow_terms_can_put_a_wall_just_lost_at_the_edge_of_sight():
    from cgps.robot.learners.memory import FOLLOW_KNOTS, VIEWS, follow_terms
    view = VIEWS["wall"]
    edge = [62 - 1, 63, 63, 0, 0, 10, 20, 30]   # seen on the left at nearness 2 (the edge hat)
    lost = [63, 63, 63, 2, 0, 10, 20, 30]       # lost on the left two steps ago
    open_ = [63, 63, 63, 0, 0, 10, 20, 30]
    F0 = follow_terms(view, np.array([edge, lost, open_]))
    F = follow_terms(view, np.array([edge, lost, open_]), FOLLOW_KNOTS[1])
    hats = F[:, 5:29].reshape(3, 6, 4)
    # the wall just lost reads as the one at the edge of sight, the open floor as before
    assert hats[1].tolist() == hats[0].tolist() and np.array_equal(F[2], F0[2])
    assert F[1, 33:].tolist() == [1, 0, 0, 0]  # the just-lost block keeps its constant alone
    assert F0[1, 5:9].tolist() == [30, 10, 2.5, 0]  # by default the clear hat's


def test_the_wall_view_recalls_the_side_the_wall_was_last_seen_on():
    from cgps.robot.learners.memory import _lost
    # rows: free left, right, front, lost (the last step's recalled value)
    assert _lost((40, 63, 63, 63), [[63, 63, 63, 3]], 5) == 0      # seen now
    assert _lost((63, 63, 63, 63), [[50, 63, 63, 0]], 5) == 1      # left, one step back
    assert _lost((63, 63, 63, 63), [[63, 50, 63, 0]], 5) == -1     # right, one step back
    assert _lost((63, 63, 63, 63), [[63, 63, 63, 1]], 5) == 2      # left, two steps back
    assert _lost((63, 63, 63, 63), [[63, 63, 63, -4]], 5) == -5    # right, five steps back
    assert _lost((63, 63, 63, 63), [[63, 63, 63, 5]], 5) == 0      # past the recall
    assert _lost((63, 63, 63, 63), [[63, 63, 63, 5]], 30) == 6     # a longer recall goes on
    assert _lost((63, 63, 63, 63), [[63, 63, 63, 0]], 30) == 0     # not seen within it
    assert _lost((63, 63, 63, 63), [], 30) == 0                    # nothing recalled
    # the learner's pending steps are (model inputs, utility, painful): a painful step ends it
    assert _lost((63, 63, 63, 63), [([63, 63, 63, 3], -200, True)], 30) == 4
    assert _lost((63, 63, 63, 63), [([63, 63, 63, 3], -200, True)], 30, pain_ends=True) == 0
    assert _lost((63, 63, 63, 63), [([50, 63, 63, 0], -200, True)], 30, pain_ends=True) == 1


def test_wall_utility_pays_the_band_only_where_the_wall_is_seen():
    from cgps.robot.behaviours import Evaluation, PROX, SPEED_L, SPEED_R
    from cgps.robot.learners.memory import wall_seen_utility
    from cgps.robot.tasks import WallFollowing
    from cgps_sim.frame import FRAME_SIZE
    t = WallFollowing()
    t.inside = True
    blind, seen = np.zeros(FRAME_SIZE, dtype=np.int32), np.zeros(FRAME_SIZE, dtype=np.int32)
    for f in (blind, seen):
        f[SPEED_L] = f[SPEED_R] = 15                             # measured: 30 of forward motion
    seen[PROX.start] = 500                                       # sensor 0 sees the wall
    for after, want in ((seen, 30.0), (blind, 30.0 * t.config.outside_share)):
        ev = Evaluation(blind, after, np.array([15.0, 15.0]), {"wall_distance": 30.0})
        assert wall_seen_utility(t, ev, 30.0) == pytest.approx(want)
    t.inside = False                                             # outside: the task's reward as it is
    assert wall_seen_utility(t, Evaluation(blind, blind, np.array([15.0, 15.0]), {}), 3.0) == 3.0


def test_wall_defaults_fill_its_open_fields():
    from cgps.robot.learners.memory import WALL_DEFAULTS
    w = MemoryConfig.for_task("wall")
    assert w.resolved and all(getattr(w, k) == v for k, v in WALL_DEFAULTS.items())
    a = MemoryConfig.for_task("avoid")
    assert a.resolved and not a.seen_pay and a.contact_pain == 0 and a.explore_top == 9
