"""Kinematic mode: exact differential-drive arcs, encoders, speed commands."""
import math

import numpy as np
import pytest

import cgps_sim
from cgps_sim import khepera as K


def _env(**kw):
    kw.setdefault("arena", "empty")
    kw.setdefault("noise", False)
    return cgps_sim.KheperaEnv(**kw)


def _closed_form(x0, y0, th0, vl, vr, n):
    """Pose after n ticks at wheel speeds vl, vr (units = pulses per tick)."""
    dl, dr = vl * K.ENCODER_MM_PER_PULSE * n, vr * K.ENCODER_MM_PER_PULSE * n
    if vl == vr:
        return x0 + dl * math.cos(th0), y0 + dl * math.sin(th0), th0
    w = (dr - dl) / K.WHEEL_BASE_MM
    r = K.WHEEL_BASE_MM / 2 * (dr + dl) / (dr - dl)
    return x0 + r * (math.sin(th0 + w) - math.sin(th0)), y0 - r * (math.cos(th0 + w) - math.cos(th0)), th0 + w


@pytest.mark.parametrize("vl,vr,n", [(10, 10, 50), (-7, -7, 40), (12, 4, 60), (3, 17, 80), (-9, 9, 100),
                                     (20, -5, 37), (0, 15, 90), (1, 2, 200)])
def test_arcs_match_closed_form(vl, vr, n):
    env = _env(ticks_per_step=1)
    env.reset(seed=0, options={"pose": (300.0, 300.0, 0.3)})
    for _ in range(n):
        obs, *_ = env.step([vl, vr])
    x, y, th = _closed_form(300.0, 300.0, 0.3, vl, vr, n)
    ex, ey, eth = env.unwrapped.pose
    assert ex == pytest.approx(x, abs=1e-9)
    assert ey == pytest.approx(y, abs=1e-9)
    assert math.cos(eth - th) == pytest.approx(1.0, abs=1e-12)
    assert obs[K.DISTANCE_LEFT] == vl * n and obs[K.DISTANCE_RIGHT] == vr * n
    assert obs[K.SPEED_LEFT] == vl and obs[K.SPEED_RIGHT] == vr


def test_ticks_per_step_is_the_same_motion_as_single_ticks():
    a, b = _env(ticks_per_step=1), _env(ticks_per_step=30)
    a.reset(seed=1, options={"pose": (250.0, 250.0, 1.0)})
    b.reset(seed=1, options={"pose": (250.0, 250.0, 1.0)})
    for _ in range(30):
        a.step([14, 9])
    _, _, _, _, info = b.step([14, 9])
    assert np.allclose(a.pose, b.pose, atol=1e-9)
    assert info["ticks"] == 30 and info["time"] == pytest.approx(0.3)


def test_rotation_in_place_keeps_the_centre():
    env = _env(ticks_per_step=10)
    env.reset(seed=0)
    x0, y0, th0 = env.pose
    for _ in range(10):
        env.step([-10, 10])
    x, y, th = env.pose
    assert (x, y) == pytest.approx((x0, y0), abs=1e-9)
    assert K.wrap_angle(th - th0) == pytest.approx(K.wrap_angle(100 * 20 * 0.08 / K.WHEEL_BASE_MM), abs=1e-9)


def test_commands_are_clipped_and_rounded():
    env = _env(ticks_per_step=1)
    env.reset(seed=0)
    obs, *_ = env.step(np.array([35.0, -3.4], dtype=np.float32))
    assert obs[K.SPEED_LEFT] == 20 and obs[K.SPEED_RIGHT] == -3
    env2 = _env(ticks_per_step=1, max_speed=5)
    env2.reset(seed=0)
    obs, *_ = env2.step([-9, 2.6])
    assert obs[K.SPEED_LEFT] == -5 and obs[K.SPEED_RIGHT] == 3
    with pytest.raises(ValueError):
        env.step([1.0, float("nan")])
    with pytest.raises(ValueError):
        env.step([1.0, 2.0, 3.0])


def test_speed_unit_is_8_mm_per_s():
    env = _env(ticks_per_step=100)
    env.reset(seed=0, options={"pose": (100.0, 300.0, 0.0)})
    env.step([10, 10])  # 1 s at 10 units
    assert env.pose[0] - 100.0 == pytest.approx(80.0, abs=1e-9)


def test_wheel_slip_noise_moves_pose_not_encoders():
    env = _env(ticks_per_step=50, noise=True)
    env.reset(seed=3, options={"pose": (100.0, 300.0, 0.0)})
    obs, *_ = env.step([10, 10])
    assert obs[K.DISTANCE_LEFT] == 500 and obs[K.DISTANCE_RIGHT] == 500
    assert env.pose[0] - 100.0 != pytest.approx(40.0, abs=1e-6)
    assert env.pose[0] - 100.0 == pytest.approx(40.0, rel=0.1)


def test_int32_wrap():
    assert K.wrap_int32(2 ** 31) == -(2 ** 31)
    assert K.wrap_int32(-(2 ** 31) - 1) == 2 ** 31 - 1
    assert K.wrap_int32(12345) == 12345


def test_sensor_layout_after_webots():
    # 6 front sensors, 2 rear ones, left/right mirror images
    ang = np.degrees(K.SENSOR_ANGLE_RAD)
    assert np.allclose(ang[:6], [85, 45, 0, 0, -45, -85], atol=0.01)
    assert np.allclose(np.abs(ang[6:]), 180, atol=0.01)
    pos = K.SENSOR_POS_MM
    assert np.allclose(pos[:3], pos[5:2:-1] * [1, -1])
    assert np.all(np.abs(np.hypot(pos[:, 0], pos[:, 1]) - K.BODY_RADIUS_MM) < 0.6)  # on the rim
