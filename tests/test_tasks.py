"""The tasks' SELECT ACTION rewards and window measures (cgps.robot.tasks)."""

import numpy as np
import pytest

from cgps.robot import tasks as T
from cgps.robot.behaviours import Evaluation
from cgps.robot.controller import ControllerConfig


def frame(amb=100, speeds=(0, 0)):
    f = np.zeros(20, dtype=np.int32)
    f[0:8] = amb
    f[16:18] = speeds
    return f


def ev(dark_time, amb_before=100, amb_after=100, bumps=0):
    return Evaluation(frame(amb_before), frame(amb_after), np.zeros(2, dtype=np.float32),
                      {"dark_time": dark_time, "bumps": bumps})


def test_hide_in_dark_pays_the_change_of_the_time_in_the_dark():
    t = T.HideInDark(T.DarkTaskConfig(still_pay=0.0))
    enter, measure, _ = t.observe(ev(0.3, 100, 450))
    stay, _, _ = t.observe(ev(0.3, 450, 450))
    leave, _, _ = t.observe(ev(0.0, 450, 100))
    assert measure == 0.3
    assert enter == pytest.approx(10 * 0.3 + 350 / 50) and stay == 0.0
    assert leave == pytest.approx(-(10 * 0.3 + 350 / 50))
    t.reset()
    assert t.observe(ev(0.3, 450, 450))[0] == pytest.approx(3.0)  # a new run: the dark is new


def test_hide_in_dark_pays_standing_in_the_dark():
    still = T.DarkTaskConfig().still_pay
    assert still > 0
    t = T.HideInDark(T.DarkTaskConfig(follow_pay=0.0))  # (the follow pay: its own test)
    t.observe(ev(0.3, 450, 450))
    stood = t.observe(ev(0.3, 450, 450))[0]
    drove = t.observe(Evaluation(frame(450), frame(450, speeds=(10, 10)), np.zeros(2, dtype=np.float32),
                                 {"dark_time": 0.3}))[0]
    assert stood == pytest.approx(still * 0.3) and drove == pytest.approx(still * 0.3 * 0.5)
    assert t.observe(ev(0.0, 100, 100))[0] == pytest.approx(-3.0)  # standing in the light: nothing


def test_hide_in_dark_follow_pay_pays_driving_along_a_wall_in_the_light():
    def along(amb, speeds):
        before, after = frame(amb), frame(amb, speeds)
        before[8], after[8] = 700, 700  # the wall follower's target reading on the left
        return Evaluation(before, after, np.array(speeds, dtype=np.float32), {"dark_time": 0.0})

    assert T.DarkTaskConfig().follow_pay > 0.0
    paid, plain = T.HideInDark(T.DarkTaskConfig(follow_pay=0.5)), T.HideInDark(T.DarkTaskConfig(follow_pay=0.0))
    from cgps.robot.behaviours import AMB_BRIGHT

    gain = paid.observe(along(AMB_BRIGHT, (6, 6)))[0] - plain.observe(along(AMB_BRIGHT, (6, 6)))[0]
    assert gain == pytest.approx(0.5 * 12)                       # all of the follower's own speed
    assert paid.observe(along(95, (0, 0)))[0] == plain.observe(along(95, (0, 0)))[0]  # standing: none
    assert paid.observe(along(500, (6, 6)))[0] == plain.observe(along(500, (6, 6)))[0]  # dark: none


def test_the_dark_tasks_select_margin_becomes_select_actions_replace_margin():
    """dark_task.select_margin is SELECT ACTION's replace_margin in the dark task (its close matches
    are draws); the primitives' populations and the other tasks keep theirs; an explicit select_gp wins."""
    from cgps import common
    from cgps.gp.population import GPConfig
    m = T.DarkTaskConfig().select_margin
    assert m > 0
    c = ControllerConfig.for_task("dark")
    assert c.select_gp.replace_margin == m and c.gp.replace_margin == 0.0
    assert c.select_gp.size == c.gp.size
    set3 = common.override(ControllerConfig(), ["dark_task.select_margin=3"])
    assert ControllerConfig.for_task("dark", set3).select_gp.replace_margin == 3.0
    assert ControllerConfig.for_task("avoid", set3).select_gp.replace_margin == 0.0
    own = ControllerConfig(select_gp=GPConfig(size=8))
    assert ControllerConfig.for_task("dark", own).select_gp == GPConfig(size=8)


def test_hide_in_dark_leaves_bumps_to_the_primitives_by_default():
    t = T.HideInDark()
    assert t.observe(ev(0.0, bumps=2))[0] == 0.0
    t = T.HideInDark(T.DarkTaskConfig(bump_cost=50.0))
    assert t.observe(ev(0.0, bumps=2))[0] == -100.0
    with pytest.raises(TypeError):
        T.HideInDark(T.AvoidTaskConfig())


def test_only_the_dark_task_repicks_with_wall_following():
    """SELECT ACTION chooses at every evaluation in the dark task (it must stop on entering a dark
    place) and in wall following; once per period in collision avoidance."""
    assert {t: ControllerConfig.for_task(t).repick for t in T.TASKS} == {"avoid": False, "dark": True,
                                                                          "wall": True}


def test_wall_task_select_action_sees_no_fitness_and_ties_go_to_seek():
    """In the wall task SEEK OBSTACLE is listed first (ties go to it) and SELECT ACTION's fitness inputs
    read 0 (a stale last fitness locked the choice); the other tasks show the fitness values."""
    from cgps.robot.controller import OnlineController, make_env

    assert {t: ControllerConfig.for_task(t).select_fitness for t in T.TASKS} == {"avoid": True, "dark": True,
                                                                                  "wall": False}
    assert ControllerConfig.for_task("wall").primitives[0] == "seek_obstacle"
    for task, shown in (("wall", False), ("avoid", True)):
        c = OnlineController(make_env("empty"), task, seed=1000)
        seen = []
        inputs = c.selector.inputs
        c.selector.inputs = lambda frame, last=None: (seen.append(last), inputs(frame, last))[1]
        for _ in range(30):
            c.step()
        c.env.close()
        assert any(f is not None for f in c.last_fitness)
        assert all((f is not None) == shown for f in seen)


def test_select_actions_ties_go_to_find_dark_in_the_dark_task():
    from cgps.robot.behaviours import SelectAction, get_primitive

    names = ControllerConfig.for_task("dark").primitives
    s = SelectAction(tuple(get_primitive(n) for n in names))
    assert names[s.choose(np.array([7, 7], dtype=np.int32))] == "find_dark"
    assert names[s.choose(np.array([7, 8], dtype=np.int32))] == "avoid_obstacle"


def wall_ev(distance, speeds=(8, 8), bumps=0, contact=False):
    return Evaluation(frame(), frame(speeds=speeds), np.zeros(2, dtype=np.float32),
                      {"wall_distance": distance, "bumps": bumps, "in_contact": contact})


def test_wall_task_exit_and_contact_costs():
    old = T.WallFollowing()
    assert old.observe(wall_ev(20.0))[0] == 16.0  # forward motion in the band
    reward, exited, _ = old.observe(wall_ev(60.0))
    assert exited == 1.0 and reward == pytest.approx(0.1 * 16 - 200)  # exit_cost 200
    assert old.observe(wall_ev(20.0, contact=True))[0] == 16.0  # contact_cost 0: the old reward
    t = T.WallFollowing(T.WallTaskConfig(exit_cost=40.0, contact_cost=20.0))
    t.observe(wall_ev(20.0))
    assert t.observe(wall_ev(60.0))[0] == pytest.approx(0.1 * 16 - 40)
    assert t.observe(wall_ev(20.0, speeds=(0, 0), bumps=1, contact=True))[0] == -220.0


def test_wall_task_pays_a_zig_zag_along_the_wall():
    """pay_ahead (the default): l + r of the measured wheels, so a follower zig-zagging in the band is
    paid for its progress; forward_straight (2 x min) paid it 4 of 14; spinning and backing pay 0."""
    t = T.WallFollowing()
    assert t.observe(wall_ev(20.0, speeds=(12, 2)))[0] == 14.0
    assert t.observe(wall_ev(20.0, speeds=(-6, 6)))[0] == 0.0
    assert t.observe(wall_ev(20.0, speeds=(-6, -6)))[0] == 0.0
    old = T.WallFollowing(T.WallTaskConfig(pay_ahead=False))
    assert old.observe(wall_ev(20.0, speeds=(12, 2)))[0] == 4.0
