"""The memory-based learner: a world model evolved on remembered events, and planning with it.

After Nordin, Banzhaf and Brameier, "Evolution of a world model for a
miniature robot using genetic programming" (Robotics and Autonomous Systems
25, 1998), the next step the paper's authors took (paper, FURTHER WORK: "a
world model would be essential ... by adding memory access to our GP
system").  The on-line GP learns only as fast as the world answers, one
0.3 s evaluation per individual; here the robot's experience is stored and
the programs are evolved on it, decoupled from robot time:

- **Control steps.**  Each 0.3 s evaluation period is ``substeps`` (3)
  control steps of 10 ticks: at full speed the robot covers 48 mm in 0.3 s,
  more than the IR range (about 40 mm), so a wall it could not see at one
  plan was hit before the next; in 0.1 s it covers 16 mm and sees the wall
  coming.  Robot time is counted as the on-line learner counts it (the env's
  ticks; one evaluation is 0.3 s, four are a tournament cycle).
- **Memory.**  An event is (the model's inputs at one control step: sensor
  aggregates, the approach of the speeds chosen, the speeds, their pleasure;
  its target: the discounted sum of the utility of that step and the next
  ``horizon - 1`` (6 steps, 0.6 s), so that "towards a visible wall at
  speed" carries the bump that comes two steps later).  With ``predict``
  "pain" (the default) the target leaves out the pleasure of the speeds
  commanded (the planner knows it) and holds what the world adds: bumps,
  contact, proximity, stalled wheels.  The memory is bounded
  (``memory_size``).  When it is full a new event replaces the *most similar*
  event of its kind, so the memory keeps covering the situations and actions
  seen rather than the last few seconds; painful events (a bump, contact, or
  a target below ``pain_below``) are never replaced by painless ones, and
  while they are fewer than ``pain_share`` of the memory they are never
  replaced at all (past that share a new painful event replaces the most
  similar painful one, so no kind of pain is forgotten).
- **World models.**  A population of linear GP programs (cgps.Program,
  compiled at birth like every individual) on (sensor aggregates, approach,
  candidate speeds, pleasure).  A model's prediction is a linear model of
  those inputs with the program's output as one more input, fitted to the
  memory in closed form (``regress`` "inputs", class Regression: the program
  finds a nonlinear term, the regression its weight); its fitness is minus
  the leave-one-out error of that fit over the whole memory (``loo``), one
  call of the compiled code per program, the inputs' part of the fit made
  once per memory.  They are evolved by the paper's steady-state tournaments
  of four (cgps.gp.population).
- **Planning.**  At each control step the model with the lowest error is run
  on the current frame with every candidate speed pair (9 x 9 = 81 by
  default; wall following: a fixed forward drive's arcs, memory_wall, ``drive``; one call) and
  the best is driven; with probability ``explore`` a
  pair drawn from the ``explore_top`` best is driven instead, so that the
  memory keeps seeing new actions without driving into walls at random.
- **Learning time.**  ``tournaments_per_step`` tournaments after every
  evaluation period (reproducible), or as many as fit in ``step_budget_s`` of
  wall time (``cgps run --realtime``: the 0.3 s step on one core).

Why it failed before, measured (docs/results.md, "The memory learner"): one
plan per 0.3 s could not see the wall it would hit; the one-step utility was
hardly predictable from the frame (least squares, 15 nearest neighbours and
the best evolved model all left 60-80 % of its variance); and with the raw
program output as the prediction the planner ranked the 81 pairs by
programs that fitted the memory about as well as least squares but
extrapolated to the pairs never tried in wild ways.  With the same memory and
inputs, a plain least-squares model drove the robots with 0-4 collisions
per window: the representation was enough, the search was the limit.  So the
linear part is now fitted, not searched for; what the evolved term adds is
small (docs/results.md).

The learner replaces the whole hierarchy of the paper (four primitives and
SELECT ACTION) with one model of the task's own utility: the task's reward
already is the pleasure and pain SELECT ACTION is paid for, a planner that
picks among 81 speed pairs at every step subsumes switching between
primitives (wall following's "oscillating task switching between obstacle
avoidance and obstacle seeking" is a choice of speeds per step), and SELECT
ACTION's ten-times-slower time scale exists only because its credit needs
robot time, which remembered events do not.  The same learner learns one
primitive at a time when ``utility`` names it: the events' utility is then
that primitive's fitness (e.g. ``utility="avoid_obstacle"``).  In wall following (``drive``
"turn", its default) it replaces the steering alone, under a fixed forward drive (memory_wall).

Figures: docs/results.md, "The memory learner".
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field
from typing import Any, Callable, NamedTuple

import numpy as np

from ... import common
from ...gp.population import GPConfig, Population
from ...machine.backends import run_many
from ...machine.cases import Cases
from cgps_sim.khepera import ENCODER_MM_PER_PULSE, WHEEL_BASE_MM, arc_chord
from ..behaviours import (AMB, AMB_SHIFT, FREE_HALF, MAX_SPEED, Evaluation, PRIMITIVES, forward_motion,
                          forward_straight, free_space, get_primitive)
from ..controller import WINDOW_CYCLES, RobotLoop
from ..measures import FLOOR_CELL_MM
from ..odometry import CELL_FRESH_STEPS, Odometry  # noqa: F401  (Odometry: re-exported)
from ..odometry import state_fields as odometry_fields
from ..tasks import Task, get_task
from .memory_wall import DRIVE_SPEED, MAX_TURN, TURNS, turn_candidates

#: Checkpoint format of the learner's state.
STATE_VERSION = 2

#: Events remembered (the issue: "bounded (50 to a few hundred events)").
#: Measured, avoid task, seeds 0-3 (collisions per 100 cycles from cycle 200):
#: see docs/results.md and benchmarks/bench_memory.py.
MEMORY_SIZE = 200
#: World models.  A batch-fitting population (cgps.gp.fit.FIT_CONFIG's habits:
#: every child mutated in its effective code, crossover on one pair in five,
#: short programs) rather than the robot's Table 1 values: the memory is a
#: fixed data set between two control steps, which Table 1's settings lose
#: their diversity on (see cgps.gp.fit.FIT_CONFIG).  All eight operators:
#: with ADD SUB MUL SHR alone the robots stayed pressed against walls (avoid,
#: seeds 1-4, 400 cycles: 76-118 collisions per window).
MODEL_GP = GPConfig(size=64, p_crossover=0.2, p_mutation=1.0, init_length=(2, 12), max_length=32,
                    p_immediate=0.25, effective_mutation=True)
#: Tournaments after every control step in the reproducible mode.
TOURNAMENTS_PER_STEP = 40
#: Candidate speeds per wheel (-20..20 in 9 steps of 5: 81 pairs, the issue's "e.g. 81").
SPEEDS_PER_WHEEL = 9
#: Probability of driving a pair drawn from the EXPLORE_TOP best predicted instead of the best.
EXPLORE = 0.1
EXPLORE_TOP = 9
#: Right after a painful event (pressed against a wall, a bump) a pair drawn
#: from all 81 may be driven with this probability, so that a pressed robot
#: whose model ranks every pair alike does not keep pushing.  Off: measured
#: with 0.5, avoid, seeds 1-4, 400 cycles, the random pairs near walls made
#: more collisions than they saved (20-80 in the last window against 3-10).
EXPLORE_IN_PAIN = 0.0
#: Control steps per evaluation period: each plans and drives for a third of
#: the 0.3 s (10 ticks, 16 mm at full speed, less than the IR range of about
#: 40 mm), so that an obstacle the robot can see is still ahead when it next
#: chooses.  Robot time is counted as before (one evaluation is 0.3 s, four
#: are a tournament cycle); only the learner acts more often within it.
SUBSTEPS = 3
#: Control steps whose utility sums into an event's target (0.6 s at 3
#: substeps): "approaching a visible obstacle at speed" carries the pain that
#: comes a few steps later.
HORIZON = 6
#: Weight of each further step's utility in the target (u0 + d u1 + d^2 u2 ...).
DISCOUNT = 0.8
#: At most this share of the memory is painful events (the rest stays for the world as it is).
PAIN_SHARE = 0.5
#: Utilities are in units of the pleasure of one evaluation (straight at full
#: speed: 40, as the primitives' pleasure; behaviours.speed_straight); the
#: task's reward is multiplied by UTILITY_SCALE[task] to get there
#: (cgps.robot.tasks: the avoid reward counts full speed as 1, the others as 40).
UTILITY_SCALE = {"avoid": 40.0, "dark": 1.0, "wall": 1.0}
#: With plan_pleasure "ahead", the share of its pleasure the planner credits backing with
#: (MemoryConfig.back_credit's default).
BACK_CREDIT = 0.5


#: Control steps the wall view recalls the side the wall was lost on (MemoryConfig.recall_steps's
#: default: the events waiting for their horizon, what it recalled before).
RECALL_STEPS = HORIZON - 1

#: An event is painful below this utility (a whole evaluation of pleasure lost), or with a bump.
PAIN_BELOW = -40.0
#: MemoryConfig.roam_span's default: the control steps of dead-reckoned track (3 s at 3 substeps)
#: whose centre the exploration drive pays for moving away from.
ROAM_SPAN = 30


#: The settings MemoryConfig leaves to the task (its None fields), by task (None: the others).
#: ``AVOID_CANDIDATE`` (the regression on nearness x motion, the candidate's pleasure counted
#: twice, no tournament) made few collisions but its robots circled or shuttled on 4-9 floor
#: cells (measures.ClassRule: parked): in the open every pair is predicted about the same pain,
#: backing full speed ties with going ahead (the task pays both), and the tie and the best
#: model's program term sent it backwards, blind, into a wall and back.  Avoid's default adds
#: ``plan_pleasure="ahead"``: the planner credits backing with BACK_CREDIT of its pleasure, so
#: that in the open it goes ahead (docs/results.md "The memory learner", third session).
AVOID_CANDIDATE = {"regress": "interact", "pleasure_steps": 2.0, "tournaments_per_step": 0}
#: Wall following's settings (docs/results.md, "Wall following with the memory learner, session
#: 6"): the least-squares model on the wall follower's columns (``follow_terms``), no tournament
#: and no program term (with the evolved term and 40 tournaments a step, the default before, the
#: predictions of the pairs driven did not correlate with what followed, -0.16 .. 0.07, and the
#: robots pivoted or stayed pressed against walls); the candidate's pleasure credited for the
#: horizon's discounted sum, as its predicted pain is (3.69 = sum of DISCOUNT ** j, j < HORIZON);
#: exploration among all 81 pairs, and at random half the time right after pain (from the 9 best,
#: a robot pivoting in the open or pressed against a wall tried only pairs like the one it drove);
#: painful = an exit or a bump (a step out of the band at full speed loses 36, and at -40 nine in
#: ten events were "painful", so the memory kept what came first); the band paid only where the
#: frame sees the wall (``seen_pay``), and a step pressed against a wall costs a step of pleasure.
#: Session 8 (memwall3): the turn planned under a fixed forward drive (``drive="turn"``,
#: memory_wall: with the 81 pairs the robots that lost the wall pivoted or stood in the band's blind
#: part), the lost side recalled for 30 control steps (3 s) or until an exit (``recall_steps``,
#: ``recall_pain_ends``: 6-10 steps went by in the blind part before most exits, past the 5 recalled
#: before), and a wall just lost put on the hats of one at the edge of sight (``lost_nearness``,
#: FOLLOW_KNOTS[1]).  Default arena, seeds 1000-1011: exits 7.2 -> 1.0, learned 4 / 12
#: (docs/results.md, "Wall following with the memory learner, session 8").
WALL_DEFAULTS = {"regress": "follow", "tournaments_per_step": 0, "program_term": False,
                 "pleasure_steps": (1 - DISCOUNT ** HORIZON) / (1 - DISCOUNT), "plan_pleasure": "task",
                 "explore_top": SPEEDS_PER_WHEEL ** 2, "explore_in_pain": 0.5, "pain_below": -150.0,
                 "seen_pay": True, "contact_pain": 40.0,
                 "drive": "turn", "recall_steps": 30, "recall_pain_ends": True, "lost_nearness": 2.0}
#: Avoid's exploration (docs/results.md, "The memory learner, session 7"): ``turn_pay`` credits a
#: robot that got nowhere for turning from the heading it kept (the shuttle at the edge of
#: sensing), the designed columns alone rank the pairs (no random program's term, which spun robots
#: on the spot in the open), and a pair drawn from all 81 three times in ten right after pain frees
#: the robots pressed against walls that the columns alone leave.  Seeds 1000-1011, 600 cycles:
#: grey 10 / 12 learned against 2, cluttered 0 against 1 (on 2-15 floor cells, none shuttling).
#: Session 8 (memavoid2): the turn paid toward the headings the track has not held (``turn_novel``
#: 2): the robots left parked bounced between two facing walls (across a corridor, in a pocket of
#: the cluttered room), headings h and h + pi whose mean the old rule cancels.  Seeds 1000-1011,
#: 600 cycles, learned: cluttered 8 / 12 against 0, gen:corridors:100 10 against 8, default 12
#: against 12; at 1000 cycles default 12 against 11 but cluttered 3 against 4 (docs/results.md,
#: "The memory learner, session 8").
AVOID_ROAM = {"turn_pay": 500.0, "program_term": False, "explore_in_pain": 0.3, "turn_novel": 2}
TASK_DEFAULTS: dict[str | None, dict[str, Any]] = {
    None: {"regress": "inputs", "pleasure_steps": 1.0, "tournaments_per_step": TOURNAMENTS_PER_STEP,
           "plan_pleasure": "task", "program_term": True,
           "explore_top": EXPLORE_TOP, "explore_in_pain": EXPLORE_IN_PAIN, "pain_below": PAIN_BELOW,
           "seen_pay": False, "contact_pain": 0.0, "turn_pay": 0.0, "turn_novel": 0, "recall_steps": RECALL_STEPS,
           "lost_nearness": 0.0, "recall_pain_ends": False, "drive": "pairs"},
    "avoid": dict(AVOID_CANDIDATE, plan_pleasure="ahead", **AVOID_ROAM),
    "wall": WALL_DEFAULTS,
}


@dataclass(frozen=True)
class MemoryConfig:
    """The memory-based learner's settings (defaults: the module's constants)."""

    memory_size: int = MEMORY_SIZE
    """Events the memory holds."""
    gp: GPConfig = field(default_factory=lambda: MODEL_GP)
    """The world models' population."""
    tournaments_per_step: int | None = None
    """Tournaments after each control step (with step_budget_s 0); 0: none, the models are never
    evolved, also under ``--realtime``; None: the task's (TASK_DEFAULTS, ``for_task``)."""
    step_budget_s: float = 0.0
    """> 0: instead, as many tournaments as fit until this many wall seconds after the step
    began (real time; not reproducible)."""
    speeds_per_wheel: int = SPEEDS_PER_WHEEL
    """Candidate speeds per wheel, evenly from -MAX_SPEED to +MAX_SPEED (n x n pairs)."""
    explore: float = EXPLORE
    """Probability of driving a pair drawn from the explore_top best instead of the best."""
    explore_top: int | None = None
    """How many of the best predicted pairs exploration draws from (at most all the candidates);
    None: the task's (EXPLORE_TOP but for wall)."""
    explore_in_pain: float | None = None
    """Probability of driving a pair drawn from all of them right after a painful event; None: the
    task's (EXPLORE_IN_PAIN but for wall)."""
    substeps: int = SUBSTEPS
    """Control steps per evaluation period (each plans, drives for 1/substeps of it and is one
    event); the env's ticks per step must divide by it."""
    horizon: int = HORIZON
    """Control steps whose (discounted) utility sums into an event's target (1: its own alone)."""
    discount: float = DISCOUNT
    """Weight per step of the later utilities in the target."""
    pain_share: float = PAIN_SHARE
    """Most of the memory painful events may hold."""
    pain_below: float | None = None
    """An event is painful when its utility is below this (or it had a bump); None: the task's
    (PAIN_BELOW but for wall)."""
    plan_models: int = 1
    """The planner averages the predictions of this many models, the best first (1: the best alone;
    measured, avoid, seeds 1, 2, 4, 400 cycles: 5 models kept the robots pressed against walls,
    64-115 collisions per window against 5-19 with the best alone)."""
    regress: str | None = None
    """How a model's output becomes its prediction: "output" linear scaling (a + b * output, a
    and b fitted to the memory), "inputs" a linear model of the inputs with the output as one
    more input (fitted to the memory), "interact" the same on the sensor aggregates and the
    products of how near each side is with how the candidate moves (``interactions``), "follow"
    the same on the wall follower's columns (``follow_terms``: the candidate's motion and its turn
    toward the nearer wall, per distance from it), "none" the output as it is; None: the task's."""
    pleasure_steps: float | None = None
    """With predict "pain", the planner adds the candidate's pleasure times this (1: for the step
    it is driven alone; the horizon's discounted sum, 3.69 at the defaults, as if it were held for
    the whole target, as the predicted pain is); None: the task's."""
    plan_pleasure: str | None = None
    """Which pleasure the planner credits the candidate with (times ``pleasure_steps``): "task"
    the task's own (the model view's: avoid pays backing as much as going ahead), "forward"
    forward, straight motion only (behaviours.forward_straight, the paper's GO AHEAD: backing
    is credited negative, a pivot nothing), "ahead" the task's going ahead and BACK_CREDIT of it
    backing (avoid's default: in the open it goes ahead, docs/results.md); the events' targets
    keep the task's pleasure either way.  None: the task's."""
    back_credit: float = BACK_CREDIT
    """With plan_pleasure "ahead", the share of backing's pleasure the planner credits.  0.5
    shuttles at the edge of sensing (ahead until a wall is seen, back 16 mm, ahead: seed 1001);
    measured, default arena, seeds 1000-1011, 600 cycles: 0 gave 5 / 12 learned, -0.25 2, the
    default 6 (docs/results.md, fourth session)."""
    gate_output: bool = False
    """With regress "interact", the program's output enters the regression times how near the
    nearest thing is (0 clear .. 1 touching), as the interactions do: the evolved term can tell
    candidates apart only where something is near."""
    state_terms: bool = False
    """With regress "interact", also each free-space aggregate's nearness squared (/ 127): how
    painful being near a wall is whatever the candidate does, a term of the state alone, so
    that the pain of being pressed is not put on the motion columns only (which made standing,
    never tried there, look the best near walls).  Measured, default arena, seeds 1000-1011,
    600 cycles: 2 / 12 learned (with back_credit 0: 4, 0.75 collisions per window from cycle 200)
    against the default's 6 (docs/results.md, fourth session)."""
    program_term: bool | None = None
    """Whether the best program's output enters the regression as one more column (regress
    "inputs"/"interact").  False: the prediction is the least-squares fit on the designed columns
    alone (the program's weight is 0; learning off still drives the random programs' raw
    outputs).  Measured, avoid: with no tournament the population stays random and its best
    program's term, fitted to the memory, ranked the candidates in the open (default arena, seed
    1005, cycle 150: -1201 for full speed ahead against -735 for a pivot, where every designed
    column predicts the same), so the robot pivoted on 2-8 floor cells.  None: the task's."""
    action_terms: bool = False
    """With regress "interact", also the candidate's motion alone (forward, backward, turn,
    |turn|: terms that rank the candidates the same wherever the robot is)."""
    value_pleasure: float = 0.0
    """With predict "pain", the weight in an event's target of the pleasure the planner credits
    (``plan_pleasure``, once per step) to the pairs driven in the later steps of its horizon:
    1 makes the target a value, the pain that followed plus the pleasure that followed, so that
    a pivot that opens a run is worth the run and a shuttle's backing (credited ``back_credit``)
    is worth what it pays; the planner still adds the candidate's own pleasure times
    ``pleasure_steps``.  0: the pain alone (the target held before)."""
    novelty: float = 0.0
    """Optimism for pairs untried where the robot is (count-based exploration, after the
    exploration bonuses of reinforcement learning): the planner adds this much utility times
    how far the candidate's model inputs are from the memory's nearest event (``novelty_of``:
    0 at an event .. 1 at ``novelty_radius`` or farther), so that a pair the model can only
    extrapolate to (standing or pivoting near a wall, never driven there) is tried rather than
    ranked by extrapolation; 0: off.  Learning off has none (it reads the memory)."""
    novelty_radius: float = 0.25
    """With novelty, the distance (the mean over the model inputs of |difference| / the
    memory's spread of that input) at and beyond which a candidate counts as untried."""
    roam: float = 0.0
    """An exploration drive (0: off): the planner credits each candidate with this much utility
    per mm its step would take the body away from the centre of the robot's own recent track
    (the mean of its last ``roam_span`` dead-reckoned positions, ``Odometry``: the wheel encoders
    of the frame, never the simulator's pose), less per mm it would bring it nearer.  Added
    because the task's reward does not pay for covering ground: a shuttle at the edge of sensing
    (full speed ahead one step, back the next) is paid as much as a run, and on that reward every
    planner measured preferred it (docs/results.md, "The memory learner, session 6").  The class
    rule's floor cells measure the same thing, so its figures are shown with the collisions and
    contact too (docs/results.md, session 7).  The events' targets do not hold it (the planner
    knows it, as it knows the pleasure); learning off has it too (the control is the drive with
    random models).  Measured, cluttered, seeds 1000-1011, 600 cycles: 10 made 14.1 collisions a
    window from cycle 200 on against the default's 1.05 (2 / 12 learned against 1): in a shuttle
    the track's centre is the middle of its 16 mm, so backing and going ahead both cross it (gain
    0, as a pivot's), and the drive credits only translation, into walls as much as anywhere."""
    roam_span: int = ROAM_SPAN
    """With roam, how many of the last control steps' dead-reckoned positions the track's centre
    is the mean of."""
    cell_pay: float = 0.0
    """An exploration drive in the utility (0: off): a control step that brings the robot into a
    floor cell of its own dead-reckoned map (``Odometry``: the frame's wheel encoders, never the
    simulator's pose; ``cell_mm`` a side) that it was not in for ``cell_fresh_steps`` is paid this
    much (40: a step of full speed ahead), in the events' targets, so that the world model learns
    which pairs lead to new ground where (a pivot at a wall that opens a run, against a shuttle's
    backing that never does) and the planner drives it.  Added because the task's reward does not
    pay for covering ground: on it every planner measured preferred a shuttle at the edge of
    sensing (docs/results.md, "The memory learner, session 6").  The class rule's floor cells
    (measures.FLOOR_CELL_MM) count the same thing, so its figures are shown with the collisions
    and contact, and on arenas not tuned on (docs/results.md, session 7).  Measured, cluttered,
    seeds 1000-1011, 600 cycles: 200 gave 1 / 12 learned as the default, 3.27 collisions a window
    from cycle 200 on against 1.05 (the model's columns cannot tell a fresh cell, and pivots near
    walls are never driven there)."""
    turn_pay: float | None = None
    """An exploration drive for a robot that has got nowhere (0: off): while its dead-reckoned
    position moved less than ``bored_mm`` over the last ``roam_span`` control steps, the planner
    credits each candidate this much utility per radian its step turns the robot's heading away
    from the mean heading of those steps (less per radian back toward it), times how steady
    that heading was (the mean resultant length of the headings, 1 for a shuttle, which never
    turns, about 0 for a robot pivoting on the spot, which has faced every way).  The task's
    reward pays a shuttle at the edge of sensing (ahead one step, back the next) as much as a
    run, and a pivot at the wall nothing (docs/results.md, "The memory learner, session 6").
    Measured, seeds 1000-1011, 600 cycles, 500: grey 4 / 12 learned against 2, collisions a window
    from cycle 200 on 4.42 against 1.83; cluttered 0 against 1, 1.30 against 1.05 (the shuttles
    broken, the random program's term spinning robots in the open instead; docs/results.md,
    session 7).  None: the task's (avoid AVOID_ROAM's, the others 0)."""
    turn_novel: int | None = None
    """With turn_pay, which heading the drive turns away from: 0 the track's mean heading, times
    how steady it was (``Odometry.turn_gain``); k > 0 every heading the track held
    (``Odometry.novel_turn_gain``, sharpness k): a robot bouncing between two facing walls (a
    corridor crossed, headings h and h + pi) has a mean heading of about nothing, so the first
    rule pays it nothing, while the headings it has not held are the two along the corridor.
    None: the task's."""
    bored_mm: float = 100.0
    """With turn_pay, the net displacement over roam_span control steps under which the robot
    counts as having got nowhere (a floor cell; a run at full speed covers 480 mm in 30 steps)."""
    cell_mm: float = FLOOR_CELL_MM
    """With cell_pay, the side of the dead-reckoned map's cells (mm; the class rule's)."""
    cell_fresh_steps: int = CELL_FRESH_STEPS
    """With cell_pay, the control steps after which a cell visited pays again."""
    seen_pay: bool | None = None
    """Wall: the band pays its forward motion (the task's reward) only where the frame after the
    step sees the wall (a side or the front under SIDE_SEEN_BELOW); in the band's blind part it
    pays as outside it (the task's outside_share): the frame cannot tell that part from the open
    (``wall_seen_utility``).  None: the task's (wall: its TASK_DEFAULTS; elsewhere off)."""
    contact_pain: float | None = None
    """Pain added to the utility of a control step that ends pressed against a wall (info
    "in_contact"), in the utility's units (40: a step of full pleasure).  The wall task charges
    contact only by its collisions, one per second of unbroken contact (-200 per 10 control
    steps), less than the band's pay for sliding along a wall at full speed (40 a step): the
    robots learned to grind along walls (docs/results.md, session 6).  None: the task's."""
    recall_steps: int | None = None
    """Wall: how many control steps the wall view's ``lost`` recalls the side the wall was last
    seen on (``_lost``; HORIZON - 1, 0.5 s, before: the events waiting for their horizon); None:
    the task's."""
    lost_nearness: float | None = None
    """Wall, regress "follow": the nearness (0 clear .. 127 touching) at which ``follow_terms``
    puts a wall just lost (recalled by ``lost``, not seen): 0 the clear hat's, shared with the open
    floor; FOLLOW_KNOTS[1] (2, a white wall at 40 mm) the edge of sight's, whose weights the
    many events with the wall in sight fit.  None: the task's."""
    drive: str | None = None
    """The candidates the planner ranks: "pairs" the speeds_per_wheel x speeds_per_wheel wheel
    speed pairs; "turn" a fixed forward drive, the turn planned (memory_wall: ``turns`` arcs
    (drive_speed - t, drive_speed + t), |t| <= ``max_turn``; the learner then replaces the wall
    primitives' steering and SELECT ACTION's choice between them, not the forward drive).  None:
    the task's (wall "turn", the others "pairs")."""
    drive_speed: int = DRIVE_SPEED
    """With drive "turn", the per-wheel forward speed of every candidate."""
    turns: int = TURNS
    """With drive "turn", how many candidate turns."""
    max_turn: int = MAX_TURN
    """With drive "turn", the largest turn (speed units taken from one wheel, given to the other)."""
    turn_escape: bool = True
    """With drive "turn", the candidates also hold the pivots on the spot and backing, at
    drive_speed (memory_wall.turn_candidates): a robot pressed against a wall by every forward
    arc can get free (without them, grey, seeds 1000-1001, 300 cycles: one robot pressed 120 s
    of a window)."""
    lost_share: float = 0.0
    """Wall: while the events with a recalled lost side (``lost`` not 0) are fewer than this share
    of the memory, a new event of another kind never replaces one of them (as pain is kept from
    the painless; Memory.slot_for): while the robot keeps the wall few new events have a lost
    side, and the most-similar replacement let the memory forget what turning back did (cluttered,
    seed 1008: 27 such events in the memory at cycle 100, 13 at 1000, exits 0 -> 21).  0: off."""
    recall_pain_ends: bool | None = None
    """Wall: a painful control step (an exit from the band, a bump) ends the recall of the lost
    side (``_lost``): the robot felt it leave the band and is in the open, where the frame looks
    as it does in the band's blind part.  None: the task's."""
    loo: bool = True
    """With regress "inputs", a model's error is its leave-one-out error over the memory (each
    event predicted by the fit on the others; Regression.fit)."""
    error: str = "sse"
    """Prediction error: "sse" (mean squared: the planner maximises the expected utility)
    or "sad" (mean absolute: the median; measured worse, avoid, seeds 1-4, 600 cycles: 8-120
    collisions in the last window against 0-17)."""
    utility: str = "task"
    """"task": the task's reward (its pleasure and pain); a primitive's name: its fitness."""
    predict: str = "pain"
    """"utility": a model predicts the whole utility; "pain": the utility minus the pleasure of
    the speeds commanded (what the world adds: bumps, contact, stalled wheels), the planner adding
    the pleasure it knows (measured worse, avoid, seeds 1-4, 400 cycles: 5-44 collisions in the
    last window against 3-10)."""
    learn: bool = True
    """False: the control, learning off: no tournaments, each step plans with a model drawn
    from the random initial ones."""
    window_cycles: int = WINDOW_CYCLES
    """Tournament cycles (4 control steps each) per measurement window."""

    def __post_init__(self) -> None:
        def bad(msg):
            raise ValueError(f"MemoryConfig: {msg}")
        if self.memory_size < 4:
            bad(f"memory_size must be >= 4, got {self.memory_size}")
        if self.tournaments_per_step is not None and self.tournaments_per_step < 0:
            bad(f"tournaments_per_step must be >= 0, got {self.tournaments_per_step}")
        if self.step_budget_s < 0:
            bad(f"step_budget_s must be >= 0, got {self.step_budget_s}")
        if self.speeds_per_wheel < 2:
            bad(f"speeds_per_wheel must be >= 2, got {self.speeds_per_wheel}")
        if not all(0.0 <= v <= 1.0 for v in (self.explore, self.explore_in_pain, self.pain_share)
                   if v is not None):
            bad("explore, explore_in_pain and pain_share are probabilities in [0, 1]")
        if self.explore_top is not None and not 1 <= self.explore_top <= self.speeds_per_wheel ** 2:
            bad(f"explore_top must be 1..{self.speeds_per_wheel ** 2}, got {self.explore_top}")
        if self.regress is not None and self.regress not in REGRESS:
            bad(f"regress must be one of {list(REGRESS)}, got {self.regress!r}")
        if self.error not in ERRORS:
            bad(f"error must be one of {sorted(ERRORS)}, got {self.error!r}")
        if self.utility != "task" and self.utility not in PRIMITIVES:
            bad(f"utility must be 'task' or a primitive ({', '.join(sorted(PRIMITIVES))}), "
                f"got {self.utility!r}")
        if self.predict not in ("pain", "utility"):
            bad(f"predict must be 'pain' or 'utility', got {self.predict!r}")
        if not 1 <= self.plan_models <= self.gp.size:
            bad(f"plan_models must be 1..gp.size, got {self.plan_models}")
        if self.window_cycles < 1:
            bad(f"window_cycles must be >= 1, got {self.window_cycles}")
        if self.substeps < 1 or self.horizon < 1:
            bad(f"substeps and horizon must be >= 1, got {self.substeps} and {self.horizon}")
        if self.plan_pleasure is not None and self.plan_pleasure not in PLAN_PLEASURES:
            bad(f"plan_pleasure must be one of {sorted(PLAN_PLEASURES)}, got {self.plan_pleasure!r}")
        if self.pleasure_steps is not None and self.pleasure_steps < 0:
            bad(f"pleasure_steps must be >= 0, got {self.pleasure_steps}")
        if not 0.0 <= self.discount <= 1.0:
            bad(f"discount must be in [0, 1], got {self.discount}")
        if self.value_pleasure < 0 or (self.value_pleasure and self.predict != "pain"):
            bad(f"value_pleasure must be >= 0, and 0 unless predict is 'pain', got {self.value_pleasure}")
        if self.cell_pay < 0 or self.cell_mm <= 0 or self.cell_fresh_steps < 1:
            bad(f"cell_pay must be >= 0, cell_mm > 0 and cell_fresh_steps >= 1, got {self.cell_pay}, "
                f"{self.cell_mm} and {self.cell_fresh_steps}")
        if (self.turn_pay is not None and self.turn_pay < 0) or self.bored_mm < 0:
            bad(f"turn_pay and bored_mm must be >= 0, got {self.turn_pay} and {self.bored_mm}")
        if self.turn_novel is not None and self.turn_novel < 0:
            bad(f"turn_novel must be >= 0, got {self.turn_novel}")
        if self.roam < 0 or self.roam_span < 1:
            bad(f"roam must be >= 0 and roam_span >= 1, got {self.roam} and {self.roam_span}")
        if self.drive is not None and self.drive not in ("pairs", "turn"):
            bad(f"drive must be 'pairs' or 'turn', got {self.drive!r}")
        if (self.turns < 2 or self.max_turn < 1 or self.drive_speed < 1
                or self.drive_speed + self.max_turn > MAX_SPEED):
            bad(f"turns must be >= 2, max_turn and drive_speed >= 1 and drive_speed + max_turn <= "
                f"{MAX_SPEED}, got {self.turns}, {self.max_turn} and {self.drive_speed}")
        if not 0.0 <= self.lost_share < 1.0:
            bad(f"lost_share must be in [0, 1), got {self.lost_share}")
        if self.recall_steps is not None and self.recall_steps < 1:
            bad(f"recall_steps must be >= 1, got {self.recall_steps}")
        if self.novelty < 0 or self.novelty_radius <= 0:
            bad(f"novelty must be >= 0 and novelty_radius > 0, got {self.novelty} and "
                f"{self.novelty_radius}")

    @classmethod
    def for_task(cls, task: "str | Task", config: "MemoryConfig | None" = None) -> "MemoryConfig":
        """``config`` (default: the defaults) with every None filled in from TASK_DEFAULTS[task]."""
        t = get_task(task)
        if t.name not in VIEWS:
            raise ValueError(f"the memory learner has no model inputs for task {t.name!r}")
        c = config or cls()
        fill = {**TASK_DEFAULTS[None], **TASK_DEFAULTS.get(t.name, {})}
        return dataclasses.replace(c, **{k: v for k, v in fill.items() if getattr(c, k) is None})

    @property
    def resolved(self) -> bool:
        """Whether no field is left to the task (see ``for_task``)."""
        return None not in (self.tournaments_per_step, self.regress, self.pleasure_steps,
                            self.plan_pleasure, self.program_term, self.explore_top,
                            self.explore_in_pain, self.pain_below, self.seen_pay, self.contact_pain,
                            self.recall_steps, self.lost_nearness, self.recall_pain_ends,
                            self.turn_pay, self.turn_novel, self.drive)

    def to_dict(self) -> dict[str, Any]:
        """The whole config, its GP's too, as nested JSON-able dicts (cgps.common.to_dict)."""
        return common.to_dict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> "MemoryConfig":
        """The config ``to_dict`` wrote; missing fields take their defaults, unknown names are refused."""
        return common.from_dict(cls, d)


# ---------------------------------------------------------------------------
# The model's inputs
# ---------------------------------------------------------------------------

def _pleasure_any(l, r):
    """behaviours.speed_straight, vectorised: |l| + |r| - |l - r| (ahead or back)."""
    return np.abs(l) + np.abs(r) - np.abs(l - r)


def _pleasure_forward(l, r):
    """behaviours.forward_straight, vectorised: l + r - |l - r| (forward only)."""
    return l + r - np.abs(l - r)


def _pleasure_moved(l, r):
    """behaviours.forward_motion, vectorised: max(0, l + r), turning or not (what the wall task
    pays with its ``pay_ahead``, the default: forward_straight's 2 x min(l, r) put a pivot's
    pleasure at -40 where the task pays it 0, so the events' pain targets held +40 for a pivot)."""
    return np.maximum(np.asarray(l) + np.asarray(r), 0)


def _pleasure_ahead(l, r, back_credit: float = BACK_CREDIT):
    """speed_straight going ahead, ``back_credit`` of it backing (ties in the open go ahead)."""
    p = _pleasure_any(l, r).astype(np.float64)
    return np.where(np.asarray(l) + np.asarray(r) < 0, back_credit * p, p)


#: MemoryConfig.plan_pleasure: the pleasure the planner credits ("task": the view's own).
PLAN_PLEASURES = {"task": None, "forward": _pleasure_forward, "ahead": _pleasure_ahead}


def _free(frame):
    """free_space as (left, right, front, rear): -64 touching .. +63 clear."""
    return free_space(frame)


def _ambient(frame):
    """FIND DARK's view: ambient right, left, rear (>> AMB_SHIFT; higher = darker), free front."""
    a = frame[AMB].tolist()
    left, right = (a[0] + a[1] + a[2]) >> AMB_SHIFT, (a[3] + a[4] + a[5]) >> AMB_SHIFT
    return right, left, (a[6] + a[7]) >> AMB_SHIFT, free_space(frame)[2]


def approach(frame, l, r) -> np.ndarray:
    """How fast each candidate pair drives the body towards what the sensors see: the forward
    speed (l + r, -40..40) times how near the nearest thing ahead is (the six front sensors,
    0 clear .. 127 touching) when it goes forward, times how near the rear is when it backs.

    Turning on the spot moves no part of the round body towards a wall, so only the
    translation counts.  One product the world model needs ("fast towards a visible wall is
    the pain that follows") given as an input, since a short linear program finds the
    product of two inputs more easily than the clipping and the choice of side.
    """
    left, right, front, rear = free_space(frame)
    ahead = FREE_HALF - 1 - min(left, right, front)
    behind = FREE_HALF - 1 - rear
    fwd = np.asarray(l, dtype=np.int64) + np.asarray(r, dtype=np.int64)
    return np.where(fwd > 0, fwd * ahead, -fwd * behind)


class ModelView(NamedTuple):
    """What a world model sees: sensor aggregates from the frame, how the candidate speeds
    approach what is seen, the speeds, and the pleasure of the speeds.  ``free_columns``: the
    sensor aggregates that are free space (FREE_HALF - 1 when nothing is near; ``interactions``
    multiplies how near each is with the candidate's motion)."""

    sensor_names: tuple[str, ...]
    sensors: Callable[[np.ndarray], tuple[int, ...]]
    pleasure: Callable[[np.ndarray, np.ndarray], np.ndarray]
    free_columns: tuple[int, ...] = (0, 1, 2, 3)
    #: If set, the last sensor aggregate is recalled rather than seen: recall(the sensor
    #: aggregates now, the learner's last control steps, oldest first (the events waiting for
    #: their horizon, so a checkpoint holds them), MemoryConfig.recall_steps, .recall_pain_ends)
    #: -> its value.
    recall: Callable[[tuple[int, ...], list, int, bool], int] | None = None

    @property
    def input_names(self) -> tuple[str, ...]:
        return self.sensor_names + ("approach", "speed_left", "speed_right", "pleasure")


#: Free space at or above this on the left and right (readings under about 16, the simulator's noise
#: in the open reads 0-9) is nothing seen on that side: at 30-40 mm from the nearest solid, the outer
#: quarter of the 4 cm wall band, 60-100 % of the control steps saw nothing (docs/results.md,
#: "Wall following with the memory learner, session 6").
SIDE_SEEN_BELOW = 62


#: Where the wall view keeps its recalled aggregate in a model-input row (its fourth: ``lost``).
LOST_COLUMN = 3


def _lost(now, past, limit: int, pain_ends: bool = False) -> int:
    """The wall view's recalled aggregate: 0 while a side sees something (free space under
    SIDE_SEEN_BELOW on the left or the right); else +j (-j) when the wall was last seen, nearer on
    the left (right), j control steps back, j <= ``limit`` (MemoryConfig.recall_steps); 0 when
    it was not seen within them, and with ``pain_ends`` (MemoryConfig.recall_pain_ends) once a
    painful step came after it (in the wall task an exit from the band: the robot is outside).
    ``past``: the learner's last control steps, oldest first, each (model inputs, utility,
    painful) or its model inputs alone; only the newest is read (its own ``lost`` counts on), so
    the recall reaches beyond the events waiting for their horizon and a checkpoint still holds
    it.  The frame cannot tell a robot that has just left a wall on its left from one in the open."""
    if min(now[0], now[1]) < SIDE_SEEN_BELOW or not past:
        return 0
    last = past[-1]
    x, hurt = (last[0], bool(last[2])) if isinstance(last, tuple) else (last, False)
    if min(x[0], x[1]) < SIDE_SEEN_BELOW:
        return 1 if x[0] <= x[1] else -1
    if pain_ends and hurt:
        return 0
    j = int(x[LOST_COLUMN])
    return j + (1 if j > 0 else -1) if j and abs(j) < limit else 0


#: A task's model inputs: r0..r3 sensor aggregates, r4 approach (the candidate's
#: speed towards what is near, see ``approach``), r5 r6 the candidate speeds, r7
#: the pleasure those speeds give if the wheels turn as commanded (the task's:
#: wall following pays the forward motion l + r, turning or not, at least 0).
_FREE = ("free_left", "free_right", "free_front", "free_rear")
VIEWS = {
    "avoid": ModelView(_FREE, _free, _pleasure_any),
    "wall": ModelView(("free_left", "free_right", "free_front", "lost"), _free, _pleasure_moved,
                      (0, 1, 2), _lost),
    "dark": ModelView(("amb_right", "amb_left", "amb_rear", "free_front"), _ambient, _pleasure_any, (3,)),
}


def motion_terms(l, r) -> np.ndarray:
    """How candidate speeds move the body, (n, 4): forward (l + r when > 0), backward (-(l + r)
    when > 0), turn (r - l, > 0 to the left) and |turn|."""
    l = np.asarray(l, dtype=np.float64)
    r = np.asarray(r, dtype=np.float64)
    fwd, turn = l + r, r - l
    return np.stack([np.maximum(fwd, 0.0), np.maximum(-fwd, 0.0), turn, np.abs(turn)], axis=1)


def nearness(view: ModelView, X: np.ndarray) -> np.ndarray:
    """How near each free-space aggregate of the model inputs X (n, k) sees something, (n, m):
    0 clear .. 2 * FREE_HALF - 1 touching, one column per ``view.free_columns``."""
    X = np.asarray(X, dtype=np.float64)
    return np.clip(FREE_HALF - 1 - X[:, list(view.free_columns)], 0.0, None)


def nearness_gate(view: ModelView, X: np.ndarray) -> np.ndarray:
    """How near the nearest thing the free-space aggregates see is, per row of X: 0 clear .. 1 touching."""
    return nearness(view, X).max(axis=1) / (2 * FREE_HALF - 1)


def interactions(view: ModelView, X: np.ndarray, action_terms: bool = False,
                 state_terms: bool = False) -> np.ndarray:
    """The regression's columns for ``regress="interact"`` from model inputs X (n, k): the
    sensor aggregates, the approach, and for each free-space aggregate its nearness (0 clear
    .. 127 touching) times each of the candidate's motion terms (motion_terms), so that
    where nothing is near every candidate is predicted the same pain and the planner drives
    the pleasure it knows; with ``action_terms`` the motion terms alone too.

    Why: with the inputs alone (``regress="inputs"``) the candidate's speeds and pleasure
    enter the prediction linearly, the same everywhere, and a memory whose pain came while
    moving fits them with weights that rank the pairs in the open by that pain: pleasure
    weights below -1 (the planner's best pair a pivot or a slow arc), or one wheel
    weighted 18 times the other (circling); docs/results.md.
    """
    X = np.asarray(X, dtype=np.float64)
    k_s = len(view.sensor_names)
    m = motion_terms(X[:, k_s + 1], X[:, k_s + 2])
    cols = [X[:, :k_s + 1]]
    if action_terms:
        cols.append(m)
    near_all = nearness(view, X)
    if state_terms:
        cols.append(near_all * near_all / (2 * FREE_HALF - 1))
    for near in near_all.T:
        cols.append(near[:, None] * m)
    return np.concatenate(cols, axis=1)


#: The nearness levels (0 clear .. 127 touching, of the nearer side's free-space aggregate) at which
#: ``follow_terms`` places its hat functions: the readings 0 (nothing seen), 18 (a white wall at
#: 40 mm, the band's outer edge: behaviours.SeekObstacleConfig.side_lo's note), 100, 300, 700 (SEEK
#: OBSTACLE's follow_target, about 28 mm) and 1023 (25 mm or nearer), as free space
#: ((1023 - reading) >> 3) - 64 turns them into nearness 63 - free.
FOLLOW_KNOTS = (0.0, 2.0, 12.0, 37.0, 87.0, 127.0)


def follow_terms(view: ModelView, X: np.ndarray, lost_nearness: float = 0.0) -> np.ndarray:
    """The regression's columns for ``regress="follow"`` (wall following) from model inputs X (n, k):
    the sensor aggregates and the approach, then, for each hat function of the nearer side's
    nearness (FOLLOW_KNOTS: piecewise linear between them), that hat times the candidate's forward
    motion, its turn toward the nearer side's wall (r - l with the wall on the left, l - r on the
    right; toward the side it was last seen on while the view's recalled ``lost`` says it was just
    lost; 0 where no side sees anything), its turn squared / 40 and its backing; the front's
    nearness times the forward motion, the turn toward the wall, |turn| and the backing; and,
    where the wall was just lost, the same motion terms alone.

    Why: ``interactions`` multiplies each side's nearness with the turn as such (left or right),
    linearly, so its prediction cannot say "turn toward the wall at the band's edge, away from it
    when too near" (the sign of the best turn must change with the distance), nor tell a wall
    followed on the left from one on the right.  The hats let each distance have its own weights;
    the square lets the best turn at a distance be a graded one, not a pivot (a prediction linear
    in the speeds is best at a corner of the candidates' diamond: straight on or a pivot).

    ``lost_nearness`` (MemoryConfig.lost_nearness): where the wall was just lost, the hats read
    at least this nearness (0: the clear hat's, as in the open), and the just-lost block keeps
    its constant alone (its motion columns read 0: the hats' weights are the motion's).
    """
    X = np.asarray(X, dtype=np.float64)
    k_s = len(view.sensor_names)
    near = nearness(view, X)                         # left, right, front (the wall view's)
    nl, nr, nf = near[:, 0], near[:, 1], near[:, 2]
    lost = X[:, k_s - 1] if view.recall is not None else np.zeros(len(X))
    seen = np.minimum(X[:, 0], X[:, 1]) < SIDE_SEEN_BELOW
    n = np.maximum(nl, nr)
    if lost_nearness:   # a wall just lost as one at the edge of sight (its hats' weights)
        n = np.where((lost != 0) & ~seen, np.maximum(n, lost_nearness), n)
    l, r = X[:, k_s + 1], X[:, k_s + 2]
    turn = r - l
    # toward the nearer side's wall while one is seen, toward the side it was last seen on after
    toward = np.where(seen, np.where(nl >= nr, turn, -turn), np.sign(lost) * turn)
    toward = np.where(seen | (lost != 0), toward, 0.0)
    fwd, back = np.maximum(l + r, 0.0), np.maximum(-(l + r), 0.0)
    knots = np.asarray(FOLLOW_KNOTS)
    hats = np.stack([np.interp(n, knots, np.eye(len(knots))[j]) for j in range(len(knots))], axis=1)
    sq = toward * toward / (2 * MAX_SPEED)
    cols = [X[:, :k_s + 1]]
    for h in hats.T:
        cols.append(np.stack([h * fwd, h * toward, h * sq, h * back], axis=1))
    cols.append(np.stack([nf * fwd, nf * toward, nf * np.abs(turn), nf * back], axis=1))
    just_lost = ((lost != 0) & ~seen).astype(np.float64)
    jl_motion = 0.0 if lost_nearness else just_lost   # with lost_nearness the hats hold its motion
    cols.append(np.stack([just_lost, jl_motion * fwd, jl_motion * toward, jl_motion * sq], axis=1))
    return np.concatenate(cols, axis=1)


def wall_seen_utility(task: Task, ev: Evaluation, reward: float) -> float:
    """The wall task's ``reward`` for ``ev`` (observed), with the band's pay for the forward motion
    cut to the task's outside share where the frame after sees nothing (MemoryConfig.seen_pay)."""
    after = free_space(ev.after)
    if not task.inside or min(after[0], after[1], after[2]) < SIDE_SEEN_BELOW:
        return reward
    c = task.config
    moved = forward_motion(ev.speeds) if c.pay_ahead else forward_straight(ev.speeds)
    return reward - (1.0 - c.outside_share) * moved


# ---------------------------------------------------------------------------
# Prediction error over the memory
# ---------------------------------------------------------------------------

def _sse(d: np.ndarray) -> np.ndarray:
    d = np.asarray(d, dtype=np.float64)
    return (d * d).mean(axis=1)


def _sad(d: np.ndarray) -> np.ndarray:
    return np.abs(d).mean(axis=1, dtype=np.float64)


#: Errors by name: (predictions - utilities) int64 (P, n) -> each model's mean error >= 0.
ERRORS = {"sse": _sse, "sad": _sad}


def linear_scaling(pred: np.ndarray, target: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(a, b) per row of ``pred`` (P, n) with a + b * pred the least-squares fit of ``target`` (n,).

    Keijzer's linear scaling ("Improving symbolic regression with interval
    arithmetic and linear scaling", EuroGP 2003): a program need only find the
    shape of the utility, its offset and scale come from the memory in closed
    form.  A program whose output is constant over the memory gets b = 0 and
    a = the mean.
    """
    p = pred.astype(np.float64)
    y = np.asarray(target, dtype=np.float64)
    pm = p.mean(axis=1, keepdims=True)
    dp = p - pm
    var = (dp * dp).sum(axis=1)
    cov = dp @ (y - y.mean())
    b = np.divide(cov, var, out=np.zeros_like(cov), where=var > 0)
    a = y.mean() - b * pm[:, 0]
    return a, b


#: Ridge weight (relative to each standardised column's energy) that keeps the regression of
#: ``regress="inputs"`` well posed when a program's output repeats an input or is constant.
RIDGE = 1e-6


class Regression:
    """The least-squares fit of ``target`` by w0 + X . w[1:k+1] + w[k+1] * p for programs'
    outputs p: each program's output is an evolved input to a linear model of the memory's
    inputs (after multiple-regression GP, Arnaldo, Krawiec and O'Reilly, GECCO 2014: the
    programs find the nonlinear terms, the regression their weights).

    The inputs' part (their standardised Gram matrix) is made once per memory and shared by
    every program fitted on it; columns are standardised and a tiny ridge (RIDGE) keeps the
    fit well posed when an output is constant or repeats an input.
    """

    def __init__(self, X: np.ndarray, target: np.ndarray):
        Xf = np.asarray(X, dtype=np.float64)
        self.n, self.k = Xf.shape
        self.mu = Xf.mean(axis=0)
        sd = Xf.std(axis=0)
        self.sd = np.where(sd > 0, sd, 1.0)
        self.A = np.empty((self.n, self.k + 1))
        self.A[:, 0] = 1.0
        self.A[:, 1:] = (Xf - self.mu) / self.sd
        self.y = np.asarray(target, dtype=np.float64)
        self.AtA = self.A.T @ self.A
        self.Aty = self.A.T @ self.y
        self.ridge = RIDGE * self.n * np.eye(self.k + 2)

    def fit(self, pred: np.ndarray, loo: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """(weights (P, k + 2) on the raw inputs and outputs, fitted predictions (P, n)); with
        ``loo`` the leave-one-out predictions instead of the fitted ones (each event predicted
        by the fit on all the others: r_i / (1 - h_ii), the PRESS residual), so that an
        output that singles out a few events (a bump or two) does not look like a good model."""
        p = np.asarray(pred, dtype=np.float64)
        P, k = p.shape[0], self.k
        pm = p.mean(axis=1, keepdims=True)
        ps = p.std(axis=1, keepdims=True)
        ps[ps == 0] = 1.0
        pz = (p - pm) / ps
        Atp = pz @ self.A                                # (P, k + 1)
        G = np.empty((P, k + 2, k + 2))
        G[:, :k + 1, :k + 1] = self.AtA
        G[:, :k + 1, k + 1] = Atp
        G[:, k + 1, :k + 1] = Atp
        G[:, k + 1, k + 1] = (pz * pz).sum(axis=1)
        G += self.ridge
        rhs = np.empty((P, k + 2))
        rhs[:, :k + 1] = self.Aty
        rhs[:, k + 1] = pz @ self.y
        wz = np.linalg.solve(G, rhs[:, :, None])[:, :, 0]
        fitted = wz[:, :k + 1] @ self.A.T + wz[:, k + 1:] * pz
        if loo:
            Z = np.concatenate([np.broadcast_to(self.A, (P, self.n, k + 1)), pz[:, :, None]], axis=2)
            h = np.einsum("pnj,pnj->pn", Z @ np.linalg.inv(G), Z)
            fitted = self.y - (self.y - fitted) / np.maximum(1.0 - h, 1e-6)
        w = np.empty((P, k + 2))
        w[:, 1:k + 1] = wz[:, 1:k + 1] / self.sd
        w[:, k + 1] = wz[:, k + 1] / ps[:, 0]
        w[:, 0] = wz[:, 0] - w[:, 1:k + 1] @ self.mu - w[:, k + 1] * pm[:, 0]
        return w, fitted


#: How a model's output becomes its prediction: "none" as it is, "output" a + b * output
#: (linear_scaling), "inputs" a linear model of the inputs and the output (regression).
REGRESS = ("none", "output", "inputs", "interact", "follow")


def model_fit(fns, cases, target: np.ndarray, error: str = "sse",
              regress: str = "none", basis: "Regression | None" = None,
              loo: bool = False, features: Callable[[np.ndarray], np.ndarray] | None = None,
              gate: Callable[[np.ndarray], np.ndarray] | None = None
              ) -> tuple[np.ndarray, np.ndarray]:
    """(errors, weights): each compiled model's error over all the cases, in one call for all
    of them, and the weights (P, k + 2) of its prediction w0 + inputs . w[1:k+1] + w[k+1] *
    output (``regress``: "none" 0 ... 0 1, "output" a 0 ... 0 b, "inputs" all fitted).

    ``cases``: the memory's inputs, int32 (n, k) or prepared once as cgps.Cases
    (the learner prepares them once per memory version); the models run
    together through cgps.machine.backends.run_many (one native call when
    they are machine code).  ``basis``: the memory's Regression, made once per memory
    (regress "inputs"); ``loo``: its error leave-one-out (Regression.fit); ``features``: the
    regression's columns from the inputs (regress "interact": ``interactions``; default the
    inputs), k their number; ``gate``: a weight per case (n,) the outputs are multiplied by
    before they are fitted (``nearness_gate``).
    """
    X = cases.rows if isinstance(cases, Cases) else np.asarray(cases)
    n = X.shape[0]
    F = X if features is None else features(X)
    k = basis.k if basis is not None else F.shape[1]
    P = len(fns)
    w = np.zeros((P, k + 2))
    w[:, -1] = 1.0
    if n == 0 or not P:
        return np.zeros(P, dtype=np.float64), w
    if not isinstance(cases, Cases):
        cases = Cases(cases)
    pred = run_many(list(fns), cases)[:, :, 0].astype(np.int64)
    if gate is not None:
        pred = pred * gate(X)
    y = np.asarray(target, dtype=np.int64)
    if regress == "none":
        return ERRORS[error](pred - y), w
    if regress == "output":
        a, b = linear_scaling(pred, y)
        w[:, 0], w[:, -1] = a, b
        return ERRORS[error](predict_with(w, F, pred) - y), w
    w, fitted = (basis or Regression(F, y)).fit(pred, loo=loo)
    return ERRORS[error](fitted - y), w


def predict_with(w: np.ndarray, X: np.ndarray, out: np.ndarray) -> np.ndarray:
    """Predictions (P, n) from weights (P, k + 2), inputs (n, k) and the models' outputs (P, n)."""
    X = np.asarray(X, dtype=np.float64)
    return w[:, :1] + w[:, 1:-1] @ X.T + w[:, -1:] * np.asarray(out, dtype=np.float64)


def model_errors(fns, cases, target: np.ndarray, error: str = "sse", regress: str = "none",
                 loo: bool = False, features: Callable[[np.ndarray], np.ndarray] | None = None
                 ) -> np.ndarray:
    """The error of each compiled model over all the cases (model_fit's errors)."""
    return model_fit(fns, cases, target, error, regress, loo=loo, features=features)[0]


# ---------------------------------------------------------------------------
# The memory
# ---------------------------------------------------------------------------

class Memory:
    """A bounded memory of events: model inputs (n, k) int32, utility int64, painful bool."""

    def __init__(self, size: int, n_inputs: int, pain_share: float = PAIN_SHARE):
        self.size = int(size)
        self.pain_share = float(pain_share)
        #: MemoryConfig.lost_share: events whose input ``keep_column`` is not 0 (wall: a lost side
        #: recalled) yield only to their own kind while fewer than keep_share of the memory.
        self.keep_column: int | None = None
        self.keep_share = 0.0
        self.X = np.zeros((self.size, n_inputs), dtype=np.int32)
        self.y = np.zeros(self.size, dtype=np.int64)
        self.painful = np.zeros(self.size, dtype=bool)
        self.n = 0
        self.added = 0      # events ever offered
        self.version = 0    # changes whenever an event is added or replaced

    def cases(self) -> tuple[np.ndarray, np.ndarray]:
        """(inputs (n, k), utilities (n,)) of the events held (views, no copy)."""
        return self.X[:self.n], self.y[:self.n]

    def slot_for(self, x: np.ndarray, painful: bool) -> int:
        """Where a new event goes: the next free slot, else the most similar event of the kind it may replace."""
        if self.n < self.size:
            return self.n
        pain = self.painful
        n_pain = int(pain.sum())
        if painful and n_pain < int(self.pain_share * self.size):
            pool = ~pain            # pain never yields to the painless
        elif painful:
            pool = pain             # over its share: the most similar pain goes
        else:
            pool = ~pain
        if not pool.any():          # (only with pain_share 1: a memory full of pain)
            pool = pain
        if self.keep_column is not None and self.keep_share > 0 and not x[self.keep_column]:
            kept = self.X[:, self.keep_column] != 0
            if kept.sum() < int(self.keep_share * self.size) and (pool & ~kept).any():
                pool = pool & ~kept     # a kept event does not yield to another kind
        X = self.X.astype(np.int64)
        # columns on one scale: each divided by its spread in the memory
        scale = np.maximum(X.max(axis=0) - X.min(axis=0), 1).astype(np.float64)
        dist = (np.abs(X - x.astype(np.int64)) / scale).sum(axis=1)
        dist[~pool] = np.inf
        return int(np.argmin(dist))

    def novelty_of(self, Xc: np.ndarray, radius: float) -> np.ndarray:
        """How untried each row of Xc (m, k) is: its distance to the nearest event held (the
        mean over the inputs of |difference| / the memory's spread of that input, as
        ``slot_for`` measures it) over ``radius``, clipped to 0..1; all 1 when the memory is empty."""
        if self.n == 0:
            return np.ones(len(Xc))
        X = self.X[:self.n].astype(np.float64)
        scale = np.maximum(X.max(axis=0) - X.min(axis=0), 1.0)
        Xs, Cs = X / scale, np.asarray(Xc, dtype=np.float64) / scale
        # the columns every row of Xc shares (the frame's sensors) once, the others per row
        same = np.all(Cs == Cs[:1], axis=0)
        d = np.abs(Xs[:, same] - Cs[0, same]).sum(axis=1)[None, :]
        if not same.all():
            d = d + np.abs(Cs[:, None, ~same] - Xs[None, :, ~same]).sum(axis=2)
        return np.minimum(d.min(axis=1) / (radius * X.shape[1]), 1.0)

    def add(self, x: np.ndarray, utility: int, painful: bool) -> int:
        """Remember an event; returns its slot."""
        i = self.slot_for(x, painful)
        self.X[i] = x
        self.y[i] = utility
        self.painful[i] = painful
        if i == self.n:
            self.n += 1
        self.added += 1
        self.version += 1
        return i

    def state_dict(self) -> dict[str, Any]:
        n = self.n
        return {"size": self.size, "pain_share": self.pain_share, "n": n, "added": self.added,
                "version": self.version, "X": self.X[:n].tolist(), "y": self.y[:n].tolist(),
                "painful": self.painful[:n].tolist()}

    @classmethod
    def from_state_dict(cls, d: dict[str, Any], n_inputs: int) -> "Memory":
        m = cls(d["size"], n_inputs, d["pain_share"])
        n = m.n = int(d["n"])
        if n:
            m.X[:n] = np.asarray(d["X"], dtype=np.int32)
            m.y[:n] = np.asarray(d["y"], dtype=np.int64)
            m.painful[:n] = np.asarray(d["painful"], dtype=bool)
        m.added, m.version = int(d["added"]), int(d["version"])
        return m


def candidate_moves(candidates: np.ndarray, ticks: int) -> np.ndarray:
    """Each candidate pair's displacement (n, 3: x ahead, y left, heading change) in the robot's
    frame over a control step of ``ticks`` ticks, if its wheels turn as commanded (a speed unit
    is a pulse per tick)."""
    mm = ticks * ENCODER_MM_PER_PULSE
    return np.array([arc_chord(float(l) * mm, float(r) * mm, WHEEL_BASE_MM)
                     for l, r in np.asarray(candidates).tolist()])


class _Mode(NamedTuple):
    """Stands in for a primitive in the results: how the step's action was chosen."""

    name: str


#: The "primitives" of a memory run's primitive_share: planned (the best
#: predicted pair) and explored.
MODES = (_Mode("planned"), _Mode("explored"))


class MemoryLearner(RobotLoop):
    """The memory-based learner driving one robot (the interface of OnlineController).

    ``env``: a cgps_sim.KheperaEnv made with ticks_per_step = the evaluation
    period (cgps.robot.controller.make_env); ``task``: "avoid", "dark",
    "wall" or a Task; ``seed``: the one seed of the run.
    """

    def __init__(self, env, task: str | Task = "avoid", config: MemoryConfig | None = None,
                 seed: int = 0, *, _reset: bool = True):
        self.env = env
        self.task = get_task(task)
        self.config = MemoryConfig.for_task(self.task, config)
        if self.task.name not in VIEWS:
            raise ValueError(f"the memory learner has no model inputs for task {self.task.name!r}")
        self.view = VIEWS[self.task.name]
        self.seed = int(seed)
        env_seq, gp_seq = np.random.SeedSequence(self.seed).spawn(2)
        self.rng = np.random.default_rng(gp_seq)
        cfg = self.config
        self.n_inputs = len(self.view.input_names)
        self.population = Population(self.n_inputs, 1, cfg.gp, rng=self.rng)
        self.memory = Memory(cfg.memory_size, self.n_inputs, cfg.pain_share)
        self._keep_lost(self.memory)
        self._utility_of = None if cfg.utility == "task" else get_primitive(cfg.utility)
        if cfg.drive == "turn":
            self.candidates = turn_candidates(cfg.drive_speed, cfg.turns, cfg.max_turn, cfg.turn_escape)
        else:
            speeds = np.rint(np.linspace(-MAX_SPEED, MAX_SPEED, cfg.speeds_per_wheel)).astype(np.int32)
            self.candidates = np.array([(l, r) for l in speeds for r in speeds], dtype=np.int32)
        self._cand_pleasure = self.view.pleasure(self.candidates[:, 0].astype(np.int64),
                                                 self.candidates[:, 1].astype(np.int64))
        k_s = self._k_s = len(self.view.sensor_names)
        self._cases = np.zeros((len(self.candidates), self.n_inputs), dtype=np.int32)
        self._cases[:, k_s + 1:k_s + 3] = self.candidates
        self._cases[:, k_s + 3] = self._cand_pleasure
        credit = (self._cand_pleasure if cfg.plan_pleasure == "task" else
                  PLAN_PLEASURES[cfg.plan_pleasure](self.candidates[:, 0].astype(np.int64),
                                                    self.candidates[:, 1].astype(np.int64),
                                                    **({"back_credit": cfg.back_credit}
                                                       if cfg.plan_pleasure == "ahead" else {})))
        self._plan_pleasure = cfg.pleasure_steps * credit
        # each candidate's credited pleasure, by its speeds (value_pleasure's later steps)
        self._credit_of = {(int(l), int(r)): float(v) for (l, r), v in zip(self.candidates.tolist(),
                                                                          np.asarray(credit).tolist())}
        self._pending: list[tuple[list[int], int, bool]] = []  # events waiting for their horizon
        self._ready: list[tuple[list[int], int, bool]] = []    # matured, to the memory at the step's end
        self.primitives = MODES
        self._errors: np.ndarray | None = None     # per position, for memory.version _errors_at
        if cfg.regress == "interact":
            view, terms, state = self.view, cfg.action_terms, cfg.state_terms
            self.features = lambda X: interactions(view, X, terms, state)
        elif cfg.regress == "follow":
            view = self.view
            ln = cfg.lost_nearness
            self.features = lambda X: follow_terms(view, X, ln)
        else:
            self.features = None
        self.gate = ((lambda X: nearness_gate(view, X))
                     if cfg.regress == "interact" and cfg.gate_output else None)
        self._plan_gate = self.gate     # what the planner multiplies the outputs by
        if not cfg.program_term:        # the fit sees a constant output: its weight is 0
            self.gate = lambda X: np.zeros(len(X))
        self.n_features = (self.n_inputs if self.features is None
                           else self.features(np.zeros((1, self.n_inputs))).shape[1])
        self._scales = np.zeros((cfg.gp.size, self.n_features + 2))  # model_fit's weights, with _errors
        self._errors_at = -1
        self._mem_cases = None
        self._basis: Regression | None = None
        self._cases_at = -1
        self.tournaments = 0
        self.tournaments_min: int | None = None
        self.tournaments_max = 0
        self.worst_step_s = 0.0
        self._hurt = False          # whether the last event was painful
        self.last_plan: tuple[np.ndarray, np.ndarray] | None = None
        self.odometry = Odometry(cfg.roam_span, cfg.cell_mm, cfg.cell_fresh_steps)
        self._moves: np.ndarray | None = None   # candidate_moves, made at the first plan
        self._start_loop(env_seq, _reset)

    def _keep_lost(self, memory: "Memory") -> None:
        """With lost_share, the memory keeps the events with a recalled lost side (wall view)."""
        if self.config.lost_share > 0 and self.view.recall is not None:
            memory.keep_column, memory.keep_share = LOST_COLUMN, self.config.lost_share

    def _new_window_acc(self) -> dict[str, Any]:
        return {"measure": 0.0, "secondary": 0.0, "counts": [0] * len(MODES)}

    # ---- the models on the memory ----------------------------------------
    def memory_cases(self):
        """(the memory's inputs prepared as cgps.Cases, its targets), remade when the memory changes."""
        if self._cases_at != self.memory.version:
            X, y = self.memory.cases()
            self._mem_cases = (Cases(X) if len(y) else X, y)
            self._basis = (Regression(X if self.features is None else self.features(X), y)
                           if len(y) and self.config.regress in ("inputs", "interact", "follow") else None)
            self._cases_at = self.memory.version
        return self._mem_cases

    def errors(self) -> np.ndarray:
        """Every model's prediction error over the whole memory (cached per memory version)."""
        if self._errors is None or self._errors_at != self.memory.version:
            X, y = self.memory_cases()
            fns = [ind.fn for ind in self.population.individuals]
            # without the program term every model's fit is the same one (its output weighs 0):
            # fit the first and give all the same errors and weights (4/5 of a wall run's time)
            one = not self.config.program_term and len(fns) > 1
            e, w = model_fit(fns[:1] if one else fns, X, y, self.config.error, self.config.regress,
                             self._basis, self.config.loo, self.features, self.gate)
            if one:
                e, w = np.repeat(e, len(fns)), np.repeat(w, len(fns), axis=0)
            self._errors, self._scales = e, w
            self._errors_at = self.memory.version
            for ind, e in zip(self.population.individuals, self._errors.tolist()):
                ind.fitness = -e
        return self._errors

    def scales(self) -> np.ndarray:
        """Weights (P, k + 2) per model position: its prediction is w0 + inputs . w[1:k+1]
        + w[k+1] * output (model_fit)."""
        self.errors()
        return self._scales

    def best_model(self):
        """The world model with the lowest error over the memory."""
        return self.population.individuals[int(np.argmin(self.errors()))]

    def predict(self, frame: np.ndarray, model=None) -> np.ndarray:
        """The model's output for every candidate pair at ``frame`` (one call of the model):
        the predicted utility, or with ``predict="pain"`` the utility less the pair's pleasure."""
        model = model or self.best_model()
        cases = self._cases
        k_s = self._k_s
        seen = self.view.sensors(frame)
        cases[:, :k_s] = seen
        if self.view.recall is not None:
            cases[:, k_s - 1] = self.view.recall(seen, self._pending[-1:], self.config.recall_steps,
                                                 self.config.recall_pain_ends)
        cases[:, k_s] = approach(frame, self.candidates[:, 0], self.candidates[:, 1])
        return model.fn(cases)[:, 0].astype(np.int64)

    def learn(self, deadline: float | None = None, count: int | None = None) -> int:
        """Tournaments on the memory: ``count`` (default tournaments_per_step), or with a
        ``deadline`` as many as fit until then (at least one); returns how many ran."""
        count = self.config.tournaments_per_step if count is None else count
        if self.config.tournaments_per_step == 0:
            deadline = None     # no tournament, also against a deadline (the models stay as born)
        errs = self.errors()
        self.scales()
        pop, rng, err_name = self.population, self.rng, self.config.error
        X, y = self.memory_cases()
        n = 0
        while True:
            if deadline is None:
                if n >= count:
                    break
            elif n and time.perf_counter() >= deadline:
                break
            idx = pop.select(rng)
            res = pop.replace(idx, [-float(errs[i]) for i in idx], rng)
            lose = res.losers
            new, w = model_fit([pop.individuals[lose[0]].fn, pop.individuals[lose[1]].fn], X, y,
                               err_name, self.config.regress, self._basis, self.config.loo,
                               self.features, self.gate)
            for j, (pos, e) in enumerate(zip(lose, new.tolist())):
                errs[pos] = e
                self._scales[pos] = w[j]
                pop.individuals[pos].fitness = -e
            n += 1
        self.tournaments += n
        return n

    # ---- one control step ---------------------------------------------------
    def _choose(self, obs: np.ndarray, u: list[float], positions) -> tuple[int, bool]:
        """The candidate driven at ``obs`` (its index) and whether it was explored; the models
        at ``positions`` predict (their mean), each scaled as it was fitted."""
        cfg = self.config
        pop = self.population.individuals
        # learning off: the random programs' raw outputs (fitting a and b would be learning)
        if cfg.learn:
            w = self.scales()[positions]
        else:
            w = np.zeros((len(positions), self.n_features + 2))
            w[:, -1] = 1.0
        out = np.stack([self.predict(obs, pop[i]) for i in positions])
        if self._plan_gate is not None:
            out = out * self._plan_gate(self._cases)
        cols = self._cases if self.features is None else self.features(self._cases)
        pred = predict_with(w, cols, out).mean(axis=0)
        pain = pred
        if cfg.predict == "pain":
            pred = pred + self._plan_pleasure
        if cfg.novelty > 0 and cfg.learn:
            pred = pred + cfg.novelty * self.memory.novelty_of(self._cases, cfg.novelty_radius)
        if cfg.roam > 0:
            pred = pred + cfg.roam * self.roam_gain()
        if cfg.turn_pay > 0:
            moves = self.candidate_moves()
            pred = pred + cfg.turn_pay * (
                self.odometry.novel_turn_gain(moves, cfg.bored_mm, cfg.turn_novel) if cfg.turn_novel
                else self.odometry.turn_gain(moves, cfg.bored_mm))
        self.last_plan = (pred, pain)   # what the planner ranked (scripts/diag_memory.py reads it)
        # best first; among equal predictions the more pleasant, then the first
        order = np.lexsort((np.arange(len(pred)), -self._cand_pleasure, -pred))
        if self._hurt and u[0] < cfg.explore_in_pain:
            return int(u[1] * len(order)), True
        explored = u[0] < cfg.explore
        top = min(cfg.explore_top, len(order))     # (drive "turn" has fewer candidates)
        return int(order[int(u[1] * top)] if explored else order[0]), explored

    def candidate_moves(self) -> np.ndarray:
        """The candidates' displacements over one control step (``candidate_moves``), made once."""
        if self._moves is None:
            full = getattr(self.env.unwrapped, "ticks_per_step", None)
            if not isinstance(full, int):
                raise ValueError("the memory learner's roam and turn_pay need an env with ticks_per_step")
            self._moves = candidate_moves(self.candidates, full // self.config.substeps)
        return self._moves

    def roam_gain(self) -> np.ndarray:
        """Per candidate, the mm its control step takes the body away from the centre of the
        robot's dead-reckoned recent track (Odometry.gain; MemoryConfig.roam pays for it)."""
        return self.odometry.gain(self.candidate_moves())

    def _remember(self, x: list[int], utility: int, painful: bool) -> None:
        """Queue an event; the one ``horizon`` steps back goes to the memory with its target:
        its utility plus the discounted utilities of the steps that followed it."""
        cfg = self.config
        self._pending.append((x, utility, painful))
        if len(self._pending) < cfg.horizon:
            return
        target, w, hurt = 0.0, 1.0, False
        for i, (xi, ui, pi) in enumerate(self._pending):
            target += w * ui
            if i and cfg.value_pleasure:
                target += w * cfg.value_pleasure * self._credit_of[(xi[self._k_s + 1], xi[self._k_s + 2])]
            w *= cfg.discount
            hurt = hurt or pi
        x0 = self._pending.pop(0)[0]
        target = int(round(target))
        self._ready.append((x0, target, hurt or target < cfg.pain_below))

    def _flush(self) -> None:
        """The period's events whose horizon has passed go to the memory (once per evaluation
        period, so that the models' errors are remade once per period)."""
        for x, y, p in self._ready:
            self.memory.add(np.asarray(x, dtype=np.int32), y, p)
        self._ready.clear()

    def _substep_ticks(self) -> int | None:
        """Ticks of one control step, or None when the env steps as it is (substeps 1)."""
        n = self.config.substeps
        if n == 1:
            return None
        full = getattr(self.env.unwrapped, "ticks_per_step", None)
        if not isinstance(full, int) or full % n:
            raise ValueError(f"the memory learner's {n} substeps need an env whose ticks per step "
                             f"divide by {n} (it has {full!r})")
        return full // n

    def step(self):
        """One evaluation period: ``substeps`` times plan, drive the chosen speeds and remember;
        then the matured events go to the memory and the period's tournaments run."""
        t0 = time.perf_counter()
        cfg, rng = self.config, self.rng
        unwrapped = self.env.unwrapped
        sub_ticks = self._substep_ticks()
        full_ticks = getattr(unwrapped, "ticks_per_step", None)
        before = obs = self.obs
        measure, utility_sum, bumps, dark = 0.0, 0, 0, 0.0
        terminated = truncated = False
        explored_any = False
        for k in range(cfg.substeps):
            u = rng.random(3).tolist()
            if cfg.learn:
                positions = np.argsort(self.errors(), kind="stable")[:cfg.plan_models].tolist()
            else:  # the control: a random initial model each step, never evolved
                positions = [int(u[2] * len(self.population))]
            c, explored = self._choose(obs, u, positions)
            explored_any = explored_any or explored
            x = self._cases[c].tolist()
            action = self.candidates[c].astype(np.float32)
            if sub_ticks is not None:
                unwrapped.ticks_per_step = sub_ticks
            try:
                after, _, terminated, truncated, info = self.env.step(action)
            finally:
                if sub_ticks is not None:
                    unwrapped.ticks_per_step = full_ticks
            after = np.asarray(after, dtype=np.int32)
            self.odometry.update(obs, after)
            ev = Evaluation(obs, after, action, info)
            reward, m, _ = self.task.observe(ev)
            measure += m
            bumps += int(info.get("bumps", 0))
            dark += float(info.get("dark_time", 0.0))
            if self._utility_of is None:
                if cfg.seen_pay and self.task.name == "wall":
                    reward = wall_seen_utility(self.task, ev, reward)
                utility = reward * UTILITY_SCALE.get(self.task.name, 1.0)
                if cfg.contact_pain and info.get("in_contact", False):
                    utility -= cfg.contact_pain
                if cfg.cell_pay and self.odometry.fresh:
                    utility += cfg.cell_pay
            else:
                utility = float(self._utility_of.fitness(ev))
            utility = int(round(utility))
            utility_sum += utility
            target = utility - int(self._cand_pleasure[c]) if cfg.predict == "pain" else utility
            self._hurt = ev.bumps > 0 or utility < cfg.pain_below
            self._remember(x, target, self._hurt)
            obs = after
            if terminated or truncated:
                break
        self._flush()
        if cfg.learn:
            deadline = t0 + cfg.step_budget_s if cfg.step_budget_s > 0 else None
            n_t = self.learn(deadline)
            self.tournaments_min = n_t if self.tournaments_min is None else min(self.tournaments_min, n_t)
            self.tournaments_max = max(self.tournaments_max, n_t)
        # the period's info as the measures' fallbacks read it (an env without counters)
        info = dict(info, bumps=bumps, dark_time=dark)
        mode = int(explored_any)
        if terminated or truncated:
            self._pending.clear()   # the next events do not follow these
            self.odometry.forget()
        self._finish_step(before, after, terminated, truncated, info, mode)
        self._win["counts"][mode] += 1
        self._count_measure(measure)
        self.worst_step_s = max(self.worst_step_s, time.perf_counter() - t0)
        return self.candidates[c].astype(np.float32), utility_sum, measure, info

    def tournaments_per_step(self) -> float:
        """Mean tournaments per control step so far."""
        return self.tournaments / max(1, self.evaluations)

    def report_lines(self) -> list[str]:
        """What ``cgps run`` prints about the learner after the windows."""
        return [f"memory learner: {len(self.population)} world models, memory {self.memory.n}/"
                f"{self.memory.size} events ({int(self.memory.painful[:self.memory.n].sum())} painful), "
                f"{self.tournaments} tournaments, {self.tournaments_per_step():.1f} per step "
                f"(min {self.tournaments_min}, max {self.tournaments_max}), "
                f"worst step {self.worst_step_s * 1000:.1f} ms of {self.eval_period * 1000:.0f} ms"]

    # ---- results ------------------------------------------------------------
    def best(self) -> dict[str, Any]:
        return {"world_model": self.best_model()}

    # ---- checkpoints -----------------------------------------------------
    def state_dict(self) -> dict[str, Any]:
        """Everything needed to go on exactly, JSON-able: the memory, the models, the env."""
        return {
            "learner": "memory",
            "version": STATE_VERSION,
            "task": self.task.name,
            "task_state": self.task.state_dict(),
            "seed": self.seed,
            "config": self.config.to_dict(),
            "population": self.population.state_dict(),
            "memory": self.memory.state_dict(),
            "evaluations": self.evaluations,
            "tournaments": self.tournaments,
            "hurt": self._hurt,
            "pending": {"X": [list(map(int, x)) for x, _, _ in self._pending],
                        "y": [int(y) for _, y, _ in self._pending],
                        "painful": [bool(p) for _, _, p in self._pending]},
            "odometry": self.odometry.state_dict(),
            **self._loop_state(),
        }

    @classmethod
    def from_state_dict(cls, env, d: dict[str, Any]) -> "MemoryLearner":
        """Rebuild a learner from ``state_dict()`` on ``env`` (its state is restored too)."""
        if d.get("learner") != "memory" or d.get("version") != STATE_VERSION:
            raise ValueError(f"not a memory learner state of version {STATE_VERSION}")
        self = cls(env, d["task"], MemoryConfig.from_dict(d["config"]), seed=d["seed"], _reset=False)
        self.task.load_state_dict(d["task_state"])
        self.population = Population.from_state_dict(d["population"])
        self.memory = Memory.from_state_dict(d["memory"], self.n_inputs)
        self._keep_lost(self.memory)
        self.evaluations = int(d["evaluations"])
        self.tournaments = int(d["tournaments"])
        self._hurt = bool(d["hurt"])
        pend = d["pending"]
        self._pending = [(list(map(int, x)), int(y), bool(p))
                         for x, y, p in zip(pend["X"], pend["y"], pend["painful"])]
        if "odometry" in d:
            self.odometry.load_state_dict(d["odometry"])
        self._load_loop_state(d)
        return self


# ---------------------------------------------------------------------------
# The checkpoint's schema (cgps.gp.checkpoint): a resumed file is checked field by field
# ---------------------------------------------------------------------------

def _config_ok(d) -> None:
    MemoryConfig.from_dict(d)


def _state_rules(d: dict, where: str) -> None:
    from ...gp import checkpoint as C

    m, size = d["memory"], d["config"]["memory_size"]
    n, k = m["n"], len(VIEWS[d["task"]].input_names)
    if m["size"] != size or n > size:
        C.fail(f"{where}.memory", f"{n} events in a memory of {m['size']} (config: {size})")
    if not len(m["X"]) == len(m["y"]) == len(m["painful"]) == n:
        C.fail(f"{where}.memory", f"X, y and painful must hold n = {n} events each")
    if any(len(x) != k for x in m["X"]):
        C.fail(f"{where}.memory.X", f"each event has {k} model inputs")
    if d["population"]["n_inputs"] != k or d["population"]["n_outputs"] != 1:
        C.fail(f"{where}.population", f"world models map {k} inputs to 1 output")
    p = d["pending"]
    if not len(p["X"]) == len(p["y"]) == len(p["painful"]) < d["config"]["horizon"]:
        C.fail(f"{where}.pending", "X, y and painful must hold the same number of events, "
                                   "fewer than the horizon")
    if any(len(x) != k for x in p["X"]):
        C.fail(f"{where}.pending.X", f"each event has {k} model inputs")
    if len(d["window_acc"]["counts"]) != len(MODES):
        C.fail(f"{where}.window_acc.counts", f"{len(MODES)} items expected")


def state_schema():
    """The schema of ``MemoryLearner.state_dict()`` (cgps.gp.checkpoint.validate checks a file with it)."""
    from ...gp import checkpoint as C

    i32 = C.Int(-(2**31), 2**31 - 1)
    return C.Dict({
        "learner": C.Const("memory"),
        "version": C.Const(STATE_VERSION),
        "task": C.Str(tuple(VIEWS)),
        "task_state": C.AnyDict(),
        "seed": C.Int(0, 2**63),
        "config": C.Custom(_config_ok),
        "population": C.POPULATION_STATE,
        "memory": C.Dict({"size": C.Int(4, 1 << 20), "pain_share": C.Float(0.0, 1.0), "n": C.COUNT,
                          "added": C.COUNT, "version": C.COUNT, "X": C.List(C.List(i32, 1, 8)),
                          "y": C.List(C.Int(-(2**62), 2**62)), "painful": C.List(C.Bool())}),
        "evaluations": C.COUNT,
        "tournaments": C.COUNT,
        "hurt": C.Bool(),
        "pending": C.Dict({"X": C.List(C.List(i32, 1, 8)), "y": C.List(C.Int(-(2**62), 2**62)),
                           "painful": C.List(C.Bool())}),
        "odometry": C.Dict(odometry_fields()),
        "windows": C.List(C.Dict({"start_cycle": C.Int(-(2**62), 2**62), "measure": C.NUMBER,
                                  "secondary": C.NUMBER, "primitive_share": C.List(C.Float(0.0, 1.0), 0, 2),
                                  "measures": C.AnyDict()}, optional=("measures",))),
        "window_acc": C.Dict({"measure": C.NUMBER, "secondary": C.NUMBER,
                              "counts": C.List(C.COUNT, 1, 8)}),
        "cycle_acc": C.NUMBER,
        "counter": C.AnyDict(),
        "obs": C.List(i32, 1, 256),
        "rng": C.RNG_STATE,
        "env": C.AnyDict(),
    }, optional=("odometry",), then=_state_rules)
