"""The robot's behaviours: what each population sees, does and is rewarded for.

The paper's GP system has five populations ("The robot's GP system"): four
action primitives (GO AHEAD, AVOID OBSTACLE, SEEK OBSTACLE, FIND DARK) that
drive the motors, and SELECT ACTION, whose programs choose the primitive in
control.  A behaviour here is three small functions, documented on each class:

- ``inputs(frame)``: 3 to 6 int32 values derived from the 20-int sensor frame
  (Table 1: "Input registers: 3 to 6"), loaded into r0..r(k-1);
- ``action(outputs)``: the output registers read as the two motor speeds;
- ``fitness(ev)``: a float from what happened during the evaluation, higher
  is better (what the tournaments of cgps.gp.population expect).

Output mapping of every primitive: two output registers, r0 the left motor
and r1 the right motor, each a signed 32-bit value >> 3 (divided by 8,
rounded down) clipped to the Khepera's speed range +-MAX_SPEED (units of
8 mm/s).  A program therefore acts like a bang-bang controller for large
values and a proportional one for values within +-160.

Extending the system (the paper's "extendable system ... new action
primitives") needs no edit of this file: subclass ``Primitive``, decorate it
with ``@register_primitive``, and name it in the controller's ``primitives``::

    from cgps.robot.behaviours import Primitive, register_primitive, PROX

    @register_primitive
    class Spin(Primitive):
        name = "spin"
        input_names = ("front", "left", "right")
        def inputs(self, frame):
            p = frame[PROX]
            return np.array([p[2] + p[3], p[0], p[5]], dtype=np.int32)
        def fitness(self, ev):
            return abs(ev.action[0] - ev.action[1])

    OnlineController(env, "avoid", ControllerConfig(
        primitives=("go_ahead", "avoid_obstacle", "spin")))
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar, Mapping

import numpy as np

# --- the sensor frame and the robot's numbers: the simulator's own definitions
# (cgps_sim.frame, cgps_sim.khepera), the layout every Khepera env (simulated or
# over the serial line) delivers; cgps keeps no copy of them -------------------------
from cgps_sim import frame as _frame, khepera as _khepera, sensors as _sensors

#: Ambient light sensors 0..7 (about 50 bright .. 500 dark).
AMB = _frame.AMBIENT
#: Proximity (reflected IR) sensors 0..7 (0..1023, high = near); 0-5 front
#: from the left side to the right side, 6-7 rear.
PROX = _frame.PROXIMITY
#: The six front proximity sensors (0-5 of PROX).
FRONT_PROX = slice(PROX.start, PROX.start + 6)
SPEED_L, SPEED_R, DIST_L, DIST_R = (_frame.SPEED_LEFT, _frame.SPEED_RIGHT,
                                    _frame.DISTANCE_LEFT, _frame.DISTANCE_RIGHT)
FRAME_SIZE = _frame.FRAME_SIZE

#: Motor commands are clipped to +-20 units of 8 mm/s (the Khepera's practical
#: speed range; the env's action space is Box(-20, 20)).
MAX_SPEED = _khepera.MAX_SPEED_UNITS
#: Largest proximity reading (Khepera manual: 10-bit IR readings, 0..1023).
PROX_MAX = _khepera.PROXIMITY_MAX
#: Ambient light readings: about 50 in bright light, about 500 in the dark
#: (Khepera manual, as cgps_sim.sensors cites it).
AMB_BRIGHT, AMB_DARK = _sensors.AMBIENT_BRIGHT, _sensors.AMBIENT_DARK


@dataclass
class Evaluation:
    """What happened while one individual was in control (one evaluation period).

    ``before``/``after``: the sensor frames fed to the program and read at the
    end; ``action``: the commanded motor speeds; ``info``: the env's info dict
    at the end of the step (bumps, in_dark, dark_time, wall_distance, ...).
    """

    before: np.ndarray
    after: np.ndarray
    action: np.ndarray
    info: Mapping[str, Any]
    away_mm: float = 0.0
    """How many mm this evaluation took the robot farther from where the contestant in control
    began its contest (its ``evals_per_contestant`` evaluations), by the robot's own wheel
    encoders (cgps.robot.odometry.Odometry, never the simulator's pose; < 0: nearer).  Summed
    over a contest it is the net displacement the contestant made: a shuttle or a circle on the
    spot makes about none.  0 where the learner does not keep odometry."""
    period_away_mm: float = 0.0
    """The same from where SELECT ACTION's individual in control took over (its slow_factor
    evaluations): summed over its period, the net displacement the robot made in it."""
    new_cell: bool = False
    """Whether this evaluation took the robot into a floor cell of its own dead-reckoned map
    (Odometry's, FLOOR_CELL_MM a side) that it had not been in for ControllerConfig.cell_fresh_evals
    evaluations: a robot covering ground enters one every few evaluations, one shuttling or
    circling on a spot none after its first pass."""

    @property
    def speeds(self) -> tuple[int, int]:
        """The wheel speeds measured at the end (0 when stalled against a wall)."""
        return int(self.after[SPEED_L]), int(self.after[SPEED_R])

    @property
    def bumps(self) -> int:
        return int(self.info.get("bumps", 0))


#: A motor speed is an output register >> 3 (an arithmetic shift: divided by
#: 8, rounded down), clipped to +-MAX_SPEED.  Without the shift almost every
#: program would be bang-bang at +-20; with it ``r0 = r0 * 2`` of a free-space
#: input (+-64) is a proportional controller at a moderate speed, so that a
#: "learned maximum speed" (the paper's AVOID OBSTACLE) is easy to reach.
OUTPUT_SHIFT = 3


def motor_speeds(outputs: np.ndarray) -> np.ndarray:
    """Two output registers (r0 left, r1 right) >> 3 as motor speeds, clipped to +-MAX_SPEED."""
    left, right = int(outputs[0]) >> OUTPUT_SHIFT, int(outputs[1]) >> OUTPUT_SHIFT
    return np.array((-MAX_SPEED if left < -MAX_SPEED else MAX_SPEED if left > MAX_SPEED else left,
                     -MAX_SPEED if right < -MAX_SPEED else MAX_SPEED if right > MAX_SPEED else right),
                    dtype=np.float32)


def speed_straight(speeds) -> float:
    """Nordin and Banzhaf's pleasure: |l| + |r| - |l - r|, 0..2*MAX_SPEED.

    Speed and straight motion, ahead or backwards, of the wheel speeds the
    robot measures (0 when stalled against a wall).
    """
    left, right = float(speeds[0]), float(speeds[1])
    return abs(left) + abs(right) - abs(left - right)


def stillness(speeds) -> float:
    """How still the measured wheels are: 1 - (|l| + |r|) / (2 * MAX_SPEED), 0..1 (1: standing)."""
    left, right = float(speeds[0]), float(speeds[1])
    return max(0.0, 1.0 - (abs(left) + abs(right)) / (2.0 * MAX_SPEED))


def forward_straight(speeds) -> float:
    """Speed and straight motion: |l| + |r| - |l - r| for forward motion (2 * min(l, r)).

    Of the wheel speeds the robot measures (Evaluation.speeds), not of the
    commands: pushing against a wall stalls the wheels and earns nothing.

    Nordin and Banzhaf's "pleasure" term rewards the sum of the motor speeds and
    penalises their difference; we reward forward motion only, so that backing
    away forever does not pay.  0..2*MAX_SPEED.
    """
    left, right = float(speeds[0]), float(speeds[1])
    return left + right - abs(left - right)


def forward_motion(speeds) -> float:
    """Forward motion, turning or not: max(0, l + r) of the measured wheel speeds, 0..2*MAX_SPEED.

    What a wall follower is paid (SEEK OBSTACLE's "follow" mode, the wall task's ``pay_ahead``): a
    proportional follower zig-zags along the wall, which forward_straight pays almost nothing;
    a spin or backing earns 0.
    """
    return max(0.0, float(speeds[0]) + float(speeds[1]))


def own_config(owner, config=None):
    """``config`` checked to be an ``owner.Config`` (a behaviour's or a task's reward-shaping
    numbers), or the defaults of that class when it is None (None if the owner has no Config)."""
    cls = type(owner).Config
    if config is not None and cls is not None and not isinstance(config, cls):
        raise TypeError(f"{type(owner).__name__} takes a {cls.__name__}, got {type(config).__name__}")
    return config if config is not None else (cls() if cls is not None else None)


class Behaviour:
    """A population's view of the robot: its inputs and its fitness."""

    #: Registry name (also the population's name in checkpoints and listings).
    name: ClassVar[str] = ""
    #: One name per input register r0..r(k-1), for listings.
    input_names: ClassVar[tuple[str, ...]] = ()
    n_outputs: ClassVar[int] = 2
    #: Multiplier of the fitness when it is fed to SELECT ACTION as an integer.
    fitness_scale: ClassVar[float] = 1.0
    #: The frozen dataclass of the behaviour's reward-shaping numbers (None: it has none);
    #: an instance's are ``self.config`` (ControllerConfig holds one per built-in primitive).
    Config: ClassVar[type | None] = None

    def __init__(self, config=None):
        self.config = own_config(self, config)

    @property
    def n_inputs(self) -> int:
        return len(self.input_names)

    def inputs(self, frame: np.ndarray) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError

    def fitness(self, ev: Evaluation) -> float:  # pragma: no cover - abstract
        raise NotImplementedError

    def bump_pain(self, ev: Evaluation) -> float:
        """The pain of the bumps in ``ev`` (also charged to the individual before, see controller)."""
        return self.config.bump_pain * ev.bumps if self.config is not None else 0.0

    def __repr__(self) -> str:
        return f"<{type(self).__name__} {self.name!r}: {self.n_inputs} inputs>"


@dataclass(frozen=True)
class PrimitiveConfig:
    """The reward-shaping number every primitive has (a primitive's own Config adds its others)."""

    bump_pain: float = 200.0
    """Pain per collision: five evaluations of full pleasure (40 each), Nordin and Banzhaf's pain."""


class Primitive(Behaviour):
    """An action primitive: its programs drive the two motors (r0 left, r1 right)."""

    n_outputs: ClassVar[int] = 2
    Config: ClassVar[type | None] = PrimitiveConfig

    def action(self, outputs: np.ndarray) -> np.ndarray:
        return motor_speeds(outputs)


#: The registered action primitives by name; ``register_primitive`` adds to it.
PRIMITIVES: dict[str, type[Primitive]] = {}


def register_primitive(cls: type[Primitive]) -> type[Primitive]:
    """Class decorator: make a Primitive subclass available by its ``name``."""
    if not (isinstance(cls, type) and issubclass(cls, Primitive)):
        raise TypeError(f"register_primitive takes a Primitive subclass, got {cls!r}")
    if not cls.name:
        raise ValueError(f"{cls.__name__} needs a non-empty class attribute 'name'")
    if not 1 <= len(cls.input_names) <= 8:
        raise ValueError(f"{cls.__name__} must name 1 to 8 inputs, got {len(cls.input_names)}")
    PRIMITIVES[cls.name] = cls
    return cls


def get_primitive(name_or_obj: str | Primitive, config=None) -> Primitive:
    """A primitive instance from its registry name (or the instance itself), with ``config``
    (its Config dataclass; None: the defaults)."""
    if isinstance(name_or_obj, Primitive):
        return name_or_obj
    try:
        cls = PRIMITIVES[name_or_obj]
    except KeyError:
        raise ValueError(f"unknown primitive {name_or_obj!r}; registered: "
                         f"{', '.join(sorted(PRIMITIVES))}") from None
    return cls(config)


def _total(a: np.ndarray) -> float:
    """The sum of a few readings (plain Python: cheaper than numpy for 8 values)."""
    return float(sum(a.tolist()))


def _i32(*values) -> np.ndarray:
    return np.array(values, dtype=np.int32)


@dataclass(frozen=True)
class GoAheadConfig:
    """GO AHEAD's reward-shaping numbers."""

    bump_pain: float = 200.0
    """Pain per collision: five evaluations of full pleasure (40 each), Nordin and Banzhaf's pain."""
    feel_stall: bool = True
    """Whether the free-space inputs read touching while both wheels stand still and the rear is
    clear (GoAhead; False: the IR's view alone, as before)."""
    stall_as: str = "turn"
    """What a stall (with ``feel_stall``) reads as: "turn" (right clear, left and front touching,
    whatever the rear: the crossed vehicle spins on the spot, which frees a round body pressed from
    any side) or "touching" (all three free spaces -FREE_HALF, and only while the rear is clear: the
    vehicle backs straight, the reading before the simulator let a pressed robot turn).  Measured,
    avoid, seeds 1000-1011, runs learned of 12, touching -> turn: default 9 -> 12, cluttered 4 -> 2
    (the runs stay on one spot, spinning), grey 10 -> 11, corridors 10 -> 11, gen:100 9 -> 9,
    gen:120 11 -> 12 (docs/results.md, "Avoidance and adaptation, session 4")."""
    sides: str = "inner"
    """How the first two inputs are made of the free spaces right R, left L and front F: "inner"
    (F + min(0, R - L), F - max(0, R - L): the front drives both wheels and the nearer side slows
    the inner one; where one side and the front are clear this is "crossed", in a narrow passage,
    both sides crowded alike, it drives ahead), "crossed" (R, L: the vehicle backs out of a
    passage; in the cluttered room most runs ended shuttling at one's entrance, on 1 floor cell)
    or "steer" (F + (R - L) / 2, F - (R - L) / 2: the outer wheel sped up as the inner one is
    slowed).  Measured, avoid, runs learned (by the class rule) of 168 (14 blocks of 12: seeds
    1000-1011 on 8 arenas, 1012-1023 on 6), crossed -> inner: 136 -> 145 (steer 147), in the
    cluttered room 5 -> 18 of 24; collisions at 800-1000 about equal (docs/results.md,
    "Avoidance, session 5")."""

    approach_pain: float = 1.0 / 100.0
    """Pain per unit by which the summed proximity grew during the evaluation, and with
    ``away_pays`` pay per unit it fell (wall_pain; 0: GO AHEAD feels only its collisions).  Without
    it a program that steers away from a crowded side (the identity program of the inputs) loses
    to one that drives both wheels from one input: turning costs forward_straight at once, the
    collision it avoids comes later or not at all; measured, avoid, cluttered seeds 1000-1011 and
    default 1012-1023, the more-steering contestant of a GO AHEAD match won 40 % of the matches in which
    the two differ (29-33 % of those without a bump), and the runs that failed ended with a GO
    AHEAD population that steers from one side or none.  With 1/100: runs learned (by the class
    rule) of 144 (12 blocks of 12), 123 -> 128, collisions over the last 3 windows, mean of the 12
    blocks' means, 5.1 -> 3.5 (worse in the open room gen:112, both blocks); 1/25 (AVOID OBSTACLE's) parked more robots in the cluttered room
    (docs/results.md, "Avoidance, session 6")."""
    away_pays: bool = True
    """Whether the summed proximity falling pays at ``approach_pain`` per unit (turning away from a
    crowded side is what earns it); False: coming closer costs, getting away earns nothing."""
    backing_pays: bool = True
    """With ``away_pays``, whether the fall pays also while the robot backs (measured l + r < 0);
    False: only a turn or a spin away earns it, backing straight off is paid nothing for it."""
    prox_pain: float = 0.0
    """Pain per unit of the summed proximity after the evaluation (wall_pain; AVOID OBSTACLE's is
    1/400).  0: the level of nearness costs nothing (with 1/400 and 1/25 more runs parked)."""
    evals_per_contestant: int = 0
    """Evaluations in a row per contestant of GO AHEAD's tournaments (0: the controller's,
    ControllerConfig.evals_per_contestant)."""
    net_pay: float = 0.0
    """Pay per mm of the net displacement a contestant makes over its contest, by the robot's own
    wheel encoders (Evaluation.away_mm: each evaluation is paid for how much farther it took the
    robot from where the contest began; the contest's fitness is the mean, so a contest of k
    evaluations earns net_pay x net mm / k).  forward_straight pays a shuttle straight at a wall
    and back, or a circle, for its wheel speeds; net displacement pays them about nothing.
    40 / 48 (0.83) pays a straight run at full speed (48 mm an evaluation) as much again as
    forward_straight does.  0: off (the old fitness)."""
    straight_pay: float = 1.0
    """Weight of forward_straight in the fitness (1: the old fitness; 0: with ``net_pay``, the net
    displacement rather than the wheel speeds pays)."""
    net_backing_pays: bool = True
    """With ``net_pay``, whether getting farther while backing (measured l + r < 0) is paid too;
    False: only driving ahead earns net displacement, while coming nearer the contest's start
    costs however the wheels turn (a shuttle still nets nothing, backing off earns nothing)."""
    cell_pay: float = 0.0
    """Pay for an evaluation that enters a fresh floor cell (Evaluation.new_cell): covering ground
    pays, a shuttle or a circle on a spot earns it once.  At full speed the robot enters about
    one cell every two evaluations, so 40 pays about half again what forward_straight does there.
    0: off."""

    def __post_init__(self):
        if not isinstance(self.evals_per_contestant, int) or isinstance(self.evals_per_contestant, bool) \
                or self.evals_per_contestant < 0:
            raise ValueError(f"go_ahead.evals_per_contestant must be an int >= 0, got {self.evals_per_contestant!r}")
        if self.stall_as not in STALL_READINGS:
            raise ValueError(f"go_ahead.stall_as must be one of {', '.join(STALL_READINGS)}, "
                             f"got {self.stall_as!r}")
        if self.sides not in SIDE_READINGS:
            raise ValueError(f"go_ahead.sides must be one of {', '.join(SIDE_READINGS)}, got {self.sides!r}")


#: GoAheadConfig.stall_as: what GO AHEAD's inputs read while its wheels are stalled.
STALL_READINGS = ("touching", "turn")
#: GoAheadConfig.sides: how GO AHEAD's first two inputs are made of the free spaces.
SIDE_READINGS = ("crossed", "steer", "inner")


@register_primitive
class GoAhead(Primitive):
    """GO AHEAD: "the robot learns to move straight ahead at maximum speed".

    Inputs (3): the free space (see free_space) on the right, on the left
    (crossed as AVOID's) and in front, as the robot feels it: while both
    wheels stand still (see stalled) they read a turn (right clear, left and
    front touching, GoAheadConfig.stall_as), whatever the IR sensors say.  A
    robot pressed against a solid turns on the spot in the simulator as on
    the robot (cgps_sim.kinematic), so its wheels stand still only while it
    pushes straight; the turn then frees it from whichever side it is
    pressed, where backing straight (the older reading, "touching": all
    three -FREE_HALF while the rear is clear) runs into what the two rear
    sensors miss behind and beside it, and drives back into the same spot.
    The wheels feel a
    wall the IR misses: a grey wall's end or a post seen edge-on reads
    under 100 while the robot is pressed against it, open space to the IR,
    and the converged GO AHEAD programs (the crossed free space passed
    through, a Braitenberg vehicle) pushed on for the rest of the run.
    With the rear crowded the stall is taken to be behind, and the IR's
    view stays (backing off would be blocked again).  Measured, avoid,
    seeds 1000-1015, collisions over the last 3 windows (mean, runs
    learned of 16): grey 58.2, 5 -> 15.2, 12; default 4.0, 14 -> 4.5, 15;
    cluttered 59.7, 3 -> 54.3, 2 (docs/results.md).
    Not the measured wheel speeds themselves: with them a stopped robot is
    a fixed point (inputs 0, 0; programs that scale them output 0, 0 for
    ever), and long runs parked or stood pressed against a wall (avoid,
    seeds 1008-1019, 5000 cycles: 4/12 runs learned at the end with the
    speeds, 8/12 with the free space; docs/results.md).
    With ``sides = "steer"`` or ``"inner"`` (GoAheadConfig) r0 and r1 are
    a forward part (the front) and a steering part instead: front + (right -
    left) / 2 and front - (right - left) / 2, or front + min(0, right -
    left) and front - max(0, right - left) (the nearer side slows the inner
    wheel): the identity program then drives ahead through a passage that
    crowds both sides, where the crossed vehicle backs out and, in the
    cluttered room, shuttles at its entrance.
    Fitness: forward_straight(measured speeds), 0..40: the maximum needs
    both wheels at +MAX_SPEED; minus ``bump_pain`` per collision (every
    primitive feels the pain of a collision, as the robot would); minus
    the growth of the summed proximity * ``approach_pain`` (plus its fall,
    ``away_pays``: turning away from a crowded side pays at once, where the
    turn itself costs forward_straight and the collision it avoids comes
    later; GoAheadConfig).
    """

    name = "go_ahead"
    input_names = ("free_right", "free_left", "free_front")
    Config = GoAheadConfig

    def inputs(self, frame):
        c = self.config
        left, right, front, rear = free_space(frame)
        if c.feel_stall and stalled(frame):
            if c.stall_as == "turn":
                return _i32(FREE_HALF - 1, -FREE_HALF, -FREE_HALF)
            if rear > 0:
                return _i32(-FREE_HALF, -FREE_HALF, -FREE_HALF)
        if c.sides == "steer":
            d = (right - left) >> 1
            return _i32(front + d, front - d, front)
        if c.sides == "inner":
            d = right - left
            return _i32(front + min(0, d), front - max(0, d), front)
        return _i32(right, left, front)

    def fitness(self, ev):
        c = self.config
        speeds = ev.speeds
        away = c.away_pays and (c.backing_pays or speeds[0] + speeds[1] >= 0)
        near = wall_pain(ev, c.prox_pain, c.approach_pain, away) if c.prox_pain or c.approach_pain else 0.0
        net = ev.away_mm if c.net_backing_pays or ev.away_mm < 0 or speeds[0] + speeds[1] >= 0 else 0.0
        return (c.straight_pay * forward_straight(speeds) + c.net_pay * net + c.cell_pay * ev.new_cell
                - near - self.bump_pain(ev))


#: Free-space inputs are (1023 - the nearest reading) >> FREE_SHIFT, centred:
#: -64 (touching) .. +63 (nothing in range).
FREE_SHIFT = 3
FREE_HALF = (PROX_MAX + 1) >> (FREE_SHIFT + 1)
#: Proximity sums are divided by this before they become SELECT ACTION inputs.
PROX_SHIFT = 4


@dataclass(frozen=True)
class AvoidObstacleConfig:
    """AVOID OBSTACLE's reward-shaping numbers (Nordin and Banzhaf's pain and pleasure)."""

    bump_pain: float = 200.0
    """Pain per collision (five evaluations of full pleasure)."""
    prox_pain: float = 1.0 / 400.0
    """Pain per unit of the summed proximity after (8 sensors, 0..8184; both front sensors
    touching, about 2000, cost 5).  With 1/100 a hand-written avoider scored below a robot parked
    against a wall, and the tournaments learned to park (docs/results.md)."""
    approach_pain: float = 1.0 / 25.0
    """Pain per unit by which the summed proximity grew during the evaluation (coming closer
    hurts whatever the situation was: a fairer contest between individuals in different places)."""
    away_pays: bool = True
    """Whether the summed proximity falling pays at ``approach_pain`` per unit (measured, 16 seeds:
    collisions in the last 3 windows 13.3 -> 7.7, docs/results.md)."""
    contact_pain: float = 40.0
    """Pain of an evaluation that ends pressed against a wall: one evaluation of full pleasure."""


def wall_pain(ev: Evaluation, prox_pain: float, approach_pain: float, away_pays: bool = True) -> float:
    """The pain of nearness: the summed proximity after * ``prox_pain`` plus its change during the
    evaluation * ``approach_pain`` (coming closer hurts; getting away pays if ``away_pays``)."""
    near = _total(ev.after[PROX])
    closer = near - _total(ev.before[PROX])
    if not away_pays:
        closer = max(0.0, closer)
    return near * prox_pain + closer * approach_pain


def stalled(frame: np.ndarray) -> bool:
    """Whether both wheels stood still at the end of the last evaluation (measured speeds 0).

    The robot's odometry: the wheels stall while the robot pushes against a
    wall (the sim reverts a move into a solid), which the IR sensors do not
    always see; it also stands still when it was told to stop.  Measured,
    grey arena, seeds 1000-1011: 98 % of the evaluations that end in contact
    end with both speeds 0, and 95 % of those that end with both 0 are in
    contact.
    """
    return int(frame[SPEED_L]) == 0 and int(frame[SPEED_R]) == 0


def free_space(frame: np.ndarray) -> tuple[int, int, int, int]:
    """Free space on the left (sensors 0-2), right (3-5), front (2-3) and rear (6-7).

    Each is (1023 - the largest of those readings) >> 3, minus 64: about +63
    when nothing is near, 0 at about 3 cm, -64 when touching.  Free space
    rather than proximity, and signed, so that short programs such as
    ``r0 = r0 * 3`` (a motor runs ahead while its side is clear and backs when
    it is crowded) are already controllers, good or bad.
    """
    p = frame[PROX].tolist()
    left = ((PROX_MAX - max(p[0], p[1], p[2])) >> FREE_SHIFT) - FREE_HALF
    right = ((PROX_MAX - max(p[3], p[4], p[5])) >> FREE_SHIFT) - FREE_HALF
    front = ((PROX_MAX - max(p[2], p[3])) >> FREE_SHIFT) - FREE_HALF
    rear = ((PROX_MAX - max(p[6], p[7])) >> FREE_SHIFT) - FREE_HALF
    return left, right, front, rear


@register_primitive
class AvoidObstacle(Primitive):
    """AVOID OBSTACLE: avoid obstacles at a learned maximum speed.

    Inputs (5), free space (see free_space: -64 touching .. +63 clear): r0 the
    right side (sensors 3-5), r1 the left side (0-2), r2 the front (2-3), r3
    the rear (6-7); r4 the measured speed left + right (0 when stalled
    against a wall, which the IR sensors do not always see).  Crossed on purpose: the left motor should slow down
    when the right side gets crowded, so ``r0 = r0 - c; r1 = r1 - c`` steers
    away from walls.
    Fitness (Nordin and Banzhaf's pain and pleasure): pleasure
    speed_straight(measured speeds) (0..40: fast and straight, ahead or back)
    minus pain: wall_pain (the summed proximity after * prox_pain plus its
    change * approach_pain), plus contact_pain if it ends pressed against a
    wall, plus bump_pain per collision (and the controller charges a share
    of the next evaluation's bump pain to this one in the avoid task:
    ControllerConfig.carry_pain).  The numbers: AvoidObstacleConfig.
    """

    name = "avoid_obstacle"
    input_names = ("free_right", "free_left", "free_front", "free_rear", "speed")
    Config = AvoidObstacleConfig

    def inputs(self, frame):
        left, right, front, rear = free_space(frame)
        return _i32(right, left, front, rear, int(frame[SPEED_L]) + int(frame[SPEED_R]))

    def fitness(self, ev):
        c = self.config
        pain = wall_pain(ev, c.prox_pain, c.approach_pain, c.away_pays) + self.bump_pain(ev) \
            + c.contact_pain * bool(ev.info.get("in_contact", False))
        return speed_straight(ev.speeds) - pain


@dataclass(frozen=True)
class SeekObstacleConfig:
    """SEEK OBSTACLE's reward-shaping numbers."""

    bump_pain: float = 200.0
    """Pain per collision (seek, not ram)."""
    seek_gain: float = 1.0 / 100.0
    """Pleasure per unit of the summed front proximity (0..15 in all with ``seek_cap``)."""
    seek_cap: float = 1500.0
    """The summed front proximity at which the pleasure saturates: close enough to follow a wall
    (a few cm), not pressed against it."""
    speed_gain: float = 0.5
    """Weight of speed_straight (measured speeds) in the fitness, so that it approaches rather than waits."""
    mode: str = "follow"
    """"follow" (the default): inputs and pay of a wall follower (see SeekObstacle and follow_error);
    "front": free-space inputs and the fitness of front nearness + speed (it pays a shuttle toward
    and away from a wall, docs/results.md, "Why wall following fails"); "side": the side sensors
    0 and 5 alone (their followers drove into walls ahead: docs/results.md, "Side-sensor SEEK
    OBSTACLE, measured").  Measured, wall task, seeds 1000-1011, runs learned of 12 in the last
    window, front -> follow: default 0 -> 5, cluttered 0 -> 7 (docs/results.md, "Wall following,
    session 4")."""
    side_lo: int = 100
    """"side": forward motion pays while the nearer side sensor (0 or 5) reads at least this (the
    wall beside, not lost: a white wall reads 18 at 40 mm, 621 at 30)..."""
    side_hi: int = 900
    """... and at most this (not touched: 1023 at 25 mm or nearer)."""
    side_target: int = 500
    """"side": the reading the side-error input is measured from (about 31 mm from a white wall)."""
    front_pain: float = 1.0 / 50.0
    """"side": pain per unit of the larger front reading (sensors 2, 3) after: up to 20."""
    contact_pain: float = 10.0
    """"side": pain of an evaluation that ends pressed against a wall."""
    follow_target: int = 700
    """"follow": the side reading the follow error is measured from (about 28 mm from a white wall:
    inside the 4 cm band with room to spare; a hand follower at 500 left the band 13-18 times a
    window, at 700 5-10, docs/results.md "Wall following, session 4")."""
    follow_front: int = 4
    """"follow": weight of the larger front reading (sensors 2, 3) in the follow error (a wall ahead
    turns the robot away from it as a wall too near on its side does).  4 with ``follow_shift`` 4
    turns away from a wall ahead as hard as 2 did with the shift 3 (docs/results.md, "Wall
    following, session 5")."""
    follow_shift: int = 4
    """"follow": the follow error is shifted right by this before it is added to ``follow_base``:
    the gain of the identity program's proportional follower.  With 3 the follower swung between
    (-5, 16) and (16, -5) at every evaluation and hovered at the band's outer edge, where the IR
    reads under 20; the hand follower (the identity program, no learning, seeds 1000-1007, cycles
    100-200, exits a window) with 3 / 4: cluttered 5.8 / 2.8, grey 10.1 / 2.3, gen:110 6.0 / 1.9,
    gen:140 9.5 / 3.5 (docs/results.md, "Wall following, session 5")."""
    follow_floor: int = 0
    """"follow": a reading of this or less is nothing seen (real sensors facing nothing read 0..13,
    khepera-wall.sample; the simulator's noise gives 0..9 in the open; a white wall at 40 mm, the
    band's edge, reads 18).  With 0 the noise in the open reads as a wall lost on one side or the
    other, and the identity program turns hard, (11, 0) or (0, 11), at random wherever no wall is
    near; with 16 it drives on.  Measured, seeds 1000-1011, runs learned of 12, 0 -> 16: cluttered
    11 -> 8, gen:130 10 -> 6, gen:100 1 -> 3, default 5 -> 9 (docs/results.md, "Wall following,
    session 5")."""
    follow_base: int = 48
    """"follow": added to the error on r0 and subtracted from it on r1 (``b + e``, ``b - e``): the
    identity program is then the proportional follower at 6 units (48 mm/s), as the free-space and
    light inputs make the identity program of AVOID and FIND DARK a controller.  Measured, seeds
    1000-1011, learned of 12: 0 (default) and 0 (cluttered) with 0, 1 and 7 with 48."""
    follow_tolerance: float = 700.0
    """"follow": the forward motion pays times 1 - |follow error| / this (before the shift), at least
    0: all of it on the target line, none when the wall is lost or 700 too near (a wall ahead adds
    twice its reading to the error, so it pays little)."""
    follow_outside: float = 0.25
    """"follow": share of the forward motion that pays where no sensor sees a wall (driving on to find
    one beats circling or standing in the open)."""
    follow_cap: bool = True
    """"follow": the forward motion pays up to 2 x (follow_base >> 3), the identity program's l + r on
    the target line (12), and no more: a fast curve such as ``r0 = r1 + 1499`` (left wheel at 20)
    that crosses the line now and then earned more than the follower on it, and SEEK's population
    converged to one in 8 of 12 runs on gen:100.  Measured, seeds 1000-1011, runs learned of 12,
    off -> on: gen:100 1 -> 5, gen:120 4 -> 10, gen:140 5 -> 6, dark_rooms 4 -> 5, grey 4 -> 5,
    gen:110 10 -> 11, gen:130 10 -> 11, cluttered 11 -> 11 (docs/results.md, "Wall following,
    session 5")."""
    outside_straight: bool = True
    """"follow": where no sensor sees a wall, pay ``follow_outside`` x forward_straight (2 x min(l, r):
    driving straight on finds a wall) rather than x the forward motion l + r, which paid a fast
    circle in the open (wheels (20, 6): 6.5 an evaluation) more than the follower driving on at
    (6, 6) (3): on the default arena SEEK converged to such a circle (``r0 = 7128``) in 3 of 12
    runs (seeds 1000-1011; docs/results.md, "Wall following, session 5")."""


#: SEEK OBSTACLE's side-error input: (side reading - side_target) >> SIDE_SHIFT (about +-64).
SIDE_SHIFT = 3
#: The follow error is clipped to +-FOLLOW_CLIP before the shift (+-63 after the default shift of
#: 4): large enough that the identity program turns away from a wall ahead (motors 13, -2) instead
#: of grinding into it.
FOLLOW_CLIP = PROX_MAX


def follow_error(frame: np.ndarray, target: int, front_weight: int, shift: int = SIDE_SHIFT,
                 floor: int = 0) -> int:
    """The wall follower's error, positive: steer right (left motor faster).

    The nearer side is the one whose larger reading (left: sensors 0-1, right: 4-5) is larger; its
    error is that reading minus ``target`` plus ``front_weight`` x the larger front reading (2-3),
    signed so that a wall too near (or ahead) turns the robot away and a wall too far turns it
    toward the wall; 0 where no sensor reads more than ``floor`` (nothing seen: drive on).  Clipped
    to +-FOLLOW_CLIP, >> ``shift`` (SeekObstacleConfig.follow_shift).
    """
    e = _follow_raw(frame, target, front_weight, floor)
    return 0 if e is None else e >> shift


def _follow_raw(frame: np.ndarray, target: int, front_weight: int, floor: int) -> int | None:
    """follow_error before the shift (clipped), None where sensors 0-5 all read ``floor`` or less."""
    p = frame[PROX].tolist()
    left, right, front = max(p[0], p[1]), max(p[4], p[5]), max(p[2], p[3])
    if left <= floor and right <= floor and front <= floor:
        return None
    e = left - target + front_weight * front if left >= right else target - right - front_weight * front
    return FOLLOW_CLIP if e > FOLLOW_CLIP else -FOLLOW_CLIP if e < -FOLLOW_CLIP else e


def follow_closeness(frame: np.ndarray, target: int, front_weight: int, tolerance: float,
                     floor: int = 0) -> float | None:
    """How near the follower is to its line: 1 - |follow_error before the shift| / ``tolerance``, at
    least 0 (1 on the target line, 0 with the wall lost or ``tolerance`` too near); None where
    sensors 0-5 see nothing (read ``floor`` or less).  SEEK OBSTACLE's "follow" pay is the forward
    motion times it."""
    e = _follow_raw(frame, target, front_weight, floor)
    return None if e is None else max(0.0, 1.0 - abs(e) / tolerance)


def side_error(frame: np.ndarray, target: int) -> int:
    """The nearer side's error: (p0 - target) if sensor 0 (left) reads at least sensor 5 (right),
    else (target - p5); >> SIDE_SHIFT.  Positive: steer right (left motor faster) -- too close to
    a wall on the left, or too far from one on the right."""
    p = frame[PROX].tolist()
    left, right = p[0], p[5]
    e = left - target if left >= right else target - right
    return e >> SIDE_SHIFT


@register_primitive
class SeekObstacle(Primitive):
    """SEEK OBSTACLE: the inverse of AVOID OBSTACLE, to make wall following.

    Inputs (4), free space as AVOID OBSTACLE's but uncrossed: r0 the left
    side, r1 the right side, r2 the front, r3 the rear (so ``r0 = r0 - c``
    slows the left motor when the left side gets crowded: it turns toward
    the obstacle).
    Fitness: the summed front proximity (sensors 0-5) capped at seek_cap,
    * seek_gain (0..15), plus speed_gain * speed_straight(measured speeds),
    minus bump_pain per collision.  The numbers: SeekObstacleConfig.

    With ``mode = "side"``: inputs r0 = side_error (the nearer side's, see
    side_error; positive: steer right), r1 = -r0, r2 free front, r3 free rear,
    so that ``r0 = r0 + 64; r1 = r1 + 64`` is a proportional wall follower on
    either side; fitness: forward_straight of the measured speeds (at least 0)
    while the nearer side sensor reads side_lo..side_hi (the wall beside,
    neither lost nor touched), minus front_pain * the larger front reading
    (2, 3), contact_pain when it ends pressed, bump_pain per collision.

    With ``mode = "follow"`` (the default): inputs r0 = follow_base + e,
    r1 = follow_base - e (e = follow_error: the nearer side's reading, sensors
    0-1 or 4-5, from follow_target, plus follow_front x the front reading, so
    that a wall ahead turns the robot away as a wall too near does; 0 where
    nothing is seen), r2 free front, r3 free rear: the identity program is a
    proportional follower at 6 units that drives straight on in the open until
    it meets a wall.  Fitness: the forward motion l + r of the measured wheels
    (at least 0: a zig-zag along the wall pays, a spin or backing does not)
    times 1 - |e| / follow_tolerance (on the target line all of it), or
    follow_outside of it where no sensor sees a wall; minus contact_pain when
    it ends pressed, bump_pain per collision.  Measured on a hand-written
    follower (docs/results.md, "Wall following, session 4"): it scores 2-4 an
    evaluation, standing or spinning 0, a shuttle or a robot pressed against
    a wall -70 to -100.
    """

    name = "seek_obstacle"
    input_names = ("free_left", "free_right", "free_front", "free_rear")
    Config = SeekObstacleConfig

    def __init__(self, config=None):
        super().__init__(config)
        if self.config.mode not in ("side", "front", "follow"):
            raise ValueError(f"seek_obstacle.mode must be 'follow', 'side' or 'front', got {self.config.mode!r}")
        if not (isinstance(self.config.follow_shift, int) and 0 <= self.config.follow_shift <= 16):
            raise ValueError(f"seek_obstacle.follow_shift must be an int 0..16, got {self.config.follow_shift!r}")
        if self.config.mode == "side":
            self.input_names = ("side_error", "minus_side_error", "free_front", "free_rear")
        elif self.config.mode == "follow":
            self.input_names = ("follow_error", "minus_follow_error", "free_front", "free_rear")

    def inputs(self, frame):
        left, right, front, rear = free_space(frame)
        if self.config.mode == "side":
            e = side_error(frame, self.config.side_target)
            return _i32(e, -e, front, rear)
        if self.config.mode == "follow":
            c = self.config
            e = follow_error(frame, c.follow_target, c.follow_front, c.follow_shift, c.follow_floor)
            b = c.follow_base
            return _i32(b + e, b - e, front, rear)
        return _i32(left, right, front, rear)

    def fitness(self, ev):
        c = self.config
        if c.mode == "side":
            p = ev.after[PROX].tolist()
            side = max(p[0], p[5])
            pay = max(0.0, forward_straight(ev.speeds)) if c.side_lo <= side <= c.side_hi else 0.0
            pain = (c.front_pain * max(p[2], p[3])
                    + c.contact_pain * bool(ev.info.get("in_contact", False)))
            return pay - pain - self.bump_pain(ev)
        if c.mode == "follow":
            moved = forward_motion(ev.speeds)
            if c.follow_cap:  # no more than the follower's own speed on the line pays
                moved = min(moved, 2.0 * (c.follow_base >> OUTPUT_SHIFT))
            near = follow_closeness(ev.after, c.follow_target, c.follow_front, c.follow_tolerance,
                                    c.follow_floor)
            if near is None:  # no wall in sight
                pay = c.follow_outside * (forward_straight(ev.speeds) if c.outside_straight else moved)
            else:
                pay = moved * near
            return (pay - c.contact_pain * bool(ev.info.get("in_contact", False))
                    - self.bump_pain(ev))
        near = min(_total(ev.after[FRONT_PROX]), c.seek_cap) * c.seek_gain
        return near + c.speed_gain * speed_straight(ev.speeds) - self.bump_pain(ev)


#: Ambient sums are divided by this before they become darkness inputs (higher = darker).
AMB_SHIFT = 2
#: FIND DARK's light inputs: (3 * AMB_DARK - the sum of three ambient readings) >> LIGHT_SHIFT,
#: at least 0: about 76 in the room light (readings about 95), 0 in the full dark (500).  On
#: the motor registers they make the identity program a Braitenberg "coward": ahead at about
#: 9 units in the light, slower on the darker side (it turns toward the dark), standing where
#: it is dark.  The earlier darkness inputs (higher = darker) made the identity program drive
#: faster the darker it got: FIND DARK's evolved programs crossed the dark places at about 34
#: of 40 units (|l| + |r|) and none stopped there (dark task, seeds 1000-1003; docs/results.md).
LIGHT_SHIFT = 4


#: FindDarkConfig.free_by_light: the free space times the summed light inputs (about 152 in the
#: room light, 0 in the dark) >> FREE_BY_LIGHT, about 1.2 times the free space in the room light.
FREE_BY_LIGHT = 7


def light_inputs(frame: np.ndarray) -> tuple[int, int]:
    """The light on the left (ambient sensors 0-2) and on the right (3-5), see LIGHT_SHIFT."""
    a = frame[AMB].tolist()
    full = 3 * AMB_DARK
    left, right = full - (a[0] + a[1] + a[2]), full - (a[3] + a[4] + a[5])
    return (left if left > 0 else 0) >> LIGHT_SHIFT, (right if right > 0 else 0) >> LIGHT_SHIFT


@dataclass(frozen=True)
class FindDarkConfig:
    """FIND DARK's reward-shaping numbers."""

    bump_pain: float = 50.0
    """Pain per collision (a quarter of the others': its pleasure is on a smaller scale)."""
    level_gain: float = 1.0
    """Weight of the darkness itself (the mean ambient reading / 50, about 1..10): staying in the dark pays."""
    gradient_gain: float = 4.0
    """Weight of the darkness's increase during the evaluation: heading toward the dark pays."""
    explore_gain: float = 0.1
    """Pay per unit of speed_straight where it is light (scaled by how light): the room is evenly lit
    away from the dark places, so there is no gradient to follow until the robot wanders near one."""
    still_gain: float = 20.0
    """Pay for standing still where it is dark (scaled by how dark, and by how slow the measured
    wheels are: 1 - (|l| + |r|) / 40): standing in the dark is the task, and the darkness level
    alone pays a robot driving through a dark place as much as one that stays.  Dark task, seeds
    1000-1023, at the end: FIND DARK's programs stand on a dark frame in 54 % of the cases against
    40 % without it; seconds in the dark in the last window 30.6 against 27.7 (docs/results.md).
    20 with ``pain_in_dark`` 0 (5 before): see there."""
    contact_pain: float = 10.0
    """Pain of an evaluation that ends pressed against a wall."""
    wall_pain: float = 1.0
    """Weight of the pain of nearness (wall_pain, with AVOID OBSTACLE's default numbers below): without
    it, FIND DARK alone ended pressed against walls (docs/results.md)."""
    prox_pain: float = 1.0 / 400.0
    """Pain per unit of the summed proximity after (as AvoidObstacleConfig.prox_pain)."""
    approach_pain: float = 1.0 / 25.0
    """Pain per unit of the summed proximity's increase (as AvoidObstacleConfig.approach_pain)."""
    still_from: float = 0.0
    """The darkness (1 - how light, 0..1) from which standing pays (``still_gain`` times the darkness
    above it, rescaled to 0..1); 0: all of it, so that the room light (darkness about 0.1) pays a
    tenth of it.  Measured, seeds 1000-1011, gen:102, cluttered, gen:corridors:103, default, 0 ->
    0.3: 43.3 -> 39.6 s (default 97.7 -> 47.3; docs/results.md, "Hiding in the dark, session 5")."""
    pain_in_dark: float = 0.0
    """Share of the bump, contact and nearness pains charged where it is dark: the pains are
    scaled by 1 - (1 - pain_in_dark) x how dark (0: by how light, so that in the dark the fitness
    is the light sensors and the wheels alone; 1: everywhere in full, as before).  In the dark the
    pains were the noise that buried the stand pay (a match there picked the stiller contestant
    58 % of the time; the nearness pain alone varies by 6-42 an evaluation, the stand pay 5).
    Measured with ``still_gain`` 20, seconds in the dark at cycle 1000, paper's protocol, seeds
    1000-1011 on default, grey, dark_rooms and 1012-1023 on default, cluttered, gen:100, gen:101
    (84 runs; docs/results.md, "Hiding in the dark, session 5"): mean 49.3 -> 72.9 s."""

    contact_in_dark: bool = False
    """Whether the contact pain is charged in full in the dark too (``pain_in_dark`` then scales the
    bump and nearness pains alone): with all three off there, nothing tells standing free in the
    dark from standing pressed against a wall there.  Measured, seeds 1000-1011 on default,
    gen:open:111, gen:rooms:110, grey, False -> True: 87.1 -> 80.2 s at cycle 1000, runs with more
    than 20 % of the last window in contact 8 -> 6 of 48: within the noise, not taken
    (docs/results.md, "Hiding in the dark, session 5")."""

    free_by_light: bool = False
    """Whether the three free-space inputs are scaled by the light (r0 + r1, see light_inputs, over
    FREE_BY_LIGHT: 0 in the dark, about 1.2 in the room light): in the dark every input then reads
    about 0, so that a program whose outputs are made of its inputs alone stands there, whatever
    the walls; in the light the free space steers as before (random programs standing on a dark
    frame and moving in the light: 22 % against 15 %).  Measured, seeds 1012-1023 on nine arenas
    (docs/results.md, "Hiding in the dark, session 6"): 63.3 against 66.8 s at cycle 1000, the
    default arena 24.0 against 74.6: not taken."""

    follow_in_light: bool = True
    """Whether the light inputs carry SEEK OBSTACLE's wall-follow error, scaled by the light: r0 =
    left + e', r1 = right - e' (e' = follow_error (SeekObstacleConfig's "follow" numbers) times the
    summed light inputs >> FREE_BY_LIGHT, about 1.2 e in the room light, 0 in the dark), so that
    the identity program drives straight on in the open, follows the first wall it meets round
    the combs of a serpentine, and still stands in the dark.  Where the light is flat (all the
    floor but the 80-120 mm ramp at a dark area's edge: ``diag_dark.py --mode cover``) the light
    inputs say nothing, and a robot that wanders off walls goes over 3-9 new floor cells a
    minute (corridors family, seeds 1000-1005) against the 30 or so a follower would.  The
    identity program so made (learning off, SELECT ACTION fixed on FIND DARK) found the dark on
    four corridors-family arenas in 7 of 8 runs (23-260 s), the plain coward in none (pressed
    against the first wall).  Taken with ``follow_gain`` 1: see there."""

    follow_even: bool = False
    """With ``follow_in_light``: the follow error is added to the mean of the two sides' light
    (r0 = m + e', r1 = m - e') rather than to each side's own, so that the identity program's
    turn is the follower's alone (r2, the left minus the right, still carries the light's)."""

    follow_gain: float = 3.0
    """Weight of SEEK OBSTACLE's "follow" pay where it is light (scaled by how light): the forward
    motion along a wall, times how near the follower's line (SeekObstacleConfig's numbers, capped
    at the follower's own speed), or its ``follow_outside`` share of the straight motion where no
    wall is seen.  0: none.  Where the light is flat only covering the floor finds the dark, and
    following walls covers a serpentine's combs; the explore pay (speed_straight) pays a robot
    shuttling up and down one corridor as much.  Without it the follower of ``follow_in_light``
    is not kept by the tournaments (55.1 -> 59.5 s, within the noise).  Measured with
    ``follow_in_light``, seconds in the dark at cycle 1000 (paper's protocol, seeds 1000-1011),
    mean of eight arenas: 55.1 -> 87.4 s (default, gen:102, gen:110, gen:119, gen:103, gen:113,
    gen:115, gen:128; runs >= 60 s 44 -> 67 of 96) and, on eight arenas not looked at before,
    79.6 -> 96.6 s (dark_rooms, grey, cluttered, gen:118, gen:121, gen:111, gen:120, gen:137;
    59 -> 71 of 96; cluttered 12.7 -> 71.9) (docs/results.md, "Hiding in the dark, session 7").
    3 (1 before): with 1 the follow pay (up to 12 an evaluation) is about what a straight driver
    earns from the level and explore pays, and the tournaments in the light did not keep the
    followers: FIND DARK was near a wall and driving along it in 3-45 % of its evaluations in the
    light (``diag_dark.py --mode cover``), the identity program alone in 60-75 %.  Measured,
    seconds in the dark at cycle 1000 (paper's protocol, seeds 1000-1011), 1 -> 3: nine
    corridors-family arenas whose start is 1.2-3.2 m of floor from the dark (gen:corridors:105,
    109, 112, 113, 121, 133, 136, 137, 139) 50.2 -> 68.7 s; default, dark_rooms, cluttered, grey,
    gen:113, gen:128 94.7 -> 97.5 (docs/results.md, "Hiding in the dark, session 8")."""

    def __post_init__(self):
        if not 0.0 <= self.still_from < 1.0:
            raise ValueError(f"find_dark.still_from must be in [0, 1), got {self.still_from!r}")


#: SEEK OBSTACLE's "follow" numbers (its defaults), for FindDarkConfig.follow_in_light.
FIND_DARK_FOLLOW = SeekObstacleConfig()


def lightness(frame: np.ndarray) -> float:
    """How light it is at ``frame``: 0 (the mean ambient reading at AMB_DARK or darker) .. 1 (at
    AMB_BRIGHT or brighter).  FIND DARK's pays and pains in the light are scaled by it."""
    amb = _total(frame[AMB]) / 8.0
    return min(1.0, max(0.0, (AMB_DARK - amb) / (AMB_DARK - AMB_BRIGHT)))


def follow_pay(ev) -> float:
    """SEEK OBSTACLE's "follow" pay (its default numbers), without its pains."""
    f = FIND_DARK_FOLLOW
    moved = min(forward_motion(ev.speeds), 2.0 * (f.follow_base >> OUTPUT_SHIFT))
    near = follow_closeness(ev.after, f.follow_target, f.follow_front, f.follow_tolerance, f.follow_floor)
    if near is None:
        return f.follow_outside * forward_straight(ev.speeds)
    return moved * near


@register_primitive
class FindDark(Primitive):
    """FIND DARK: "the robot searches for a dark gradient to head towards".

    Inputs (6): r0 the light on the left (ambient sensors 0-2), r1 on the
    right (3-5), both as light_inputs (about 76 in the room light, 0 in the
    dark; uncrossed, so that the identity program turns toward the darker
    side and stands in the dark; with ``follow_in_light``, the default, plus
    and minus SEEK OBSTACLE's wall-follow error scaled by the light, so that
    it follows walls where the light is flat), r2 the left minus the right
    (the light alone), r3 the free
    space on the right and r4 on the left (crossed as AVOID's, so that
    ``r0 = r0 + r3`` slows the left motor when the right side is crowded and
    turns away from the wall), r5 the free space in front.  Without the free
    space on the sides a program cannot see the walls it meets while it searches.
    Fitness: level_gain times the mean ambient reading after the evaluation
    / 50 (about 1..10: darker is better), plus gradient_gain times its
    increase during the evaluation (heading toward the dark pays), plus
    still_gain times how dark and how still (standing in the dark pays),
    plus explore_gain * speed_straight of the measured speeds scaled by how
    light it is (0 in the dark, 1 at 50: exploring pays where there is no
    gradient yet), plus follow_gain times SEEK OBSTACLE's follow pay scaled
    the same way (driving along walls covers the floor where the light has
    no gradient), minus contact_pain if it ends pressed against a wall,
    minus wall_pain times the pain of nearness, minus bump_pain per
    collision; these three pains scaled by how light it is (pain_in_dark 0:
    in the dark the pay is the light sensors' and the wheels' alone, the
    pains belong to finding the dark, not to staying there).  The numbers:
    FindDarkConfig.
    SELECT ACTION sees it times fitness_scale (4).
    """

    name = "find_dark"
    input_names = ("light_left", "light_right", "light_left_minus_right", "free_right", "free_left", "free_front")
    Config = FindDarkConfig
    #: Its fitness (about 1..10 from the darkness) is fed to SELECT ACTION times
    #: 4, on the scale of AVOID's (0..40 of pleasure), so that the plain choice
    #: "the primitive with the best last fitness" takes FIND DARK in the dark.
    #: Measured, dark task, seeds 400-415 and 500-515 (mean seconds in the dark
    #: in the last 3 windows): 1: 33.0, 30.7; 4: 44.7, 39.9; 8 (500-515): 21.4.
    fitness_scale = 4.0

    def inputs(self, frame):
        left, right = light_inputs(frame)
        fl, fr, ff, _ = free_space(frame)
        diff = left - right
        if self.config.follow_in_light:
            f = FIND_DARK_FOLLOW
            e = (follow_error(frame, f.follow_target, f.follow_front, f.follow_shift, f.follow_floor)
                 * (left + right)) >> FREE_BY_LIGHT
            if self.config.follow_even:
                left = right = (left + right) >> 1
            left, right = left + e, right - e
        if self.config.free_by_light:
            g = left + right
            fl, fr, ff = (fl * g) >> FREE_BY_LIGHT, (fr * g) >> FREE_BY_LIGHT, (ff * g) >> FREE_BY_LIGHT
        return _i32(left, right, diff, fr, fl, ff)

    def fitness(self, ev):
        c = self.config
        amb = (_total(ev.after[AMB]) / 8.0)
        now = amb / AMB_BRIGHT
        was = (_total(ev.before[AMB]) / 8.0) / AMB_BRIGHT
        light = lightness(ev.after)
        contact = c.contact_pain * bool(ev.info.get("in_contact", False))
        pains = self.bump_pain(ev) + c.wall_pain * wall_pain(ev, c.prox_pain, c.approach_pain)
        full = contact if c.contact_in_dark else 0.0  # charged wherever it is
        pains += contact - full                         # charged by how light it is
        follow = c.follow_gain * light * follow_pay(ev) if c.follow_gain else 0.0
        return (-full + follow + c.level_gain * now + c.gradient_gain * (now - was)
                + c.still_gain * max(0.0, (1.0 - light - c.still_from) / (1.0 - c.still_from))
                * stillness(ev.speeds)
                + light * c.explore_gain * speed_straight(ev.speeds)
                - (1.0 - (1.0 - c.pain_in_dark) * (1.0 - light)) * pains)


#: A FIND DARK program written by hand, in the text form of cgps.Program.from_text: the light
#: inputs times the crossed free space on each side, so that each motor runs at full speed in the
#: room light and slows as its side gets crowded (it turns away from walls) or dark (it turns
#: toward the dark and stands where it is dark), plus a turn on the spot when the front is
#: blocked.  It shows what these inputs and outputs allow (an upper bound for what evolution can
#: find): with SELECT ACTION always choosing it and learning off, it holds 120 s in the dark in
#: the last of two windows on the default arena, seeds 1000-1003 (docs/results.md,
#: "Hiding in the dark, session 4"; ``scripts/diag_dark.py --hand``).  It is written for the plain
#: light inputs (FindDarkConfig.follow_in_light False).
HAND_FIND_DARK = """
r3 = r3 + 64   # free space on the right, 0 (touching) .. 127 (clear)
r4 = r4 + 64   # on the left
r0 = r0 * r3   # left motor: the light on the left times the free space on the right
r1 = r1 * r4   # right motor: the light on the right times the free space on the left
r0 = r0 >> 5
r1 = r1 >> 5
r6 = r5 - 63   # free space in front - 63: 0 when clear, down to -127 when blocked
r0 = r0 - r6   # a blocked front speeds the left motor: it turns right on the spot
"""

#: Default primitives, in the order of the paper's list.
DEFAULT_PRIMITIVES = ("go_ahead", "avoid_obstacle", "seek_obstacle", "find_dark")

#: SELECT ACTION feeds each primitive's last fitness as round(fitness *
#: fitness_scale), clipped to +-FITNESS_INPUT_MAX (the range of the constants).
FITNESS_INPUT_MAX = 8191


#: SELECT ACTION's sensor inputs are small numbers (summed front proximity
#: 0..6138 >> 6, summed ambient 0..4000 >> 5), like its fitness inputs
#: (round(fitness), about -100..40): a constant (0..8191) written to an output
#: register then decides the choice, so that an individual's choice is a
#: trait of its program more than of the moment's readings.
SELECT_PROX_SHIFT = 6
SELECT_AMB_SHIFT = 5


class SelectAction(Behaviour):
    """SELECT ACTION: its programs choose the primitive in control.

    Inputs (k + 2, k the number of primitives, at most 6): the primitives'
    last fitness values (each round(fitness * its fitness_scale), clipped to
    +-8191), the summed front proximity >> 6 (sensors 0-5, 0..95) and the
    summed ambient light >> 5 (0..125, higher = darker).
    Output: k registers r0..r(k-1); the primitive with the largest signed
    value is chosen (ties: the first).  The identity program therefore picks
    the primitive with the best last fitness, and "r1 = r4" style programs
    switch on what the sensors see.
    Fitness: given by the task (cgps.robot.tasks), accumulated over the
    slow_factor evaluations this individual is in control.
    """

    name = "select_action"

    def __init__(self, primitives: tuple[Primitive, ...]):
        super().__init__()
        if not 1 <= len(primitives) <= 6:
            raise ValueError(f"SELECT ACTION chooses among 1 to 6 primitives, got {len(primitives)}")
        self.primitives = tuple(primitives)
        self.input_names = tuple(f"fitness_{p.name}" for p in primitives) + ("proximity", "ambient")
        self.n_outputs = len(primitives)  # type: ignore[misc]

    def inputs(self, frame, last_fitness=None):
        k = len(self.primitives)
        x = [0] * (k + 2)
        if last_fitness is not None:
            for i, (p, f) in enumerate(zip(self.primitives, last_fitness)):
                if f is not None:
                    v = round(f * p.fitness_scale)
                    x[i] = max(-FITNESS_INPUT_MAX, min(FITNESS_INPUT_MAX, v))
        fl = frame.tolist()
        x[k] = sum(fl[FRONT_PROX]) >> SELECT_PROX_SHIFT
        x[k + 1] = sum(fl[AMB]) >> SELECT_AMB_SHIFT
        return np.array(x, dtype=np.int32)

    def choose(self, outputs: np.ndarray) -> int:
        return int(np.argmax(np.asarray(outputs[:len(self.primitives)])))
