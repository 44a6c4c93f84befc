"""GO AHEAD's opt-in settings from the long-run diagnosis (docs/results.md, "Avoidance, session 7"):
its own contest length, no pay for backing straight away, and the avoid task's pay for backing."""

import numpy as np
import pytest

from cgps.gp.population import GPConfig
from cgps.robot import behaviours as B
from cgps.robot.behaviours import Evaluation
from cgps.robot.controller import POPULATION_SIZE, TOURNAMENT_SIZE, ControllerConfig, OnlineController
from cgps.robot.tasks import AvoidTaskConfig, CollisionAvoidance

from fake_env import FakeKhepera


def frame(prox=0, speeds=(0, 0)):
    f = np.zeros(20, dtype=np.int32)
    f[8:16] = prox
    f[16:18] = speeds
    return f


def ev(before, after):
    return Evaluation(before, after, np.zeros(2, dtype=np.float32), {})


def test_backing_straight_away_earns_no_away_pay_unless_backing_pays():
    near = frame(prox=500)
    back, spin = frame(speeds=(-7, -7)), frame(speeds=(7, -7))
    paid, unpaid = B.GoAhead(), B.GoAhead(B.GoAheadConfig(backing_pays=False))
    pay = 8 * 500 / 100  # the summed proximity's fall times approach_pain
    assert paid.fitness(ev(near, back)) == pytest.approx(-14 + pay)
    assert unpaid.fitness(ev(near, back)) == pytest.approx(-14)
    # a spin away (l + r = 0) and driving ahead out of it are paid as before
    assert unpaid.fitness(ev(near, spin)) == paid.fitness(ev(near, spin)) == pytest.approx(-14 + pay)
    ahead = frame(speeds=(7, 7))
    assert unpaid.fitness(ev(near, ahead)) == paid.fitness(ev(near, ahead)) == pytest.approx(14 + pay)
    # coming closer hurts whichever way the wheels turn
    assert unpaid.fitness(ev(frame(), frame(prox=500, speeds=(-7, -7)))) == pytest.approx(-14 - pay)


def test_avoid_task_backing_pay_scales_what_backing_earns():
    back = ev(frame(), frame(speeds=(-10, -10)))
    ahead = ev(frame(), frame(speeds=(10, 10)))
    r = {pay: CollisionAvoidance(AvoidTaskConfig(backing_pay=pay)).observe(back)[0] for pay in (1.0, 0.0, -1.0)}
    assert r[1.0] == pytest.approx(0.5) and r[0.0] == 0 and r[-1.0] == pytest.approx(-0.5)
    assert CollisionAvoidance(AvoidTaskConfig(backing_pay=-1.0)).observe(ahead)[0] == pytest.approx(0.5)


def test_go_ahead_evals_per_contestant_is_checked():
    with pytest.raises(ValueError, match="evals_per_contestant"):
        B.GoAheadConfig(evals_per_contestant=-1)
    with pytest.raises(ValueError, match="evals_per_contestant"):
        B.GoAheadConfig(evals_per_contestant=2.5)


@pytest.mark.parametrize("own", [0, 2, 8])
def test_go_ahead_contests_last_its_own_evaluations(own):
    """With go_ahead.evals_per_contestant set, GO AHEAD's contestants are in control that many
    evaluations each (AVOID OBSTACLE's keep the controller's); every evaluation is accounted for."""
    cfg = ControllerConfig(gp=GPConfig(size=POPULATION_SIZE, backend="python"), evals_per_contestant=5,
                           go_ahead=B.GoAheadConfig(evals_per_contestant=own))
    c = OnlineController(FakeKhepera(seed=1), "avoid", cfg, seed=3)
    ks = [c._contest_evals(p) for p in range(len(c.primitives))]
    assert ks == [own or 5, 5]
    seen = [0, 0]
    for _ in range(400):
        seen[c.step().primitive] += 1
    unsettled = [0, 0]
    if c._unsettled is not None:
        unsettled[c._unsettled[0]] = ks[c._unsettled[0]] * len(c._unsettled[1].fits)
    for p, pop in enumerate(c.populations):
        pend = c._pending[p]
        pending = 0 if pend is None else ks[p] * len(pend.fits) + pend.n
        assert ks[p] * TOURNAMENT_SIZE * pop.tournaments + unsettled[p] + pending == seen[p]
        assert pend is None or pend.n < ks[p]
