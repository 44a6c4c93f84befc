"""Net displacement by the robot's own wheel encoders (docs/results.md, "Avoidance, session 8"):
Evaluation.away_mm / period_away_mm as the on-line controller measures them, and the opt-in pays
of GO AHEAD (go_ahead.net_pay) and of SELECT ACTION in the avoid task (avoid_task.net_pay,
avoid_task.straight_pay)."""

import json
import math

import numpy as np
import pytest

from cgps.gp.population import GPConfig
from cgps.robot import behaviours as B
from cgps.robot.behaviours import DIST_L, DIST_R, Evaluation
from cgps.robot.controller import POPULATION_SIZE, ControllerConfig, OnlineController, make_env
from cgps.robot.odometry import Odometry
from cgps.robot.tasks import AvoidTaskConfig, CollisionAvoidance
from cgps_sim.khepera import ENCODER_MM_PER_PULSE

from fake_env import FakeKhepera


def frame(speeds=(0, 0), dist=(0, 0)):
    f = np.zeros(20, dtype=np.int32)
    f[16:18] = speeds
    f[DIST_L], f[DIST_R] = dist
    return f


def ev(after, away=0.0, period_away=0.0, new_cell=False):
    return Evaluation(frame(), after, np.zeros(2, dtype=np.float32), {}, away, period_away, new_cell)


def test_go_ahead_net_pay_adds_the_contest_displacement():
    run = frame(speeds=(7, 7))
    plain, paid = B.GoAhead(), B.GoAhead(B.GoAheadConfig(net_pay=0.5))
    assert plain.fitness(ev(run, away=30.0)) == plain.fitness(ev(run)) == pytest.approx(14.0)
    assert paid.fitness(ev(run, away=30.0)) == pytest.approx(14.0 + 15.0)
    assert paid.fitness(ev(run, away=-30.0)) == pytest.approx(14.0 - 15.0)  # coming back costs
    net = B.GoAhead(B.GoAheadConfig(net_pay=0.5, straight_pay=0.0))
    assert net.fitness(ev(run, away=30.0)) == pytest.approx(15.0)
    ahead = B.GoAhead(B.GoAheadConfig(net_pay=0.5, straight_pay=0.0, net_backing_pays=False))
    back = frame(speeds=(-7, -7))
    assert ahead.fitness(ev(run, away=30.0)) == pytest.approx(15.0)
    assert ahead.fitness(ev(back, away=30.0)) == 0.0 and net.fitness(ev(back, away=30.0)) == pytest.approx(15.0)
    assert ahead.fitness(ev(back, away=-30.0)) == pytest.approx(-15.0)  # coming back costs


def test_avoid_task_net_pay_and_straight_pay():
    run = frame(speeds=(10, 10))
    assert CollisionAvoidance().observe(ev(run, period_away=48.0))[0] == pytest.approx(0.5)
    both = CollisionAvoidance(AvoidTaskConfig(net_pay=1 / 48, proximity_cost=0.0))
    assert both.observe(ev(run, period_away=48.0))[0] == pytest.approx(1.5)
    net = CollisionAvoidance(AvoidTaskConfig(net_pay=1 / 48, straight_pay=0.0, proximity_cost=0.0))
    assert net.observe(ev(run, period_away=24.0))[0] == pytest.approx(0.5)
    assert net.observe(ev(run, period_away=-24.0))[0] == pytest.approx(-0.5)


def _drive(commands):
    """Sum of the per-evaluation gains, measured as the controller does, over ``commands`` on
    the simulator (the default arena's open middle), and the odometry's net displacement."""
    from cgps.robot.controller import _farther
    env = make_env("default")
    obs, _ = env.reset(seed=5)
    obs = np.asarray(obs, dtype=np.int32)
    odo = Odometry(span=1)
    total = 0.0
    for cmd in commands:
        after = np.asarray(env.step(np.array(cmd, dtype=np.float32))[0], dtype=np.int32)
        was = (odo.x, odo.y)
        odo.update(obs, after)
        total += _farther((0.0, 0.0), was, odo)
        obs = after
    env.close()
    return total, math.hypot(odo.x, odo.y)


def test_gains_sum_to_the_net_displacement_a_shuttle_earns_none():
    straight, net = _drive([(5, 5)] * 4)
    assert straight == pytest.approx(net) and straight > 40  # 4 x 0.3 s at 40 mm/s: 48 mm
    shuttle, net_s = _drive([(5, 5), (-5, -5)] * 2)
    assert shuttle == pytest.approx(net_s) and abs(shuttle) < 0.2 * straight
    spin, net_c = _drive([(5, -5)] * 4)
    assert spin == pytest.approx(net_c) and abs(spin) < 0.2 * straight


def _config(**kw):
    return ControllerConfig(gp=GPConfig(size=POPULATION_SIZE, backend="python"), **kw)


def test_controller_gains_are_the_encoders_net_displacement_per_contest_and_period():
    """Summed over each SELECT ACTION period and each contestant's evaluations in a row, the
    controller's gains are the distance from where the period / contest began, by the frame's
    encoder counts dead-reckoned (an independent Odometry fed the same frames)."""
    c = OnlineController(FakeKhepera(seed=1), "avoid", _config(), seed=3)
    seen = []
    observe = c.task.observe
    c.task.observe = lambda e: (seen.append(e), observe(e))[1]
    odo = Odometry(span=1)
    poses, steps = [], []
    for _ in range(200):
        before = c.obs
        steps.append(c.step())
        odo.update(before, c.obs)
        poses.append((odo.x, odo.y))
    assert len(seen) == 200
    k = c.config.slow_factor
    start = (0.0, 0.0)
    for i in range(0, 200, k):  # SELECT ACTION's periods (the first begins at the start)
        got = sum(e.period_away_mm for e in seen[i:i + k])
        end = poses[i + k - 1]
        assert got == pytest.approx(math.hypot(end[0] - start[0], end[1] - start[1]), abs=1e-6)
        start = end
    assert any(abs(e.away_mm) > 1 for e in seen)
    moved = sum(abs(int(e.after[DIST_L]) - int(e.before[DIST_L])) for e in seen) * ENCODER_MM_PER_PULSE
    assert moved > 100  # the robot drove: the check above is not of zeros


def test_checkpoint_with_net_pay_resumes_exactly():
    cfg = _config(window_cycles=20, cell_fresh_evals=50, go_ahead=B.GoAheadConfig(net_pay=0.8, cell_pay=40.0),
                  avoid_task=AvoidTaskConfig(net_pay=0.02, cell_pay=1.0))
    full = OnlineController(make_env("default"), "avoid", cfg, seed=4)
    full.run(60)
    first = OnlineController(make_env("default"), "avoid", cfg, seed=4)
    first.run(27)
    state = json.loads(json.dumps(first.state_dict()))
    first.env.close()
    resumed = OnlineController.from_state_dict(make_env("default"), state)
    resumed.run(33)
    assert resumed.measures() == full.measures()
    assert (resumed.odometry.x, resumed.odometry.y) == (full.odometry.x, full.odometry.y)
    for p, q in zip(resumed.populations + [resumed.select_population],
                    full.populations + [full.select_population]):
        assert [i.fitness for i in p.individuals] == [i.fitness for i in q.individuals]


def test_checkpoint_odometry_passes_the_cli_schema_and_a_bad_one_is_refused(tmp_path):
    from cgps.cli.run import RUN_STATE, _save
    from cgps.gp import checkpoint as C
    c = OnlineController(make_env("empty"), "avoid", _config(), seed=4)
    for _ in range(13):
        c.step()
    p = tmp_path / "odo.ckpt"
    _save(str(p), c, "empty")
    c.env.close()
    state = C.load_checkpoint(p)
    assert len(state["controller"]["odometry"]["contest_from"]) == 2
    C.validate(state, RUN_STATE)
    state["controller"]["odometry"]["pose"] = [0.0, 1.0]
    with pytest.raises(Exception, match="odometry"):
        C.validate(state, RUN_STATE)


def test_cell_pays_go_ahead_and_the_avoid_task():
    run = frame(speeds=(7, 7))
    assert B.GoAhead(B.GoAheadConfig(cell_pay=40.0)).fitness(ev(run, new_cell=True)) == pytest.approx(54.0)
    assert B.GoAhead(B.GoAheadConfig(cell_pay=40.0)).fitness(ev(run)) == pytest.approx(14.0)
    task = CollisionAvoidance(AvoidTaskConfig(cell_pay=1.0, proximity_cost=0.0))
    assert task.observe(ev(run, new_cell=True))[0] == pytest.approx(14 / 40 + 1.0)


def test_new_cells_stop_on_a_spot_and_come_back_when_fresh():
    """A robot driving on enters new cells; one shuttling on a spot (the simulator's signed
    encoders: FakeKhepera's count up either way) enters none after its first pass, until the
    cells are fresh again (cell_fresh_evals)."""
    def cells(commands, fresh):
        c = OnlineController(make_env("empty"), "avoid", _config(cell_fresh_evals=fresh), seed=3)
        got = []
        for cmd in commands:
            before = c.obs
            after = np.asarray(c.env.step(np.array(cmd, dtype=np.float32))[0], dtype=np.int32)
            c.odometry.update(before, after)
            c.obs = after
            got.append(c.odometry.fresh)
        c.env.close()
        return got
    shuttle = [(10, 10)] * 6 + [(-10, -10)] * 6  # 144 mm ahead and back: across a cell's edge
    many = cells(shuttle * 5, 1000)
    assert sum(many[:12]) >= 2 and sum(many[12:]) == 0
    assert sum(cells([(10, 10)] * 12, 1000)) >= 3  # 12 x 24 mm straight on: three or more cells
    assert sum(cells(shuttle * 5, 5)[12:]) > 0  # fresh again after 5 evaluations away
    with pytest.raises(ValueError, match="cell_fresh_evals"):
        ControllerConfig(cell_fresh_evals=0)
