"""The behaviours: inputs from the sensor frame, output mapping, fitness, the extension point."""

import numpy as np
import pytest

from cgps.robot import behaviours as B
from cgps.robot.behaviours import Evaluation


def frame(amb=100, prox=0, speeds=(0, 0), dist=(0, 0)):
    f = np.zeros(20, dtype=np.int32)
    f[0:8] = amb
    f[8:16] = prox
    f[16:18] = speeds
    f[18:20] = dist
    return f


def ev(before=None, after=None, action=(0, 0), **info):
    return Evaluation(frame() if before is None else before, frame() if after is None else after,
                      np.asarray(action, dtype=np.float32), info)


@pytest.mark.parametrize("name", B.DEFAULT_PRIMITIVES)
def test_primitive_inputs_are_3_to_6_int32(name):
    p = B.get_primitive(name)
    rng = np.random.default_rng(1)
    for _ in range(50):
        f = np.concatenate([rng.integers(0, 1024, 16), rng.integers(-20, 21, 2),
                            rng.integers(-2**31, 2**31 - 1, 2)]).astype(np.int32)
        x = p.inputs(f)
        assert x.dtype == np.int32 and x.shape == (p.n_inputs,)
    assert 3 <= p.n_inputs <= 6
    assert p.n_outputs == 2


def test_motor_speeds_clip_two_registers():
    assert B.motor_speeds(np.array([40, -56], dtype=np.int32)).tolist() == [5, -7]
    assert B.motor_speeds(np.array([7, -1], dtype=np.int32)).tolist() == [0, -1]  # >> 3 floors
    assert B.motor_speeds(np.array([2**31 - 1, -2**31], dtype=np.int32)).tolist() == [20, -20]
    assert B.motor_speeds(np.array([168, -168, 99], dtype=np.int32)).tolist() == [20, -20]


def test_free_space_is_signed_and_crossed_for_avoid():
    clear, crowded_left = frame(prox=0), frame(prox=0)
    crowded_left[8:11] = 1023
    left, right, front, rear = B.free_space(clear)
    assert left > 60 and right > 60 and front > 0 and rear > 0
    left, right, _, _ = B.free_space(crowded_left)
    assert left < -60 and right > 60
    # AVOID feeds the right side first: r0 (left motor) follows the right side's free space
    a = B.AvoidObstacle().inputs(crowded_left)
    assert a[0] > 60 and a[1] < -60
    s = B.SeekObstacle().inputs(crowded_left)
    assert s[0] < -60 and s[1] > 60


def test_avoid_fitness_pain_and_pleasure():
    f = B.AvoidObstacle().fitness
    fast = f(ev(after=frame(speeds=(20, 20))))
    slow = f(ev(after=frame(speeds=(5, 5))))
    turning = f(ev(after=frame(speeds=(20, -20))))
    near = f(ev(after=frame(speeds=(20, 20), prox=800)))
    bump = f(ev(after=frame(speeds=(20, 20)), bumps=1))
    assert fast > slow > turning
    assert fast > near and fast > bump
    # the measured speeds count, not the commands: stalled against a wall earns nothing
    assert f(ev(after=frame(speeds=(0, 0)), action=(20, 20))) == f(ev(after=frame()))


def test_seek_is_the_inverse_of_avoid_on_proximity():
    f = B.SeekObstacle().fitness
    assert f(ev(after=frame(prox=150))) > f(ev(after=frame(prox=0)))
    assert f(ev(after=frame(prox=150), bumps=1)) < f(ev(after=frame(prox=150)))


def test_find_dark_rewards_darkness_and_its_gradient():
    f = B.FindDark().fitness
    dark, bright = frame(amb=480), frame(amb=60)
    assert f(ev(before=dark, after=dark)) > f(ev(before=bright, after=bright))
    assert f(ev(before=bright, after=frame(amb=200))) > f(ev(before=frame(amb=200), after=bright))


def test_go_ahead_wants_full_speed_straight():
    f = B.GoAhead().fitness
    assert f(ev(after=frame(speeds=(20, 20)))) == 40
    assert f(ev(after=frame(speeds=(20, 10)))) < 40
    assert f(ev(after=frame(speeds=(-20, -20)))) < 0


def test_select_action_inputs_and_choice():
    prims = tuple(B.get_primitive(n) for n in B.DEFAULT_PRIMITIVES)
    s = B.SelectAction(prims)
    assert s.n_inputs == 6 and s.n_outputs == 4
    x = s.inputs(frame(prox=100, amb=300), [40.0, None, -1e9, 2.5])
    # each fitness times its primitive's fitness_scale (FIND DARK: 4)
    assert x.tolist() == [40, 0, -B.FITNESS_INPUT_MAX, round(2.5 * B.FindDark.fitness_scale),
                          (6 * 100) >> 6, (8 * 300) >> 5]
    assert s.choose(np.array([1, 9, 9, -3], dtype=np.int32)) == 1
    assert s.choose(np.array([-5, -9, -1, -3], dtype=np.int32)) == 2
    with pytest.raises(ValueError):
        B.SelectAction(())


def test_register_primitive_extension_point():
    @B.register_primitive
    class Spin(B.Primitive):
        name = "test_spin"
        input_names = ("front", "left", "right")

        def inputs(self, frame):
            p = frame[B.PROX]
            return np.array([p[2] + p[3], p[0], p[5]], dtype=np.int32)

        def fitness(self, ev):
            return abs(float(ev.action[0]) - float(ev.action[1]))

    try:
        assert isinstance(B.get_primitive("test_spin"), Spin)
        assert B.get_primitive("test_spin").n_inputs == 3
    finally:
        del B.PRIMITIVES["test_spin"]
    with pytest.raises(ValueError, match="unknown primitive"):
        B.get_primitive("test_spin")
    with pytest.raises(TypeError):
        B.register_primitive(int)

    class Nameless(B.Primitive):
        input_names = ("a",)
    with pytest.raises(ValueError, match="name"):
        B.register_primitive(Nameless)


def test_go_ahead_feels_a_stall_as_touching_unless_the_rear_is_crowded():
    g = B.GoAhead()
    clear = g.inputs(frame(prox=0, speeds=(7, 7)))
    assert clear.tolist() == [63, 63, 63]
    stalled = g.inputs(frame(prox=0, speeds=(0, 0)))  # pressed against a wall the IR misses
    assert stalled.tolist() == [-B.FREE_HALF] * 3
    behind = frame(prox=0, speeds=(0, 0))
    behind[14:16] = 1023  # the rear sensors see what stops it: the IR's view stays
    assert g.inputs(behind).tolist() == clear.tolist()
    assert B.stalled(frame(speeds=(0, 0))) and not B.stalled(frame(speeds=(0, 3)))
