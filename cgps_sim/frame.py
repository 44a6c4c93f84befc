"""The sensor frame's layout (docs/design.md "The robot"): 20 ints, defined here once.

Order: ambient[0..7], proximity[0..7], speed_left, speed_right,
distance_left, distance_right. Speeds are in Khepera units (8 mm/s, see
`khepera.SPEED_UNIT_MM_S`), distances are the wheels' 32-bit encoder counts
(`khepera.ENCODER_MM_PER_PULSE` mm per pulse).
"""
from __future__ import annotations

N_SENSORS = 8  # eight SFH900 IR sensors, each gives an ambient and a proximity reading
FRAME_SIZE = 2 * N_SENSORS + 4
AMBIENT = slice(0, N_SENSORS)
PROXIMITY = slice(N_SENSORS, 2 * N_SENSORS)
SPEED_LEFT, SPEED_RIGHT, DISTANCE_LEFT, DISTANCE_RIGHT = range(2 * N_SENSORS, 2 * N_SENSORS + 4)
SPEEDS = slice(SPEED_LEFT, SPEED_RIGHT + 1)
DISTANCES = slice(DISTANCE_LEFT, DISTANCE_RIGHT + 1)
# The name of each entry, in order (also the sensor names that `faults` accepts:
# "ir3" is proximity sensor 3, "amb3" the same sensor's ambient reading).
AMBIENT_NAMES = tuple(f"amb{i}" for i in range(N_SENSORS))
PROXIMITY_NAMES = tuple(f"ir{i}" for i in range(N_SENSORS))
NAMES = AMBIENT_NAMES + PROXIMITY_NAMES + ("speed_left", "speed_right", "distance_left", "distance_right")
