"""The gymnasium environment `KheperaEnv`: a simulated Khepera I in an arena, stepped in 10 ms ticks."""
from __future__ import annotations

import collections
import math
import os
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from . import khepera as K
from .arena import Arena, arena_to_dict, load_arena, point_clearance_2d
from .sensors import (AMBIENT_LOOKAHEAD_MM, AMBIENT_NOISE_REL, IR_RANGE_MM, PROXIMITY_NOISE_ABS,
                      PROXIMITY_NOISE_REL, RAY_START_INSIDE_MM, AMBIENT_BRIGHT, AMBIENT_DARK, SensorModel,
                      ambient_reading_scalar, ray_layout)
from .world import CLEARANCE_HORIZON_MM, MM, StaticWorld

MODES = ("kinematic", "physics")
# Wheel slip against the floor (relative s.d. of each wheel's travel, redrawn every
# step) when noise is on: the encoders count the regulated wheel speed exactly, the
# pose drifts a little from odometry, as on the real robot.
WHEEL_SLIP_SD = 0.02
# A contact ends when the body is this far from every solid again; touching a
# wall while wiggling against it is one bump, not one per tick.
CONTACT_RELEASE_MM = 1.0
# The kinematic robot's disc is tested against the world at most this far apart
# along its path (mm); a tick that moves further is split.
MAX_CHECK_TRAVEL_MM = 4.0
# Safety margin on cached clearances (mm).
_EPS_MM = 1e-6
# Measured speeds are reported within the speed register's range.
SPEED_OBS_LIMIT = 127
TRAIL_MAX_POINTS = 50000


def _display_available() -> bool:
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


_HAS_DISPLAY = _display_available()


class KheperaEnv(gym.Env):
    """A Khepera I robot in an arena (see DESIGN.md "The robot" and "Time model").

    One `step(action)` holds the two motor speeds (Khepera units of 8 mm/s,
    clipped to +-max_speed and rounded to integers) for `ticks_per_step` 10 ms
    ticks, checking collisions every tick, then reads the sensors once.
    Observation: the 20-int sensor frame (ambient[0..7], proximity[0..7],
    speed_left, speed_right, distance_left, distance_right). Reward: 0.0.
    """

    # "human" is offered only where there is a display to open pybullet's GUI on
    # (asking for it elsewhere raises a clear RuntimeError).
    metadata = {"render_modes": (["human"] if _HAS_DISPLAY else []) + ["rgb_array"], "render_fps": 10}

    def __init__(self, arena="default", mode: str = "kinematic", ticks_per_step: int = 1,
                 render_mode: str | None = None, seed: int | None = None, noise: bool = True,
                 max_steps: int | None = None, max_speed: int = K.MAX_SPEED_UNITS,
                 sensor_model: SensorModel | None = None, physics_dt: float | None = None,
                 physics_options: dict | None = None, clearance_cache: bool = True):
        super().__init__()
        if mode not in MODES:
            raise ValueError(f"mode must be one of {MODES}, got {mode!r}")
        if not isinstance(ticks_per_step, (int, np.integer)) or isinstance(ticks_per_step, bool) or ticks_per_step < 1:
            raise ValueError(f"ticks_per_step must be an integer >= 1, got {ticks_per_step!r}")
        if render_mode not in (None, "human", "rgb_array"):
            raise ValueError(f"render_mode must be None, 'human' or 'rgb_array', got {render_mode!r}")
        if max_steps is not None and (not isinstance(max_steps, (int, np.integer)) or max_steps < 1):
            raise ValueError(f"max_steps must be None or an integer >= 1, got {max_steps!r}")
        if not isinstance(max_speed, (int, np.integer)) or not 1 <= max_speed <= SPEED_OBS_LIMIT:
            raise ValueError(f"max_speed must be an integer in 1..{SPEED_OBS_LIMIT}, got {max_speed!r}")
        if render_mode == "human" and not _display_available():
            raise RuntimeError("render_mode='human' opens pybullet's GUI and needs a display, but neither "
                               "DISPLAY nor WAYLAND_DISPLAY is set; use render_mode='rgb_array' instead")
        self.mode = mode
        self.ticks_per_step = int(ticks_per_step)
        self.render_mode = render_mode
        self.noise = bool(noise)
        self.max_steps = None if max_steps is None else int(max_steps)
        self.spec_robot = K.RobotSpec(max_speed=int(max_speed))
        self.sensor_model = sensor_model or SensorModel.load()
        self._init_seed = seed
        # Kinematic mode: skip a tick's pybullet overlap test when it cannot fail (see
        # _run_kinematic); the outcome is identical, off: a pybullet test every tick.
        self.clearance_cache = bool(clearance_cache)
        self.exact_checks = 0  # pybullet overlap tests done (for the benchmark)
        self._seeded_once = False

        self.action_space = spaces.Box(-float(max_speed), float(max_speed), shape=(2,), dtype=np.float32)
        low = np.array([0] * 16 + [-SPEED_OBS_LIMIT] * 2 + [K.INT32_MIN] * 2, dtype=np.int32)
        high = np.array([K.AMBIENT_MAX] * 8 + [K.PROXIMITY_MAX] * 8 + [SPEED_OBS_LIMIT] * 2 + [K.INT32_MAX] * 2,
                        dtype=np.int32)
        self.observation_space = spaces.Box(low, high, shape=(K.FRAME_SIZE,), dtype=np.int32)

        self._base_arena = load_arena(arena)
        self._offsets: dict[str, list[float]] = {}
        self.arena = self._base_arena
        self.world = StaticWorld(self.arena, gui=(render_mode == "human"))
        self._world_version = 0  # bumped whenever the solids change
        self._sensor_cache = None
        self._prepare_sensors()
        self._physics = None
        if mode == "physics":
            from .physics import PhysicsRobot
            self._physics = PhysicsRobot(self.world, self.spec_robot, dt=physics_dt, **(physics_options or {}))
        self._gui_robot = None
        self._reset_counters()
        self._trail_color = (0.2, 0.7, 1.0)

    # ------------------------------------------------------------------ gym API
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Start again at the arena's start pose with zeroed counters and trail.

        options: "arena" (a name, path, dict or Arena to switch to), "pose"
        (x_mm, y_mm, theta_rad instead of the start pose). Obstacles moved with
        `move_obstacle` stay where they are (a new arena has none moved)."""
        if seed is None and not self._seeded_once:
            seed = self._init_seed
        super().reset(seed=seed)
        self._seeded_once = True
        options = options or {}
        if "arena" in options:
            self._set_arena(load_arena(options["arena"]), offsets={})
        pose = options.get("pose")
        self._reset_counters()
        if self._physics is not None:
            # fresh bodies: no contact caches from before, so a seeded reset replays exactly
            self._set_arena(self._base_arena, self._offsets)
            self._physics.rebuild()
            self._physics.reset_counters()
        self._place(pose)
        self._trail = collections.deque([(self.x, self.y)], maxlen=TRAIL_MAX_POINTS)
        self._trail_colors = collections.deque(maxlen=TRAIL_MAX_POINTS - 1)
        obs = self._read_sensors()
        return obs, self._info(0, 0)

    def step(self, action):
        try:
            a0, a1 = action
            a0, a1 = float(a0), float(a1)
        except (TypeError, ValueError):
            raise ValueError(f"action must be two motor speeds, got {action!r}") from None
        if not (math.isfinite(a0) and math.isfinite(a1)):
            raise ValueError(f"action must be finite, got {[a0, a1]}")
        ms = self.spec_robot.max_speed
        # clipped, then rounded half to even like np.rint: the speed controller takes integers
        cl, cr = round(min(ms, max(-ms, a0))), round(min(ms, max(-ms, a1)))
        if self.noise:
            # one draw per step: 2 wheel slips, then the 24 sensor noises
            z = self.np_random.normal(size=26).tolist()
            slip = (WHEEL_SLIP_SD * z[0], WHEEL_SLIP_SD * z[1])
        else:
            z = None
            slip = (0.0, 0.0)
        if self._physics is None:
            bumps, dark_ticks = self._run_kinematic(cl, cr, float(slip[0]), float(slip[1]))
        else:
            bumps, dark_ticks = self._run_physics(cl, cr, float(slip[0]), float(slip[1]))
        self.th = K.wrap_angle(self.th)
        self.steps += 1
        self._trail.append((self.x, self.y))
        self._trail_colors.append(self._trail_color)
        obs = self._read_sensors(z)
        truncated = self.max_steps is not None and self.steps >= self.max_steps
        if self.render_mode == "human":
            self._update_gui()
        return obs, 0.0, False, bool(truncated), self._info(bumps, dark_ticks)

    def render(self):
        if self.render_mode == "rgb_array":
            return self.render_top_view()
        if self.render_mode == "human":
            self._update_gui()
        return None

    def close(self):
        if getattr(self, "world", None) is not None:
            self.world.close()
            self.world = None

    # ------------------------------------------------------------ extensions
    def render_top_view(self, width_px: int = 600) -> np.ndarray:
        """A top-view RGB image (arena, walls, dark areas, lamps, robot, trail), whatever the render mode."""
        from .render import render_top_view
        return render_top_view(self.arena, (self.x, self.y, self.th), self._trail, self._trail_colors,
                               self.spec_robot.body_radius_mm, width_px, self.spec_robot.sensor_angle_rad)

    def set_trail_color(self, rgb):
        """Colour (r, g, b in 0..1, or 0..255 ints) of the trail segments drawn from now on."""
        c = tuple(float(v) for v in rgb)
        if len(c) != 3:
            raise ValueError(f"a colour is (r, g, b), got {rgb!r}")
        if max(c) > 1.0:
            c = tuple(v / 255.0 for v in c)
        if not all(0.0 <= v <= 1.0 for v in c):
            raise ValueError(f"colour components must be in 0..1 (or 0..255), got {rgb!r}")
        self._trail_color = c

    def move_obstacle(self, name_or_index, dx_mm: float, dy_mm: float):
        """Move an obstacle (by name or index in the arena's obstacles; walls by name) while running.
        Refused (ValueError) if it would overlap the robot."""
        i = self._base_arena.solid_index(name_or_index)
        solids = self._base_arena.obstacles + self._base_arena.walls
        name = solids[i].name
        old = self._offsets.get(name, [0.0, 0.0])
        new_offsets = dict(self._offsets)
        new_offsets[name] = [old[0] + float(dx_mm), old[1] + float(dy_mm)]
        prev = (self.arena, dict(self._offsets))
        self._set_arena(self._base_arena, new_offsets)
        if self._overlaps(self.x, self.y):
            self._set_arena(self._base_arena, prev[1])
            raise ValueError(f"moving {name!r} by ({dx_mm}, {dy_mm}) mm would put it on the robot")

    def lift_to(self, arena, pose=None):
        """Put the robot into another arena (a name, path, dict or Arena) at `pose`
        (x_mm, y_mm, theta_rad; None: the arena's start pose); counters are kept."""
        new = load_arena(arena)
        old = (self._base_arena, dict(self._offsets), self.pose, self.in_contact)
        self._set_arena(new, offsets={})
        try:
            self._place(pose)
        except ValueError:
            self._set_arena(old[0], old[1])  # refused: everything stays as it was
            self.x, self.y, self.th = old[2]
            self.in_contact = old[3]
            if self._physics is not None:
                self._physics.place(self.x, self.y, self.th)
            raise
        # a new arena, a new trail (the old one's coordinates mean nothing here)
        self._trail = collections.deque([(self.x, self.y)], maxlen=TRAIL_MAX_POINTS)
        self._trail_colors = collections.deque(maxlen=TRAIL_MAX_POINTS - 1)

    def get_state(self) -> dict:
        """Everything needed to resume this run exactly, JSON-serialisable."""
        st = {
            "version": 1, "mode": self.mode,
            "pose": [self.x, self.y, self.th],
            "encoders": [self.enc_l, self.enc_r], "speeds": [self.speed_l, self.speed_r],
            "in_contact": self.in_contact, "collisions": self.collisions, "ticks": self.ticks, "steps": self.steps,
            "rng": _jsonable(self.np_random.bit_generator.state),
            "arena": arena_to_dict(self._base_arena), "arena_name": self._base_arena.name,
            "obstacle_offsets": {k: list(v) for k, v in self._offsets.items()},
            "trail_color": list(self._trail_color),
            # the clearance cache decides only which ticks are tested; kept so that a
            # resumed run takes the very same (floating-point) path
            "clearance_cache": [None if self._clear == -math.inf else self._clear, self._travel],
        }
        if self._physics is not None:
            st["physics"] = self._physics.get_state()
        return st

    def set_state(self, state: dict):
        """Resume from `get_state()`'s dict (the arena travels with it)."""
        if state.get("version") != 1:
            raise ValueError("not a KheperaEnv state (version 1)")
        if state["mode"] != self.mode:
            raise ValueError(f"state is from mode {state['mode']!r}, this env runs {self.mode!r}")
        self._set_arena(load_arena(state["arena"]), {k: list(v) for k, v in state["obstacle_offsets"].items()})
        self.x, self.y, self.th = (float(v) for v in state["pose"])
        self.enc_l, self.enc_r = (int(v) for v in state["encoders"])
        self.speed_l, self.speed_r = (int(v) for v in state["speeds"])
        self.in_contact = bool(state["in_contact"])
        self.collisions, self.ticks, self.steps = int(state["collisions"]), int(state["ticks"]), int(state["steps"])
        self._seeded_once = True
        self.np_random = np.random.Generator(getattr(np.random, state["rng"]["bit_generator"])())
        self.np_random.bit_generator.state = state["rng"]
        self._trail_color = tuple(state.get("trail_color", self._trail_color))
        self._trail = collections.deque([(self.x, self.y)], maxlen=TRAIL_MAX_POINTS)
        self._trail_colors = collections.deque(maxlen=TRAIL_MAX_POINTS - 1)
        clear, travel = state.get("clearance_cache", [None, 0.0])
        self._clear, self._travel = (-math.inf if clear is None else float(clear)), float(travel)
        if self._physics is not None:
            self._physics.set_state(state["physics"])

    @property
    def pose(self):
        return (self.x, self.y, self.th)

    # --------------------------------------------------------------- internals
    def _reset_counters(self):
        self.x = self.y = self.th = 0.0
        self.enc_l = self.enc_r = 0
        self.speed_l = self.speed_r = 0
        self.in_contact = False
        self.collisions = 0
        self.ticks = 0
        self.steps = 0
        self._clear, self._travel = -math.inf, 0.0
        self._blocked_key = None
        self._trail = collections.deque(maxlen=TRAIL_MAX_POINTS)
        self._trail_colors = collections.deque(maxlen=TRAIL_MAX_POINTS - 1)

    def _set_arena(self, arena: Arena, offsets: dict):
        self._base_arena = arena
        self._offsets = {k: list(v) for k, v in offsets.items()}
        self.arena = arena.with_offsets({k: tuple(v) for k, v in offsets.items()}) if offsets else arena
        self.world.set_arena(self.arena)
        self._world_version += 1
        self._blocked_key = None
        self._clear, self._travel = -math.inf, 0.0

    def _place(self, pose):
        if pose is None:
            x, y = self.arena.start_position
            th = self.arena.start_heading
        else:
            x, y, th = (float(v) for v in pose)
        if self._overlaps(x, y):
            raise ValueError(f"pose ({x:.1f}, {y:.1f}) mm puts the robot inside a solid of arena {self.arena.name!r}")
        self.x, self.y, self.th = x, y, K.wrap_angle(th)
        self._clear, self._travel = -math.inf, 0.0
        self.in_contact = False
        if self._physics is not None:
            self._physics.place(self.x, self.y, self.th)

    def _overlaps(self, x, y) -> bool:
        """Whether the body's disc at (x, y) overlaps a solid (also when its centre is inside
        one, which the hollow meshes' distance query cannot tell)."""
        R = self.spec_robot.body_radius_mm
        return self.world.clearance(x, y) - R < 0.0 or point_clearance_2d(self.arena, (x, y)) - R < 0.0

    def _run_kinematic(self, cl: int, cr: int, slip_l: float, slip_r: float):
        """One step of exact arcs, tick by tick; returns (bumps, ticks in the dark).

        Every tick's new pose is tested for overlap with the arena's static body; on
        overlap the pose is reverted (the wheels stall) and a bump counted if the robot
        was not already in contact. pybullet decides every test that could fail; a
        test that cannot is skipped: while the distance moved since a known clearance
        is below it (a conservative-advancement bound), or when the exact 2D distance
        to the solids exceeds the meshes' tolerance. A move refused from the same pose
        is refused again without asking. A step that cannot touch anything nor enter
        a dark area is one closed-form arc. Off (`clearance_cache=False`), pybullet
        tests every tick; outcomes are the same (tests/test_sim_world.py)."""
        spec = self.spec_robot
        R = spec.body_radius_mm
        world = self.world
        arena = self.arena
        dl = cl * spec.mm_per_pulse * (1.0 + slip_l)
        dr = cr * spec.mm_per_pulse * (1.0 + slip_r)
        travel = abs(0.5 * (dl + dr))  # bounds how far the centre moves in a tick
        n_sub = max(1, math.ceil(travel / MAX_CHECK_TRAVEL_MM))
        lx, ly, dth = K.arc_chord(dl / n_sub, dr / n_sub, spec.wheel_base_mm)
        sub_travel = travel / n_sub
        x, y, th = self.x, self.y, self.th
        clear, acc = self._clear, self._travel
        in_contact = self.in_contact
        bumps = 0
        dark_ticks = 0
        has_dark = bool(arena.dark_areas)
        enc_l, enc_r = self.enc_l, self.enc_r
        sl = sr = 0
        cache = self.clearance_cache
        tol = self.world.mesh_tolerance_mm
        clearance_2d = point_clearance_2d
        checks = 0
        cos, sin = math.cos, math.sin
        n = self.ticks_per_step
        total = travel * n
        # the centre stays within `total` of where it is: no dark area that far, no dark ticks
        has_dark = has_dark and arena.dark_area_near(x, y, total)
        blocked_key = self._blocked_key
        remaining = n
        while remaining > 0:
            if cache and n_sub == 1 and not in_contact and not has_dark and clear > -math.inf:
                # free running: ticks that cannot touch a solid (nor enter a dark area) are
                # identical arcs, composed in closed form
                k = remaining if travel == 0.0 else min(remaining, math.ceil((clear - _EPS_MM - acc) / travel) - 1)
                if k >= 2 or (k >= 1 and travel == 0.0):
                    fx, fy, fth = K.arc_chord(dl * k, dr * k, spec.wheel_base_mm)
                    c, s = cos(th), sin(th)
                    x, y, th = x + c * fx - s * fy, y + s * fx + c * fy, th + fth
                    acc += k * travel
                    enc_l += k * cl
                    enc_r += k * cr
                    sl, sr = cl, cr
                    remaining -= k
                    continue
            remaining -= 1
            nx, ny, nth = x, y, th
            blocked = False
            if cache and blocked_key is not None and blocked_key == (x, y, th, lx, ly, dth, n_sub):
                # the same move from the same pose was just refused: it is refused again
                blocked, n_sub_run = True, 0
            else:
                n_sub_run = n_sub
            for _s in range(n_sub_run):
                c, s = cos(nth), sin(nth)
                nx, ny, nth = nx + c * lx - s * ly, ny + s * lx + c * ly, nth + dth
                if sub_travel > 0.0:
                    if cache and acc + sub_travel < clear - _EPS_MM:
                        acc += sub_travel
                        continue
                    if cache:
                        # the exact 2D distance settles every case but a near touch
                        q2 = clearance_2d(arena, (nx, ny)) - R
                        if q2 > tol:
                            clear, acc = q2 - tol, 0.0
                            continue
                    checks += 1  # pybullet decides
                    q = world.clearance(nx, ny) - R
                    if q < 0.0:
                        blocked = True
                        blocked_key = (x, y, th, lx, ly, dth, n_sub)
                        break
                    clear, acc = q, 0.0
            if blocked:
                # the pose is reverted; the wheels stall against the obstacle
                sl = sr = 0
                clear, acc = -math.inf, 0.0
                if not in_contact:
                    bumps += 1
                    in_contact = True
            else:
                x, y, th = nx, ny, nth
                enc_l += cl
                enc_r += cr
                sl, sr = cl, cr
                if in_contact:  # released once CONTACT_RELEASE_MM clear, as pybullet measures it
                    q2 = clearance_2d(arena, (x, y)) - R if cache else 0.0
                    if cache and q2 - tol >= CONTACT_RELEASE_MM:
                        in_contact = False
                        clear, acc = q2 - tol, 0.0
                    elif cache and q2 + tol < CONTACT_RELEASE_MM:
                        clear, acc = q2 - tol, 0.0  # a lower bound (maybe negative)
                    else:
                        checks += 1
                        clear, acc = world.clearance(x, y) - R, 0.0
                        in_contact = clear < CONTACT_RELEASE_MM
            if has_dark and arena.in_dark(x, y):
                dark_ticks += 1
        self.x, self.y, self.th = x, y, th
        self._clear, self._travel = clear, acc
        self._blocked_key = blocked_key
        self.in_contact = in_contact
        self.enc_l, self.enc_r = enc_l, enc_r
        self.speed_l, self.speed_r = sl, sr
        self.collisions += bumps
        self.ticks += n
        self.exact_checks += checks
        return bumps, dark_ticks

    def _run_physics(self, cl, cr, slip_l, slip_r):
        ph = self._physics
        bumps = dark_ticks = 0
        ph.set_speeds(cl, cr)
        n = self.ticks_per_step
        dark = bool(self.arena.dark_areas)
        for k in range(n):
            # the measured speed is the last tick's: read the encoders before and after it
            contact = ph.tick(read_encoders=k >= n - 2, read_pose=dark or k == n - 1)
            if contact and not self.in_contact:
                bumps += 1
            self.in_contact = contact
            if dark and self.arena.in_dark(ph.x, ph.y):
                dark_ticks += 1
        self.x, self.y, self.th = ph.x, ph.y, ph.th
        self.enc_l, self.enc_r = ph.enc_l, ph.enc_r
        self.speed_l, self.speed_r = (max(-SPEED_OBS_LIMIT, min(SPEED_OBS_LIMIT, v)) for v in (ph.speed_l, ph.speed_r))
        self.collisions += bumps
        self.ticks += self.ticks_per_step
        return bumps, dark_ticks

    def _prepare_sensors(self):
        """Robot-frame geometry of the rays (stacked so that one product places them all)
        and of the ambient sensors; per-reading work is then a few array operations and
        plain-Python arithmetic for the rays that hit something."""
        spec, m = self.spec_robot, self.sensor_model
        o, u, t0 = ray_layout(m, spec)
        n_per = o.shape[1]
        o, u = o.reshape(-1, 2), u.reshape(-1, 2)
        n = len(o)
        self._n_ir = n
        # homogeneous robot-frame points (x, y, 1): one product with
        # [[c, s, 0], [-s, c, 0], [X, Y, Z]] places them in the world at sensor height
        pts = np.ones((2 * n, 3))
        pts[:n, :2] = o * MM
        pts[n:, :2] = (o + u * IR_RANGE_MM) * MM
        self._ray_pts_r = pts
        w = m.ray_weights()
        self._ir_fast = m.ir_fast_constants()
        self._ray_info = tuple((float(u[j, 0]), float(u[j, 1]), float(t0.reshape(-1)[j]), float(w[j % n_per]),
                                j // n_per) for j in range(n))
        spos = np.asarray(spec.sensor_pos_mm, dtype=float)
        sang = np.asarray(spec.sensor_angle_rad, dtype=float)
        self._sensors_r = tuple((float(spos[i, 0]), float(spos[i, 1]), math.cos(sang[i]), math.sin(sang[i]))
                                for i in range(len(spos)))
        # beyond this distance a lamp adds less than 1e-3 of full light (under half a unit
        # of ambient reading) and needs no ray
        self._lamp_reach_mm = m.light_d50_mm + m.light_scale_mm * math.log(max(m.light_gain, 1e-3) / 1e-3) \
            + spec.body_radius_mm
        self._lamp_cmin = math.cos(math.radians(m.light_half_fov_deg))

    def sensor_values(self, noise: bool | None = None, noise_z: list | None = None) -> tuple[list, list]:
        """(ambient, proximity) float readings at the current pose (noise: default the env's;
        noise_z: the standard normal draws to use for it (the last 24), drawn here if None).

        Proximity: the rays of `SensorModel` cast in one `rayTestBatch`; ambient:
        the room light dimmed by dark areas, sampled a little ahead of each
        sensor, plus the lamps each sensor sees (one occlusion ray per lamp)."""
        x, y, th = self.x, self.y, self.th
        key = (x, y, th, self._world_version)
        if self._sensor_cache is not None and self._sensor_cache[0] == key:
            amb, prox = self._sensor_cache[1]  # same pose, same world (a stalled robot): same light
        else:
            amb, prox = self._clean_sensor_values(x, y, th)
            self._sensor_cache = (key, (amb, prox))
        if self.noise if noise is None else noise:
            z = self.np_random.normal(size=24).tolist() if noise_z is None else noise_z[-24:]
            pr, pa, ar = PROXIMITY_NOISE_REL, PROXIMITY_NOISE_ABS, AMBIENT_NOISE_REL
            prox = [v * (1.0 + pr * zr) + pa * za for v, zr, za in zip(prox, z[:8], z[8:16])]
            amb = [v * (1.0 + ar * zr) for v, zr in zip(amb, z[16:24])]
        return list(amb), list(prox)

    def _clean_sensor_values(self, x: float, y: float, th: float) -> tuple[list, list]:
        m = self.sensor_model
        c, s = math.cos(th), math.sin(th)
        n = self._n_ir
        zh = K.SENSOR_HEIGHT_MM * MM
        P = self._ray_pts_r @ np.array([[c, s, 0.0], [-s, c, 0.0], [x * MM, y * MM, zh]])
        fr, to = P[:n], P[n:]
        arena = self.arena
        lamps = [lp for lp in arena.lamps
                 if math.hypot(lp.position[0] - x, lp.position[1] - y) < self._lamp_reach_mm * max(lp.intensity, 1.0)]
        if lamps:
            r_edge = self.spec_robot.body_radius_mm - RAY_START_INSIDE_MM
            lf, lt = [], []
            for lamp in lamps:
                lx, ly = lamp.position
                vx, vy = lx - x, ly - y
                d = math.hypot(vx, vy) or 1e-9
                lf.append(((x + vx / d * r_edge) * MM, (y + vy / d * r_edge) * MM, zh))
                lt.append((lx * MM, ly * MM, zh))
            fr, to = fr.tolist() + lf, to.tolist() + lt
        body = self.world.body
        res = self.world.ray_test_batch(fr, to) if body >= 0 else []
        acc = [0.0] * K.N_SENSORS
        if res:
            refl = self.world.reflectivity_ext
            info, fast = self._ray_info, self._ir_fast
            for r, (ux, uy, t0, wk, i) in zip(res, info):  # the first n results are the IR rays
                if r[0] != body:
                    continue
                nrm = r[4]
                ci = -((c * ux - s * uy) * nrm[0] + (s * ux + c * uy) * nrm[1])
                if ci <= 0.0:
                    continue
                p, inv_decay = fast[i][0], fast[i][1]  # SensorModel.ir_reading, inlined
                acc[i] += wk * refl[r[1] + 1] * (ci ** p) * math.exp(-(t0 + r[2] * IR_RANGE_MM) * inv_decay)
        pmax = float(K.PROXIMITY_MAX)
        prox = []
        for a_, (_, _, s0, inv_span, off) in zip(acc, self._ir_fast):
            f_ = (a_ - s0) * inv_span
            prox.append(min(pmax, pmax * (0.0 if f_ < 0.0 else (1.0 if f_ > 1.0 else f_)) + off))
        # ambient light
        room = arena.ambient_light
        look = AMBIENT_LOOKAHEAD_MM
        visible = [res[n + k][0] != body for k in range(len(lamps))] if res else [True] * len(lamps)
        dark_near = arena.dark_areas and arena.darkness_may_reach(x, y, self.spec_robot.body_radius_mm + look)
        if not dark_near and not lamps:
            amb = [ambient_reading_scalar(room)] * K.N_SENSORS
        else:
            amb = []
            lit = [(lp.position[0], lp.position[1], lp.intensity * m.light_gain)
                   for k, lp in enumerate(lamps) if visible[k]]
            cmin, cpow = self._lamp_cmin, m.light_cos_power
            d50, lscale = m.light_d50_mm, m.light_scale_mm
            dark, span = float(AMBIENT_DARK), float(AMBIENT_DARK - AMBIENT_BRIGHT)
            for sx, sy, ux, uy in self._sensors_r:
                px, py = x + c * sx - s * sy, y + s * sx + c * sy
                dx, dy = c * ux - s * uy, s * ux + c * uy
                light = room * (1.0 - arena.darkness_at(px + dx * look, py + dy * look)) if dark_near else room
                for lx, ly, gain_i in lit:  # SensorModel.lamp_light, inlined
                    vx, vy = lx - px, ly - py
                    d = math.hypot(vx, vy) or 1e-9
                    cp = (vx * dx + vy * dy) / d
                    if cp > cmin:
                        z = (d - d50) / lscale
                        if z < 60.0:
                            light += gain_i * min(1.0, (cp - cmin) / (1.0 - cmin)) ** cpow / (1.0 + math.exp(z))
                amb.append(dark - span * (0.0 if light < 0.0 else (1.0 if light > 1.0 else light)))
        return amb, prox

    def _read_sensors(self, z: list | None = None) -> np.ndarray:
        amb, prox = self.sensor_values(noise_z=z)
        amax, pmax = K.AMBIENT_MAX, K.PROXIMITY_MAX
        frame = [0 if v < 0.5 else (amax if v >= amax else round(v)) for v in amb]
        frame += [0 if v < 0.5 else (pmax if v >= pmax else round(v)) for v in prox]
        frame += (self.speed_l, self.speed_r, K.wrap_int32(self.enc_l), K.wrap_int32(self.enc_r))
        return np.array(frame, dtype=np.int32)

    def _info(self, bumps: int, dark_ticks: int) -> dict[str, Any]:
        R = self.spec_robot.body_radius_mm
        if self._travel == 0.0 and -math.inf < self._clear < CLEARANCE_HORIZON_MM - R - 1.0:
            wd = self._clear  # pybullet's, measured at this very pose
        else:
            # the exact 2D distance (plain Python, cheaper than a pybullet query); as a
            # bound for skipping overlap tests it is shrunk by more than the meshes'
            # polygon error, so it never skips a test pybullet would fail
            wd = point_clearance_2d(self.arena, (self.x, self.y)) - R
            if self._physics is None and self.clearance_cache:
                self._clear, self._travel = wd - self.world.mesh_tolerance_mm, 0.0
        return {
            "bumps": int(bumps), "collisions": int(self.collisions), "in_contact": bool(self.in_contact),
            "pose": (float(self.x), float(self.y), float(self.th)),
            "in_dark": bool(self.arena.in_dark(self.x, self.y)),
            "dark_time": dark_ticks * self.spec_robot.tick_s,
            "wall_distance": float(max(wd, 0.0)),
            "time": self.ticks * self.spec_robot.tick_s, "ticks": int(self.ticks), "arena": self.arena.name,
        }

    def _update_gui(self):
        if self.world is None or not self.world.gui:
            return
        c = self.world.client
        from ._pybullet import pybullet as p
        if self._physics is not None:
            return  # the physics robot is a real body, already shown
        if self._gui_robot is None:
            vis = c.createVisualShape(p.GEOM_CYLINDER, radius=self.spec_robot.body_radius_mm / 1000,
                                      length=self.spec_robot.body_height_mm / 1000, rgbaColor=[0.1, 0.6, 0.25, 1])
            self._gui_robot = c.createMultiBody(baseMass=0, baseCollisionShapeIndex=-1, baseVisualShapeIndex=vis)
        c.resetBasePositionAndOrientation(self._gui_robot, [self.x / 1000, self.y / 1000, 0.015],
                                          p.getQuaternionFromEuler([0, 0, self.th]))


def _jsonable(obj):
    if isinstance(obj, dict):
        return {k: _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    return obj
