"""The gymnasium environment `KheperaEnv`: a simulated Khepera I in an arena, stepped in 10 ms ticks."""
from __future__ import annotations

import collections
import math
import numbers
import os
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from . import frame
from . import khepera as K
from .arena import Arena, ArenaError, arena_to_dict, load_arena, point_clearance_2d
from .faults import apply_faults, faults_to_json, parse_faults
from .kinematic import KinematicRobot
from .measures import DEFAULT_WALL_BAND_MM, Measures
from .sensors import (AMBIENT_NOISE_REL, PROXIMITY_NOISE_ABS, PROXIMITY_NOISE_REL, SensorModel, clean_readings,
                      sensor_rig)
from .world import StaticWorld

MODES = ("kinematic", "physics")
# Wheel slip against the floor (relative s.d. of each wheel's travel, redrawn every
# step) when noise is on: the encoders count the regulated wheel speed exactly, the
# pose drifts a little from odometry, as on the real robot.
WHEEL_SLIP_SD = 0.02
# Measured speeds are reported within the speed register's range.
SPEED_OBS_LIMIT = 127
TRAIL_MAX_POINTS = 50000


def _display_available() -> bool:
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


_HAS_DISPLAY = _display_available()


#: The random bit generators a saved state may name.
_BIT_GENERATORS = {"PCG64": np.random.PCG64, "PCG64DXSM": np.random.PCG64DXSM, "MT19937": np.random.MT19937,
                   "Philox": np.random.Philox, "SFC64": np.random.SFC64}


class KheperaEnv(gym.Env):
    """A Khepera I robot in an arena (see docs/design.md "The robot" and "Time model").

    One `step(action)` holds the two motor speeds (Khepera units of 8 mm/s,
    clipped to +-max_speed and rounded to integers) for `ticks_per_step` 10 ms
    ticks, checking collisions every tick, then reads the sensors once.
    Observation: the 20-int sensor frame (ambient[0..7], proximity[0..7],
    speed_left, speed_right, distance_left, distance_right; indices and slices
    in `cgps_sim.frame`, also `env.frame`). Reward: 0.0.

    The robot's facts, for learners to read rather than copy: `env.tick_s`
    (s per tick), `env.ticks_per_step`, `env.max_speed` (units), `env.speed_unit_mm_s`
    (mm/s per unit), `env.mm_per_pulse` (encoder mm per pulse), `env.frame`.

    info, per step: `bumps` (collisions in this step, honest rule), `in_contact`,
    `in_dark`, `in_band` (body edge within `wall_band_mm` of a wall/obstacle),
    `wall_distance` (mm, body edge to the nearest solid, exact 2D), `dark_time`
    (seconds of this step in the dark), `pose` (x_mm, y_mm, theta_rad), `time` (s),
    `ticks`, `arena`. Cumulative since reset (kept by `lift_to`/`move_obstacle`),
    counted every tick (see `cgps_sim.measures`): `collisions` (a contact's start plus
    one per further full second of it), `contact_s`, `mm_travelled` (the body
    centre's path), `dark_s`, `band_exits` (ticks that leave the band),
    `mm_in_band`. All of it is in `get_state()`.

    The floor's edge stops the robot like a wall (that its sensors do not see); an
    arena whose start pose puts the body on a solid or over the edge is an ArenaError.
    `faults` ({"ir3": "dead" | "stuck" | "noisy" or {"kind": ..., "at_s": s}}) breaks
    sensors of the frame from a moment on (see `cgps_sim.faults`; `set_faults` changes
    them while running). Actions are two real numbers; strings and booleans are refused.
    """

    frame = frame  # the sensor frame's layout

    # "human" is offered only where there is a display to open pybullet's GUI on
    # (asking for it elsewhere raises a clear RuntimeError).
    metadata = {"render_modes": (["human"] if _HAS_DISPLAY else []) + ["rgb_array"], "render_fps": 10}

    def __init__(self, arena="default", mode: str = "kinematic", ticks_per_step: int = 1,
                 render_mode: str | None = None, seed: int | None = None, noise: bool = True,
                 max_steps: int | None = None, max_speed: int = K.MAX_SPEED_UNITS,
                 sensor_model: SensorModel | None = None, physics_dt: float | None = None,
                 physics_options: dict | None = None, clearance_cache: bool = True,
                 wall_band_mm: float = DEFAULT_WALL_BAND_MM, faults: dict | None = None):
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
        if isinstance(wall_band_mm, bool) or not isinstance(wall_band_mm, (int, float, np.integer, np.floating)) \
                or not math.isfinite(wall_band_mm) or wall_band_mm < 0:
            raise ValueError(f"wall_band_mm must be a finite number >= 0, got {wall_band_mm!r}")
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
        self._seeded_once = False

        self.action_space = spaces.Box(-float(max_speed), float(max_speed), shape=(2,), dtype=np.float32)
        low = np.array([0] * 16 + [-SPEED_OBS_LIMIT] * 2 + [K.INT32_MIN] * 2, dtype=np.int32)
        high = np.array([K.AMBIENT_MAX] * 8 + [K.PROXIMITY_MAX] * 8 + [SPEED_OBS_LIMIT] * 2 + [K.INT32_MAX] * 2,
                        dtype=np.int32)
        self.observation_space = spaces.Box(low, high, shape=(K.FRAME_SIZE,), dtype=np.int32)

        self._faults = parse_faults(faults)
        self._held: dict[str, int] = {}
        self.measures = Measures(self.spec_robot.tick_s, self.spec_robot.body_radius_mm, float(wall_band_mm))
        self._base_arena = self._check_start(load_arena(arena))
        self._offsets: dict[str, list[float]] = {}
        self.arena = self._base_arena
        self.world = StaticWorld(self.arena, gui=(render_mode == "human"))
        self.measures.set_arena(self.arena)
        self._world_version = 0  # bumped whenever the solids change
        self._sensor_cache = None
        self._prepare_sensors()
        self._physics = None
        if mode == "physics":
            from .physics import PhysicsRobot
            self.robot = self._physics = PhysicsRobot(self.world, self.spec_robot, dt=physics_dt,
                                                      **(physics_options or {}))
        else:
            # clearance_cache: skip a tick's pybullet overlap test when it cannot fail (see
            # KinematicRobot.run); the outcome is identical, off: a pybullet test every tick.
            self.robot = KinematicRobot(self.world, self.spec_robot, clearance_cache)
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
            self._set_arena(self._check_start(load_arena(options["arena"])), offsets={})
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
        return obs, self._info()

    def step(self, action):
        a0, a1 = _speeds(action)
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
        self.measures.begin_step()
        robot = self.robot
        robot.run(cl, cr, float(slip[0]), float(slip[1]), self.ticks_per_step, self.measures)
        self.ticks += self.ticks_per_step
        robot.th = K.wrap_angle(robot.th)
        self.steps += 1
        self._trail.append((self.x, self.y))
        self._trail_colors.append(self._trail_color)
        obs = self._read_sensors(z)
        truncated = self.max_steps is not None and self.steps >= self.max_steps
        if self.render_mode == "human":
            self._update_gui()
        return obs, 0.0, False, bool(truncated), self._info()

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
        """A top-view RGB image (arena, walls, dark areas, lamps, robot, trail, collisions), whatever
        the render mode (cgps_sim.render.env_frame: numpy, the arena drawn once)."""
        from .render import env_frame
        return env_frame(self, width_px)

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
        # the robot did not move: the band may now be elsewhere, but it was not left
        self.measures.in_band = self.measures.distance(self.x, self.y) <= self.measures.band_mm

    def lift_to(self, arena, pose=None):
        """Put the robot into another arena (a name, path, dict or Arena) at `pose`
        (x_mm, y_mm, theta_rad; None: the arena's start pose); counters and measures are kept
        (a contact in progress ends: the robot was lifted off)."""
        new = load_arena(arena)
        if pose is None:
            self._check_start(new)
        old = (self._base_arena, dict(self._offsets), self.pose, self.in_contact, self.measures.get_state())
        self._set_arena(new, offsets={})
        try:
            self._place(pose)
        except ValueError:
            self._set_arena(old[0], old[1])  # refused: everything stays as it was
            self.robot.place(*old[2])
            self.in_contact = old[3]
            self.measures.set_state(old[4])
            raise
        # a new arena, a new trail (the old one's coordinates mean nothing here)
        self._trail = collections.deque([(self.x, self.y)], maxlen=TRAIL_MAX_POINTS)
        self._trail_colors = collections.deque(maxlen=TRAIL_MAX_POINTS - 1)

    @property
    def faults(self) -> dict:
        """The sensor faults in force or to come ({sensor: {"kind", "at_s"}}; see `cgps_sim.faults`)."""
        return faults_to_json(self._faults)

    def set_faults(self, faults: dict | None):
        """Replace the sensor faults (onsets in seconds since reset; a stuck sensor already
        stuck keeps its held reading if it stays stuck)."""
        new = parse_faults(faults)
        keep = {f.sensor for f in new if f.kind == "stuck"}
        self._faults = new
        self._held = {k: v for k, v in self._held.items() if k in keep}

    def get_state(self) -> dict:
        """Everything needed to resume this run exactly, JSON-serialisable."""
        st = {
            "version": 1, "mode": self.mode,
            "pose": [self.x, self.y, self.th],
            "encoders": [self.enc_l, self.enc_r], "speeds": [self.speed_l, self.speed_r],
            "in_contact": self.in_contact, "collisions": self.collisions, "ticks": self.ticks, "steps": self.steps,
            "measures": self.measures.get_state(),
            "rng": _jsonable(self.np_random.bit_generator.state),
            "arena": arena_to_dict(self._base_arena), "arena_name": self._base_arena.name,
            "obstacle_offsets": {k: list(v) for k, v in self._offsets.items()},
            "trail_color": list(self._trail_color),
            "faults": faults_to_json(self._faults), "held": dict(self._held),
        }
        if self._physics is not None:
            st["physics"] = self._physics.get_state()
        else:
            st.update(self.robot.get_state())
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
        self.ticks, self.steps = int(state["ticks"]), int(state["steps"])
        self.measures.reset()
        self.measures.set_state(state.get("measures", {"collisions": state["collisions"], "contact_run": int(self.in_contact)}))
        self._seeded_once = True
        kind = _BIT_GENERATORS.get(str(state["rng"].get("bit_generator")))
        if kind is None:  # a name from a file is looked up in a fixed table, never on numpy.random
            raise ValueError(f"state.rng.bit_generator {state['rng'].get('bit_generator')!r} is not one of "
                             f"{', '.join(_BIT_GENERATORS)}")
        self.np_random = np.random.Generator(kind())
        self.np_random.bit_generator.state = state["rng"]
        self._trail_color = tuple(state.get("trail_color", self._trail_color))
        self._faults = parse_faults(state.get("faults", {}))
        self._held = {str(k): int(v) for k, v in state.get("held", {}).items()}
        self._trail = collections.deque([(self.x, self.y)], maxlen=TRAIL_MAX_POINTS)
        self._trail_colors = collections.deque(maxlen=TRAIL_MAX_POINTS - 1)
        if self._physics is not None:
            self._physics.set_state(state["physics"])
        else:
            self.robot.set_state(state)

    @property
    def pose(self):
        return (self.robot.x, self.robot.y, self.robot.th)

    # the robot's state, held by the robot (kinematic or physics)
    x = property(lambda self: self.robot.x, lambda self, v: setattr(self.robot, "x", v))
    y = property(lambda self: self.robot.y, lambda self, v: setattr(self.robot, "y", v))
    th = property(lambda self: self.robot.th, lambda self, v: setattr(self.robot, "th", v))
    enc_l = property(lambda self: self.robot.enc_l, lambda self, v: setattr(self.robot, "enc_l", v))
    enc_r = property(lambda self: self.robot.enc_r, lambda self, v: setattr(self.robot, "enc_r", v))
    speed_l = property(lambda self: self.robot.speed_l, lambda self, v: setattr(self.robot, "speed_l", v))
    speed_r = property(lambda self: self.robot.speed_r, lambda self, v: setattr(self.robot, "speed_r", v))
    in_contact = property(lambda self: self.robot.in_contact, lambda self, v: setattr(self.robot, "in_contact", v))

    @property
    def exact_checks(self) -> int:
        """pybullet overlap tests the kinematic robot has done (for the benchmark)."""
        return self.robot.exact_checks

    @property
    def clearance_cache(self) -> bool:
        return getattr(self.robot, "clearance_cache", False)

    @property
    def collisions(self) -> int:
        """Collisions since reset by the honest rule (see `measures`)."""
        return self.measures.collisions

    @property
    def tick_s(self) -> float:
        """Seconds per tick (the Khepera's 10 ms speed controller period)."""
        return self.spec_robot.tick_s

    @property
    def max_speed(self) -> int:
        """Motor commands are clipped to +-max_speed (Khepera speed units)."""
        return self.spec_robot.max_speed

    @property
    def mm_per_pulse(self) -> float:
        """Wheel travel per encoder pulse (mm); distance_left/right count pulses."""
        return self.spec_robot.mm_per_pulse

    @property
    def speed_unit_mm_s(self) -> float:
        """One speed unit (a pulse per 10 ms tick) in mm/s: 8 for the Khepera."""
        return self.spec_robot.mm_per_pulse / self.spec_robot.tick_s

    @property
    def wall_band_mm(self) -> float:
        return self.measures.band_mm

    # --------------------------------------------------------------- internals
    def _reset_counters(self):
        self._held = {}
        self.robot.place(0.0, 0.0, 0.0)
        self.robot.reset_counters()
        self.robot.forget()
        self.measures.reset()
        self.ticks = 0
        self.steps = 0
        self._trail = collections.deque(maxlen=TRAIL_MAX_POINTS)
        self._trail_colors = collections.deque(maxlen=TRAIL_MAX_POINTS - 1)

    def _set_arena(self, arena: Arena, offsets: dict):
        self._base_arena = arena
        self._offsets = {k: list(v) for k, v in offsets.items()}
        self.arena = arena.with_offsets({k: tuple(v) for k, v in offsets.items()}) if offsets else arena
        self.world.set_arena(self.arena)
        self.measures.set_arena(self.arena)
        self._world_version += 1
        self.robot.forget()

    def _place(self, pose):
        if pose is None:
            x, y = self.arena.start_position
            th = self.arena.start_heading
        else:
            x, y, th = (float(v) for v in pose)
        if self._overlaps(x, y):
            raise ValueError(f"pose ({x:.1f}, {y:.1f}) mm puts the robot inside a solid of arena {self.arena.name!r}"
                             " or over the floor's edge")
        self.robot.place(x, y, K.wrap_angle(th))
        self.measures.place(x, y)

    def _check_start(self, arena: Arena) -> Arena:
        """The arena, if its start pose leaves the robot's body clear of every solid and on the
        floor (exact 2D geometry); else an ArenaError naming the arena."""
        R = self.spec_robot.body_radius_mm
        (x, y), (W, H) = arena.start_position, arena.size
        d = min(point_clearance_2d(arena, (x, y)), x, W - x, y, H - y) - R
        if d < 0.0:
            raise ArenaError(f"{arena.source or arena.name}: start.position: the robot's body (radius {R} mm) at "
                             f"[{x:g}, {y:g}] overlaps a wall or obstacle or reaches over the floor's edge "
                             f"(by {-d:.2f} mm)")
        return arena

    def _overlaps(self, x, y) -> bool:
        """Whether the body's disc at (x, y) overlaps a solid (also when its centre is inside
        one, which the hollow meshes' distance query cannot tell) or reaches over the floor's edge."""
        R = self.spec_robot.body_radius_mm
        W, H = self.arena.size
        return (min(x, W - x, y, H - y) - R < 0.0 or point_clearance_2d(self.arena, (x, y)) - R < 0.0
                or self.world.clearance(x, y) - R < 0.0)

    def _prepare_sensors(self):
        self._rig = sensor_rig(self.sensor_model, self.spec_robot)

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
        return clean_readings(self._rig, self.sensor_model, self.world, self.arena, x, y, th)

    def _read_sensors(self, z: list | None = None) -> np.ndarray:
        amb, prox = self.sensor_values(noise_z=z)
        amax, pmax = K.AMBIENT_MAX, K.PROXIMITY_MAX
        frame = [0 if v < 0.5 else (amax if v >= amax else round(v)) for v in amb]
        frame += [0 if v < 0.5 else (pmax if v >= pmax else round(v)) for v in prox]
        lim = SPEED_OBS_LIMIT
        frame += (max(-lim, min(lim, self.speed_l)), max(-lim, min(lim, self.speed_r)),
                  K.wrap_int32(self.enc_l), K.wrap_int32(self.enc_r))
        if self._faults:
            apply_faults(self._faults, frame, self.ticks * self.spec_robot.tick_s, self._held, self.np_random)
        return np.array(frame, dtype=np.int32)

    def _info(self) -> dict[str, Any]:
        meas = self.measures
        # the exact 2D distance (plain Python, cheaper than a pybullet query)
        wd = meas.distance(self.x, self.y)
        self.robot.note_clearance(meas._d)
        info = {
            "bumps": int(meas.step_bumps), "in_contact": bool(self.in_contact),
            "pose": (float(self.x), float(self.y), float(self.th)),
            "in_dark": bool(self.arena.in_dark(self.x, self.y)),
            "dark_time": meas.step_dark_ticks * self.spec_robot.tick_s,
            "in_band": bool(meas.in_band), "wall_distance": float(wd),
            "time": self.ticks * self.spec_robot.tick_s, "ticks": int(self.ticks), "arena": self.arena.name,
        }
        info.update(meas.info())
        return info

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


def _speeds(action) -> tuple[float, float]:
    """The two motor speeds of an action: two real numbers (ints, floats, numpy numbers, an
    array of shape (2,) of them); strings, bytes, booleans and the like are refused."""
    if isinstance(action, np.ndarray):
        if action.shape != (2,) or action.dtype.kind not in "iuf":
            raise ValueError(f"action must be two motor speeds (numbers), got an array of shape {action.shape} "
                             f"and dtype {action.dtype}")
        return float(action[0]), float(action[1])
    if isinstance(action, (str, bytes, bytearray, dict)):
        raise ValueError(f"action must be two motor speeds (numbers), got {action!r}")
    try:
        a0, a1 = action
    except (TypeError, ValueError):
        raise ValueError(f"action must be two motor speeds (numbers), got {action!r}") from None
    for v in (a0, a1):
        if type(v) is not float and type(v) is not int and (
                isinstance(v, (bool, np.bool_)) or not isinstance(v, (numbers.Real, np.integer, np.floating))):
            raise ValueError(f"action must be two motor speeds (numbers), got {action!r}")
    return float(a0), float(a1)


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
