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


def _rays(m, t, cos=1.0):
    """Every ray of every sensor at distances t (n,): arrays (n, 8, rays)."""
    shape = (len(t), K.N_SENSORS, m.ir_rays)
    return np.broadcast_to(np.asarray(t, float)[:, None, None], shape), np.full(shape, cos)


def test_ir_curve_monotonic_and_in_range_per_sensor():
    m = SensorModel.load()
    t = np.linspace(-5.0, 200.0, 2000)
    tt, c = _rays(m, t)
    r = m.ir_reading(tt, c, 1.0)  # (n, 8)
    assert r.shape == (len(t), K.N_SENSORS)
    assert np.all(np.diff(r, axis=0) <= 1e-9)
    assert r.min() >= 0 and r.max() <= K.PROXIMITY_MAX
    for i in range(K.N_SENSORS):
        assert r[np.searchsorted(t, m.ir_sat_mm[i] - 0.5), i] == pytest.approx(K.PROXIMITY_MAX)
        assert r[np.searchsorted(t, m.ir_zero_mm[i] + 0.5), i] == pytest.approx(m.ir_offset[i])
    # each sensor on its own curve
    assert len(set(np.round(m.ir_sat_mm, 3))) == K.N_SENSORS
    # the (8, rays) form (sensor axis first) gives the same as the batched form
    k = np.searchsorted(t, 25.0)
    assert np.allclose(m.ir_reading(tt[k], c[k], 1.0), r[k])
    # darker (less reflective) surfaces and oblique incidence read less, where the sensor is not saturated
    mid = 0.5 * (np.asarray(m.ir_sat_mm) + np.asarray(m.ir_zero_mm))
    tm = np.broadcast_to(mid[:, None], (K.N_SENSORS, m.ir_rays))
    full = m.ir_reading(tm, np.ones_like(tm), 1.0)
    assert np.all(m.ir_reading(tm, np.ones_like(tm), 0.5) < full)
    oblique = m.ir_reading(tm, np.full_like(tm, math.cos(math.radians(40))), 1.0)
    assert np.all(oblique[np.asarray(m.ir_cos_power) > 0.1] < full[np.asarray(m.ir_cos_power) > 0.1])
    with pytest.raises(ValueError, match="shape"):
        m.ir_reading(np.ones((3, m.ir_rays)), np.ones((3, m.ir_rays)), 1.0)


def test_sensor_model_per_sensor_fields_and_json_round_trip():
    m = SensorModel(ir_sat_mm=20.0)
    assert m.ir_sat_mm == (20.0,) * K.N_SENSORS  # a scalar applies to every sensor
    fitted = SensorModel.load()
    again = SensorModel(**{k: v for k, v in fitted.to_json().items()})
    assert again == fitted
    with pytest.raises(ValueError, match="ir_zero_mm"):
        SensorModel(ir_sat_mm=30.0, ir_zero_mm=25.0)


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
        # (pybullet's hit fractions are single precision: ~1e-5 mm, under 0.01 of a reading unit)
        assert np.allclose(prox, want, atol=1e-2)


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
    assert "light" not in m.fitted_from
    err = fit.errors(m, d)
    # the committed fit's recorded errors are the ones the committed parameters give
    import json
    rec = json.loads(SensorModel.load.__defaults__[0].read_text())["errors"]
    assert rec["wall_rmse_units"] == pytest.approx(err["wall_rmse_units"], rel=1e-6)
    # the shared-curve fit had wall RMSE 80 and cylinder RMSE above 100; per sensor with the angle model:
    assert err["wall_rmse_units"] < 40
    assert max(err["wall_rmse_units_per_sensor"]) < 60
    assert err["cylinder_rmse_units"] < 90
    assert err["wall_rmse_units"] < fit.errors(SensorModel(), d)["wall_rmse_units"]
    # each sensor on its own: the real fade-out distances differ by sensor, and so do the simulated ones
    fade = err["fade_mm"]
    assert len(set(fade["sim_wall"])) >= 4
    # every real and simulated sensor facing the wall is (about) saturated at 15 mm and is out (< 60) by 43 mm
    wall, dist, heading = fit.load_sample(d / fit.WALL_FILE)
    sim, real = fit.model_wall(m, dist, heading).max(axis=1), wall.max(axis=1) * K.PROXIMITY_MAX
    for r in (sim, real):
        assert r[dist <= 15].min() > 950
        assert r[dist >= 43].max() < 80
    # round obstacles are seen at shorter range than walls, within 6 mm of the real fade-out
    for i in range(K.N_SENSORS):
        assert fade["sim_cylinder"][i] < (fade["sim_wall"][i] or 99)
        assert abs(fade["sim_cylinder"][i] - fade["real_cylinder"][i]) <= 6


def test_env_readings_of_a_post_equal_the_fitted_model_geometry():
    """A round post in an arena reads what the fit's closed-form cylinder gives (posts are 48-gons)."""
    fit = _fit_module()
    m = SensorModel.load()
    r = fit.CYLINDER_RADIUS_MM
    arena = {"name": "post", "size": [600, 600], "ambient_light": 0.5,
             "walls": [{"from": [5, 5], "to": [595, 5]}, {"from": [595, 5], "to": [595, 595]},
                       {"from": [595, 595], "to": [5, 595]}, {"from": [5, 595], "to": [5, 5]}],
             "obstacles": [{"name": "p", "shape": "cylinder", "center": [300, 300], "radius": r}],
             "start": {"position": [150, 150], "heading": 0}}
    env = cgps_sim.KheperaEnv(arena=arena, noise=False)
    env.reset(seed=0)
    seen = []
    for gap, heading_deg in [(4.0, 0), (12.0, 20), (18.0, 80), (22.0, 180), (26.0, 300)]:
        h = math.radians(heading_deg)
        # the post lies at direction -h in the robot frame: the robot at distance R + gap + r
        # from its centre, heading pi + h relative to the line to it
        d = K.BODY_RADIUS_MM + gap + r
        env.unwrapped.lift_to(arena, pose=(300.0 - d, 300.0, h))
        _, prox = env.unwrapped.sensor_values(noise=False)
        want = fit.model_cylinder(m, np.array([gap]), np.array([h]))[0, 0]
        # a 48-gon's facet normals are off the radius by up to 3.75 deg, which the steep incidence
        # power of the side sensors turns into up to ~10 % (the real sensors' noise)
        assert np.allclose(prox, want, rtol=0.12, atol=10.0), (gap, heading_deg, np.round(prox), np.round(want))
        seen.append(max(prox))
    assert min(seen[:3]) > 300  # the near cases are seen, not just nothing against nothing
