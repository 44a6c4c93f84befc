"""cgps compare: the finer robot time to learn, the per-cycle records it is counted on, the PPO
peer's settings and the memory learner's tournaments per step in the report."""

import numpy as np
import pytest

from cgps.bench import compare as K
from cgps.robot import experiments as X
from cgps.robot.controller import ControllerConfig

CYCLE_S = 1.2  # 4 evaluations of 0.3 s


def _record(n, bumps_at):
    pc = np.zeros(n)
    for c in bumps_at:
        pc[c] += 1
    return pc.tolist()


def test_finer_time_to_learn_of_a_known_record():
    # 8 collisions in cycles 0-35, then none: windows 0-100, ... say 8, 0, 0, ... -> from cycle 100;
    # every 10 cycles the first 100 cycles holding at most 3 start at cycle 30 (30, 35 in it)
    pc = _record(600, range(0, 40, 5))
    assert K.time_to_learn([8, 0, 0, 0, 0, 0], 120.0, 3) == 120.0
    assert K.time_to_learn_fine(pc, CYCLE_S, 3) == pytest.approx(30 * CYCLE_S)
    # the hold is 300 cycles, as the issue's: 4 collisions at 300-303 spoil every start up to 300
    pc = _record(700, list(range(0, 40, 5)) + [300, 301, 302, 303])
    assert K.time_to_learn([8, 0, 0, 4, 0, 0, 0], 120.0, 3) == 480.0
    assert K.time_to_learn_fine(pc, CYCLE_S, 3) == pytest.approx(310 * CYCLE_S)
    # three windows must fit in the record: none at 0-299 clean of a 400-cycle record's bad end
    assert K.time_to_learn_fine(_record(400, [150] * 4), CYCLE_S, 3) is None
    assert K.time_to_learn_fine(_record(300, []), CYCLE_S, 3) == 0.0
    with pytest.raises(ValueError):
        K.time_to_learn_fine(pc, CYCLE_S, 3, window=100, step=30)


def test_finer_time_is_never_later_and_is_the_issues_with_a_window_step():
    rng = np.random.default_rng(0)
    for _ in range(200):
        rate = rng.uniform(0, 0.08, 11).repeat(100)
        pc = rng.poisson(rate).astype(float)
        per_window = pc.reshape(11, 100).sum(axis=1).tolist()
        coarse = K.time_to_learn(per_window, 100 * CYCLE_S, 3)
        fine = K.time_to_learn_fine(pc, CYCLE_S, 3)
        assert K.time_to_learn_fine(pc, CYCLE_S, 3, step=100) == coarse
        if coarse is not None:
            assert fine is not None and fine <= coarse
        assert K.sliding_curve(pc)[::10] == per_window


def _fake_run(seed, per_cycle, window=100, stats=None):
    m = np.asarray(per_cycle).reshape(-1, window).sum(axis=1).tolist()
    r = {"seed": seed, "measures": m, "secondary": [1000.0] * len(m), "window_s": window * CYCLE_S,
         "primitive_share": [[1.0]] * len(m), "primitives": ["p"], "cycle_measures": list(per_cycle)}
    if stats:
        r["learner_stats"] = stats
    return r


def test_learner_row_has_the_finer_figure_and_the_tournaments_per_step():
    runs = [_fake_run(0, _record(500, range(0, 40, 5)),
                      stats={"tournaments": 60, "tournaments_per_step": 0.03, "tournaments_min": 0,
                             "tournaments_max": 5, "worst_step_s": 0.0123}),
            _fake_run(1, _record(500, [5, 6, 7, 8, 250]),
                      stats={"tournaments": 100, "tournaments_per_step": 0.05, "tournaments_min": 0,
                             "tournaments_max": 9, "worst_step_s": 0.02})]
    res = X.summarize("avoid", runs, 400, {"controller": {"window_cycles": 100}, "run_wall_seconds": [1, 2]})
    row = K.summarize_learner("avoid", res, 120.0, runs)
    assert row["time_to_learn_s"] == [120.0, 120.0]
    assert row["time_to_learn_fine_s"] == pytest.approx([36.0, 1.2 * 10])
    assert row["reached_fine"] == 2 and row["median_time_to_learn_fine_s"] == pytest.approx(24.0)
    assert row["median_tournaments_per_step"] == 0.04 and row["tournaments_max"] == 9
    assert row["worst_step_ms"] == 20.0
    cmp = {"task": "avoid", "runs": 2, "cycles": 400, "seed": 0, "arena": "grey", "window_s": 120.0,
           "rows": {"online": dict(row, speedup_vs_online=1.0, speedup_fine_vs_online=1.0)},
           "skipped": []}
    md = K.markdown(cmp)
    assert "| 120 s | 1.0 | 24 s (2 reached) | 1.0 |" in md
    assert "0.04 (0-9)" in md and "worst step 20 ms" in md
    # records that do not sum to the windows are refused, not reported
    runs[1]["cycle_measures"][250] = 0.0
    with pytest.raises(ValueError, match="do not sum"):
        K.summarize_learner("avoid", res, 120.0, runs)


def test_run_one_records_the_measure_per_cycle_as_the_windows_count_it():
    cfg = ControllerConfig(window_cycles=10).to_dict()
    r = X.run_one(X.RunSpec("avoid", 3, 40, "cluttered", cfg))
    pc = r["cycle_measures"]
    assert len(pc) == 50 and len(r["measures"]) == 5
    assert np.asarray(pc).reshape(5, 10).sum(axis=1).tolist() == r["measures"]
    assert sum(pc) > 0  # random programs in a cluttered room collide: the record is not all zeros


def test_ppo_records_per_cycle_and_takes_its_settings():
    pytest.importorskip("stable_baselines3")
    from cgps.bench.peer_ppo import PPOConfig, run_ppo

    r = run_ppo("avoid", seed=0, cycles=20, window_cycles=10, arena="cluttered",
                config=PPOConfig(n_steps=32, batch_size=16, log_std_init=-1.0, net_arch=(16,),
                                 normalize_reward=True))
    assert len(r["cycle_measures"]) == 30
    assert np.asarray(r["cycle_measures"]).reshape(3, 10).sum(axis=1).tolist() == r["measures"]
    off = run_ppo("avoid", seed=0, cycles=20, window_cycles=10, arena="cluttered",
                  config=PPOConfig(n_steps=32, batch_size=16, learn=False))
    assert len(off["measures"]) == 3 and len(off["cycle_measures"]) == 30
    assert np.asarray(off["cycle_measures"]).reshape(3, 10).sum(axis=1).tolist() == off["measures"]
    for bad in ({"batch_size": 600}, {"n_steps": 0}, {"net_arch": ()}, {"learning_rate": 0.0}):
        with pytest.raises(ValueError):
            PPOConfig(**bad)


def test_cli_compare_ppo_set_is_checked(capsys):
    from cgps.cli.main import main

    assert main(["compare", "avoid", "--learners", "online", "--ppo-set", "no_such=1"]) == 2
    assert "--ppo-set" in capsys.readouterr().err
    assert main(["compare", "avoid", "--learners", "online", "--ppo-set", "n_steps=many"]) == 2
