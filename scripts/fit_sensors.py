#!/usr/bin/env python3
"""Fit the simulated Khepera's IR and ambient-light responses to real Khepera readings; writes cgps_sim/data/sensor_fit.json.

The readings (Nolfi's evorobot samples, see ../shared/data/khepera/README.md)
are read from ``../shared/data/khepera`` next to the repository, or from the
directory named by the environment variable CGPS_KHEPERA_DATA; they are never
copied into this repository.

    python scripts/fit_sensors.py            # fit and write cgps_sim/data/sensor_fit.json
    python scripts/fit_sensors.py --check    # only report the committed fit's errors

The model (cgps_sim.sensors.SensorModel) is evaluated on the tables' geometry
exactly: the robot at distance D (mm, body to wall or lamp) with the wall or
lamp at angle -heading in its frame; each sensor's rays are intersected with
the wall line in closed form. Nelder-Mead minimises the mean squared error of
the 0..1023 readings (wall) and of the 0..1 light activation (lamp).
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from cgps_sim import khepera as K  # noqa: E402
from cgps_sim.sensors import FIT_FILE, IR_RANGE_MM, SensorModel, ray_layout  # noqa: E402

WALL_FILE = "khepera-wall.sample"
LIGHT_FILE = "khepera-light.sample"


def data_dir() -> Path | None:
    """Where the real readings are, or None if absent."""
    env = os.environ.get("CGPS_KHEPERA_DATA")
    for d in ([Path(env)] if env else []) + [REPO.parent / "shared" / "data" / "khepera"]:
        if (d / WALL_FILE).exists():
            return d
    return None


def load_sample(path: Path):
    """(readings (ndist, nangles, nsensors) in 0..1, distances mm (ndist,), headings rad (nangles,))."""
    lines = Path(path).read_text().split("\n")
    ns, na, nd, d0, step = (float(v) for v in lines[0].split())
    ns, na, nd = int(ns), int(na), int(nd)
    out = np.zeros((nd, na, ns))
    i = 1
    for t in range(nd):
        if not lines[i].startswith("TURN"):
            raise ValueError(f"{path}: line {i + 1}: expected 'TURN {t}', got {lines[i]!r}")
        i += 1
        for a in range(na):
            out[t, a] = [float(v) for v in lines[i].split()]
            i += 1
    dist = d0 + step * np.arange(nd)
    heading = np.radians(np.arange(na) * 360.0 / na)
    return out, dist, heading


def model_wall(m: SensorModel, dist: np.ndarray, heading: np.ndarray) -> np.ndarray:
    """Simulated proximity readings facing a white wall: (ndist, nangles, 8)."""
    o, u, t0 = ray_layout(m, K.RobotSpec())  # (8, n, 2)
    R = K.BODY_RADIUS_MM
    nx, ny = np.cos(-heading), np.sin(-heading)  # wall normal in the robot frame (nangles,)
    on = o[None, :, :, 0] * nx[:, None, None] + o[None, :, :, 1] * ny[:, None, None]  # (na, 8, n)
    un = u[None, :, :, 0] * nx[:, None, None] + u[None, :, :, 1] * ny[:, None, None]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (R + dist[:, None, None, None] - on[None]) / un[None]  # (nd, na, 8, n)
    hit = (un[None] > 0) & (t >= 0) & (t <= IR_RANGE_MM)
    tt = np.where(hit, t0[None, None] + t, np.inf)
    cos_inc = np.broadcast_to(np.clip(un[None], 0.0, 1.0), tt.shape)
    return m.ir_reading(tt, cos_inc, 1.0)


def model_light(m: SensorModel, dist: np.ndarray, heading: np.ndarray) -> np.ndarray:
    """Simulated light activation (0..1) facing a lamp: (ndist, nangles, 8)."""
    R = K.BODY_RADIUS_MM
    lx = (R + dist[:, None]) * np.cos(-heading)[None, :]
    ly = (R + dist[:, None]) * np.sin(-heading)[None, :]
    spos = K.SENSOR_POS_MM
    vx = lx[..., None] - spos[:, 0]
    vy = ly[..., None] - spos[:, 1]
    d = np.hypot(vx, vy)
    cos_psi = (vx * np.cos(K.SENSOR_ANGLE_RAD) + vy * np.sin(K.SENSOR_ANGLE_RAD)) / d
    return np.minimum(1.0, m.lamp_light(d, cos_psi))


def nelder_mead(f, x0, step, iters=1500, tol=1e-9):
    """Minimise f from x0 (plain Nelder-Mead; no SciPy needed)."""
    n = len(x0)
    pts = [np.asarray(x0, float)] + [np.asarray(x0, float) + np.eye(n)[i] * step[i] for i in range(n)]
    vals = [f(p) for p in pts]
    for _ in range(iters):
        order = np.argsort(vals)
        pts = [pts[i] for i in order]
        vals = [vals[i] for i in order]
        if abs(vals[-1] - vals[0]) <= tol * (abs(vals[0]) + tol):
            break
        c = np.mean(pts[:-1], axis=0)
        xr = c + (c - pts[-1])
        fr = f(xr)
        if fr < vals[0]:
            xe = c + 2.0 * (c - pts[-1])
            fe = f(xe)
            pts[-1], vals[-1] = (xe, fe) if fe < fr else (xr, fr)
        elif fr < vals[-2]:
            pts[-1], vals[-1] = xr, fr
        else:
            xc = c + 0.5 * (pts[-1] - c)
            fc = f(xc)
            if fc < vals[-1]:
                pts[-1], vals[-1] = xc, fc
            else:
                pts = [pts[0]] + [pts[0] + 0.5 * (p - pts[0]) for p in pts[1:]]
                vals = [vals[0]] + [f(p) for p in pts[1:]]
    i = int(np.argmin(vals))
    return pts[i], vals[i]


IR_FIELDS = ("ir_t50_mm", "ir_scale_mm", "ir_gain", "ir_cos_power", "ir_sigma_deg", "ir_offset")
LIGHT_FIELDS = ("light_d50_mm", "light_scale_mm", "light_gain", "light_cos_power", "light_half_fov_deg")
BOUNDS = {"ir_t50_mm": (5, 60), "ir_scale_mm": (0.5, 20), "ir_gain": (0.1, 20), "ir_cos_power": (0, 6),
          "ir_sigma_deg": (3, 80), "ir_offset": (0, 30), "light_d50_mm": (20, 500), "light_scale_mm": (2, 200),
          "light_gain": (0.1, 20), "light_cos_power": (0.1, 8), "light_half_fov_deg": (10, 89)}


def _fit(m0: SensorModel, names, loss_of_model):
    def unpack(x):
        kw = {k: float(np.clip(v, *BOUNDS[k])) for k, v in zip(names, x)}
        return dataclasses.replace(m0, **kw)

    def loss(x):
        pen = sum(max(0.0, BOUNDS[k][0] - v) + max(0.0, v - BOUNDS[k][1]) for k, v in zip(names, x))
        return loss_of_model(unpack(x)) * (1.0 + pen)

    x0 = np.array([getattr(m0, k) for k in names], float)
    x, _ = nelder_mead(loss, x0, step=np.maximum(np.abs(x0) * 0.2, 0.5))
    x, _ = nelder_mead(loss, x, step=np.maximum(np.abs(x) * 0.05, 0.1))  # restart
    return unpack(x)


def errors(m: SensorModel, d: Path) -> dict:
    wall, wd, wh = load_sample(d / WALL_FILE)
    light, ld, lh = load_sample(d / LIGHT_FILE)
    sim_wall = model_wall(m, wd, wh)
    sim_light = model_light(m, ld, lh)
    real_wall = wall * K.PROXIMITY_MAX
    return {
        "wall_rmse_units": float(np.sqrt(np.mean((sim_wall - real_wall) ** 2))),
        "wall_rmse_units_front_facing": float(np.sqrt(np.mean((sim_wall[:, 0, 2:4] - real_wall[:, 0, 2:4]) ** 2))),
        "light_rmse_activation": float(np.sqrt(np.mean((sim_light - light) ** 2))),
    }


def fit(d: Path, rays: int = 3, half_fov: float = 30.0) -> SensorModel:
    wall, wd, wh = load_sample(d / WALL_FILE)
    light, ld, lh = load_sample(d / LIGHT_FILE)
    real_wall = wall * K.PROXIMITY_MAX
    m = dataclasses.replace(SensorModel(), ir_rays=rays, ir_half_fov_deg=half_fov)
    m = _fit(m, IR_FIELDS, lambda mm: float(np.mean((model_wall(mm, wd, wh) - real_wall) ** 2)))
    m = _fit(m, LIGHT_FIELDS, lambda mm: float(np.mean((model_light(mm, ld, lh) - light) ** 2)))
    return dataclasses.replace(m, fitted_from=f"{WALL_FILE}, {LIGHT_FILE} (evorobotpy2, S. Nolfi) by scripts/fit_sensors.py")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--check", action="store_true", help="only report the committed fit's errors")
    ap.add_argument("--out", type=Path, default=FIT_FILE)
    ap.add_argument("--rays", type=int, default=3, help="rays per proximity sensor")
    ap.add_argument("--half-fov", type=float, default=30.0, help="half field of view of the rays (deg)")
    args = ap.parse_args(argv)
    d = data_dir()
    if d is None:
        print("real Khepera readings not found: set CGPS_KHEPERA_DATA or put them in ../shared/data/khepera",
              file=sys.stderr)
        return 2
    if args.check:
        m = SensorModel.load(args.out)
        print(json.dumps({"model": m.to_json(), "errors": errors(m, d)}, indent=2))
        return 0
    m = fit(d, args.rays, args.half_fov)
    out = m.to_json()
    out["errors"] = errors(m, d)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(out, indent=2) + "\n")
    print(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
