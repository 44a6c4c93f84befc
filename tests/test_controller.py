"""The on-line controller on the simulated robot: learning, determinism, exact resume, adaptation."""

import itertools
import json
import warnings

import numpy as np
import pytest

from cgps import available_backends
from cgps.robot.controller import (POPULATION_SIZE, TOURNAMENT_SIZE, ControllerConfig, OnlineController,
                             make_env)
from cgps.gp.population import GPConfig

from fake_env import FakeKhepera

#: The fastest backend this build runs for single cases (the JIT when it is there).
BACKEND = "auto" if "jit" in available_backends() else "python"


def config(**kw):
    return ControllerConfig(gp=GPConfig(size=POPULATION_SIZE, backend=BACKEND), **kw)


def test_time_model_counts():
    env = FakeKhepera(seed=1)
    c = OnlineController(env, "avoid", config(window_cycles=10), seed=3)
    gen = c.cycles()
    assert list(itertools.islice(gen, 3)) == [1, 2, 3]  # an endless generator, cycle by cycle
    assert c.evaluations == 3 * TOURNAMENT_SIZE
    c.run(27)
    assert c.cycle == 30 and len(c.windows) == 3
    assert [w.start_cycle for w in c.windows] == [0, 10, 20]
    # 10 evaluations per SELECT ACTION individual, 4 per tournament: 120 evaluations, 3 tournaments
    assert c.select_population.tournaments == 3
    # every evaluation went to a primitive's tournament: settled, full and
    # awaiting the next evaluation's carried pain (the avoid task), or pending
    # (each contestant is in control for evals_per_contestant evaluations in a row)
    k = c.config.evals_per_contestant
    unsettled = 0 if c._unsettled is None else k * len(c._unsettled[1].fits)
    assert sum(k * TOURNAMENT_SIZE * p.tournaments for p in c.populations) + unsettled + sum(
        k * len(p.fits) + p.n for p in c._pending if p is not None) == 120
    assert abs(c.sim_seconds - 120 * 0.3) < 1e-9
    for w in c.windows:
        assert abs(sum(w.primitive_share) - 1) < 1e-9


def test_same_seed_same_run_different_seed_different_run():
    def run(seed):
        c = OnlineController(make_env("empty"), "avoid", config(), seed=seed)
        c.run(60)
        return ([p.program.words.tolist() for pop in c.populations for p in pop.individuals],
                c.obs.tolist(), c.env.unwrapped.pose)

    a, b, d = run(5), run(5), run(6)
    assert a == b
    assert a != d


def test_checkpoint_resumes_exactly():
    full = OnlineController(make_env("default"), "wall", config(window_cycles=20), seed=2)
    full.run(70)

    first = OnlineController(make_env("default"), "wall", config(window_cycles=20), seed=2)
    first.run(33)
    state = json.loads(json.dumps(first.state_dict()))  # the checkpoint is JSON
    first.env.close()
    resumed = OnlineController.from_state_dict(make_env("default"), state)
    resumed.run(37)

    assert resumed.cycle == full.cycle == 70
    assert resumed.measures() == full.measures()
    assert resumed.obs.tolist() == full.obs.tolist()
    assert resumed.env.unwrapped.pose == full.env.unwrapped.pose
    for p, q in zip(resumed.populations + [resumed.select_population],
                    full.populations + [full.select_population]):
        assert [i.program for i in p.individuals] == [i.program for i in q.individuals]
        assert [i.fitness for i in p.individuals] == [i.fitness for i in q.individuals]


def test_learning_happens_collisions_fall():
    """600 cycles of AVOID OBSTACLE from random programs: clearly fewer bumps at the end, over seeds.

    In the cluttered arena, where random programs bump most.  Not every run
    learns in 600 cycles (the reported figures count how many do): at least 3
    of 4 seeds end with at most half their first window's collisions.  The
    robot must keep moving (a robot parked against a wall has no new
    collisions): the last window's travel is at least 30 % of the first's (it
    learns to slow down among the obstacles).
    """
    first, last, moved0, moved = [], [], [], []
    for seed in range(4):
        c = OnlineController(make_env("cluttered"), "avoid",
                             config(primitives=("avoid_obstacle",)), seed=seed)
        c.run(600)
        w = c.windows
        first.append(w[0].measure)
        last.append(w[-1].measure)
        moved0.append(w[0].secondary)
        moved.append(w[-1].secondary)
    assert len(w) == 6
    assert sum(b <= 0.5 * a for a, b in zip(first, last)) >= 3, (first, last)
    assert sum(moved) > 0.3 * sum(moved0), (moved0, moved)


def test_keeps_going_when_the_world_changes():
    c = OnlineController(make_env("default"), "avoid", config(window_cycles=20), seed=4)
    c.run(30)
    c.lift_to("cluttered")
    c.move_obstacle(0, 30.0, 0.0)
    c.run(30)
    assert c.cycle == 60 and c.env.unwrapped.arena.name == "cluttered"


def test_truncated_env_is_reset_not_stopped():
    env = FakeKhepera(seed=1, max_steps=10)
    c = OnlineController(env, "dark", config(), seed=1)
    c.run(20)
    assert c.cycle == 20 and env.steps < 10


def test_bad_config():
    with pytest.raises(ValueError):
        OnlineController(FakeKhepera(), "avoid", ControllerConfig(slow_factor=0))
    with pytest.raises(ValueError, match="unknown task"):
        OnlineController(FakeKhepera(), "fly")
    with pytest.raises(ValueError, match="unknown primitive"):
        OnlineController(FakeKhepera(), "avoid", ControllerConfig(primitives=("nope",)))


def test_config_resolved_once_with_no_nulls_and_reward_numbers_as_fields():
    import dataclasses

    from cgps.robot.behaviours import AvoidObstacleConfig

    def nulls(d):
        return [k for k, v in d.items() if v is None or (isinstance(v, dict) and nulls(v))]

    for task in ("avoid", "dark", "wall"):
        c = ControllerConfig.for_task(task)
        assert c.resolved and nulls(c.to_dict()) == []
        assert ControllerConfig.from_dict(c.to_dict()) == c
    c = dataclasses.replace(ControllerConfig(), avoid_obstacle=AvoidObstacleConfig(contact_pain=7.0))
    ctrl = OnlineController(FakeKhepera(seed=1), "avoid", c, seed=1)
    assert ctrl.primitives[1].config.contact_pain == 7.0
    assert ctrl.config.carry_pain == 1.0 and ctrl.config.primitives == ("go_ahead", "avoid_obstacle")
    with pytest.raises(ValueError, match="unknown setting"):
        ControllerConfig.from_dict({"avoid_obstacle": {"nope": 1}})
