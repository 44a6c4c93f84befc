"""The Khepera's IR proximity and ambient-light sensor models: ray layout, response curves fitted to real readings, noise."""
from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, fields
from functools import cached_property
from pathlib import Path

import numpy as np

from . import khepera as K

FIT_FILE = Path(__file__).resolve().parent / "data" / "sensor_fit.json"

# K-Team, "Khepera User Manual" (v5.02, 1999), section 5.3 "Infra-red proximity
# sensors", "Ambient light measurements": the same SFH900 sensors read about 500
# in the dark and about 50 in bright light (docs/design.md "The robot").
AMBIENT_DARK = 500
AMBIENT_BRIGHT = 50
# docs/design.md: noise about 10 % on proximity, 5 % on ambient light.
PROXIMITY_NOISE_REL = 0.10
AMBIENT_NOISE_REL = 0.05
# Real sensors facing nothing read a few units (khepera-wall.sample: 0..13 of 1023).
PROXIMITY_NOISE_ABS = 3.0
# How far a proximity ray reaches (beyond ~45 mm the real sensors read ~0).
IR_RANGE_MM = 60.0
# Rays start this far inside the body's disc (on the ray through the sensor), so
# that they never start inside a wall the body touches (the Webots sensors sit up
# to 0.5 mm outside a 55 mm disc). The robot itself is never hit: in kinematic
# mode it is no pybullet body at all, in physics mode rays skip its collision
# group (rays starting inside a body it could hit cost ~2.5 x more in Bullet).
RAY_START_INSIDE_MM = 0.5
# The ambient sensors look at the light a little ahead of themselves: sampling the
# room light there turns the light field into a gradient across the body.
AMBIENT_LOOKAHEAD_MM = 30.0
_MM = 0.001  # pybullet works in metres (world.MM)

N_IR = K.N_SENSORS  # one value per proximity sensor in each per-sensor field


def _per_sensor(v) -> tuple:
    """A per-sensor field as a tuple of 8 floats (a scalar applies to every sensor)."""
    a = np.broadcast_to(np.asarray(v, dtype=float), (N_IR,))
    return tuple(float(x) for x in a)


PER_SENSOR_FIELDS = ("ir_sat_mm", "ir_zero_mm", "ir_decay_mm", "ir_cos_power", "ir_offset")


@dataclass(frozen=True)
class SensorModel:
    """Parameters of the sensor responses (defaults: rough; fitted values in data/sensor_fit.json).

    Proximity, each of the 8 sensors on its own curve (the `ir_*` fields other
    than the ray fan hold one value per sensor): sensor i casts `ir_rays` rays
    over +-`ir_half_fov_deg`, weighted by a Gaussian of width `ir_sigma_deg`
    (weights summing to 1). A ray hitting a surface of reflectivity rho at
    distance t (mm from the sensor) with incidence cosine c returns
    e = rho * c**ir_cos_power[i] * exp(-t / ir_decay_mm[i]); with S the
    weighted sum over the sensor's rays, the reading is
    1023 * clip((S - S0) / (S1 - S0), 0, 1) + ir_offset[i] (at most 1023), where
    S1 = exp(-ir_sat_mm[i] / ir_decay_mm[i]) and S0 = exp(-ir_zero_mm[i] / ir_decay_mm[i]):
    a white surface filling the fan at normal incidence reads 1023 up to
    `ir_sat_mm` and nothing (the offset) from `ir_zero_mm` on. The threshold S0
    gives the real sensors' sharp fade; it also makes a surface that fills
    only part of the fan (a post, a corner) or is seen obliquely fade sooner.
    Ambient: a lamp at distance d (from the sensor) seen at angle psi off the
    sensor's axis, not hidden behind a solid, gives light
    intensity * light_gain * max(0, cos psi)**light_cos_power / (1 + exp((d - light_d50_mm) / light_scale_mm)).
    The reading is AMBIENT_DARK - (AMBIENT_DARK - AMBIENT_BRIGHT) * min(1, room + lamps),
    where room is the arena's ambient light dimmed by its dark areas.
    AMBIENT_DARK and AMBIENT_BRIGHT are the manual's; the real tables hold no
    light readings, so the lamp's reach is a modelling choice, not a fit: the
    receiver is taken as a cosine (Lambertian) one over its half space
    (light_cos_power 1, light_half_fov_deg 90), and a unit lamp saturates it
    (the manual's bright reading, ~50) within about 9 cm and adds under 1 %
    of full light beyond about 24 cm.
    """

    ir_rays: int = 5
    ir_half_fov_deg: float = 60.0
    ir_sigma_deg: float = 35.0
    ir_sat_mm: tuple = (22.0,) * N_IR
    ir_zero_mm: tuple = (40.0,) * N_IR
    ir_decay_mm: tuple = (10.0,) * N_IR
    ir_cos_power: tuple = (1.0,) * N_IR
    ir_offset: tuple = (3.0,) * N_IR
    light_d50_mm: float = 60.0
    light_scale_mm: float = 30.0
    light_gain: float = 4.0
    light_cos_power: float = 1.0
    light_half_fov_deg: float = 90.0
    fitted_from: str = "defaults (not fitted)"

    def __post_init__(self):
        for name in PER_SENSOR_FIELDS:
            object.__setattr__(self, name, _per_sensor(getattr(self, name)))
        for i in range(N_IR):
            if not self.ir_decay_mm[i] > 0.0 or not self.ir_zero_mm[i] > self.ir_sat_mm[i]:
                raise ValueError(f"SensorModel: sensor {i} needs ir_decay_mm > 0 and ir_zero_mm > ir_sat_mm, "
                                 f"got {self.ir_decay_mm[i]}, {self.ir_zero_mm[i]} <= {self.ir_sat_mm[i]}")

    @classmethod
    def load(cls, path=FIT_FILE) -> "SensorModel":
        """The fitted model if `path` exists, else the defaults (fields of older files are ignored)."""
        path = Path(path)
        if not path.exists():
            return cls()
        raw = json.loads(path.read_text())
        names = {f.name for f in fields(cls)}
        return cls(**{k: v for k, v in raw.items() if k in names})

    def to_json(self) -> dict:
        d = asdict(self)
        for name in PER_SENSOR_FIELDS:
            d[name] = list(d[name])
        return d

    # --- response curves (vectorised; the sensor axis is the one before the ray axis) ---
    def ray_offsets(self) -> np.ndarray:
        if self.ir_rays == 1:
            return np.zeros(1)
        return np.radians(np.linspace(-self.ir_half_fov_deg, self.ir_half_fov_deg, self.ir_rays))

    def ray_weights(self) -> np.ndarray:
        a = self.ray_offsets()
        w = np.exp(-0.5 * (a / math.radians(self.ir_sigma_deg)) ** 2)
        return w / w.sum()

    def ir_thresholds(self) -> tuple[np.ndarray, np.ndarray]:
        """(S0, S1) per sensor: the weighted ray sum reading nothing, and saturating."""
        lam = np.asarray(self.ir_decay_mm)
        return np.exp(-np.asarray(self.ir_zero_mm) / lam), np.exp(-np.asarray(self.ir_sat_mm) / lam)

    @cached_property
    def _ir_arrays(self) -> tuple:
        """(ray weights, decay (8, 1), cos power (8, 1), S0, S1 - S0, offset): ir_reading's constants, made once."""
        s0, s1 = self.ir_thresholds()
        col = (slice(None), None)  # per-sensor parameters on the sensor axis
        return (self.ray_weights(), np.asarray(self.ir_decay_mm)[col], np.asarray(self.ir_cos_power)[col],
                s0, s1 - s0, np.asarray(self.ir_offset))

    def ir_reading(self, t_mm, cos_inc, reflectivity) -> np.ndarray:
        """Noise-free proximity readings (float) from per-ray distances (mm from the sensor), incidence
        cosines and reflectivities of shape (..., 8, n_rays), sensors on the axis before the rays
        (e.g. (8, n_rays)); inf distance = no hit. Returns shape (..., 8)."""
        t = np.asarray(t_mm, dtype=float)
        if t.ndim < 2 or t.shape[-2] != N_IR or t.shape[-1] != self.ir_rays:
            raise ValueError(f"ir_reading: expected distances of shape (..., {N_IR}, {self.ir_rays}), got {t.shape}")
        w, lam, p, s0, span, off = self._ir_arrays
        c = np.clip(cos_inc, 0.0, 1.0)
        hit = np.isfinite(t) & (c > 0.0)  # a surface seen edge-on or from behind reflects nothing back
        e = np.where(hit, reflectivity * c ** p * np.exp(-np.where(hit, t, 0.0) / lam), 0.0)
        frac = np.clip((e @ w - s0) / span, 0.0, 1.0)
        return np.minimum(K.PROXIMITY_MAX, K.PROXIMITY_MAX * frac + off)

    def lamp_light(self, d_mm, cos_psi, intensity=1.0) -> np.ndarray:
        z = np.clip((np.asarray(d_mm, dtype=float) - self.light_d50_mm) / self.light_scale_mm, -60.0, 60.0)
        cmin = math.cos(math.radians(self.light_half_fov_deg))
        c = np.asarray(cos_psi, dtype=float)
        ang = np.where(c > cmin, np.clip((c - cmin) / (1.0 - cmin), 0.0, 1.0) ** self.light_cos_power, 0.0)
        return intensity * self.light_gain * ang / (1.0 + np.exp(z))


def ambient_reading_scalar(light: float) -> float:
    """`ambient_reading` for one light level."""
    light = 0.0 if light < 0.0 else (1.0 if light > 1.0 else light)
    return AMBIENT_DARK - (AMBIENT_DARK - AMBIENT_BRIGHT) * light


def ambient_reading(light) -> np.ndarray:
    """Noise-free ambient readings from a light level (0 dark .. 1 bright)."""
    return AMBIENT_DARK - (AMBIENT_DARK - AMBIENT_BRIGHT) * np.clip(light, 0.0, 1.0)


def ray_layout(model: SensorModel, spec: K.RobotSpec | None = None):
    """Per-ray origins and directions in the robot frame, and the signed distance from
    each sensor to its ray's origin along the ray: arrays (8, n, 2), (8, n, 2), (8, n)."""
    spec = spec or K.RobotSpec()
    pos = np.asarray(spec.sensor_pos_mm, dtype=float)
    ang = np.asarray(spec.sensor_angle_rad, dtype=float)[:, None] + model.ray_offsets()[None, :]
    u = np.stack([np.cos(ang), np.sin(ang)], axis=-1)
    p = np.broadcast_to(pos[:, None, :], u.shape)
    r_start = spec.body_radius_mm - RAY_START_INSIDE_MM
    # the ray leaves the disc of radius r_start at p + t0 u (t0 < 0: behind the sensor)
    b = (p * u).sum(-1)
    c = (p * p).sum(-1) - r_start ** 2
    disc = b * b - c
    t0 = np.where(disc >= 0.0, -b + np.sqrt(np.maximum(disc, 0.0)), 0.0)
    return p + t0[..., None] * u, u, t0


# --- ray casting: the sensors in a world (the responses above turn hits into readings) -------

@dataclass(frozen=True)
class SensorRig:
    """The sensors' robot-frame geometry, prepared once: the IR rays stacked so that one
    product places them all, and each ambient sensor's position and axis."""

    ray_pts: np.ndarray
    """(2n, 3) homogeneous robot-frame points in m (x, y, 1): the n rays' starts, then their ends."""
    rays: tuple
    """Per ray (ux, uy, t0): its robot-frame direction and the sensor-to-start distance (mm)."""
    n_per: int
    """Rays per sensor."""
    sensors: tuple
    """Per sensor (x_mm, y_mm, cos, sin) of its position and axis in the robot frame."""
    body_radius_mm: float
    lamp_reach_mm: float
    """Beyond this distance (times a lamp's intensity, if > 1) a lamp needs no ray."""
    lamp_cmin: float
    """Cosine of the ambient sensors' half field of view."""
    no_hit: tuple
    """The proximity readings when no ray hits anything (the model's, computed once)."""


def sensor_rig(model: SensorModel, spec: K.RobotSpec) -> SensorRig:
    o, u, t0 = ray_layout(model, spec)
    n_per = o.shape[1]
    o, u = o.reshape(-1, 2), u.reshape(-1, 2)
    n = len(o)
    # homogeneous robot-frame points (x, y, 1): one product with
    # [[c, s, 0], [-s, c, 0], [X, Y, Z]] places them in the world at sensor height
    pts = np.ones((2 * n, 3))
    pts[:n, :2] = o * _MM
    pts[n:, :2] = (o + u * IR_RANGE_MM) * _MM
    t0 = t0.reshape(-1)
    rays = tuple((float(u[j, 0]), float(u[j, 1]), float(t0[j])) for j in range(n))
    spos = np.asarray(spec.sensor_pos_mm, dtype=float)
    sang = np.asarray(spec.sensor_angle_rad, dtype=float)
    sensors = tuple((float(spos[i, 0]), float(spos[i, 1]), math.cos(sang[i]), math.sin(sang[i]))
                    for i in range(len(spos)))
    # beyond this distance a lamp adds less than 1e-3 of full light (under half a unit
    # of ambient reading) and needs no ray
    reach = model.light_d50_mm + model.light_scale_mm * math.log(max(model.light_gain, 1e-3) / 1e-3) \
        + spec.body_radius_mm
    shape = (K.N_SENSORS, n_per)
    no_hit = tuple(model.ir_reading(np.full(shape, np.inf), np.zeros(shape), np.zeros(shape)).tolist())
    return SensorRig(pts, rays, n_per, sensors, float(spec.body_radius_mm), reach,
                     math.cos(math.radians(model.light_half_fov_deg)), no_hit)


def clean_readings(rig: SensorRig, model: SensorModel, world, arena, x: float, y: float,
                   th: float) -> tuple[list, list]:
    """Noise-free (ambient, proximity) float readings of the robot at (x, y, th) in `world`
    (a `world.StaticWorld`) holding `arena`.

    Proximity: the IR rays cast in one `rayTestBatch` with the lamps' occlusion rays;
    each hit's distance from its sensor, incidence cosine and the solid's reflectivity
    go to `model.ir_reading` as (8, n_per) arrays. Ambient: the room light dimmed by the
    dark areas, sampled AMBIENT_LOOKAHEAD_MM ahead of each sensor, plus the lamps each
    sensor sees."""
    c, s = math.cos(th), math.sin(th)
    n = len(rig.rays)
    zh = K.SENSOR_HEIGHT_MM * _MM
    P = rig.ray_pts @ np.array([[c, s, 0.0], [-s, c, 0.0], [x * _MM, y * _MM, zh]])
    fr, to = P[:n], P[n:]
    reach = rig.lamp_reach_mm
    lamps = [lp for lp in arena.lamps
             if math.hypot(lp.position[0] - x, lp.position[1] - y) < reach * max(lp.intensity, 1.0)]
    if lamps:
        r_edge = rig.body_radius_mm - RAY_START_INSIDE_MM
        lf, lt = [], []
        for lamp in lamps:
            lx, ly = lamp.position
            vx, vy = lx - x, ly - y
            d = math.hypot(vx, vy) or 1e-9
            lf.append(((x + vx / d * r_edge) * _MM, (y + vy / d * r_edge) * _MM, zh))
            lt.append((lx * _MM, ly * _MM, zh))
        fr, to = fr.tolist() + lf, to.tolist() + lt
    body = world.body
    res = world.ray_test_batch(fr, to) if body >= 0 else []
    hits = [j for j in range(n) if res[j][0] == body] if res else []
    if hits:
        t = np.full(n, np.inf)
        cos_inc = np.zeros(n)
        rho = np.zeros(n)
        refl = world.reflectivity_ext
        for j in hits:  # the first n results are the IR rays
            r = res[j]
            ux, uy, t0 = rig.rays[j]
            nrm = r[4]
            t[j] = t0 + r[2] * IR_RANGE_MM
            cos_inc[j] = -((c * ux - s * uy) * nrm[0] + (s * ux + c * uy) * nrm[1])
            rho[j] = refl[r[1] + 1]
        shape = (K.N_SENSORS, rig.n_per)
        prox = model.ir_reading(t.reshape(shape), cos_inc.reshape(shape), rho.reshape(shape)).tolist()
    else:
        prox = list(rig.no_hit)
    # ambient light
    room = arena.ambient_light
    look = AMBIENT_LOOKAHEAD_MM
    visible = [res[n + k][0] != body for k in range(len(lamps))] if res else [True] * len(lamps)
    dark_near = arena.dark_areas and arena.darkness_may_reach(x, y, rig.body_radius_mm + look)
    if not dark_near and not lamps:
        return [ambient_reading_scalar(room)] * K.N_SENSORS, prox
    amb = []
    m = model
    lit = [(lp.position[0], lp.position[1], lp.intensity * m.light_gain) for k, lp in enumerate(lamps) if visible[k]]
    cmin, cpow = rig.lamp_cmin, m.light_cos_power
    d50, lscale = m.light_d50_mm, m.light_scale_mm
    dark, span = float(AMBIENT_DARK), float(AMBIENT_DARK - AMBIENT_BRIGHT)
    for sx, sy, ux, uy in rig.sensors:
        px, py = x + c * sx - s * sy, y + s * sx + c * sy
        dx, dy = c * ux - s * uy, s * ux + c * uy
        light = room * (1.0 - arena.darkness_at(px + dx * look, py + dy * look)) if dark_near else room
        for lx, ly, gain_i in lit:  # SensorModel.lamp_light, inlined (plain Python on every reading)
            vx, vy = lx - px, ly - py
            d = math.hypot(vx, vy) or 1e-9
            cp = (vx * dx + vy * dy) / d
            if cp > cmin:
                z = (d - d50) / lscale
                if z < 60.0:
                    light += gain_i * min(1.0, (cp - cmin) / (1.0 - cmin)) ** cpow / (1.0 + math.exp(z))
        amb.append(dark - span * (0.0 if light < 0.0 else (1.0 if light > 1.0 else light)))
    return amb, prox
