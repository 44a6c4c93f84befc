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
    s = B.SeekObstacle(B.SeekObstacleConfig(mode="front")).inputs(crowded_left)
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
    f = B.SeekObstacle(B.SeekObstacleConfig(mode="front")).fitness
    assert f(ev(after=frame(prox=150))) > f(ev(after=frame(prox=0)))
    assert f(ev(after=frame(prox=150), bumps=1)) < f(ev(after=frame(prox=150)))


def side_frame(left=0, right=0, front=0, speeds=(0, 0)):
    f = frame(speeds=speeds)
    f[8], f[13], f[10], f[11] = left, right, front, front
    return f


def test_seek_side_error_input_steers_along_the_nearer_wall():
    """r0 = the nearer side's error (positive: steer right), r1 = -r0: the program
    r0 = r0 + c, r1 = r1 + c is a proportional wall follower on either side."""
    seek = B.SeekObstacle(B.SeekObstacleConfig(mode="side"))
    assert seek.input_names[0] == "side_error"
    target = B.SeekObstacleConfig().side_target
    assert seek.inputs(side_frame(left=target)).tolist()[:2] == [0, 0]
    close_left = seek.inputs(side_frame(left=target + 400))
    assert close_left[0] == 400 >> B.SIDE_SHIFT and close_left[1] == -close_left[0]
    close_right = seek.inputs(side_frame(right=target + 400))
    assert close_right[0] == -(400 >> B.SIDE_SHIFT)  # slow the left motor: turn left, away
    far_right = seek.inputs(side_frame(right=target - 200))
    assert far_right[0] > 0  # too far from a wall on the right: turn right, toward it
    assert seek.inputs(side_frame(front=1023))[2] < -60
    with pytest.raises(ValueError, match="mode"):
        B.SeekObstacle(B.SeekObstacleConfig(mode="sideways"))


def test_seek_side_pays_forward_motion_only_beside_a_wall():
    f = B.SeekObstacle(B.SeekObstacleConfig(mode="side")).fitness
    beside = f(ev(after=side_frame(left=500, speeds=(8, 8))))
    assert beside == pytest.approx(16.0)
    assert f(ev(after=side_frame(right=500, speeds=(8, 8)))) == beside
    assert f(ev(after=side_frame(left=20, speeds=(8, 8)))) == 0.0  # lost: nothing
    assert f(ev(after=side_frame(left=1023, speeds=(8, 8)))) == 0.0  # touching: nothing
    assert f(ev(after=side_frame(left=500, speeds=(-8, -8)))) == 0.0  # backing away does not pay
    assert f(ev(after=side_frame(left=500, speeds=(8, 8), front=800))) < beside  # heading into a wall
    assert f(ev(after=side_frame(left=500, speeds=(8, 8)), bumps=1)) < 0
    assert f(ev(after=side_frame(left=500), in_contact=True)) < f(ev(after=side_frame(left=500)))


def follow_frame(left=0, right=0, front=0, speeds=(0, 0)):
    f = frame(speeds=speeds)
    f[8], f[9], f[12], f[13], f[10], f[11] = left, left, right, right, front, front
    return f


def test_seek_follow_inputs_make_the_identity_a_wall_follower():
    """r0 = base + e, r1 = base - e: the program that passes them to the motors drives on in the
    open, holds the target reading beside a wall on either side and turns away from a wall ahead."""
    seek = B.SeekObstacle()
    c = B.SeekObstacleConfig()
    assert c.mode == "follow" and seek.input_names[0] == "follow_error"

    def motors(f):
        return B.motor_speeds(seek.inputs(f)[:2]).tolist()

    ahead = [c.follow_base >> 3] * 2
    assert motors(follow_frame()) == ahead  # nothing seen: straight on
    assert motors(follow_frame(left=c.follow_target)) == ahead  # on the line: straight on
    near_l, far_l = motors(follow_frame(left=1000)), motors(follow_frame(left=200))
    assert near_l[0] > near_l[1] and far_l[0] < far_l[1]  # wall on the left: away when near, toward when far
    near_r, far_r = motors(follow_frame(right=1000)), motors(follow_frame(right=200))
    assert near_r[0] < near_r[1] and far_r[0] > far_r[1]
    wall_ahead = motors(follow_frame(left=c.follow_target, front=600))
    assert wall_ahead[0] > 0 > wall_ahead[1]  # a wall ahead with one on the left: spin right, away
    assert B.follow_error(follow_frame(left=1023, front=1023), c.follow_target, c.follow_front) == B.FOLLOW_CLIP >> 3


def test_seek_follow_pays_motion_along_the_target_line():
    f = B.SeekObstacle().fitness
    c = B.SeekObstacleConfig()
    on_line = f(ev(after=follow_frame(left=c.follow_target, speeds=(6, 6))))
    assert on_line == pytest.approx(12.0)
    assert f(ev(after=follow_frame(left=c.follow_target, speeds=(9, 3)))) == on_line  # a zig-zag pays
    assert 0 < f(ev(after=follow_frame(left=300, speeds=(6, 6)))) < on_line  # off the line: less
    assert f(ev(after=follow_frame(left=c.follow_target, speeds=(-6, 6)))) == 0.0  # spinning: nothing
    assert f(ev(after=follow_frame(left=c.follow_target, speeds=(-6, -6)))) == 0.0  # backing: nothing
    assert f(ev(after=follow_frame(speeds=(6, 6)))) == pytest.approx(c.follow_outside * 12)  # the open
    assert f(ev(after=follow_frame(left=c.follow_target, front=800, speeds=(6, 6)))) < on_line
    assert f(ev(after=follow_frame(left=c.follow_target), in_contact=True)) < 0
    assert f(ev(after=follow_frame(left=c.follow_target, speeds=(6, 6)), bumps=1)) < 0


def test_seek_follow_pays_no_more_than_the_followers_own_speed():
    """follow_cap: a fast curve crossing the target line earns what the follower on it earns, not more."""
    c = B.SeekObstacleConfig()
    on_line = follow_frame(left=c.follow_target, speeds=(6, 6))
    fast = follow_frame(left=c.follow_target, speeds=(20, 6))
    capped, uncapped = B.SeekObstacle().fitness, B.SeekObstacle(B.SeekObstacleConfig(follow_cap=False)).fitness
    assert capped(ev(after=fast)) == capped(ev(after=on_line)) == pytest.approx(2 * (c.follow_base >> 3))
    assert uncapped(ev(after=fast)) == pytest.approx(26.0)


def test_seek_follow_gain_and_noise_floor():
    """follow_shift sets the identity follower's gain; readings at or below follow_floor are nothing."""
    c = B.SeekObstacleConfig()
    near = follow_frame(left=1023)
    assert B.follow_error(near, c.follow_target, c.follow_front, 4) == (1023 - c.follow_target) >> 4
    assert B.follow_error(near, c.follow_target, c.follow_front, 3) == (1023 - c.follow_target) >> 3
    noise = follow_frame(left=9, right=5)
    assert B.follow_error(noise, c.follow_target, c.follow_front, 4, floor=16) == 0  # nothing: drive on
    assert B.follow_error(noise, c.follow_target, c.follow_front, 4, floor=0) < 0  # a wall far on the left
    assert B.follow_closeness(noise, c.follow_target, c.follow_front, c.follow_tolerance, floor=16) is None
    seek = B.SeekObstacle(B.SeekObstacleConfig(follow_floor=16))
    assert B.motor_speeds(seek.inputs(noise)[:2]).tolist() == [c.follow_base >> 3] * 2
    with pytest.raises(ValueError, match="follow_shift"):
        B.SeekObstacle(B.SeekObstacleConfig(follow_shift=40))


def test_find_dark_rewards_darkness_and_its_gradient():
    f = B.FindDark().fitness
    dark, bright = frame(amb=480), frame(amb=60)
    assert f(ev(before=dark, after=dark)) > f(ev(before=bright, after=bright))
    assert f(ev(before=bright, after=frame(amb=200))) > f(ev(before=frame(amb=200), after=bright))


def test_find_dark_light_inputs_make_the_identity_a_coward():
    """Light in (about 76 in the room, 0 in the dark), uncrossed: the program that passes r0, r1 to
    the motors drives ahead in the light, turns toward the darker side and stands in the dark."""
    fd = B.FindDark()
    room, dark = fd.inputs(frame(amb=95)), fd.inputs(frame(amb=500))
    assert room[0] == room[1] == (3 * 500 - 3 * 95) >> B.LIGHT_SHIFT and room[2] == 0
    assert dark[0] == dark[1] == 0
    assert fd.inputs(frame(amb=900))[0] == 0  # never negative (a reading above the dark level)
    identity = fd.action
    assert identity(room).tolist() == [room[0] >> B.OUTPUT_SHIFT] * 2 and identity(room)[0] > 0
    assert identity(dark).tolist() == [0, 0]
    right_darker = frame(amb=95)
    right_darker[3:6] = 400
    x = fd.inputs(right_darker)
    assert x[0] > x[1] and x[2] > 0  # the left motor runs faster: it turns right, toward the dark
    # r3 is the free space on the right (crossed): a wall on the right slows the left motor
    wall_right = frame(amb=95)
    wall_right[8 + 3:8 + 6] = 1023
    assert fd.inputs(wall_right)[3] < -60 < 60 < fd.inputs(wall_right)[4]


def test_find_dark_free_space_by_the_light():
    """free_by_light: the free-space inputs are scaled by the summed light inputs, 0 in the dark
    (every input about 0 there, walls or not), about 1.2 times the free space in the room light."""
    plain, gated = B.FindDark(), B.FindDark(B.FindDarkConfig(free_by_light=True))
    assert not B.FindDarkConfig().free_by_light
    wall = frame(amb=95, prox=600)
    x, y = plain.inputs(wall), gated.inputs(wall)
    assert x[:3].tolist() == y[:3].tolist()
    g = int(x[0]) + int(x[1])
    assert y[3:].tolist() == [(int(v) * g) >> B.FREE_BY_LIGHT for v in x[3:]]
    assert 1.1 < y[3] / x[3] < 1.3
    dark_wall = frame(amb=B.AMB_DARK, prox=600)
    assert gated.inputs(dark_wall).tolist() == [0] * 6 and plain.inputs(dark_wall)[3:].tolist() != [0, 0, 0]


def test_find_dark_pays_standing_in_the_dark():
    f = B.FindDark().fitness
    dark = frame(amb=500)
    stood = f(ev(before=dark, after=dark))
    drove = f(ev(before=dark, after=frame(amb=500, speeds=(10, 10))))
    assert stood - drove == pytest.approx(B.FindDarkConfig().still_gain * 0.5)
    # in the light standing earns nothing extra: exploring pays there
    room = frame(amb=95)
    assert f(ev(before=room, after=frame(amb=95, speeds=(10, 10)))) > f(ev(before=room, after=room))
    off = B.FindDark(B.FindDarkConfig(still_gain=0.0)).fitness
    assert off(ev(before=dark, after=dark)) == pytest.approx(stood - B.FindDarkConfig().still_gain)


def test_find_dark_pays_in_the_dark_on_the_light_sensors_and_wheels_alone():
    """With pain_in_dark 0, a contestant standing in the dark against a wall beats one driving past
    it whatever the bumps and the nearness; in the light the pains count in full."""
    c = B.FindDarkConfig(pain_in_dark=0.0)
    f = B.FindDark(c).fitness
    dark = frame(amb=B.AMB_DARK)
    pressed = frame(amb=B.AMB_DARK, prox=1023)
    assert f(ev(before=dark, after=pressed, bumps=1, in_contact=True)) == pytest.approx(f(ev(before=dark, after=dark)))
    assert f(ev(before=pressed, after=pressed, bumps=2)) > f(ev(before=dark, after=frame(amb=B.AMB_DARK, speeds=(10, 10))))
    room = frame(amb=B.AMB_BRIGHT)
    full = B.FindDark().fitness
    assert f(ev(before=room, after=room, bumps=1)) == pytest.approx(full(ev(before=room, after=room, bumps=1)))
    assert f(ev(before=room, after=room, bumps=1)) < f(ev(before=room, after=room)) - c.bump_pain * 0.99
    # still_from: standing pays only where it is darker than that (the room light pays nothing)
    g = B.FindDark(B.FindDarkConfig(still_from=0.3)).fitness
    lit = frame(amb=95)  # the room light: darkness (95 - 50) / 450 = 0.1
    darkness = (95 - B.AMB_BRIGHT) / (B.AMB_DARK - B.AMB_BRIGHT)
    assert f(ev(before=lit, after=lit)) - g(ev(before=lit, after=lit)) == pytest.approx(c.still_gain * darkness)
    assert g(ev(before=dark, after=dark)) == pytest.approx(f(ev(before=dark, after=dark)))  # full dark: all of it
    with pytest.raises(ValueError, match="still_from"):
        B.FindDarkConfig(still_from=1.0)
    # contact_in_dark: standing pressed against a wall in the dark costs the contact pain, free does not
    h = B.FindDark(B.FindDarkConfig(contact_in_dark=True)).fitness
    assert h(ev(before=pressed, after=pressed, in_contact=True)) == pytest.approx(
        f(ev(before=pressed, after=pressed, in_contact=True)) - c.contact_pain)
    assert h(ev(before=dark, after=dark)) == pytest.approx(f(ev(before=dark, after=dark)))


def test_go_ahead_wants_full_speed_straight():
    f = B.GoAhead().fitness
    assert f(ev(after=frame(speeds=(20, 20)))) == 40
    assert f(ev(after=frame(speeds=(20, 10)))) < 40
    assert f(ev(after=frame(speeds=(-20, -20)))) < 0


def test_go_ahead_pays_for_getting_away_and_feels_coming_closer():
    g = B.GoAhead()  # approach_pain 1/100, away_pays: the defaults
    far, near = frame(prox=0, speeds=(7, 7)), frame(prox=500, speeds=(7, 7))
    assert g.fitness(ev(before=far, after=far)) == 14  # nothing changed: the pleasure alone
    closer, away = g.fitness(ev(before=far, after=near)), g.fitness(ev(before=near, after=far))
    assert closer == pytest.approx(14 - 8 * 500 / 100) and away == pytest.approx(14 + 8 * 500 / 100)
    # the level of nearness costs nothing (prox_pain 0): near and staying near is the pleasure alone
    assert g.fitness(ev(before=near, after=near)) == 14
    off = B.GoAhead(B.GoAheadConfig(approach_pain=0.0))
    assert off.fitness(ev(before=far, after=near)) == off.fitness(ev(before=near, after=far)) == 14
    no_pay = B.GoAhead(B.GoAheadConfig(away_pays=False))
    assert no_pay.fitness(ev(before=near, after=far)) == 14 and no_pay.fitness(ev(before=far, after=near)) < 14
    level = B.GoAhead(B.GoAheadConfig(approach_pain=0.0, prox_pain=1 / 400))
    assert level.fitness(ev(before=near, after=near)) == pytest.approx(14 - 8 * 500 / 400)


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
    g = B.GoAhead(B.GoAheadConfig(stall_as="touching"))
    clear = g.inputs(frame(prox=0, speeds=(7, 7)))
    assert clear.tolist() == [63, 63, 63]
    stalled = g.inputs(frame(prox=0, speeds=(0, 0)))  # pressed against a wall the IR misses
    assert stalled.tolist() == [-B.FREE_HALF] * 3
    behind = frame(prox=0, speeds=(0, 0))
    behind[14:16] = 1023  # the rear sensors see what stops it: the IR's view stays
    assert g.inputs(behind).tolist() == clear.tolist()
    assert B.stalled(frame(speeds=(0, 0))) and not B.stalled(frame(speeds=(0, 3)))
    off = B.GoAhead(B.GoAheadConfig(feel_stall=False))
    assert off.inputs(frame(prox=0, speeds=(0, 0))).tolist() == clear.tolist()


def test_go_ahead_can_feel_a_stall_as_a_turn_whatever_the_rear():
    g = B.GoAhead()  # the default reading
    assert g.config.stall_as == "turn"
    turn = [B.FREE_HALF - 1, -B.FREE_HALF, -B.FREE_HALF]  # right clear, left and front touching
    assert g.inputs(frame(prox=0, speeds=(0, 0))).tolist() == turn
    behind = frame(prox=0, speeds=(0, 0))
    behind[14:16] = 1023  # pressed from behind: turning frees it too
    assert g.inputs(behind).tolist() == turn
    assert g.inputs(frame(prox=0, speeds=(7, 7))).tolist() == [63, 63, 63]
    # the crossed vehicle (left motor = free right, right motor = free left) spins on the spot
    left, right = B.motor_speeds(np.array(turn[:2]) * 8).tolist()
    assert left > 0 > right
    with pytest.raises(ValueError, match="stall_as"):
        B.GoAheadConfig(stall_as="sideways")


def test_go_ahead_steer_and_inner_inputs_drive_ahead_in_a_passage_and_turn_from_the_nearer_side():
    crossed, steer = B.GoAhead(B.GoAheadConfig(sides="crossed")), B.GoAhead(B.GoAheadConfig(sides="steer"))
    assert B.GoAhead().config.sides == "inner"
    passage = frame(prox=0, speeds=(5, 5))
    passage[8:16] = [700, 0, 0, 0, 0, 700, 0, 0]  # walls beside, the front clear: a narrow passage
    r, l, f = crossed.inputs(passage).tolist()
    assert r == l < 0 < f  # the crossed identity program backs out of it
    sr, sl, sf = steer.inputs(passage).tolist()
    assert sr == sl == sf == f  # the steer identity program drives ahead through it
    right_wall = frame(prox=0, speeds=(5, 5))
    right_wall[8:16] = [0, 0, 0, 0, 0, 1023, 0, 0]
    left, right = B.motor_speeds(steer.inputs(right_wall)[:2] * 8).tolist()
    assert right > left  # it turns away from the wall on its right (to the left)
    turn = [B.FREE_HALF - 1, -B.FREE_HALF, -B.FREE_HALF]
    assert steer.inputs(frame(prox=0, speeds=(0, 0))).tolist() == turn  # a stall still reads a turn
    inner = B.GoAhead()
    assert inner.inputs(passage).tolist() == [f, f, f]  # ahead through the passage
    # one side crowded, the other and the front clear: the crossed reading itself
    assert inner.inputs(right_wall).tolist() == crossed.inputs(right_wall).tolist()
    left_post = frame(prox=0, speeds=(5, 5))
    left_post[8:16] = [0, 900, 0, 0, 0, 0, 0, 0]
    assert inner.inputs(left_post).tolist() == crossed.inputs(left_post).tolist()
    assert inner.inputs(frame(prox=0, speeds=(0, 0))).tolist() == turn
    with pytest.raises(ValueError, match="sides"):
        B.GoAheadConfig(sides="uncrossed")
