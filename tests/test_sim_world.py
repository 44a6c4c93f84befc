"""The world: collisions counted as bumps, no tunnelling, moving obstacles, lifting the robot, physics mode."""
import math

import numpy as np
import pytest

import cgps_sim
from cgps_sim import khepera as K

R = K.BODY_RADIUS_MM
INNER = 10.0  # the empty box's walls' inner faces are at 10 and 590 mm


def _box(extra_walls=(), size=600, **kw):
    s = size
    walls = [{"from": [5, 5], "to": [s - 5, 5]}, {"from": [s - 5, 5], "to": [s - 5, s - 5]},
             {"from": [s - 5, s - 5], "to": [5, s - 5]}, {"from": [5, s - 5], "to": [5, 5]}]
    return dict({"name": "box", "size": [s, s], "walls": walls + list(extra_walls),
                 "start": {"position": [s / 2, s / 2], "heading": 0}}, **kw)


@pytest.mark.parametrize("cache", [True, False])
def test_scripted_drive_into_a_wall_counts_bumps(cache):
    env = cgps_sim.KheperaEnv(arena="empty", ticks_per_step=10, noise=False, clearance_cache=cache)
    env.reset(seed=0, options={"pose": (300.0, 300.0, 0.0)})  # facing the east wall, 262.5 mm away
    infos = []
    for _ in range(30):  # 3 s at full speed: 480 mm, into the wall
        _, _, _, _, info = env.step([20, 20])
        infos.append(info)
        assert env.unwrapped.pose[0] <= 590.0 - R + 1e-9
    assert sum(i["bumps"] for i in infos) == 1
    assert infos[-1]["collisions"] == 1 and infos[-1]["in_contact"]
    assert infos[-1]["wall_distance"] < 1.6  # stopped within one tick's travel of the wall
    first = next(k for k, i in enumerate(infos) if i["bumps"])
    assert first == 16  # 262.5 mm at 1.6 mm per tick: contact in the 165th tick
    obs, *_ = env.step([20, 20])
    assert obs[K.SPEED_LEFT] == 0 and obs[K.SPEED_RIGHT] == 0  # the wheels stall
    # pushing on does not count again; backing off and coming back does
    for _ in range(5):
        _, _, _, _, info = env.step([20, 20])
        assert info["bumps"] == 0
    for _ in range(5):
        _, _, _, _, info = env.step([-10, -10])
    assert not info["in_contact"]
    for _ in range(10):
        _, _, _, _, info = env.step([20, 20])
    assert info["collisions"] == 2


def test_turning_against_a_wall_is_one_bump():
    env = cgps_sim.KheperaEnv(arena="empty", ticks_per_step=5, noise=False)
    env.reset(seed=0, options={"pose": (590.0 - R - 0.5, 300.0, 0.0)})
    total = 0
    for k in range(40):
        _, _, _, _, info = env.step([20, 20] if k % 2 == 0 else [-10, 10])
        total += info["bumps"]
    assert total == 1


def test_no_tunnelling_through_a_thin_wall_at_full_speed():
    arena = _box(extra_walls=[{"from": [400, 20], "to": [400, 580], "thickness": 2}])
    for max_speed in (20, 127):
        env = cgps_sim.KheperaEnv(arena=arena, ticks_per_step=30, noise=False, max_speed=max_speed)
        env.reset(seed=0, options={"pose": (300.0, 300.0, 0.0)})
        for _ in range(20):
            _, _, _, _, info = env.step([max_speed, max_speed])
            assert env.unwrapped.pose[0] < 399.0 - R + 1e-9
        assert info["collisions"] == 1


def test_collisions_random_drive_never_overlap():
    env = cgps_sim.KheperaEnv(arena="cluttered", ticks_per_step=3, seed=4)
    env.reset()
    rng = np.random.default_rng(4)
    from cgps_sim.arena import point_clearance_2d
    for _ in range(300):
        fwd, turn = rng.uniform(8, 20), rng.uniform(-8, 8)
        _, _, _, _, info = env.step([fwd + turn, fwd - turn])
        assert point_clearance_2d(env.unwrapped.arena, info["pose"][:2]) >= R - 1e-6
        assert info["wall_distance"] == pytest.approx(point_clearance_2d(env.unwrapped.arena, info["pose"][:2]) - R,
                                                      abs=0.05)
    assert info["collisions"] > 0


def test_move_obstacle_and_lift_to_keep_counters():
    env = cgps_sim.KheperaEnv(arena="default", ticks_per_step=10, noise=False)
    env.reset(seed=0, options={"pose": (720.0, 150.0, math.pi / 2)})  # below the block, facing it
    u = env.unwrapped
    before = u.sensor_values(noise=False)[1]
    u.move_obstacle("block", 0.0, -15.0)  # towards the robot, 6 mm from it
    after = u.sensor_values(noise=False)[1]
    assert max(after[2], after[3]) > max(before[2], before[3]) + 100
    with pytest.raises(ValueError, match="on the robot"):
        u.move_obstacle("block", 0.0, -30.0)
    with pytest.raises(KeyError):
        u.move_obstacle("nope", 1.0, 1.0)
    u.move_obstacle(0, 0.0, 15.0)  # by index: back where it was
    assert np.allclose(u.sensor_values(noise=False)[1], before)
    for _ in range(10):
        _, _, _, _, info = env.step([20, 20])
    n = info["collisions"]
    assert n == 1
    u.lift_to("cluttered")
    _, _, _, _, info = env.step([0, 0])
    assert info["arena"] == "cluttered" and info["collisions"] == n and info["ticks"] == 110
    assert info["pose"][:2] == pytest.approx(cgps_sim.load_arena("cluttered").start_position)
    pose = u.pose
    with pytest.raises(ValueError, match="inside a solid"):
        u.lift_to("empty", pose=(5.0, 300.0, 0.0))
    assert u.arena.name == "cluttered" and u.pose == pose  # refused: nothing changed


def test_dark_time_and_in_dark():
    env = cgps_sim.KheperaEnv(arena="default", ticks_per_step=30, noise=False)
    env.reset(seed=0, options={"pose": (150.0, 120.0, 0.0)})
    _, _, _, _, info = env.step([0, 0])
    assert info["in_dark"] and info["dark_time"] == pytest.approx(0.3)
    env.reset(seed=0)
    _, _, _, _, info = env.step([5, 5])
    assert not info["in_dark"] and info["dark_time"] == 0.0


def test_physics_wheels_roll_the_real_distance():
    """Bullet's 1 mm URDF margin makes an uncompensated wheel roll ~13 % too far."""
    got = {}
    for comp in (1.0, 0.0):
        env = cgps_sim.KheperaEnv(arena="empty", mode="physics", ticks_per_step=10, noise=False,
                             physics_options={"margin_compensation_mm": comp})
        env.reset(seed=0, options={"pose": (100.0, 300.0, 0.0)})
        env.step([0, 0])
        x0 = env.unwrapped.pose[0]
        for _ in range(15):
            obs, *_ = env.step([10, 10])
        got[comp] = (env.unwrapped.pose[0] - x0, obs[K.DISTANCE_LEFT] * K.ENCODER_MM_PER_PULSE)
        env.close()
    want = 15 * 10 * 10 * K.ENCODER_MM_PER_PULSE  # 120 mm
    assert got[1.0][0] == pytest.approx(want, rel=0.03)
    assert got[1.0][1] == pytest.approx(want, rel=0.02)
    assert got[0.0][0] / want > 1.08


def test_physics_bumps_on_a_wall():
    env = cgps_sim.KheperaEnv(arena="empty", mode="physics", ticks_per_step=10, noise=False)
    env.reset(seed=0, options={"pose": (500.0, 300.0, 0.0)})
    for _ in range(20):
        _, _, _, _, info = env.step([20, 20])
    assert info["collisions"] == 1 and info["in_contact"]
    assert env.unwrapped.pose[0] == pytest.approx(590.0 - R, abs=0.3)
    x, y, th = info["pose"]
    assert abs(y - 300.0) < 25 and abs(th) < 0.2  # pressed on (sliding a little along it), no bounce


def test_clearance_cache_changes_nothing_but_speed():
    """With or without the cache (which only skips overlap tests that cannot fail) the
    robot meets the same walls at the same ticks."""
    runs = []
    for cache in (True, False):
        env = cgps_sim.KheperaEnv(arena="cluttered", ticks_per_step=30, seed=3, clearance_cache=cache)
        env.reset()
        rng = np.random.default_rng(3)
        out = []
        for _ in range(60):
            fwd, turn = rng.uniform(5, 20), rng.uniform(-10, 10)
            obs, _, _, _, info = env.step([fwd + turn, fwd - turn])
            out.append((obs.copy(), info))
        runs.append(out)
    for (oa, ia), (ob, ib) in zip(*runs):
        assert ia["collisions"] == ib["collisions"] and ia["in_contact"] == ib["in_contact"]
        assert np.allclose(ia["pose"], ib["pose"], atol=1e-6)
        assert np.abs(oa.astype(int) - ob.astype(int)).max() <= 1
    assert runs[0][-1][1]["collisions"] > 0


def test_physics_robot_rolls_without_bouncing():
    """At the default 5 ms physics step the body stays level (at 10 ms its height
    jitters ~0.7 mm, and the robot bounces at 30 ms)."""
    env = cgps_sim.KheperaEnv(arena="empty", mode="physics", ticks_per_step=1, noise=False)
    env.reset(seed=0, options={"pose": (100.0, 300.0, 0.0)})
    c, body = env.unwrapped.world.client, env.unwrapped._physics.body
    for _ in range(30):
        env.step([0, 0])
    zs = []
    for k in range(150):
        env.step([15, 15] if k < 75 else [20, 5])
        zs.append(c.getBasePositionAndOrientation(body)[0][2] * 1000.0)
    assert np.ptp(zs) < 0.2


def test_physics_body_is_55_mm_against_walls():
    """The imported cylinder's margins are compensated: the body meets a wall at its radius."""
    env = cgps_sim.KheperaEnv(arena="empty", mode="physics", noise=False)
    env.reset(seed=0)
    u = env.unwrapped
    c, body = u.world.client, u._physics.body
    for gap in (5.0, 1.0, 0.3):
        c.resetBasePositionAndOrientation(body, [(590.0 - R - gap) / 1000, 0.3, K.WHEEL_RADIUS_MM / 1000],
                                          [0, 0, 0, 1])
        d = min(q[8] for q in c.getClosestPoints(body, u.world.body, 0.02, linkIndexA=-1)) * 1000
        assert d == pytest.approx(gap, abs=0.15)
