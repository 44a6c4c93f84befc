"""Sensors: rays against exact 2D geometry, the IR and ambient responses, darkness, noise, the fit to real readings."""
import importlib.util
import math
from pathlib import Path

import numpy as np
import pytest

import cgps_sim
from cgps_sim import khepera as K
from cgps_sim.arena import point_clearance_2d, ray_distance_2d
from cgps_sim.sensors import SensorModel, ambient_reading

REPO = Path(__file__).resolve().parent.parent


def _fit_module():
    spec = importlib.util.spec_from_file_location("fit_sensors", REPO / "scripts" / "fit_sensors.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_rays_match_exact_2d_intersection():
    env = cgps_sim.KheperaEnv(arena="cluttered", noise=False)
    arena = env.unwrapped.arena
    rng = np.random.default_rng(7)
    o = rng.uniform([15, 15], [985, 985], size=(400, 2))
    ang = rng.uniform(-math.pi, math.pi, 400)
    u = np.stack([np.cos(ang), np.sin(ang)], axis=1)
    L = 300.0
    frac, idx, nrm = env.unwrapped.world.cast(o, o + u * L, K.SENSOR_HEIGHT_MM)
    n_hits = 0
    for i in range(len(o)):
        if point_clearance_2d(arena, o[i]) <= 0.0:
            continue  # started inside a solid
        exact = ray_distance_2d(arena, o[i], u[i], L)
        if math.isinf(exact):
            assert idx[i] == -1
        else:
            n_hits += 1
            assert idx[i] >= 0
            # solids are triangle-mesh prisms: exact for boxes, posts are 48-gons
            tol = 1e-3 if arena.solids[idx[i]].shape == "box" else 0.3
            assert frac[i] * L == pytest.approx(exact, abs=tol)
            assert np.hypot(*nrm[i]) == pytest.approx(1.0, abs=1e-6)
            assert (nrm[i] @ u[i]) < 0  # facing the ray
    assert n_hits > 100


def test_clearance_matches_exact_2d_distance():
    env = cgps_sim.KheperaEnv(arena="cluttered", noise=False)
    arena = env.unwrapped.arena
    rng = np.random.default_rng(8)
    for p in rng.uniform(0, 1000, size=(200, 2)):
        exact = point_clearance_2d(arena, p)
        got = env.unwrapped.world.clearance(*p, horizon_mm=2000.0)
        if exact > 0.01:  # (solids are hollow meshes: inside one the probe sees its surface)
            assert got == pytest.approx(exact, abs=0.05)


def test_ir_curve_monotonic_and_in_range():
    m = SensorModel.load()
    t = np.linspace(-5.0, 200.0, 2000)
    f = m.ir_distance_response(t)
    assert np.all(np.diff(f) <= 0)
    r = m.ir_reading(np.tile(t[:, None], (1, m.ir_rays)), np.ones((len(t), m.ir_rays)), 1.0)
    assert np.all(np.diff(r) <= 1e-9)
    assert r.min() >= 0 and r.max() <= K.PROXIMITY_MAX
    assert r[np.searchsorted(t, 10.0)] > 1000  # near saturation at about 1 cm
    assert r[np.searchsorted(t, 50.0)] < 20  # about 0 beyond 5 cm
    # darker (less reflective) surfaces and oblique incidence read less
    half = m.ir_reading(np.full((1, m.ir_rays), 25.0), np.ones((1, m.ir_rays)), 0.5)
    full = m.ir_reading(np.full((1, m.ir_rays), 25.0), np.ones((1, m.ir_rays)), 1.0)
    assert half[0] < full[0]


def test_proximity_facing_a_wall_falls_with_distance():
    env = cgps_sim.KheperaEnv(arena="empty", noise=False)
    env.reset(seed=0)
    front = []
    for gap in [0.5, 5, 10, 15, 20, 25, 30, 35, 40, 50, 60]:
        env.unwrapped.lift_to("empty", pose=(10 + K.BODY_RADIUS_MM + gap, 300.0, math.pi))
        amb, prox = env.unwrapped.sensor_values(noise=False)
        front.append(0.5 * (prox[2] + prox[3]))
        assert max(prox[6], prox[7]) < 20  # the rear sensors see nothing
    assert all(a >= b for a, b in zip(front, front[1:]))
    assert front[0] > 1000 and front[-1] < 10


def test_env_readings_equal_the_fitted_model_geometry():
    """The env's plain-Python reading path = the vectorised model the fit uses."""
    fit = _fit_module()
    m = SensorModel.load()
    env = cgps_sim.KheperaEnv(arena="empty", noise=False)
    env.reset(seed=0)
    for gap, heading_deg in [(3.0, 0), (12.0, 30), (20.0, 90), (8.0, 170), (15.0, 250)]:
        h = math.radians(heading_deg)
        # the wall x=10 lies at direction -h in the robot frame: robot heading pi + h
        env.unwrapped.lift_to("empty", pose=(10 + K.BODY_RADIUS_MM + gap, 300.0, math.pi + h))
        _, prox = env.unwrapped.sensor_values(noise=False)
        want = fit.model_wall(m, np.array([gap]), np.array([h]))[0, 0]
        assert np.allclose(prox, want, atol=1e-6)


def test_dark_areas_read_dark_and_bright_floor_reads_bright():
    env = cgps_sim.KheperaEnv(arena="default", noise=False)
    env.reset(seed=0)
    u = env.unwrapped
    inside = {"bay": (150.0, 120.0), "nook": (850.0, 650.0)}
    for name, (x, y) in inside.items():
        u.lift_to("default", pose=(x, y, 0.3))
        amb, _ = u.sensor_values(noise=False)
        assert min(amb) > 450, name
        assert u._info()["in_dark"]
    u.lift_to("default", pose=(500.0, 650.0, 0.0))
    amb, _ = u.sensor_values(noise=False)
    assert max(amb) < 150
    assert not u._info()["in_dark"]
    # near the lamp: brighter still
    u.lift_to("default", pose=(560.0, 230.0, -math.pi / 2))
    amb_lamp, _ = u.sensor_values(noise=False)
    assert min(amb_lamp) < min(amb)
    assert min(amb_lamp) == pytest.approx(50, abs=5)


def test_darkness_is_a_gradient_to_follow():
    env = cgps_sim.KheperaEnv(arena="default", noise=False)
    env.reset(seed=0)
    u = env.unwrapped
    means = []
    for x in np.linspace(600.0, 760.0, 12):  # heading into the nook (x >= 705) at y = 550
        u.lift_to("default", pose=(x, 550.0, 0.0))
        amb, _ = u.sensor_values(noise=False)
        means.append(np.mean(amb))
        if x < 705:
            assert amb[2] + amb[3] > amb[6] + amb[7]  # the front sensors, nearer the dark, read darker
    assert all(b >= a - 1e-9 for a, b in zip(means, means[1:]))
    assert means[-1] - means[0] > 200


def test_walls_occlude_lamps():
    base = {"name": "occl", "size": [600, 300], "lamps": [{"position": [400, 150]}],
            "walls": [{"from": [5, 5], "to": [595, 5]}, {"from": [595, 5], "to": [595, 295]},
                      {"from": [595, 295], "to": [5, 295]}, {"from": [5, 295], "to": [5, 5]}],
            "ambient_light": 0.3, "start": {"position": [300, 150], "heading": 0}}
    screened = dict(base, walls=base["walls"] + [{"from": [360, 60], "to": [360, 240]}])
    readings = []
    for a in (base, screened):
        env = cgps_sim.KheperaEnv(arena=a, noise=False)
        env.reset(seed=0)
        readings.append(env.unwrapped.sensor_values(noise=False)[0])
    lit, shadow = readings
    assert min(lit[2], lit[3]) < 100  # the front sensors face the lamp
    assert shadow[2] == pytest.approx(ambient_reading(0.3), abs=1e-6)
    assert shadow[3] == pytest.approx(ambient_reading(0.3), abs=1e-6)


def test_noise_levels():
    env = cgps_sim.KheperaEnv(arena="empty", noise=True)
    env.reset(seed=11, options={"pose": (10 + K.BODY_RADIUS_MM + 22.0, 300.0, math.pi)})
    u = env.unwrapped
    clean_amb, clean_prox = (np.array(v) for v in u.sensor_values(noise=False))
    s = np.array([np.concatenate(u.sensor_values()) for _ in range(400)])
    amb, prox = s[:, :8], s[:, 8:]
    k = int(np.argmax(clean_prox))
    assert 100 < clean_prox[k] < 1000
    assert np.std(prox[:, k]) / clean_prox[k] == pytest.approx(0.10, abs=0.03)
    assert np.std(amb[:, 0]) / clean_amb[0] == pytest.approx(0.05, abs=0.015)
    assert np.mean(prox[:, k]) == pytest.approx(clean_prox[k], rel=0.05)


def test_fit_reproduces_real_khepera_readings():
    fit = _fit_module()
    d = fit.data_dir()
    if d is None:
        pytest.skip("real Khepera readings not found (../shared/data/khepera or CGPS_KHEPERA_DATA)")
    m = SensorModel.load()
    assert m.fitted_from.startswith("khepera-wall.sample")
    err = fit.errors(m, d)
    assert err["wall_rmse_units"] < 100
    assert err["light_rmse_activation"] < 0.15
    # and the fit beats the unfitted defaults
    assert err["wall_rmse_units"] < fit.errors(SensorModel(), d)["wall_rmse_units"]
    # facing the wall, the front sensors saturate close and fade out by ~4 cm like the real ones
    wall, dist, _ = fit.load_sample(d / fit.WALL_FILE)
    sim_front = fit.model_wall(m, dist, np.array([0.0]))[:, 0, 2:4].mean(axis=1)
    real_front = wall[:, 0, 2:4].mean(axis=1) * K.PROXIMITY_MAX
    assert sim_front[dist <= 15].min() > 900 and real_front[dist <= 15].min() > 900
    assert sim_front[dist >= 41].max() < 60 and real_front[dist >= 41].max() < 60
