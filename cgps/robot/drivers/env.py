"""The gymnasium environment of a Khepera on a serial line: the simulated one's frame and action.

``KheperaRobotEnv`` speaks the K-Team protocol (cgps.robot.drivers.khepera)
and looks to the on-line controller exactly like cgps_sim.KheperaEnv: the
observation is the 20-int sensor frame (ambient O[0..7], proximity N[0..7],
speeds E, position counters H), the action the two motor speeds (units of
8 mm/s, clipped to +-max_speed and rounded half to even, as the simulator
does), sent with D.  One step holds the speeds for ``ticks_per_step`` 10 ms
ticks of the robot's own clock, then reads the frame.

The robot's clock: a real robot runs in real time, so the host waits on its
own monotonic clock from the moment the D command was answered
(``clock="host"``).  The simulator's server (cgps_sim.kserver) announces
itself in its B reply; with its virtual clock the host waits through its
turret (``T,31,W,n``), which makes a run deterministic (``clock="robot"``),
and its turret also reports what an observer of the arena sees (bumps,
contact, pose, darkness, wall distance) as the simulator's ``info``.

On a real robot nobody reports bumps: ``info`` then holds an estimate from
the robot's own readings (a wheel commanded to move that does not turn, with
something in front of the IR sensors, is a contact; its start is a bump).

A robot that restarts mid-run (its banner on the line) gets its counters and
speeds back (G, D) and the run goes on (``info["robot_resets"]`` counts it);
one that stops answering raises RobotNotAnswering, which ``cgps run`` turns
into a saved checkpoint and exit status 2.
"""

from __future__ import annotations

import time
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from cgps_sim import frame as _frame, khepera as _khepera

from .khepera import (COUNTER_MAX, COUNTER_MIN, DEFAULT_RETRIES, DEFAULT_TIMEOUT_S, IR_MAX, Khepera,
                      ProtocolError, SPEED_LIMIT, open_line)

#: The Khepera's speed regulation period, one tick of its clock (User Manual 5.02,
#: motors), and the default command limit: the same robot's numbers as the simulator's.
TICK_S = _khepera.SPEED_REGULATION_S
MAX_SPEED = _khepera.MAX_SPEED_UNITS
#: One evaluation: 30 ticks (docs/design.md, "Time model").
from ..controller import TICKS_PER_EVAL as TICKS_PER_STEP  # noqa: E402
#: The simulator server's turret id (cgps_sim.kserver.SIM_TURRET; read from the robot's
#: side of the protocol, the two packages share no code).
SIM_TURRET = 31
#: Contact estimate on a real robot: a wheel commanded at least this fast (units)...
STALL_MIN_COMMAND = 3
#: ... that turns at less than this share of its command ...
STALL_SHARE = 0.25
#: ... with a proximity reading at least this high (0..1023) is pressed against something.
CONTACT_PROXIMITY = 600
FRAME_SIZE = _frame.FRAME_SIZE


def _value(text: str):
    """A value of the simulator turret's info: a bool, a tuple of floats (``;``), an int, a float
    (exact: written with repr) or else the text."""
    if text in ("True", "False"):
        return text == "True"
    if ";" in text:
        return tuple(float(x) for x in text.split(";"))
    try:
        return int(text)
    except ValueError:
        pass
    try:
        return float(text)
    except ValueError:
        return text


def _wrap32(v: int) -> int:
    return ((int(v) + 2 ** 31) % 2 ** 32) - 2 ** 31


class KheperaRobotEnv(gym.Env):
    """A Khepera (real, or cgps_sim's server) on ``url`` as a gymnasium environment.

    ``url``: ``serial:///dev/ttyUSB0?baud=38400`` or ``tcp://HOST:PORT``
    (or pass ``robot``, a connected cgps.robot.drivers.Khepera).
    ``clock``: "auto" (the simulator's virtual clock when its server says it
    has one, else the host's), "host" or "robot".
    """

    metadata = {"render_modes": []}

    def __init__(self, url: str | None = None, *, robot: Khepera | None = None,
                 ticks_per_step: int = TICKS_PER_STEP, max_speed: int = MAX_SPEED, clock: str = "auto",
                 timeout: float = DEFAULT_TIMEOUT_S, retries: int = DEFAULT_RETRIES):
        super().__init__()
        if (url is None) == (robot is None):
            raise ValueError("give the robot's url or a connected robot, not both")
        if not isinstance(ticks_per_step, (int, np.integer)) or ticks_per_step < 1:
            raise ValueError(f"ticks_per_step must be an integer >= 1, got {ticks_per_step!r}")
        if not 1 <= int(max_speed) <= SPEED_LIMIT:
            raise ValueError(f"max_speed must be in 1..{SPEED_LIMIT}, got {max_speed!r}")
        if clock not in ("auto", "host", "robot"):
            raise ValueError(f"clock must be 'auto', 'host' or 'robot', got {clock!r}")
        self.url = url
        self.robot = robot if robot is not None else Khepera(open_line(url), timeout=timeout, retries=retries)
        self.robot.on_reset = self._restore
        self.ticks_per_step = int(ticks_per_step)
        self.max_speed = int(max_speed)
        self.action_space = spaces.Box(-float(max_speed), float(max_speed), shape=(2,), dtype=np.float32)
        low = np.array([0] * 16 + [-SPEED_LIMIT] * 2 + [COUNTER_MIN] * 2, dtype=np.int32)
        high = np.array([IR_MAX] * 16 + [SPEED_LIMIT] * 2 + [COUNTER_MAX] * 2, dtype=np.int32)
        self.observation_space = spaces.Box(low, high, shape=(FRAME_SIZE,), dtype=np.int32)
        self.bios, self.protocol = self.robot.version()
        self.simulated = "cgps_sim" in self.bios
        robot_clock = None
        if self.simulated:
            robot_clock = self.robot.turret(SIM_TURRET, "K")[1]
        if clock == "robot" and robot_clock != "virtual":
            raise ValueError(f"{url}: this robot has no clock the host can wait on; use clock='host'")
        self.clock = "robot" if (clock == "robot" or (clock == "auto" and robot_clock == "virtual")) else "host"
        self.speeds = (0, 0)           # the speeds commanded
        self.counters = (0, 0)         # the last counters read
        self.resets = 0
        self.steps = 0
        self.ticks = 0
        self._contact = False
        self.collisions = 0
        self._seen = (0, 0)

    # ---- gym API -------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Stop, clear the counters, read the frame.  The simulator's robot is also put
        back at its start (seeded); a real one stays where it is."""
        super().reset(seed=seed)
        if self.simulated:
            self.robot.turret(SIM_TURRET, "R", -1 if seed is None else int(seed))
        self.speeds = (0, 0)
        self.robot.set_speed(0, 0)
        self.robot.set_position(0, 0)
        self.counters = (0, 0)
        self.steps = self.ticks = 0
        self._contact = False
        self.collisions = 0
        self._seen = (0, 0)  # the simulator's running totals last read: collisions, dark ticks
        obs = self._frame()
        info = self._sim_info() if self.simulated else self._estimate(obs)
        return obs, info

    def step(self, action):
        try:
            a0, a1 = (float(a) for a in action)
        except (TypeError, ValueError):
            raise ValueError(f"action must be two motor speeds, got {action!r}") from None
        if not (np.isfinite(a0) and np.isfinite(a1)):
            raise ValueError(f"action must be finite, got {[a0, a1]}")
        ms = self.max_speed
        # clipped, then rounded half to even, as the simulator does
        left, right = round(min(ms, max(-ms, a0))), round(min(ms, max(-ms, a1)))
        self.speeds = (left, right)
        self.robot.set_speed(left, right)
        t0 = time.monotonic()
        n = self.ticks_per_step
        if self.clock == "robot":  # until an absolute tick: a retried wait does not wait twice
            self.robot.turret(SIM_TURRET, "W", self.ticks + n)
        else:
            wait = n * TICK_S - (time.monotonic() - t0)
            if wait > 0:
                time.sleep(wait)
        self.steps += 1
        self.ticks += n
        obs = self._frame()
        info = self._sim_info() if self.simulated else self._estimate(obs)
        info["robot_resets"] = self.resets
        return obs, 0.0, False, False, info

    def close(self):
        if self.robot is not None:
            self.robot.retries = 0  # one try: a robot that stopped answering is not waited for again
            try:
                self.robot.set_speed(0, 0)
            except Exception:  # closing a robot that does not answer: nothing more to do
                pass
            self.robot.close()
            self.robot = None

    # ---- state, for checkpoints --------------------------------------------------
    def get_state(self) -> dict:
        """What a checkpoint keeps of the robot: its counters (the robot is where it is)."""
        return {"kind": "khepera-robot", "version": 1, "url": self.url, "counters": list(self.counters),
                "steps": self.steps, "ticks": self.ticks, "collisions": self.collisions}

    def set_state(self, state: dict):
        """Go on from a checkpoint: the counters are set back (a simulator's state is not a robot's:
        a run learned in the simulator goes on from wherever the robot stands)."""
        if state.get("kind") == "khepera-robot":
            left, right = (int(v) for v in state["counters"])
            self.robot.set_position(left, right)
            self.counters = (left, right)
            self.steps, self.ticks = int(state["steps"]), int(state["ticks"])
            self.collisions = int(state.get("collisions", 0))

    # ---- internals -------------------------------------------------------------
    def _frame(self) -> np.ndarray:
        amb = self.robot.ambient()
        prox = self.robot.proximity()
        speeds = self.robot.read_speed()
        counters = self.robot.read_position()
        self.counters = counters
        return np.array(amb + prox + list(speeds) + [_wrap32(c) for c in counters], dtype=np.int32)

    def _restore(self) -> None:
        """The robot restarted: give it back its counters and its speeds."""
        self.resets += 1
        self.robot.set_position(*self.counters)
        self.robot.set_speed(*self.speeds)

    def _sim_info(self) -> dict[str, Any]:
        """The simulator's info (its turret's key=value fields), bumps and dark time per step."""
        f = self.robot.turret(SIM_TURRET, "I")
        if not f or f[0] != "i":
            raise ProtocolError(f"T,{SIM_TURRET},I: expected 'i' and key=value fields, got {f!r}")
        info: dict[str, Any] = {}
        try:
            for field_ in f[1:]:
                k, sep, v = field_.partition("=")
                if not sep or not k:
                    raise ValueError(field_)
                info[k] = _value(v)
            dark_ticks = int(info.pop("dark_ticks"))
            collisions = int(info["collisions"])
        except (ValueError, KeyError, TypeError):
            raise ProtocolError(f"T,{SIM_TURRET},I: malformed fields {f!r}") from None
        info["bumps"] = collisions - self._seen[0]
        info["dark_time"] = (dark_ticks - self._seen[1]) * TICK_S
        self._seen = (collisions, dark_ticks)
        return info

    def _estimate(self, obs: np.ndarray) -> dict[str, Any]:
        """Bumps and contact from the robot's own readings (no observer on a real robot)."""
        stalled = any(abs(c) >= STALL_MIN_COMMAND and abs(int(m)) < STALL_SHARE * abs(c)
                      for c, m in zip(self.speeds, obs[16:18]))
        contact = bool(stalled and int(obs[8:16].max()) >= CONTACT_PROXIMITY)
        bumps = int(contact and not self._contact)
        self._contact = contact
        self.collisions += bumps
        return {"bumps": bumps, "collisions": self.collisions, "in_contact": contact,
                "time": self.ticks * TICK_S, "ticks": self.ticks, "estimated": True}


def make_robot_env(url: str, ticks_per_step: int = TICKS_PER_STEP, **kw) -> KheperaRobotEnv:
    """The robot on ``url`` as the on-line controller expects it: one evaluation per step.

    Raises ValueError for a bad URL or a line that cannot be opened, RobotError
    for a robot that does not answer as a Khepera."""
    try:
        return KheperaRobotEnv(url, ticks_per_step=ticks_per_step, **kw)
    except OSError as e:  # pyserial's SerialException is one
        raise ValueError(f"cannot open {url}: {e}") from None
