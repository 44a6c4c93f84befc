"""The memory learner's exploration drive (MemoryConfig.roam) and its dead reckoning (Odometry)."""

import json
import math

import numpy as np
import pytest

from cgps.machine.program import Program
from cgps.robot.controller import make_env
from cgps.robot.learners import learner_from_state_dict, make_learner
from cgps.robot.odometry import Odometry
from cgps.robot.learners.memory import (MemoryConfig, MemoryLearner,
                                        candidate_moves)
from cgps_sim.frame import DISTANCE_LEFT, DISTANCE_RIGHT, FRAME_SIZE
from cgps_sim.khepera import ENCODER_MM_PER_PULSE, WHEEL_BASE_MM

from fake_env import FakeKhepera
from helpers import memory_config


def config(**kw):
    kw.setdefault("tournaments_per_step", 0)
    return memory_config(**kw)


def frame(dl_pulses, dr_pulses):
    f = np.zeros(FRAME_SIZE, dtype=np.int32)
    f[DISTANCE_LEFT], f[DISTANCE_RIGHT] = dl_pulses, dr_pulses
    return f


def test_odometry_dead_reckons_from_the_encoders_alone():
    o = Odometry(span=3)
    o.update(frame(0, 0), frame(1000, 1000))            # 80 mm straight ahead
    assert (o.x, o.y, o.th) == pytest.approx((80.0, 0.0, 0.0))
    quarter = round(math.pi / 4 * WHEEL_BASE_MM / ENCODER_MM_PER_PULSE)  # a pivot of 90 degrees
    o.update(frame(1000, 1000), frame(1000 - quarter, 1000 + quarter))
    assert (o.x, o.y) == pytest.approx((80.0, 0.0)) and o.th == pytest.approx(math.pi / 2, abs=1e-3)
    o.update(frame(0, 0), frame(500, 500))              # 40 mm ahead, now along +y
    assert (o.x, o.y) == pytest.approx((80.0, 40.0), abs=0.1)
    o.update(frame(0, 0), frame(500, 500))
    assert len(o.track) == 3 and o.track[-1] == pytest.approx((80.0, 80.0), abs=0.1)
    assert o.centre() == pytest.approx((80.0, 40.0), abs=0.1)   # the span's last three positions


def test_roam_gain_pays_for_leaving_the_tracks_centre():
    moves = candidate_moves(np.array([[20, 20], [-20, -20], [20, -20]]), ticks=10)
    assert moves[:, :2].ravel().tolist() == pytest.approx([16.0, 0.0, -16.0, 0.0, 0.0, 0.0])
    assert moves[:, 2].tolist() == pytest.approx([0.0, 0.0, -32 / WHEEL_BASE_MM])
    o = Odometry(span=10)
    for k in range(1, 6):                                # came along +x to (80, 0)
        o.update(frame(0, 0), frame(200, 200))
    g = o.gain(moves)                                    # the centre (48, 0) is behind
    assert g.tolist() == pytest.approx([16.0, -16.0, 0.0])
    # the same robot turned round: ahead now leads back towards the centre
    o.th = math.pi
    assert o.gain(moves).tolist() == pytest.approx([-16.0, 16.0, 0.0])
    assert Odometry(span=4).gain(moves).tolist() == pytest.approx([16.0, 16.0, 0.0])  # no track


def test_the_planner_credits_roam_and_learning_records_the_odometry():
    prog = Program.from_text("r0 = r0 - r0")          # every pair predicted alike
    picks = {}
    for roam in (0.0, 20.0):
        L = MemoryLearner(FakeKhepera(seed=1), "avoid",
                          config(explore=0.0, regress="none", plan_pleasure="ahead", roam=roam), seed=0)
        for ind in L.population.individuals:
            ind.program, ind.fn = prog, L.population.compile(prog)
        L.odometry.track = [(100.0, 0.0)] * 5          # where it has been lies straight ahead
        L.odometry.x = L.odometry.y = L.odometry.th = 0.0
        c, _ = L._choose(L.obs, [0.5, 0.0, 0.0], [0])
        picks[roam] = L.candidates[c].tolist()
    assert picks[0.0] == [20, 20] and picks[20.0] == [-20, -20]
    L = MemoryLearner(FakeKhepera(seed=1), "avoid", config(roam=2.0, roam_span=7), seed=0)
    L.run(3)
    assert len(L.odometry.track) == 7 and (L.odometry.x, L.odometry.y) != (0.0, 0.0)
    for bad in (dict(roam=-1.0), dict(roam_span=0)):
        with pytest.raises(ValueError, match="roam"):
            MemoryConfig(**bad)


def test_roam_checkpoint_resumes_exactly_odometry_included():
    cfg = config(roam=5.0, window_cycles=10)

    def fresh():
        return make_learner("memory", make_env("default"), "avoid", cfg, seed=7)

    full = fresh()
    full.run(30)
    first = fresh()
    first.run(13)
    state = json.loads(json.dumps(first.state_dict()))
    first.env.close()
    resumed = learner_from_state_dict(make_env("default"), state)
    resumed.run(17)
    assert resumed.measures() == full.measures()
    assert resumed.odometry.state_dict() == full.odometry.state_dict()
    assert resumed.env.unwrapped.pose == full.env.unwrapped.pose
    full.env.close()
    resumed.env.close()


def test_the_dead_reckoned_map_pays_a_cell_not_visited_lately():
    o = Odometry(span=3, cell_mm=100.0, fresh_steps=20)
    o.y = 50.0                                          # mid-cell across
    fresh = []
    for _ in range(8):                                  # 16 mm a step along +x: cells 0 then 1
        o.update(frame(0, 0), frame(200, 200))
        fresh.append(o.fresh)
    assert fresh == [True, False, False, False, False, False, True, False]   # x 16 .. 128
    half = round(math.pi / 2 * WHEEL_BASE_MM / ENCODER_MM_PER_PULSE)        # turn round
    o.update(frame(0, 0), frame(-half, half))
    back = []
    for _ in range(3):                                  # back into cell 0, visited 3 steps ago
        o.update(frame(0, 0), frame(200, 200))
        back.append(o.fresh)
    assert o.cell == (0, 0) and back == [False, False, False]
    assert abs(o.th) == pytest.approx(math.pi, abs=0.01)
    o.steps += 21                                       # ... and long ago
    o.update(frame(0, 0), frame(2000, 2000))            # to cell -1, never visited
    assert o.cell == (-1, 0) and o.fresh
    state = json.loads(json.dumps(o.state_dict()))
    p = Odometry(span=3, cell_mm=100.0, fresh_steps=20)
    p.load_state_dict(state)
    assert p.state_dict() == o.state_dict()


def test_cell_pay_enters_the_events_targets():
    def memory_targets(pay):
        L = MemoryLearner(FakeKhepera(seed=3), "avoid",
                          config(learn=False, memory_size=400, cell_pay=pay, window_cycles=5,
                                 explore_in_pain=0.0), seed=2)
        L.run(10)
        X, y = L.memory.cases()
        return X.copy(), y.astype(float), L.odometry.steps

    X0, y0, n0 = memory_targets(0.0)
    X1, y1, n1 = memory_targets(1000.0)
    assert n0 == n1 == 120 and (X0 == X1).all()         # learning off: the same drive either way
    d = y1 - y0
    assert (d >= 0).all() and d.max() >= 1000 * 0.8 ** 5 - 1
    with pytest.raises(ValueError, match="cell_pay"):
        MemoryConfig(cell_pay=-1.0)


def test_turn_pay_credits_a_new_heading_only_to_a_robot_that_got_nowhere():
    moves = candidate_moves(np.array([[20, 20], [-20, -20], [20, -20]]), ticks=10)
    o = Odometry(span=4)
    for k in range(4):                                  # a shuttle: ahead, back, ahead, back
        o.update(frame(0, 0), frame(200, 200) if k % 2 == 0 else frame(-200, -200))
    g = o.turn_gain(moves, bored_mm=100.0)
    assert g.tolist() == pytest.approx([0.0, 0.0, 32 / WHEEL_BASE_MM])      # the pivot turns away
    assert o.turn_gain(moves, bored_mm=0.0).tolist() == [0.0, 0.0, 0.0]     # not bored
    run = Odometry(span=4)
    for _ in range(4):                                  # a run: 48 mm over its track is somewhere at 40
        run.update(frame(0, 0), frame(200, 200))
    assert run.turn_gain(moves, bored_mm=40.0).tolist() == [0.0, 0.0, 0.0]
    spin = Odometry(span=4)
    quarter = round(math.pi / 4 * WHEEL_BASE_MM / ENCODER_MM_PER_PULSE)
    for _ in range(4):                                  # pivoting: has faced every way
        spin.update(frame(0, 0), frame(-quarter, quarter))
    assert np.abs(spin.turn_gain(moves, bored_mm=100.0)).max() < 0.01
    with pytest.raises(ValueError, match="turn_pay"):
        MemoryConfig(turn_pay=-1.0)


def test_turn_novel_credits_turning_across_a_corridor_crossed_back_and_forth():
    moves = candidate_moves(np.array([[20, 20], [-20, -20], [20, -20]]), ticks=10)
    half = round(math.pi / 2 * WHEEL_BASE_MM / ENCODER_MM_PER_PULSE)    # a pivot of 180 degrees
    bounce = Odometry(span=8)
    for k in range(8):             # across a corridor and back: ahead, turn round, ahead, turn round
        bounce.update(frame(0, 0), frame(200, 200) if k % 2 == 0 else frame(half, -half))
    bounce.update(frame(0, 0), frame(200, 200))
    assert abs(np.cos(bounce.th)) == pytest.approx(1.0, abs=1e-3)      # facing one of the walls
    # the mean-heading rule pays it nothing (its headings h and h + pi cancel) ...
    assert np.abs(bounce.turn_gain(moves, bored_mm=100.0)).max() < 0.05
    # ... the heading-novelty rule pays the pivot toward the headings along the corridor
    g = bounce.novel_turn_gain(moves, bored_mm=100.0, sharpness=4)
    assert g[0] == g[1] == 0.0 and g[2] > 0.3
    assert bounce.novel_turn_gain(moves, bored_mm=0.0, sharpness=4).tolist() == [0.0, 0.0, 0.0]
    # and a robot that has faced every way (pivoting on the spot) is paid about nothing, as before
    spin = Odometry(span=8)
    eighth = round(math.pi / 8 * WHEEL_BASE_MM / ENCODER_MM_PER_PULSE)
    for _ in range(8):
        spin.update(frame(0, 0), frame(-eighth, eighth))
    assert np.abs(spin.novel_turn_gain(moves, bored_mm=100.0, sharpness=4)).max() < 0.05
    # nor a robot looping in the open (ahead, turn, ahead ...: it has not kept to one line)
    loop = Odometry(span=12)
    twelfth = round(math.pi / 12 * WHEEL_BASE_MM / ENCODER_MM_PER_PULSE)
    for k in range(12):
        loop.update(frame(0, 0), frame(100, 100) if k % 2 == 0 else frame(2 * twelfth, -2 * twelfth))
    assert np.hypot(loop.x - loop.track[0][0], loop.y - loop.track[0][1]) < 100.0
    assert np.abs(loop.novel_turn_gain(moves, bored_mm=100.0, sharpness=4)).max() < 0.05
    with pytest.raises(ValueError, match="turn_novel"):
        MemoryConfig(turn_novel=-1)


def test_the_planner_uses_the_heading_novelty_rule_when_asked():
    prog = Program.from_text("r0 = r0 - r0")          # every pair predicted alike
    picks = {}
    for novel in (0, 4):
        L = MemoryLearner(FakeKhepera(seed=1), "avoid",
                          config(explore=0.0, regress="none", plan_pleasure="ahead", turn_pay=500.0,
                                 turn_novel=novel, roam_span=8), seed=0)
        for ind in L.population.individuals:
            ind.program, ind.fn = prog, L.population.compile(prog)
        o = L.odometry
        o.track, o.headings = [(0.0, 0.0)] * 8, [0.0, math.pi] * 4   # crossed a corridor 8 times
        o.x = o.y = o.th = 0.0
        c, _ = L._choose(L.obs, [0.5, 0.0, 0.0], [0])
        picks[novel] = L.candidates[c].tolist()
    assert picks[0] == [20, 20]                         # the mean-heading rule: straight at the wall
    assert picks[4][0] == -picks[4][1] != 0             # the novelty rule: a pivot
