"""FindDarkConfig.follow_in_light: FIND DARK's light inputs carry the wall-follow error, scaled by the light."""
import numpy as np

from cgps.gp.population import Population
from cgps.machine.program import Program
from cgps.robot import behaviours as B

from helpers import light_frame


frame = light_frame


def identity(follow):
    fd = B.FindDark(B.FindDarkConfig(follow_in_light=follow))
    fn = Population(fd.n_inputs, fd.n_outputs, programs=[Program.from_text("r0 = r0 + 0")] * 36)[0].fn
    return lambda fr: fd.action(fn(fd.inputs(fr))).tolist()


def test_off_the_inputs_are_the_light_alone():
    on, off = B.FindDark(B.FindDarkConfig(follow_in_light=True)), B.FindDark(B.FindDarkConfig(follow_in_light=False))
    assert B.FindDarkConfig().follow_in_light
    wall_left = frame(95, prox=(900, 900, 0, 0, 0, 0, 0, 0))
    a, b = on.inputs(wall_left).tolist(), off.inputs(wall_left).tolist()
    assert a[2:] == b[2:]            # the light difference and the free space are untouched
    assert a[0] > b[0] and a[1] < b[1] and a[0] - b[0] == b[1] - a[1]
    assert on.inputs(frame(95)).tolist() == off.inputs(frame(95)).tolist()  # nothing seen: no error


def test_the_identity_program_follows_walls_in_the_light_and_stands_in_the_dark():
    drive, coward = identity(True), identity(False)
    left, right = drive(frame(95))
    assert left == right > 0                                     # open floor: straight on
    left, right = drive(frame(95, prox=(1000, 1000, 0, 0, 0, 0, 0, 0)))  # a wall too near on the left
    assert left > right                                          # it turns right, away from it
    left, right = drive(frame(95, prox=(60, 60, 0, 0, 0, 0, 0, 0)))      # a wall far on the left
    assert left < right                                          # it turns left, toward it
    left, right = drive(frame(95, prox=(0, 0, 900, 900, 0, 0, 0, 0)))    # a wall ahead
    assert left != right                                         # it turns, where the coward drives on
    assert coward(frame(95, prox=(0, 0, 900, 900, 0, 0, 0, 0)))[0] == coward(frame(95))[0]
    assert drive(frame(500, prox=(1000, 1000, 0, 0, 0, 0, 0, 0))) == [0, 0]  # dark: it stands


def ev(amb, prox, speeds):
    before = frame(amb, prox)
    after = frame(amb, prox)
    after[B.SPEED_L], after[B.SPEED_R] = speeds
    return B.Evaluation(before, after, np.array(speeds, dtype=np.float32), {"bumps": 0, "in_contact": False})


def test_follow_gain_pays_driving_along_a_wall_in_the_light_only():
    paid, plain = B.FindDark(B.FindDarkConfig(follow_gain=1.0)), B.FindDark(B.FindDarkConfig(follow_gain=0.0))
    on_line = (0, 700, 0, 0, 0, 0, 0, 0)  # the follower's target reading on the left
    light_along = paid.fitness(ev(95, on_line, (6, 6))) - plain.fitness(ev(95, on_line, (6, 6)))
    light_stand = paid.fitness(ev(95, on_line, (0, 0))) - plain.fitness(ev(95, on_line, (0, 0)))
    dark_along = paid.fitness(ev(500, on_line, (6, 6))) - plain.fitness(ev(500, on_line, (6, 6)))
    assert light_along > 5.0 and light_stand == 0.0 and dark_along == 0.0
    open_fast = paid.fitness(ev(95, (0,) * 8, (20, 20))) - plain.fitness(ev(95, (0,) * 8, (20, 20)))
    assert 0.0 < open_fast < light_along  # straight on in the open pays a share of it


def test_follow_even_turns_as_the_follower_where_one_side_is_darker():
    # a wall near on the left whose side reads dark (its sensors shaded), the right side in the light
    shaded = frame((900, 1000, 85, 0, 0, 0, 0, 0), prox=(360, 480, 340, 270, 95, 95, 0, 0))
    own, even = B.FindDark(B.FindDarkConfig()), B.FindDark(B.FindDarkConfig(follow_even=True))
    a, b = own.inputs(shaded).tolist(), even.inputs(shaded).tolist()
    assert a[2:] == b[2:] and abs(a[0] + a[1] - b[0] - b[1]) <= 1  # the same light in all, the difference kept
    assert b[0] - b[1] > a[0] - a[1] + 40                  # it turns away from the wall; its own hardly
    assert own.inputs(frame(95)).tolist() == even.inputs(frame(95)).tolist()  # an even light: the same
    assert even.inputs(frame(500, prox=(1000, 1000, 0, 0, 0, 0, 0, 0))).tolist()[:2] == [0, 0]  # dark
