"""A tiny stand-in for cgps_sim.KheperaEnv (same observation/action/info contract), for controller tests.

A square box with one dark corner; a disc robot with differential drive;
proximity from the distance to the walls along each sensor's direction.
"""

from __future__ import annotations

import math

import numpy as np

R = 27.5  # body radius, mm
AXLE = 53.0
#: sensor angles (rad, 0 = ahead, + = left), Khepera layout: 0 left side .. 5 right side, 6-7 rear
ANGLES = np.radians([90, 45, 10, -10, -45, -90, -170, 170])


class FakeKhepera:
    def __init__(self, size=500.0, ticks_per_step=30, seed=None, max_steps=None, dark=True):
        self.size = size
        self.ticks_per_step = ticks_per_step
        self.max_steps = max_steps
        self.dark = dark
        self.rng = np.random.default_rng(seed)
        self.unwrapped = self
        self.obstacles = []  # (x, y, r) discs
        self.reset(seed=seed)

    def reset(self, *, seed=None, options=None):
        if seed is not None:
            self.rng = np.random.default_rng(seed)
        self.x, self.y, self.th = self.size / 2, self.size / 2, 0.0
        self.dl = self.dr = 0.0
        self.sl = self.sr = 0.0
        self.collisions = 0
        self.contact = False
        self.steps = 0
        self.t = 0.0
        return self._obs(), self._info(0, 0.0)

    # geometry
    def _wall_dist(self, x, y):
        d = min(x, y, self.size - x, self.size - y) - R
        for ox, oy, orad in self.obstacles:
            d = min(d, math.hypot(x - ox, y - oy) - orad - R)
        return d

    def _ray(self, a):
        dx, dy = math.cos(self.th + a), math.sin(self.th + a)
        best = 1e9
        sx, sy = self.x + R * dx, self.y + R * dy
        if dx > 1e-9: best = min(best, (self.size - sx) / dx)
        if dx < -1e-9: best = min(best, -sx / dx)
        if dy > 1e-9: best = min(best, (self.size - sy) / dy)
        if dy < -1e-9: best = min(best, -sy / dy)
        for ox, oy, orad in self.obstacles:
            fx, fy = sx - ox, sy - oy
            b = fx * dx + fy * dy
            c = fx * fx + fy * fy - orad * orad
            disc = b * b - c
            if disc >= 0:
                t = -b - math.sqrt(disc)
                if t >= 0:
                    best = min(best, t)
        return max(best, 0.0)

    def _obs(self):
        prox = []
        for a in ANGLES:
            d = self._ray(a)
            v = 1023.0 if d < 18 else (1023.0 * math.exp(-(d - 18) / 6.0) if d < 60 else 0.0)
            prox.append(v * (1 + 0.1 * self.rng.standard_normal()))
        darkness = self._darkness()
        amb = [darkness * (1 + 0.05 * self.rng.standard_normal()) for _ in ANGLES]
        o = np.array(amb + prox + [self.sl, self.sr, self.dl / 0.08, self.dr / 0.08])
        return np.clip(np.round(o), -2**31, 2**31 - 1).astype(np.int32)

    def _darkness(self, x=None, y=None):
        x = self.x if x is None else x
        y = self.y if y is None else y
        if not self.dark:
            return 50.0
        d = math.hypot(x, y)  # dark corner at (0, 0)
        return 50 + 450 * max(0.0, 1 - d / 300.0)

    def _info(self, bumps, dark_time):
        return {"bumps": bumps, "collisions": self.collisions, "in_contact": self.contact,
                "pose": (self.x, self.y, self.th), "in_dark": math.hypot(self.x, self.y) < 150,
                "dark_time": dark_time, "wall_distance": self._wall_dist(self.x, self.y),
                "time": self.t, "ticks": self.steps * self.ticks_per_step, "arena": "fake"}

    def step(self, action):
        l, r = float(action[0]), float(action[1])
        self.sl, self.sr = l, r
        bumps, dark = 0, 0.0
        for _ in range(self.ticks_per_step):
            vl, vr = l * 8.0 * 0.01, r * 8.0 * 0.01  # mm per tick
            v, w = (vl + vr) / 2, (vr - vl) / AXLE
            nth = self.th + w
            nx, ny = self.x + v * math.cos(self.th + w / 2), self.y + v * math.sin(self.th + w / 2)
            if self._wall_dist(nx, ny) < 0:
                if not self.contact:
                    bumps += 1
                    self.collisions += 1
                self.contact = True
                self.th = nth
            else:
                self.contact = False
                self.x, self.y, self.th = nx, ny, nth
            self.dl += abs(vl)
            self.dr += abs(vr)
            if math.hypot(self.x, self.y) < 150:
                dark += 0.01
            self.t += 0.01
        self.steps += 1
        trunc = self.max_steps is not None and self.steps >= self.max_steps
        return self._obs(), 0.0, False, trunc, self._info(bumps, dark)

    def move_obstacle(self, i, dx, dy):
        ox, oy, r = self.obstacles[i]
        self.obstacles[i] = (ox + dx, oy + dy, r)

    def lift_to(self, arena, pose=None):
        self.obstacles = [(150.0, 350.0, 40.0), (350.0, 150.0, 40.0)]
        self.x, self.y, self.th = self.size / 2, self.size / 2, 1.0
        return self._obs()

    def get_state(self):
        return {"x": self.x, "y": self.y, "th": self.th, "dl": self.dl, "dr": self.dr,
                "sl": self.sl, "sr": self.sr, "collisions": self.collisions,
                "contact": self.contact, "steps": self.steps, "t": self.t,
                "obstacles": [list(o) for o in self.obstacles],
                "rng": self.rng.bit_generator.state}

    def set_state(self, d):
        for k in ("x", "y", "th", "dl", "dr", "sl", "sr", "collisions", "contact", "steps", "t"):
            setattr(self, k, d[k])
        self.obstacles = [tuple(o) for o in d["obstacles"]]
        self.rng.bit_generator.state = d["rng"]

    def close(self):
        pass
