"""The on-line controller: the robot's GP system running while the robot moves.

It talks to the robot only through the gymnasium environment (sim contract).
Each *evaluation* puts one individual in control for one step of the env
(``eval_period``, 0.3 s = 30 ticks by default): the program is fed the
current sensor frame, its two outputs drive the motors, and its fitness is
computed from what happened (stochastic sampling: every individual meets its
own situation).

Time scales (docs/design.md, "Time model"):

- A primitive's tournament (cgps.gp.population) collects the fitness of its
  four individuals over the evaluations in which that primitive is in
  control, then replaces the two losers.  Tournaments of different
  primitives interleave; each population keeps its pending tournament.
- SELECT ACTION works ``slow_factor`` (10) times slower: each of its
  individuals is in control for ``slow_factor`` evaluations (3 s).  At each
  of them it is run on the current frame and the primitives' last fitness
  values and picks the primitive that acts (so it can switch, as wall
  following needs); its fitness is the task's reward summed over those
  evaluations.  Its tournament thus takes 4 x 10 evaluations.
- A *tournament cycle* of the whole system is four evaluations, one
  tournament's worth of primitive evaluations (1.2 s of robot time), whichever
  primitives they went to: 100 cycles are 400 evaluations, the 120 s window of
  the paper's Table 3, and 1000 cycles are 100 SELECT ACTION tournaments.

The controller never stops by itself: ``cycles()`` is an endless generator.
It is deterministic for a seed, and ``state_dict``/``from_state_dict`` with
the env's own state resume a run exactly.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any, Callable, Iterator, Sequence

import numpy as np
from cgps_sim import khepera as _khepera

from .. import common
from .behaviours import (AvoidObstacleConfig, Evaluation, FindDarkConfig, GoAheadConfig, Primitive,
                         SeekObstacleConfig, SelectAction, get_primitive)
from ..common import to_jsonable
from ..gp.population import GPConfig, Population
from .measures import FLOOR_CELL_MM, MeasureCounter
from .odometry import Odometry
from .tasks import AvoidTaskConfig, DarkTaskConfig, Task, WallTaskConfig, get_task

#: "the GP system randomly takes four individuals of the same population"
#: (paper, Compiling Genetic Programming): evaluations per tournament cycle.
TOURNAMENT_SIZE = 4
#: "the action selection mechanism operates on a ten times slower time scale".
SLOW_FACTOR = 10
#: The paper's measurements are per window of 100 tournament cycles (Tables 2, 3).
WINDOW_CYCLES = 100
#: Khepera speed regulation every 10 ms: one tick (the simulator's definition).
TICK_S = _khepera.SPEED_REGULATION_S
#: One evaluation: 0.3 s = 30 ticks (docs/design.md, "Time model").
TICKS_PER_EVAL = 30
#: Individuals per population.  Table 1 gives 36 as the maximum ("The
#: controlling algorithm has a small population size, typically less than 40
#: individuals").  Chosen by what one tournament can tell apart: a single
#: 0.3 s evaluation says little about an individual (measured with learning
#: off, seeds 1000-1002, default arena: the share of fitness variance between
#: individuals is 0.08 for AVOID OBSTACLE, 0.12 for GO AHEAD, 0.04 for FIND
#: DARK, and the better individual wins a single match 61 %, 64 % and 50 % of
#: the time), so selection is weak and a large population hardly moves.  With
#: EVALS_PER_CONTESTANT = 5, avoid task, seeds 1000-1007, honest collisions
#: over the last 3 windows (mean, median; runs learned): size 8: 18.6, 1.7, 7/8;
#: 12: 7.4, 2.8, 7/8; 20: 25.5, 14.3, 4/8 (docs/results.md).
POPULATION_SIZE = 12
#: Evaluations in a row per contestant of a primitive's tournament (its fitness
#: is their mean): averaging 5 raises the between-individual share of the
#: variance from about 0.08 to about 0.3.  Measured, avoid task, seeds
#: 1000-1007, population 12: 1: no run learned (defaults before, size 20);
#: 3: 4/8; 5: 7/8; 8: 3/8; 10: 3/8 learned (docs/results.md).
EVALS_PER_CONTESTANT = 5
#: Off by default: an individual that has won before may compete with a
#: running average of its fitness (m * last + (1 - m) * now).  Measured with
#: m = 0.5 on the avoid task: no better than the single evaluation the paper
#: uses ("in the long term the better performing individuals survive").
FITNESS_MEMORY = 0.0
#: Share of a bump's pain that also goes to the individual in control just
#: before it: at full speed the robot covers 48 mm in one evaluation, more
#: than the IR sensors' range (about 40 mm), so a fast individual hands its
#: successor a wall it could not see coming and the successor is hurt in its
#: place (see docs/results.md).  Its tournament is settled one evaluation late
#: for this.  The default of a task that uses it (cgps.robot.tasks, Task.carry_pain:
#: the avoid task); 0: each evaluation alone.
CARRY_PAIN = 1.0
#: ControllerConfig.cell_fresh_evals's default: a floor cell of the robot's own map is fresh
#: (Evaluation.new_cell) when it was not entered in this many evaluations (60 s, half a window).
CELL_FRESH_EVALS = 200
#: Checkpoint format of the controller's state.
STATE_VERSION = 3


@dataclass(frozen=True)
class ControllerConfig:
    """The on-line GP system's settings (the GP engine's own are in ``gp``).

    Fields left None stand for "the task's default"; ``for_task`` fills them
    in before a run starts, so that a run records (and can be given back)
    the whole resolved configuration.
    """

    primitives: tuple[str, ...] | None = None
    """Registry names of the action primitives SELECT ACTION chooses from
    (None: the task's own set, cgps.robot.tasks; DEFAULT_PRIMITIVES: all four)."""
    gp: GPConfig = field(default_factory=lambda: GPConfig(size=POPULATION_SIZE))
    """The primitives' populations: size, variation rates, program lengths (Table 1)."""
    select_gp: GPConfig | None = None
    """SELECT ACTION's own population settings (None: the same as ``gp``, with the task's
    ``select_margin`` as its replace_margin where the task's config has one: the dark task's)."""
    slow_factor: int = SLOW_FACTOR
    """Evaluations that one SELECT ACTION individual stays in control."""
    window_cycles: int = WINDOW_CYCLES
    """Tournament cycles per measurement window."""
    fitness_memory: float = FITNESS_MEMORY
    """Weight of an individual's earlier fitness in the one it competes with:
    f = m * last + (1 - m) * now (0: the evaluation alone)."""
    repick: bool | None = None
    """True: the SELECT ACTION individual in control picks a primitive at every
    evaluation; False: once, when it takes control (the paper: "Every chosen
    individual selects one of the four action primitives"); None: the task's
    choice (cgps.robot.tasks: wall following switches, the others do not)."""
    carry_pain: float | None = None
    """Share of an evaluation's bump pain charged also to the primitive
    individual in control before it (0: none; None: the task's choice,
    cgps.robot.tasks: the avoid task carries CARRY_PAIN, the others none)."""
    select_fitness: bool | None = None
    """Whether SELECT ACTION's programs see the primitives' last fitness values (False: those inputs
    read 0, and it chooses on the proximity and light alone); None: the task's choice
    (cgps.robot.tasks, Task.select_fitness: the wall task does not show them)."""
    evals_per_contestant: int = EVALS_PER_CONTESTANT
    """Evaluations in a row that each contestant of a primitive's tournament is in control; its
    fitness is their mean (1: the paper's single evaluation)."""
    learn: bool = True
    """False: the control of an experiment, tournaments are run and scored but
    never settled, so the random initial programs stay (learning off)."""
    pain_gate: float = 0.0
    """Opt-in (0: learning always on, the paper): tournaments are settled only while the robot
    has felt more than this many bumps (ev.bumps) in the last ``window_cycles`` cycles, and are
    scored only, as with learning off, while it has felt fewer (docs/results.md "Adaptation,
    session 6"; 0.5: learn while any bump was felt)."""
    pain_gate_from: int = 0
    """With ``pain_gate``: the tournament cycle from which the gate holds (0: from the start).  Before
    it the robot learns as without a gate, so a learned robot (``cgps reproduce adapt``: 1000
    cycles) keeps its programs afterwards until a change hurts it; a fresh robot (cycle 0) learns
    ungated.  Measured with ``cgps reproduce adapt`` on seeds 1000-1023: where nothing hurts the
    gated robot is its frozen twin (learning costs nothing), but where a change hurts it learns
    later, and the first-window wins of the plain learner become ties (docs/results.md
    "Adaptation, session 7"): not a default."""
    cell_fresh_evals: int = CELL_FRESH_EVALS
    """Evaluations after which a floor cell of the robot's own dead-reckoned map counts as fresh
    again (Evaluation.new_cell, what GoAheadConfig.cell_pay and AvoidTaskConfig.cell_pay pay)."""
    go_ahead: GoAheadConfig = field(default_factory=GoAheadConfig)
    """GO AHEAD's reward-shaping numbers (cgps.robot.behaviours)."""
    avoid_obstacle: AvoidObstacleConfig = field(default_factory=AvoidObstacleConfig)
    """AVOID OBSTACLE's reward-shaping numbers."""
    seek_obstacle: SeekObstacleConfig = field(default_factory=SeekObstacleConfig)
    """SEEK OBSTACLE's reward-shaping numbers."""
    find_dark: FindDarkConfig = field(default_factory=FindDarkConfig)
    """FIND DARK's reward-shaping numbers."""
    avoid_task: AvoidTaskConfig = field(default_factory=AvoidTaskConfig)
    """SELECT ACTION's reward in the avoid task (cgps.robot.tasks)."""
    dark_task: DarkTaskConfig = field(default_factory=DarkTaskConfig)
    """SELECT ACTION's reward in the dark task."""
    wall_task: WallTaskConfig = field(default_factory=WallTaskConfig)
    """SELECT ACTION's reward in the wall task."""

    def primitive_config(self, name: str):
        """The reward-shaping numbers of primitive ``name`` (None for one registered without a field here)."""
        return getattr(self, name, None) if name in PRIMITIVE_FIELDS else None

    def task_config(self, name: str):
        """The reward-shaping numbers of SELECT ACTION in task ``name``."""
        return getattr(self, f"{name}_task", None)

    def __post_init__(self) -> None:
        if not isinstance(self.slow_factor, int) or self.slow_factor < 1:
            raise ValueError(f"slow_factor must be an int >= 1, got {self.slow_factor!r}")
        if not isinstance(self.evals_per_contestant, int) or self.evals_per_contestant < 1:
            raise ValueError(f"evals_per_contestant must be an int >= 1, got {self.evals_per_contestant!r}")
        if not isinstance(self.pain_gate, (int, float)) or isinstance(self.pain_gate, bool) \
                or not 0 <= self.pain_gate < float("inf"):
            raise ValueError(f"pain_gate must be a finite number >= 0, got {self.pain_gate!r}")
        if not isinstance(self.pain_gate_from, int) or isinstance(self.pain_gate_from, bool) \
                or self.pain_gate_from < 0:
            raise ValueError(f"pain_gate_from must be an int >= 0, got {self.pain_gate_from!r}")
        if not isinstance(self.window_cycles, int) or self.window_cycles < 1:
            raise ValueError(f"window_cycles must be an int >= 1, got {self.window_cycles!r}")
        if not isinstance(self.cell_fresh_evals, int) or isinstance(self.cell_fresh_evals, bool) \
                or self.cell_fresh_evals < 1:
            raise ValueError(f"cell_fresh_evals must be an int >= 1, got {self.cell_fresh_evals!r}")

    @classmethod
    def for_task(cls, task: "str | Task", config: "ControllerConfig | None" = None) -> "ControllerConfig":
        """``config`` (default: the defaults) with every None filled in from ``task``'s defaults."""
        t = get_task(task)
        c = config or cls()
        # a task's SELECT ACTION may settle close matches as draws (its config's select_margin)
        margin = float(getattr(c.task_config(t.name), "select_margin", 0.0) or 0.0)
        select_gp = c.select_gp if c.select_gp is not None else \
            dataclasses.replace(c.gp, replace_margin=margin) if margin else c.gp
        return dataclasses.replace(
            c,
            primitives=tuple(t.primitives) if c.primitives is None else tuple(c.primitives),
            select_gp=select_gp,
            repick=bool(t.repick) if c.repick is None else bool(c.repick),
            carry_pain=float(t.carry_pain) if c.carry_pain is None else float(c.carry_pain),
            select_fitness=bool(t.select_fitness) if c.select_fitness is None else bool(c.select_fitness))

    @property
    def resolved(self) -> bool:
        """Whether no field is left to the task (see ``for_task``)."""
        return None not in (self.primitives, self.select_gp, self.repick, self.carry_pain, self.select_fitness)

    def to_dict(self) -> dict[str, Any]:
        """The whole tree as nested JSON-able dicts (cgps.common.to_dict); ``from_dict`` reverses it."""
        return common.to_dict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> "ControllerConfig":
        """The config ``to_dict`` wrote; missing fields take their defaults, unknown names are refused."""
        return common.from_dict(cls, d)


#: The ControllerConfig fields that hold a built-in primitive's numbers (by its registry name).
PRIMITIVE_FIELDS = ("go_ahead", "avoid_obstacle", "seek_obstacle", "find_dark")


@dataclass
class Step:
    """One evaluation, as the controller reports it to callbacks."""

    evaluation: int          # evaluations so far, this one included
    cycle: int               # the tournament cycle it belongs to (0-based)
    primitive: int           # index into controller.primitives
    action: np.ndarray       # the motor speeds it commanded
    fitness: float           # the primitive individual's fitness
    reward: float            # the task's reward for SELECT ACTION
    measure: float           # contribution to the window measure
    info: dict               # the env's info


@dataclass
class Window:
    """The task's figures over one window of ``window_cycles`` cycles."""

    start_cycle: int
    measure: float                # the task's metric (cgps.robot.tasks, Task.measure_key)
    secondary: float              # the task's secondary figure (Task.secondary_key)
    primitive_share: list[float]  # fraction of evaluations each primitive was in control
    measures: dict[str, float] = field(default_factory=dict)  # every honest measure (cgps.robot.measures)


class _Pending:
    """A tournament under way: the four chosen indices, the fitness so far, the evaluations of
    the contestant in control (``acc``, ``n``: summed over its ``evals_per_contestant`` evaluations)."""

    __slots__ = ("idx", "fits", "acc", "n")

    def __init__(self, idx, fits=None, acc=0.0, n=0):
        self.idx = [int(i) for i in idx]
        self.fits = list(fits or [])
        self.acc = float(acc)
        self.n = int(n)

    def to_dict(self):
        return {"idx": self.idx, "fits": self.fits, "acc": self.acc, "n": self.n}

    @classmethod
    def from_dict(cls, d):
        return cls(d["idx"], d["fits"], d.get("acc", 0.0), d.get("n", 0))

    @property
    def full(self) -> bool:
        return len(self.fits) == TOURNAMENT_SIZE

    @property
    def next_index(self) -> int:
        """The contestant whose evaluation comes next."""
        return self.idx[len(self.fits)]


class RobotLoop:
    """What every learner driving the robot shares (OnlineController, cgps.robot.learners.memory):
    robot time counted in evaluations and tournament cycles, the window figures, the trace,
    the env reset when an episode ends, running, and changing the world under it.

    A subclass sets ``env``, ``task``, ``config`` (with ``window_cycles``) and ``primitives``
    (what ``primitive_share`` counts), defines ``_new_window_acc``, and calls ``_start_loop``
    at the end of its ``__init__``.
    """

    def _start_loop(self, env_seq, reset: bool) -> None:
        """The counters, the windows and (with ``reset``) the env reset from ``env_seq``."""
        self.evaluations = 0
        self.windows: list[Window] = []
        self._win = self._new_window_acc()
        self.counter = MeasureCounter()
        self.trace: list[tuple[float, float, int]] | None = None  # (x, y, primitive) if enabled
        self.cycle_measures: list[float] | None = None  # the measure per cycle, if enabled
        self._cycle_acc = 0.0
        self.obs: np.ndarray | None = None
        if reset:
            self.obs, info = self.env.reset(seed=int(env_seq.generate_state(1)[0]))
            self.obs = np.asarray(self.obs, dtype=np.int32)
            self.counter.rebase(info)

    # ---- counters ------------------------------------------------------
    @property
    def cycle(self) -> int:
        """Completed tournament cycles."""
        return self.evaluations // TOURNAMENT_SIZE

    @property
    def sim_seconds(self) -> float:
        return self.evaluations * self.eval_period

    @property
    def eval_period(self) -> float:
        """Seconds of robot time per evaluation, as the env says (its ticks per step times its tick)."""
        return env_eval_period(self.env)

    @property
    def window_seconds(self) -> float:
        return self.config.window_cycles * TOURNAMENT_SIZE * self.eval_period

    # ---- after one evaluation -------------------------------------------
    def _finish_step(self, obs: np.ndarray, after: np.ndarray, terminated: bool, truncated: bool,
                     info: dict, who: int) -> None:
        """Trace (``who``: what was in control), measure, put the robot back at an episode's end
        and count the evaluation."""
        if self.trace is not None and "pose" in info:
            x, y = info["pose"][0], info["pose"][1]
            self.trace.append((float(x), float(y), who))
        self.counter.update(info, obs, after, self.eval_period, self.task.band_mm)
        self.obs = after
        if terminated or truncated:  # never stop: the robot is put back and goes on learning
            obs, info = self.env.reset()
            self.obs = np.asarray(obs, dtype=np.int32)
            self.counter.rebase(info)
            self.task.reset()
        self.evaluations += 1

    def _count_measure(self, measure: float) -> None:
        """Add this evaluation's measure to its cycle (and the cycle to cycle_measures at its
        end) and close the window at its end; the caller has counted the rest in ``_win``."""
        self._win["measure"] += measure
        self._cycle_acc += measure
        if self.evaluations % TOURNAMENT_SIZE == 0:
            if self.cycle_measures is not None:
                self.cycle_measures.append(self._cycle_acc)
            self._cycle_acc = 0.0
        if self.evaluations % (self.config.window_cycles * TOURNAMENT_SIZE) == 0:
            w = self._win
            n = sum(w["counts"]) or 1
            m = self.counter.take()
            m.update(self._window_extras(w))
            self.windows.append(Window(start_cycle=self.cycle - self.config.window_cycles,
                                       measure=m[self.task.measure_key],
                                       secondary=m[self.task.secondary_key],
                                       primitive_share=[c / n for c in w["counts"]], measures=m))
            self._win = self._new_window_acc()

    def _window_extras(self, w: dict[str, Any]) -> dict[str, float]:
        """Measures of a closing window beyond the counter's (from its accumulator ``w``)."""
        return {}

    # ---- running -------------------------------------------------------
    def cycles(self) -> Iterator[int]:
        """An endless generator: run one tournament cycle (4 evaluations), yield its number."""
        while True:
            for _ in range(TOURNAMENT_SIZE - self.evaluations % TOURNAMENT_SIZE):
                self.step()
            yield self.cycle

    def run(self, cycles: int | None, callback: Callable[[Any], Any] | None = None,
            stop: Callable[[], bool] | None = None):
        """Run ``cycles`` more tournament cycles (None or 0: until ``stop()`` or Ctrl-C).

        ``callback(self)`` is called after every cycle.
        """
        forever = not cycles
        target = self.cycle + (cycles or 0)
        for c in self.cycles():
            if callback is not None:
                callback(self)
            if (not forever and c >= target) or (stop is not None and stop()):
                break
        return self

    # ---- changing the world --------------------------------------------
    def lift_to(self, arena, pose=None) -> None:
        """Pick the robot up and put it into another arena; learning goes on."""
        result = self.env.unwrapped.lift_to(arena, pose)
        self._refresh_obs(result)
        self.task.reset()
        if isinstance(result, tuple) and len(result) > 1 and isinstance(result[1], dict):
            self.counter.rebase(result[1])

    def move_obstacle(self, name_or_index, dx_mm: float, dy_mm: float) -> None:
        self.env.unwrapped.move_obstacle(name_or_index, dx_mm, dy_mm)

    def _refresh_obs(self, result) -> None:
        obs = result[0] if isinstance(result, tuple) else result
        if obs is None and hasattr(self.env.unwrapped, "observe"):
            obs = self.env.unwrapped.observe()
        if obs is not None:
            self.obs = np.asarray(obs, dtype=np.int32)

    def measures(self) -> list[float]:
        return [w.measure for w in self.windows]

    # ---- checkpoints ---------------------------------------------------
    def _loop_state(self) -> dict[str, Any]:
        """The last entries of a learner's state_dict: the windows, the counters, the frame,
        the generator and the env's state."""
        return {
            "windows": [dataclasses.asdict(w) for w in self.windows],
            "window_acc": self._win,
            "cycle_acc": self._cycle_acc,
            "counter": self.counter.state_dict(),
            "obs": self.obs.tolist(),
            "rng": to_jsonable(self.rng.bit_generator.state),
            "env": self.env.unwrapped.get_state(),
        }

    def _load_loop_state(self, d: dict[str, Any]) -> None:
        """Restore what ``_loop_state`` saved (the env's state too)."""
        self.windows = [Window(**w) for w in d["windows"]]
        self._win = d["window_acc"]
        self._cycle_acc = float(d["cycle_acc"])
        self.counter.load_state_dict(d["counter"])
        self.obs = np.asarray(d["obs"], dtype=np.int32)
        self.rng.bit_generator.state = d["rng"]
        self.env.unwrapped.set_state(d["env"])


class OnlineController(RobotLoop):
    """The five populations learning on-line on one robot.

    ``env``: a cgps_sim.KheperaEnv (or anything with its interface) made with
    ticks_per_step = the evaluation period.  ``task``: "avoid", "dark",
    "wall" or a cgps.robot.tasks.Task.  ``seed``: the one seed of the whole run
    (the env's reset seed and the GP's generator both derive from it).
    """

    @classmethod
    def on_arena(cls, arena: str, task: str | Task = "avoid", seed: int = 0, sets: Sequence[str] = (),
                 config: ControllerConfig | None = None) -> "OnlineController":
        """A controller on a new ``make_env(arena)``, ``config`` (default: the defaults) with the
        ``name=value`` assignments ``sets`` applied (``common.override``): the set-up the
        diagnostic scripts share; the env is ``.env``."""
        cfg = common.override(config if config is not None else ControllerConfig(), sets)
        return cls(make_env(arena), task, cfg, seed=seed)

    def __init__(self, env, task: str | Task = "avoid", config: ControllerConfig | None = None,
                 seed: int = 0, *, _reset: bool = True):
        self.env = env
        self.config = ControllerConfig.for_task(task, config)
        self.task = get_task(task, None if isinstance(task, Task) else self.config.task_config(task))
        band = getattr(env.unwrapped, "wall_band_mm", None)  # the env's band, where it says
        if band is not None:
            self.task.band_mm = float(band)
        self.seed = int(seed)
        env_seq, gp_seq = np.random.SeedSequence(self.seed).spawn(2)
        self.rng = np.random.default_rng(gp_seq)
        self.primitives: tuple[Primitive, ...] = tuple(
            get_primitive(p, self.config.primitive_config(p)) for p in self.config.primitives)
        self.selector = SelectAction(self.primitives)
        gp = self.config.gp
        self.populations = [Population(n_inputs=p.n_inputs, n_outputs=p.n_outputs, config=gp,
                                       rng=self.rng) for p in self.primitives]
        self.select_population = Population(n_inputs=self.selector.n_inputs,
                                            n_outputs=self.selector.n_outputs,
                                            config=self.config.select_gp, rng=self.rng)
        k = len(self.primitives)
        self._pending: list[_Pending | None] = [None] * k
        self._sel_pending: _Pending | None = None
        self._sel_left = 0          # evaluations left for the SELECT ACTION individual in control
        self._sel_reward = 0.0
        self._choice = 0            # the primitive in control
        self._unsettled: tuple[int, _Pending] | None = None  # a full tournament awaiting the carry
        self._prev: tuple[int, int] | None = None  # (primitive, slot) of the last evaluation
        self.last_fitness: list[float | None] = [None] * k
        self._bumps: list[int] = []  # with pain_gate: the bumps of the last window's evaluations
        # the robot's own idea of where it is (wheel encoders), and where each primitive's
        # contestant in control began its contest and SELECT ACTION's individual its period:
        # what Evaluation.away_mm and period_away_mm are measured from
        self.odometry = Odometry(span=1, cell_mm=FLOOR_CELL_MM, fresh_steps=self.config.cell_fresh_evals)
        self._contest_from: list[tuple[float, float]] = [(0.0, 0.0)] * k
        self._period_from = (0.0, 0.0)
        self._start_loop(env_seq, _reset)

    def _new_window_acc(self) -> dict[str, Any]:
        k = len(self.primitives)
        return {"measure": 0.0, "secondary": 0.0, "counts": [0] * k, "dark_counts": [0] * k}

    # ---- one evaluation --------------------------------------------------
    def step(self) -> Step:
        """Put the next individual in control for one evaluation period.

        SELECT ACTION's individual in control picks the primitive; that
        primitive's next contestant drives for one evaluation; its fitness goes
        to its tournament (and the carried pain to the one before); the task's
        reward goes to SELECT ACTION; the window's figures are counted.
        """
        obs = self.obs
        p = self._choose_primitive(obs)
        prim, pend = self.primitives[p], self._pending_of(p)
        ind = self.populations[p].individuals[pend.next_index]
        action = prim.action(ind.fn(prim.inputs(obs)))
        odo = self.odometry
        if pend.n == 0:  # a contestant begins its evaluations here
            self._contest_from[p] = (odo.x, odo.y)

        after, _, terminated, truncated, info = self.env.step(action)
        after = np.asarray(after, dtype=np.int32)
        was = (odo.x, odo.y)
        odo.update(obs, after)
        ev = Evaluation(obs, after, action, info, _farther(self._contest_from[p], was, odo),
                        _farther(self._period_from, was, odo), odo.fresh)
        fit = float(prim.fitness(ev))
        if self.config.pain_gate > 0:
            self._bumps = (self._bumps + [ev.bumps])[-self.config.window_cycles * TOURNAMENT_SIZE:]
        self._score_primitive(p, pend, ind, ev, fit)
        reward, measure, _ = self.task.observe(ev)
        self._score_selector(reward)

        self._finish_step(obs, after, terminated, truncated, info, p)
        self._count(p, measure, bool(info.get("in_dark", False)))
        return Step(self.evaluations, (self.evaluations - 1) // TOURNAMENT_SIZE, p, action, fit,
                    reward, measure, info)

    def _choose_primitive(self, obs: np.ndarray) -> int:
        """The primitive in control for this evaluation: SELECT ACTION's individual picks it."""
        fresh = self._sel_left == 0
        if fresh:
            if self._sel_pending is None:
                self._sel_pending = _Pending(self.select_population.select(self.rng))
            self._sel_left = self.config.slow_factor
            self._sel_reward = 0.0
            self._period_from = (self.odometry.x, self.odometry.y)
        if fresh or self.config.repick:
            chooser = self.select_population.individuals[self._sel_pending.next_index]
            seen = self.last_fitness if self.config.select_fitness else None
            self._choice = self.selector.choose(chooser.fn(self.selector.inputs(obs, seen)))
        return self._choice

    def _pending_of(self, p: int) -> _Pending:
        """Primitive ``p``'s tournament under way (a new one drawn when none is)."""
        pend = self._pending[p]
        if pend is None:
            pend = self._pending[p] = _Pending(self.populations[p].select(self.rng))
        return pend

    def _contest_evals(self, p: int) -> int:
        """Evaluations per contestant of primitive ``p``'s tournaments: its own config's
        ``evals_per_contestant`` where it sets one (GoAheadConfig), else the controller's."""
        return getattr(self.primitives[p].config, "evals_per_contestant", 0) or self.config.evals_per_contestant

    def _score_primitive(self, p: int, pend: _Pending, ind, ev: Evaluation, fit: float) -> None:
        """Record primitive ``p``'s contestant's fitness; settle tournaments that are complete.

        With ``carry_pain``, the contestant in control just before shares this
        evaluation's bump pain, so a complete tournament waits one evaluation
        (``_unsettled``) before it is settled.
        """
        carry = self.config.carry_pain
        k = self._contest_evals(p)
        if carry:
            if self._prev is not None:  # the one before handed this one the bump
                q, slot = self._prev
                qp = self._unsettled[1] if self._unsettled is not None and self._unsettled[0] == q \
                    else self._pending[q]
                pain = carry * self.primitives[q].bump_pain(ev)
                if slot < len(qp.fits):
                    qp.fits[slot] -= pain / self._contest_evals(q)
                else:  # still in control of its evaluations
                    qp.acc -= pain
            if self._unsettled is not None:
                self._settle(self.populations[self._unsettled[0]], self._unsettled[1])
                self._unsettled = None
        self.last_fitness[p] = fit
        self._prev = (p, len(pend.fits))
        pend.acc += fit
        pend.n += 1
        if pend.n < k:
            return
        pend.fits.append(self._remembered(ind, pend.acc / k))
        pend.acc, pend.n = 0.0, 0
        if pend.full:
            if carry:
                self._unsettled = (p, pend)
            else:
                self._settle(self.populations[p], pend)
            self._pending[p] = None

    def _score_selector(self, reward: float) -> None:
        """Add the task's reward to SELECT ACTION's individual in control; settle its tournament."""
        self._sel_reward += reward
        self._sel_left -= 1
        if self._sel_left == 0:
            sp = self._sel_pending
            sp.fits.append(self._remembered(self.select_population.individuals[sp.next_index],
                                            self._sel_reward))
            if sp.full:
                self._settle(self.select_population, sp)
                self._sel_pending = None

    def _settle(self, pop: Population, pend: _Pending) -> None:
        """The tournament's winners breed over its losers (with learning off: only scored)."""
        gate = self.config.pain_gate
        if self.config.learn and (gate <= 0 or self.cycle < self.config.pain_gate_from
                                  or sum(self._bumps) > gate):
            pop.replace(pend.idx, pend.fits, self.rng)
        else:
            pop.score(pend.idx, pend.fits)

    def _count(self, p: int, measure: float, in_dark: bool) -> None:
        """Add this evaluation to the window figures; close the window at its end."""
        w = self._win
        w["counts"][p] += 1
        if in_dark:
            w.setdefault("dark_counts", [0] * len(self.primitives))[p] += 1
        self._count_measure(measure)

    def _window_extras(self, w: dict[str, Any]) -> dict[str, float]:
        """The share of each primitive while the robot was in the dark / in the light (-1: never)."""
        dc = w.get("dark_counts", [0] * len(self.primitives))
        nd = sum(dc)
        lc = [c - d for c, d in zip(w["counts"], dc)]
        nl = sum(lc)
        out = {f"share_dark_{q.name}": dc[i] / nd if nd else -1.0 for i, q in enumerate(self.primitives)}
        out.update({f"share_light_{q.name}": lc[i] / nl if nl else -1.0
                    for i, q in enumerate(self.primitives)})
        return out

    def _remembered(self, ind, fit: float) -> float:
        m = self.config.fitness_memory
        if m and ind.fitness is not None and ind.fitness == ind.fitness:
            return m * ind.fitness + (1.0 - m) * fit
        return fit

    # ---- the evolved programs -------------------------------------------
    def best(self) -> dict[str, Any]:
        """The best individual (by last fitness) of each population, by name."""
        out = {p.name: pop.best() for p, pop in zip(self.primitives, self.populations)}
        out[self.selector.name] = self.select_population.best()
        return out

    # ---- checkpoints ---------------------------------------------------
    def state_dict(self) -> dict[str, Any]:
        """Everything needed to go on exactly, JSON-able (the env's state included)."""
        return {
            "version": STATE_VERSION,
            "task": self.task.name,
            "task_state": self.task.state_dict(),
            "seed": self.seed,
            "config": self.config.to_dict(),
            "populations": [pop.state_dict() for pop in self.populations],
            "select_population": self.select_population.state_dict(),
            "pending": [None if p is None else p.to_dict() for p in self._pending],
            "select_pending": None if self._sel_pending is None else self._sel_pending.to_dict(),
            "select_left": self._sel_left,
            "select_reward": self._sel_reward,
            "choice": self._choice,
            "unsettled": None if self._unsettled is None else [self._unsettled[0],
                                                              self._unsettled[1].to_dict()],
            "prev": None if self._prev is None else list(self._prev),
            "last_fitness": list(self.last_fitness),
            **({"bumps": list(self._bumps)} if self.config.pain_gate > 0 else {}),  # with a gate only
            "odometry": {**self.odometry.state_dict(),
                         "contest_from": [list(a) for a in self._contest_from],
                         "period_from": list(self._period_from)},
            "evaluations": self.evaluations,
            **self._loop_state(),
        }

    @classmethod
    def from_state_dict(cls, env, d: dict[str, Any]) -> "OnlineController":
        """Rebuild a controller from ``state_dict()`` on ``env`` (its state is restored too)."""
        if d.get("version") != STATE_VERSION:
            raise ValueError(f"controller state version {d.get('version')!r}, "
                             f"this cgps reads {STATE_VERSION}")
        config = ControllerConfig.from_dict(d["config"])
        self = cls(env, d["task"], config, seed=d["seed"], _reset=False)
        self.task.load_state_dict(d["task_state"])
        self.populations = [Population.from_state_dict(s) for s in d["populations"]]
        self.select_population = Population.from_state_dict(d["select_population"])
        self._pending = [None if p is None else _Pending.from_dict(p) for p in d["pending"]]
        sp = d["select_pending"]
        self._sel_pending = None if sp is None else _Pending.from_dict(sp)
        self._sel_left = int(d["select_left"])
        self._sel_reward = float(d["select_reward"])
        self._choice = int(d["choice"])
        u = d.get("unsettled")
        self._unsettled = None if u is None else (int(u[0]), _Pending.from_dict(u[1]))
        self._prev = None if d.get("prev") is None else (int(d["prev"][0]), int(d["prev"][1]))
        self.last_fitness = list(d["last_fitness"])
        self._bumps = [int(b) for b in d.get("bumps", ())]
        if "odometry" in d:  # states written before it had none: the pose starts at 0
            o = d["odometry"]
            self.odometry.load_state_dict(o)
            self._contest_from = [(float(a), float(b)) for a, b in o["contest_from"]]
            self._period_from = (float(o["period_from"][0]), float(o["period_from"][1]))
        self.evaluations = int(d["evaluations"])
        self._load_loop_state(d)
        return self


def _farther(anchor: tuple[float, float], was: tuple[float, float], odo: Odometry) -> float:
    """How many mm the last update took the odometry's pose (from ``was``) farther from ``anchor``."""
    return float(np.hypot(odo.x - anchor[0], odo.y - anchor[1]) - np.hypot(was[0] - anchor[0], was[1] - anchor[1]))


def env_eval_period(env) -> float:
    """Seconds of robot time per env step: the env's ticks per step times its tick.

    Read from the env (cgps learns the sim's facts from it); an env that does
    not say is taken to tick as the Khepera does (TICK_S).
    """
    u = env.unwrapped
    tick = getattr(u, "tick_s", None)
    if tick is None:
        tick = getattr(getattr(u, "spec_robot", None), "tick_s", TICK_S)
    return float(getattr(u, "ticks_per_step", TICKS_PER_EVAL)) * float(tick)


def make_env(arena: str = "default", seed: int | None = None, render_mode: str | None = None,
             mode: str = "kinematic", **kw):
    """The simulated Khepera as the controller expects it: one evaluation per step."""
    import cgps_sim  # the robot lives behind the gymnasium interface; imported on demand

    return cgps_sim.KheperaEnv(arena=arena, mode=mode, ticks_per_step=TICKS_PER_EVAL,
                          render_mode=render_mode, seed=seed, **kw)
