"""The Khepera I robot: its constants (with sources), sensor layout and exact differential-drive kinematics."""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

# The sensor frame's layout and the sensor count live in frame.py (re-exported here).
from .frame import (AMBIENT, DISTANCE_LEFT, DISTANCE_RIGHT, FRAME_SIZE, N_SENSORS, PROXIMITY,  # noqa: F401
                    SPEED_LEFT, SPEED_RIGHT)

# --- Geometry and drive -------------------------------------------------------
# Sources: K-Team, "Khepera User Manual" (v5.02, 1999; "The Khepera robot",
# "Motors and motor control", "Infra-red proximity sensors"), as summarised in
# docs/design.md "The robot" and issue 5. Body: 55 mm across, 30 mm high (base and
# CPU boards, no turret), about 70 g.
BODY_DIAMETER_MM = 55.0
BODY_RADIUS_MM = BODY_DIAMETER_MM / 2.0
BODY_HEIGHT_MM = 30.0
BODY_MASS_KG = 0.070
# User Manual: the two wheels are 53 mm apart (between their contact points).
WHEEL_BASE_MM = 53.0
# User Manual, "Motors and motor control": one pulse of the incremental encoder
# is 0.08 mm of wheel travel, 600 pulses per wheel turn (so the wheel radius is
# 48 mm / 2 pi = 7.64 mm, the "7.65 mm wheel" of issue 5).
ENCODER_MM_PER_PULSE = 0.08
ENCODER_PULSES_PER_TURN = 600
WHEEL_RADIUS_MM = ENCODER_PULSES_PER_TURN * ENCODER_MM_PER_PULSE / (2.0 * math.pi)
# User Manual, "Motors and motor control": the PID speed controller runs every
# 10 ms and speeds are given in pulses per 10 ms, so one speed unit is
# 0.08 mm / 10 ms = 8 mm/s.
SPEED_REGULATION_S = 0.010
SPEED_UNIT_MM_S = ENCODER_MM_PER_PULSE / SPEED_REGULATION_S  # 8 mm/s
# docs/design.md "The robot": commands are clipped to +-20 units by default (160 mm/s).
MAX_SPEED_UNITS = 20
# The real robot's wheel position counters are 32-bit signed (User Manual).
INT32_MIN, INT32_MAX = -(2 ** 31), 2 ** 31 - 1

# --- Sensors -------------------------------------------------------------------
# Eight SFH900 IR proximity/ambient sensors (User Manual); positions
# and orientations from Cyberbotics' Webots model Khepera1.proto
# (projects/robots/k-team/khepera1/protos/Khepera1.proto, DistanceSensor ds0..ds7 /
# LightSensor ls0..ls7), converted from Webots' frame (y up, forward = -z,
# left = -x, sensor axis = +x rotated about y by a) to ours (x forward, y left,
# mm; heading = a - 90 degrees).
_WEBOTS_SENSORS = (  # (translation x, z in m, rotation about y in rad)
    (-0.0245, -0.012, 3.0543),  # ds0: left
    (-0.0185, -0.021, 2.3562),  # ds1: front left (45 deg)
    (-0.0075, -0.027, 1.5708),  # ds2: front, left of centre
    (0.0075, -0.027, 1.5708),   # ds3: front, right of centre
    (0.0185, -0.021, 0.7854),   # ds4: front right (45 deg)
    (0.0245, -0.012, 0.0873),   # ds5: right
    (0.009, 0.026, -1.5708),    # ds6: rear right
    (-0.009, 0.026, -1.5708),   # ds7: rear left
)
# Sensor height above the floor, Webots model: 14.5 mm.
SENSOR_HEIGHT_MM = 14.5


def _sensor_layout():
    pos = np.array([[-z * 1000.0, -x * 1000.0] for x, z, _ in _WEBOTS_SENSORS])
    ang = np.array([a - math.pi / 2.0 for _, _, a in _WEBOTS_SENSORS])
    ang = (ang + math.pi) % (2.0 * math.pi) - math.pi
    return pos, ang


SENSOR_POS_MM, SENSOR_ANGLE_RAD = _sensor_layout()

# Reading ranges (User Manual, "Infra-red proximity sensors"): 10-bit A/D values.
PROXIMITY_MAX = 1023
AMBIENT_MAX = 1023


def wrap_int32(v: int) -> int:
    """Wrap an integer like the robot's 32-bit position counters do."""
    return ((int(v) - INT32_MIN) % (2 ** 32)) + INT32_MIN


def wrap_angle(a: float) -> float:
    """An angle in (-pi, pi]."""
    a = math.fmod(a + math.pi, 2.0 * math.pi)
    if a <= 0.0:
        a += 2.0 * math.pi
    return a - math.pi


@dataclass(frozen=True)
class RobotSpec:
    """The robot's constants; defaults are the Khepera I's."""

    body_radius_mm: float = BODY_RADIUS_MM
    """Radius of the round body (the collision disc)."""
    body_height_mm: float = BODY_HEIGHT_MM
    """Height of the body (physics mode and rendering)."""
    wheel_base_mm: float = WHEEL_BASE_MM
    """Distance between the wheels."""
    wheel_radius_mm: float = WHEEL_RADIUS_MM
    """Wheel radius (physics mode; kinematics uses pulses)."""
    mm_per_pulse: float = ENCODER_MM_PER_PULSE
    """Wheel travel per encoder pulse; also one speed unit per tick."""
    tick_s: float = SPEED_REGULATION_S
    """The speed controller's period: one simulation tick."""
    max_speed: int = MAX_SPEED_UNITS
    """Commands are clipped to +-max_speed units."""
    sensor_pos_mm: np.ndarray = field(default_factory=lambda: SENSOR_POS_MM.copy())
    """(8, 2) sensor positions in the robot frame (x forward, y left)."""
    sensor_angle_rad: np.ndarray = field(default_factory=lambda: SENSOR_ANGLE_RAD.copy())
    """(8,) sensor axis directions in the robot frame."""


def arc_chord(dl_mm: float, dr_mm: float, wheel_base_mm: float):
    """The exact displacement of a differential drive in its own frame.

    Wheels travelling dl and dr move the centre along a circular arc; returns
    (dx, dy, dtheta) in the frame of the start pose (x forward, y left).
    """
    ds = 0.5 * (dl_mm + dr_mm)
    dth = (dr_mm - dl_mm) / wheel_base_mm
    if abs(dth) < 1e-12:
        return ds, 0.0, dth
    r = ds / dth
    return r * math.sin(dth), r * (1.0 - math.cos(dth)), dth

