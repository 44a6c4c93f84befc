"""The memory learner's wall drive (cgps.robot.learners.memory_wall): a fixed forward drive, the turn planned."""

import numpy as np
import pytest

from cgps.gp.population import GPConfig
from cgps.robot.controller import make_env
from cgps.robot.learners.memory import MODEL_GP, MemoryConfig, MemoryLearner
from cgps.robot.learners.memory_wall import turn_candidates


def test_turn_candidates_keep_the_forward_drive_and_list_straight_first():
    c = turn_candidates(8, 9, 12)
    assert c.shape == (9, 2) and c.dtype == np.int32
    assert c[0].tolist() == [8, 8]                     # straight on first: the planner's ties
    assert (c.sum(axis=1) == 16).all()                 # the same forward motion for every turn
    turns = (c[:, 1] - c[:, 0]) // 2
    assert sorted(turns.tolist()) == [-12, -9, -6, -3, 0, 3, 6, 9, 12]
    assert np.abs(turns).tolist() == sorted(np.abs(turns).tolist())
    e = turn_candidates(8, 9, 12, escape=True)        # then the ways out of a wall: pivots, backing
    assert e[:9].tolist() == c.tolist() and e[9:].tolist() == [[8, -8], [-8, 8], [-8, -8]]


def test_the_drive_is_a_config_field_checked_and_left_to_the_task():
    assert MemoryConfig.for_task("wall").drive == "turn"
    assert MemoryConfig.for_task("avoid").drive == "pairs"
    assert MemoryConfig.for_task("dark").drive == "pairs"
    with pytest.raises(ValueError, match="drive"):
        MemoryConfig(drive="wander")
    with pytest.raises(ValueError, match="drive_speed"):
        MemoryConfig(drive_speed=10, max_turn=12)       # a wheel past full speed


def test_the_wall_learner_drives_only_its_arcs_and_avoid_keeps_the_81_pairs():
    gp = GPConfig(**dict(MODEL_GP.to_dict(), size=8))
    w = MemoryLearner(make_env("default"), "wall", MemoryConfig(gp=gp, window_cycles=5), seed=1000)
    a = MemoryLearner(make_env("default"), "avoid", MemoryConfig(gp=gp, window_cycles=5), seed=1000)
    assert len(w.candidates) == 9 + 3 and len(a.candidates) == 81   # the arcs, then the ways out
    driven = set()
    orig = w._choose

    def choose(obs, u, positions):
        c, e = orig(obs, u, positions)
        driven.add(tuple(w.candidates[c].tolist()))
        return c, e
    w._choose = choose
    w.run(5)
    assert driven and driven <= set(map(tuple, w.candidates.tolist()))
    assert len(w.windows) == 1


def test_the_memory_keeps_the_lost_side_events_under_their_share():
    from cgps.robot.learners.memory import Memory

    def filled(keep_share):
        m = Memory(4, 2, pain_share=0.5)
        m.keep_column, m.keep_share = 1, keep_share
        for x in ([0, 1], [100, 0], [200, 0], [300, 10]):   # column 1 not 0: a lost side recalled
            m.add(np.array(x), 0, painful=False)
        return m
    # off: the new event of the other kind replaces the most similar, a kept one
    assert filled(0.0).add(np.array([0, 0]), 0, painful=False) == 0
    # on: the kept events (2, under 0.75 of 4) yield only to their own kind
    assert filled(0.75).add(np.array([0, 0]), 0, painful=False) == 1
    assert filled(0.75).add(np.array([0, 2]), 0, painful=False) == 0
    # at their share they yield again
    assert filled(0.5).add(np.array([0, 0]), 0, painful=False) == 0
    with pytest.raises(ValueError, match="lost_share"):
        MemoryConfig(lost_share=1.0)
