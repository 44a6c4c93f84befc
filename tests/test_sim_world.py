"""The world: collisions counted as bumps, no tunnelling, moving obstacles, lifting the robot, physics mode."""
import math

import numpy as np
import pytest

import cgps_sim
from cgps_sim import khepera as K

R = K.BODY_RADIUS_MM


def _honest(contact_s):
    """Collisions of one unbroken contact lasting contact_s: its start, then one per further full second."""
    ticks = round(contact_s / K.SPEED_REGULATION_S)
    return 0 if ticks == 0 else 1 + (ticks - 1) // 100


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
    first = next(k for k, i in enumerate(infos) if i["bumps"])
    assert first == 16  # 262.5 mm at 1.6 mm per tick: contact in the 165th tick
    # ticks 165..300 in contact: the start, and one more after a full second (tick 265)
    assert infos[-1]["contact_s"] == pytest.approx(1.36)
    assert sum(i["bumps"] for i in infos) == 2 and [i["bumps"] for i in infos[16:]].count(1) == 2
    assert infos[-1]["collisions"] == 2 and infos[-1]["in_contact"]
    assert infos[-1]["wall_distance"] < 1.6  # stopped within one tick's travel of the wall
    obs, *_ = env.step([20, 20])
    assert obs[K.SPEED_LEFT] == 0 and obs[K.SPEED_RIGHT] == 0  # the wheels stall
    # pushing on counts once more when the second full second is over (contact tick 201)
    for _ in range(5):
        _, _, _, _, info = env.step([20, 20])
        assert info["bumps"] == 0  # up to contact tick 196
    _, _, _, _, info = env.step([20, 20])
    assert info["bumps"] == 1 and info["collisions"] == 3
    # backing off ends the contact; coming back is a new one
    for _ in range(5):
        _, _, _, _, info = env.step([-10, -10])
    assert not info["in_contact"]
    for _ in range(10):
        _, _, _, _, info = env.step([20, 20])
    assert info["collisions"] == 4


def test_turning_against_a_wall_is_one_unbroken_contact():
    env = cgps_sim.KheperaEnv(arena="empty", ticks_per_step=5, noise=False)
    env.reset(seed=0, options={"pose": (590.0 - R - 0.5, 300.0, 0.0)})
    total = 0
    for k in range(18):  # 0.9 s, pushing and turning (at heading 1.36 it slides along the wall)
        _, _, _, _, info = env.step([20, 20] if k % 2 == 0 else [-10, 10])
        total += info["bumps"]
        assert info["in_contact"]
    assert info["contact_s"] == pytest.approx(0.9)
    assert total == info["collisions"] == 1  # less than a second: its start only


def test_pressed_robot_turns_on_the_spot_and_gets_free():
    """A round body pressed against a wall with one wheel faster turns about its centre.

    The wheels slip: they measure the command's turning part only, (r - l) / 2
    each way; the centre stays.  Turned far enough, the forward part takes it
    along the wall and away.
    """
    env = cgps_sim.KheperaEnv(arena="empty", ticks_per_step=10, noise=False)
    x0 = 590.0 - R - 0.5
    env.reset(seed=0, options={"pose": (x0, 300.0, 0.0)})
    obs, _, _, _, info = env.step([20, 20])  # straight into the wall: no turn, no motion
    assert info["in_contact"] and env.unwrapped.pose[2] == 0.0
    assert obs[K.SPEED_LEFT] == 0 and obs[K.SPEED_RIGHT] == 0
    obs, _, _, _, info = env.step([8, 14])  # forward and left: it turns where it is
    x, y, th = env.unwrapped.pose
    assert (x, y) == pytest.approx((x0, 300.0)) and th > 0.0 and info["in_contact"]
    assert (obs[K.SPEED_LEFT], obs[K.SPEED_RIGHT]) == (-3, 3)
    for _ in range(20):
        _, _, _, _, info = env.step([8, 14])
        if not info["in_contact"]:
            break
    assert not info["in_contact"] and env.unwrapped.pose[1] > 310.0  # it slid along the wall
    assert env.unwrapped.pose[0] <= 590.0 - R + 1e-9


def test_no_tunnelling_through_a_thin_wall_at_full_speed():
    arena = _box(extra_walls=[{"from": [400, 20], "to": [400, 580], "thickness": 2}])
    for max_speed in (20, 127):
        env = cgps_sim.KheperaEnv(arena=arena, ticks_per_step=30, noise=False, max_speed=max_speed)
        env.reset(seed=0, options={"pose": (300.0, 300.0, 0.0)})
        for _ in range(20):
            _, _, _, _, info = env.step([max_speed, max_speed])
            assert env.unwrapped.pose[0] < 399.0 - R + 1e-9
        assert info["in_contact"] and info["collisions"] == _honest(info["contact_s"]) >= 1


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
    assert info["in_contact"] and info["collisions"] == _honest(info["contact_s"]) == 2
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


# --- the honest measures (cgps_sim/measures.py) --------------------------------------------------

@pytest.mark.parametrize("seconds", [1, 3, 120])
def test_pressed_against_a_wall_for_n_seconds_collides_n_times(seconds):
    env = cgps_sim.KheperaEnv(arena="empty", ticks_per_step=100, noise=False)
    env.reset(seed=0, options={"pose": (590.0 - R - 0.5, 300.0, 0.0)})  # the first tick touches
    for _ in range(seconds):
        _, _, _, _, info = env.step([20, 20])
        assert info["in_contact"]
    assert info["contact_s"] == pytest.approx(seconds)
    assert info["collisions"] == seconds
    _, _, _, _, info = env.step([20, 20])  # one tick into the next second: one more
    assert info["collisions"] == seconds + 1 and info["bumps"] == 1
    assert info["mm_travelled"] == 0.0  # the wheels stalled all along


def test_physics_pressed_against_a_wall_collides_once_per_second():
    env = cgps_sim.KheperaEnv(arena="empty", mode="physics", ticks_per_step=50, noise=False)
    env.reset(seed=0, options={"pose": (590.0 - R - 0.4, 300.0, 0.0)})
    for _ in range(7):
        _, _, _, _, info = env.step([20, 20])
    assert info["in_contact"] and info["contact_s"] > 3.0
    assert info["collisions"] == _honest(info["contact_s"])


def test_standing_still_in_the_open_counts_nothing():
    env = cgps_sim.KheperaEnv(arena="empty", ticks_per_step=100)
    env.reset(seed=0)
    for _ in range(30):
        _, _, _, _, info = env.step([0, 0])
    assert info["collisions"] == 0 and info["contact_s"] == 0.0 and info["mm_travelled"] == 0.0
    assert info["dark_s"] == 0.0 and info["band_exits"] == 0 and info["mm_in_band"] == 0.0
    assert not info["in_band"] and info["time"] == pytest.approx(30.0)


def test_mm_travelled_is_the_centre_path_length():
    env = cgps_sim.KheperaEnv(arena="empty", ticks_per_step=10, noise=False)
    env.reset(seed=0, options={"pose": (100.0, 300.0, 0.0)})
    for _ in range(10):
        _, _, _, _, info = env.step([10, 10])  # 0.8 mm per tick
    assert info["mm_travelled"] == pytest.approx(80.0) and info["pose"][0] == pytest.approx(180.0)
    for _ in range(10):
        _, _, _, _, info = env.step([-7, 7])  # turning on the spot: the centre stays
    assert info["mm_travelled"] == pytest.approx(80.0)
    for _ in range(10):
        _, _, _, _, info = env.step([6, 14])  # an arc: its length, not its chord
    assert info["mm_travelled"] == pytest.approx(80.0 + 100 * 0.08 * 10)


def test_dark_seconds_accumulate_and_survive_a_lift():
    env = cgps_sim.KheperaEnv(arena="default", ticks_per_step=30, noise=False)
    env.reset(seed=0, options={"pose": (150.0, 120.0, 0.0)})  # in the bay
    for _ in range(10):
        _, _, _, _, info = env.step([0, 0])
    assert info["dark_s"] == pytest.approx(3.0) and info["dark_time"] == pytest.approx(0.3)
    env.unwrapped.lift_to("empty")
    _, _, _, _, info = env.step([0, 0])
    assert info["dark_s"] == pytest.approx(3.0) and info["dark_time"] == 0.0 and info["ticks"] == 330


def test_band_exits_and_mm_in_band():
    env = cgps_sim.KheperaEnv(arena="empty", ticks_per_step=50, noise=False)
    env.reset(seed=0, options={"pose": (590.0 - R - 60.0, 300.0, 0.0)})  # 60 mm from the east wall
    assert not env.unwrapped.measures.in_band
    _, _, _, _, info = env.step([10, 10])  # 40 mm on: in the band from the 25th tick (d = 40)
    assert info["in_band"] and info["band_exits"] == 0 and info["wall_distance"] == pytest.approx(20.0)
    _, _, _, _, info = env.step([-10, -10])  # back out: one exit
    assert not info["in_band"] and info["band_exits"] == 1
    assert info["mm_in_band"] == pytest.approx(26 * 0.8 + 25 * 0.8)
    wide = cgps_sim.KheperaEnv(arena="empty", ticks_per_step=50, noise=False, wall_band_mm=70.0)
    wide.reset(seed=0, options={"pose": (590.0 - R - 60.0, 300.0, 0.0)})
    assert wide.step([-10, -10])[4]["band_exits"] == 1 and wide.wall_band_mm == 70.0  # 60 mm: inside a 70 mm band
    with pytest.raises(ValueError, match="wall_band_mm"):
        cgps_sim.KheperaEnv(wall_band_mm=-1)


@pytest.mark.parametrize("arena", ["cluttered", "default"])
def test_measures_match_a_per_tick_reference(arena):
    """The counters of 30-tick steps (free-running arcs composed in closed form) equal those
    recomputed here from the poses of a 1-tick run along the same path."""
    from cgps_sim.arena import point_clearance_2d
    rng = np.random.default_rng(7)
    acts = [rng.uniform(-20, 20, 2) if k % 3 else np.array([20.0, 20.0]) for k in range(90)]
    fine = cgps_sim.KheperaEnv(arena=arena, ticks_per_step=1, noise=False)
    fine.reset(seed=0)
    coarse = cgps_sim.KheperaEnv(arena=arena, ticks_per_step=30, noise=False)
    coarse.reset(seed=0)
    a = fine.unwrapped.arena
    prev = fine.unwrapped.pose
    was_in = point_clearance_2d(a, prev[:2]) - R <= 40.0
    run = collisions = exits = dark = 0
    mm = mm_band = 0.0
    for act in acts:
        info = coarse.step(act)[4]
        for _ in range(30):
            fi = fine.step(act)[4]
            x, y, _ = fi["pose"]
            moved = math.hypot(x - prev[0], y - prev[1])  # chords: short ticks, about the arc
            prev = fi["pose"]
            run = run + 1 if fi["in_contact"] else 0
            collisions += run > 0 and (run - 1) % 100 == 0
            inside = point_clearance_2d(a, (x, y)) - R <= 40.0
            exits += was_in and not inside
            was_in = inside
            mm += moved
            mm_band += moved if inside else 0.0
            dark += a.in_dark(x, y)
        assert info["pose"] == pytest.approx(fi["pose"], abs=1e-6)
    assert info["collisions"] == fi["collisions"] == collisions > 0
    assert info["band_exits"] == fi["band_exits"] == exits > 0
    assert info["contact_s"] == pytest.approx(fi["contact_s"])
    assert info["mm_travelled"] == pytest.approx(mm, rel=1e-4) and info["mm_in_band"] == pytest.approx(mm_band, rel=1e-3)
    assert info["dark_s"] == pytest.approx(dark * 0.01)


def test_measures_resume_exactly_mid_contact():
    import json
    env = cgps_sim.KheperaEnv(arena="empty", ticks_per_step=10, noise=False)
    env.reset(seed=0, options={"pose": (590.0 - R - 0.5, 300.0, 0.0)})
    for _ in range(7):  # 0.7 s pressed
        env.step([20, 20])
    state = json.loads(json.dumps(env.get_state()))
    other = cgps_sim.KheperaEnv(arena="empty", ticks_per_step=10, noise=False)
    other.reset(seed=0)
    other.set_state(state)
    for _ in range(5):
        a, b = env.step([20, 20])[4], other.step([20, 20])[4]
        assert a == b
    assert b["collisions"] == 2  # the contact went on through the resume


POSTS = {"name": "posts", "size": [400, 400],
         "walls": [{"from": [5, 5], "to": [395, 5]}, {"from": [395, 5], "to": [395, 395]},
                   {"from": [395, 395], "to": [5, 395]}, {"from": [5, 395], "to": [5, 5]}],
         "obstacles": [{"shape": "cylinder", "center": [120, 130], "radius": 40},
                       {"shape": "cylinder", "center": [280, 150], "radius": 25},
                       {"shape": "cylinder", "center": [200, 300], "radius": 60},
                       {"shape": "box", "center": [300, 300], "size": [30, 50], "angle": 30}],
         "start": {"position": [200, 200], "heading": 90}}


def test_never_inside_a_solid_over_100k_fast_steps():
    """10^5 one-tick steps at full speed (127 units: 10 mm per tick), mostly straight into
    things, 4 seeds, with wheel slip: the body is never inside a solid by the exact 2D
    geometry (pybullet's polygonal posts alone let it in by up to 0.04 mm; main did 90 times
    in 2 x 10^4 env steps of this), nor off the floor. The robot is stepped directly, without
    reading its sensors, to keep the test fast."""
    from cgps_sim.arena import point_clearance_2d
    bad = []
    for seed in range(4):
        env = cgps_sim.KheperaEnv(arena=POSTS, ticks_per_step=1, seed=seed, max_speed=127)
        env.reset()
        rob, meas, a = env.robot, env.measures, env.arena
        rng = np.random.default_rng(seed)
        acts = np.where(rng.random((25_000, 2)) < 0.8, 127, -127).tolist()
        slips = (0.02 * rng.standard_normal((25_000, 2))).tolist()
        for (cl, cr), (sl, sr) in zip(acts, slips):
            rob.run(cl, cr, sl, sr, 1, meas)
            if point_clearance_2d(a, (rob.x, rob.y)) < R or not (R <= rob.x <= 400 - R and R <= rob.y <= 400 - R):
                bad.append((seed, rob.x, rob.y))
        assert meas.collisions > 100
    assert bad == []


def test_never_inside_a_solid_through_the_env():
    from cgps_sim.arena import point_clearance_2d
    env = cgps_sim.KheperaEnv(arena=POSTS, ticks_per_step=3, seed=1, max_speed=127)
    env.reset()
    rng = np.random.default_rng(1)
    for act in np.where(rng.random((3000, 2)) < 0.8, 127.0, -127.0):
        x, y, _ = env.step(act)[4]["pose"]
        assert point_clearance_2d(env.arena, (x, y)) >= R


def test_moving_obstacles_and_lifting_do_not_pile_up_collision_shapes():
    from cgps_sim._pybullet import pybullet as p
    env = cgps_sim.KheperaEnv(arena="default", ticks_per_step=10, noise=False)
    env.reset(seed=0)
    c = env.world.client

    def next_shape_id():
        return c.createCollisionShape(p.GEOM_SPHERE, radius=0.001)

    env.lift_to("cluttered")  # its shapes are made once
    env.lift_to("default")
    first = next_shape_id()
    for k in range(30):
        env.move_obstacle("block", 1.0 if k % 2 else -1.0, 0.0)
        env.step([5, 5])
        env.lift_to("cluttered")
        env.move_obstacle("p1", 0.0, 1.0)
        env.lift_to("default")
    assert next_shape_id() == first + 1  # nothing created but the probe itself


def test_physics_robot_keeps_to_the_floor():
    bare = {"name": "bare", "size": [400, 300], "start": {"position": [200, 150], "heading": 0}}
    env = cgps_sim.KheperaEnv(arena=bare, mode="physics", ticks_per_step=10, noise=False)
    env.reset(seed=0)
    for _ in range(40):  # 4 s towards the east edge, 172.5 mm away
        _, _, _, _, info = env.step([20, 20])
    assert info["pose"][0] == pytest.approx(400 - R, abs=1.0) and info["in_contact"]
    assert info["collisions"] >= 1
    obs = env.step([0, 0])[0]
    assert obs[K.PROXIMITY].max() < 20  # the edge is no wall the sensors see
