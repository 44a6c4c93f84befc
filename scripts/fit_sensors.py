#!/usr/bin/env python3
"""Fit each simulated Khepera IR sensor to the real wall readings and check the fit on the real cylinder readings; writes cgps_sim/data/sensor_fit.json.

The readings (Nolfi's evorobot samples, see ../shared/data/khepera/README.md)
are read from the directory named by the environment variable
CGPS_KHEPERA_DATA, else from ``shared/data/khepera`` beside the repository
(``../shared/data/khepera``) or beside one of its parent folders (a git
worktree); they are never copied into this repository.

    python scripts/fit_sensors.py            # fit, print the errors, write cgps_sim/data/sensor_fit.json
    python scripts/fit_sensors.py --check    # only print the committed fit's errors

The model (cgps_sim.sensors.SensorModel) is evaluated on the tables' geometry
exactly: the robot at distance D (mm, body to surface) with the wall or the
cylinder at angle -heading in its frame; each sensor's rays are intersected
with the wall line or the cylinder's circle in closed form, giving each ray's
distance and angle of incidence. Each sensor's own curve (saturation and
fade-out distances, decay, power of the incidence cosine, offset) is fitted by
Nelder-Mead to that sensor's wall readings at every distance and heading
(mean squared error of the 0..1023 readings); the ray fan is shared and set
on the command line. The cylinder table is not fitted: its errors check the
fit. There are no real ambient-light readings in the tables (the files named
light and scylinder are copies of the cylinder table), so nothing is fitted
to them: the light model's numbers come from the Khepera manual
(cgps_sim/sensors.py).
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from cgps_sim import khepera as K  # noqa: E402
from cgps_sim.sensors import FIT_FILE, IR_RANGE_MM, SensorModel, ray_layout  # noqa: E402

WALL_FILE = "khepera-wall.sample"
CYLINDER_FILE = "khepera-cylinder.sample"
# The cylinder's radius is not documented upstream (README of the tables); this
# is an assumption (a small round obstacle; --cylinder-radius changes it).
CYLINDER_RADIUS_MM = 12.5
# A reading below this counts as "nothing seen" when the fade-out distance is reported
FADE_LEVEL = 50.0
DATA_SUBDIR = Path("shared") / "data" / "khepera"


def data_dir() -> Path | None:
    """Where the real readings are, or None if absent."""
    env = os.environ.get("CGPS_KHEPERA_DATA")
    cands = ([Path(env)] if env else []) + [p / DATA_SUBDIR for p in REPO.parents]
    for d in cands:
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


def wall_rays(m: SensorModel, dist: np.ndarray, heading: np.ndarray):
    """Per-ray distances (inf = miss) and incidence cosines facing a wall: (ndist, nangles, 8, n) each."""
    o, u, t0 = ray_layout(m, K.RobotSpec())  # (8, n, 2)
    R = K.BODY_RADIUS_MM
    nx, ny = np.cos(-heading), np.sin(-heading)  # wall normal in the robot frame (nangles,)
    on = o[None, :, :, 0] * nx[:, None, None] + o[None, :, :, 1] * ny[:, None, None]  # (na, 8, n)
    un = u[None, :, :, 0] * nx[:, None, None] + u[None, :, :, 1] * ny[:, None, None]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (R + dist[:, None, None, None] - on[None]) / un[None]  # (nd, na, 8, n)
    hit = (un[None] > 0) & (t >= 0) & (t <= IR_RANGE_MM)
    tt = np.where(hit, t0[None, None] + t, np.inf)
    return tt, np.broadcast_to(np.clip(un[None], 0.0, 1.0), tt.shape)


def cylinder_rays(m: SensorModel, dist: np.ndarray, heading: np.ndarray, radius: float = CYLINDER_RADIUS_MM):
    """Per-ray distances (inf = miss) and incidence cosines facing a cylinder of `radius`: (ndist, nangles, 8, n)."""
    o, u, t0 = ray_layout(m, K.RobotSpec())
    R = K.BODY_RADIUS_MM
    d = np.stack([np.cos(-heading), np.sin(-heading)], axis=-1)  # direction of the centre (na, 2)
    ctr = (R + dist[:, None, None] + radius) * d[None]  # (nd, na, 2)
    p = o[None, None] - ctr[:, :, None, None, :]  # ray origins relative to the centre (nd, na, 8, n, 2)
    b = (p * u).sum(-1)
    disc = b * b - ((p * p).sum(-1) - radius * radius)
    t = -b - np.sqrt(np.maximum(disc, 0.0))
    hit = (disc >= 0.0) & (t >= 0.0) & (t <= IR_RANGE_MM)
    q = p + t[..., None] * u  # hit point relative to the centre
    cos_inc = np.clip(-(q * u).sum(-1) / radius, 0.0, 1.0)
    return np.where(hit, t0 + t, np.inf), cos_inc


def model_wall(m: SensorModel, dist: np.ndarray, heading: np.ndarray) -> np.ndarray:
    """Simulated proximity readings facing a white wall: (ndist, nangles, 8)."""
    tt, c = wall_rays(m, dist, heading)
    return m.ir_reading(tt, c, 1.0)


def model_cylinder(m: SensorModel, dist: np.ndarray, heading: np.ndarray,
                   radius: float = CYLINDER_RADIUS_MM) -> np.ndarray:
    """Simulated proximity readings facing a white cylinder: (ndist, nangles, 8)."""
    tt, c = cylinder_rays(m, dist, heading, radius)
    return m.ir_reading(tt, c, 1.0)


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


# Each sensor's own parameters (SensorModel's per-sensor fields) and their bounds
IR_FIELDS = ("ir_sat_mm", "ir_zero_mm", "ir_decay_mm", "ir_cos_power", "ir_offset")
BOUNDS = {"ir_sat_mm": (0.0, 40.0), "ir_zero_mm": (5.0, 70.0), "ir_decay_mm": (0.5, 200.0),
          "ir_cos_power": (0.0, 8.0), "ir_offset": (0.0, 30.0)}
STARTS = [(15.0, 35.0, decay, p, 3.0) for decay in (5.0, 20.0) for p in (0.3, 1.5, 4.0)]


def _clip(x) -> list:
    v = [float(np.clip(x[j], *BOUNDS[k])) for j, k in enumerate(IR_FIELDS)]
    v[1] = max(v[1], v[0] + 1.0)  # fade-out beyond saturation
    return v


def _sensor_reading(x, tt, c, w) -> np.ndarray:
    """One sensor's readings (SensorModel.ir_reading for one sensor) from its rays (..., n)."""
    sat, zero, decay, p, off = x
    hit = np.isfinite(tt) & (c > 0.0)
    e = np.where(hit, c ** p * np.exp(-np.where(hit, tt, 0.0) / decay), 0.0)
    s1, s0 = math.exp(-sat / decay), math.exp(-zero / decay)
    return np.minimum(K.PROXIMITY_MAX, K.PROXIMITY_MAX * np.clip((e @ w - s0) / (s1 - s0), 0.0, 1.0) + off)


def fit_sensor(tt, c, w, real) -> list:
    """One sensor's parameters (IR_FIELDS order) fitted to its readings `real` given its rays' geometry."""
    def loss(x):
        pen = sum(max(0.0, BOUNDS[k][0] - v) + max(0.0, v - BOUNDS[k][1]) for k, v in zip(IR_FIELDS, x))
        pen += max(0.0, x[0] + 1.0 - x[1])
        return float(np.mean((_sensor_reading(_clip(x), tt, c, w) - real) ** 2)) * (1.0 + pen)

    best = None
    for x0 in STARTS:
        x, v = nelder_mead(loss, np.array(x0), step=np.maximum(np.abs(x0) * 0.2, 0.3), iters=800)
        x, v = nelder_mead(loss, x, step=np.maximum(np.abs(x) * 0.05, 0.1), iters=800)  # restart
        if best is None or v < best[1]:
            best = (x, v)
    return _clip(best[0])


def fit(d: Path, rays: int, half_fov: float, sigma: float) -> SensorModel:
    wall, wd, wh = load_sample(d / WALL_FILE)
    real = wall * K.PROXIMITY_MAX
    m = dataclasses.replace(SensorModel(), ir_rays=rays, ir_half_fov_deg=half_fov, ir_sigma_deg=sigma)
    tt, c = wall_rays(m, wd, wh)
    w = m.ray_weights()
    per = [fit_sensor(tt[:, :, i], c[:, :, i], w, real[:, :, i]) for i in range(K.N_SENSORS)]
    kw = {k: tuple(p[j] for p in per) for j, k in enumerate(IR_FIELDS)}
    return dataclasses.replace(m, **kw, fitted_from=f"{WALL_FILE} (evorobotpy2, S. Nolfi) by scripts/fit_sensors.py, "
                                                    f"each sensor on its own; checked on {CYLINDER_FILE}")


def _fade_mm(readings: np.ndarray, dist: np.ndarray) -> list:
    """Per sensor, the first distance at which the reading is below FADE_LEVEL at every heading (None: never)."""
    mx = readings.max(axis=1)  # (ndist, 8)
    out = []
    for i in range(mx.shape[1]):
        below = np.nonzero(mx[:, i] < FADE_LEVEL)[0]
        out.append(float(dist[below[0]]) if len(below) else None)
    return out


def errors(m: SensorModel, d: Path, radius: float = CYLINDER_RADIUS_MM) -> dict:
    """RMSE (0..1023 units) per sensor and over all, against the wall table (fitted) and the cylinder
    table (the check), and the distances at which real and simulated readings fade."""
    wall, wd, wh = load_sample(d / WALL_FILE)
    cyl, cd, ch = load_sample(d / CYLINDER_FILE)
    real_w, real_c = wall * K.PROXIMITY_MAX, cyl * K.PROXIMITY_MAX
    sim_w, sim_c = model_wall(m, wd, wh), model_cylinder(m, cd, ch, radius)

    def rmse(a, b):
        return [float(v) for v in np.sqrt(np.mean((a - b) ** 2, axis=(0, 1)))], float(np.sqrt(np.mean((a - b) ** 2)))

    (wall_ps, wall_all), (cyl_ps, cyl_all) = rmse(sim_w, real_w), rmse(sim_c, real_c)
    return {
        "wall_rmse_units": wall_all, "wall_rmse_units_per_sensor": wall_ps,
        "cylinder_rmse_units": cyl_all, "cylinder_rmse_units_per_sensor": cyl_ps,
        "cylinder_radius_mm_assumed": radius,
        "fade_mm": {"real_wall": _fade_mm(real_w, wd), "sim_wall": _fade_mm(sim_w, wd),
                    "real_cylinder": _fade_mm(real_c, cd), "sim_cylinder": _fade_mm(sim_c, cd)},
    }


def format_errors(err: dict) -> str:
    def row(name, vals, fmt="{:6.1f}"):
        return f"{name:<28}" + "".join("     -" if v is None else fmt.format(v) for v in vals)

    lines = [f"{'sensor':<28}" + "".join(f"{i:6d}" for i in range(K.N_SENSORS)) + "    all",
             row("wall RMSE", err["wall_rmse_units_per_sensor"]) + f"{err['wall_rmse_units']:7.1f}",
             row("cylinder RMSE", err["cylinder_rmse_units_per_sensor"]) + f"{err['cylinder_rmse_units']:7.1f}"]
    for k, v in err["fade_mm"].items():
        lines.append(row(f"fade < {FADE_LEVEL:.0f} mm, {k.replace('_', ' ')}", v, "{:6.0f}"))
    lines.append(f"(cylinder radius assumed {err['cylinder_radius_mm_assumed']} mm; RMSE in 0..1023 units "
                 f"over {K.N_SENSORS} sensors x every heading and distance)")
    return "\n".join(lines)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--check", action="store_true", help="only report the committed fit's errors")
    ap.add_argument("--out", type=Path, default=FIT_FILE)
    ap.add_argument("--rays", type=int, default=SensorModel.ir_rays, help="rays per proximity sensor")
    ap.add_argument("--half-fov", type=float, default=SensorModel.ir_half_fov_deg,
                    help="half field of view of the rays (deg)")
    ap.add_argument("--sigma", type=float, default=SensorModel.ir_sigma_deg, help="width of the rays' weights (deg)")
    ap.add_argument("--cylinder-radius", type=float, default=CYLINDER_RADIUS_MM,
                    help="radius of the real table's cylinder (mm; undocumented upstream)")
    args = ap.parse_args(argv)
    d = data_dir()
    if d is None:
        print("real Khepera readings not found: set CGPS_KHEPERA_DATA or put them in ../shared/data/khepera",
              file=sys.stderr)
        return 2
    if args.check:
        m = SensorModel.load(args.out)
        print(format_errors(errors(m, d, args.cylinder_radius)))
        return 0
    m = fit(d, args.rays, args.half_fov, args.sigma)
    err = errors(m, d, args.cylinder_radius)
    out = m.to_json()
    out["errors"] = err
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(out, indent=2) + "\n")
    print(format_errors(err))
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
