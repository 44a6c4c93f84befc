"""Adaptation against controls: collisions after a change of the world, learning robot vs frozen, fresh, unchanged.

The paper: "When the robot is placed into a different environment, it takes
about two additional minutes until it has adapted its behavior, e.g., by
adjusting to new reflection properties of the walls".  Each seed learns
collision avoidance for ``cycles`` cycles; the learned state is then copied
into robots that each run ``after_cycles`` more cycles:

- per change (``Change``: a lift to another arena, obstacles moved, or a
  sensor fault):
  - ``learning``: the learned robot after the change, learning on;
  - ``frozen``: the same robot after the change, learning off;
  - ``fresh``: random initial programs put into the changed world, learning on;
- once per seed, the references without a change:
  - ``unchanged``: the learned robot, learning on, with no change at all;
  - ``unchanged_frozen``: the same, learning off (the recovery rule's null check).

results.json gives their collisions per window (docs/design.md's honest
collisions), their medians over seeds, the paired comparison of the
learning robot with the frozen one, and what the learning robot's
populations did after the change (tournaments, diversity).

The recovery rule (``recovery``), counted only for seeds whose robot had
``learned`` before the change: the change *disrupted* a run if the frozen
robot (the same programs, unable to adapt) is above the class rule's
collision bound in the first window after it; a disrupted run *recovered*
at the first cycle from which its robot holds the bound for a whole window
(sliding by ADAPT_STEP).  A run the change did not disrupt has nothing to
recover from and is not counted (the old rule said such runs "recovered in 0
cycles", and did so with nothing changed at all); the same rule applied to
the no-change pair (``unchanged`` / ``unchanged_frozen``) shows how often it
fires by chance.
"""

from __future__ import annotations

import copy
import time
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np

from . import paper
from .controller import TOURNAMENT_SIZE, ControllerConfig, OnlineController, env_eval_period, make_env
from .measures import MEASURES, ClassRule, classify

#: The obstacle moves of ``move`` with no moves given (index, dx mm, dy mm), made together.
ADAPT_MOVES = ((0, 0.0, 120.0), (1, 0.0, -100.0))
#: The changes ``reproduce adapt`` makes by default: the paper's own example, new
#: reflection properties of the walls, twice: the same room with black walls (the
#: black arena, reflectivity 0.2: the one of these that disrupts a robot learned on
#: white walls, docs/results.md "Adaptation, session 5") and another room with grey
#: ones (reflectivity 0.35-0.5); and obstacles moved in the learning arena.
DEFAULT_CHANGES = ("lift:black", "lift:grey", "move")
#: Sliding-window step (cycles) when looking for the recovery after a change.
ADAPT_STEP = 10
#: Cycles run after each change, by each robot.
AFTER_CYCLES = 300
#: The robots compared after a change, and the two references without one.
CHANGE_ARMS = ("learning", "frozen", "fresh")
REFERENCE_ARMS = ("unchanged", "unchanged_frozen")
ARMS = CHANGE_ARMS + REFERENCE_ARMS
#: Seed offset of the fresh robot's random programs (a different draw from the learned one's).
FRESH_SEED_OFFSET = 100_000
#: Sensor frames kept, spread over the learning run and over the learning robot's run after a
#: change, to probe the populations' behavioural diversity (``diversity``).
PROBE_FRAMES = 50
#: What a change spec may name (``parse_change``).
CHANGE_KINDS = ("lift", "move", "fault")
CHANGE_SPEC = ("lift:ARENA | move | move:I:DX:DY[,I:DX:DY...] (obstacle index or name, mm) | "
               "fault:SENSOR=KIND[,SENSOR=KIND...] (ir0..ir7, amb0..amb7; dead, stuck, noisy, mirrored)")


@dataclass(frozen=True)
class Change:
    """One change of the world after learning: ``lift`` to ``arena``, ``move`` obstacles, or sensor ``faults``."""

    kind: str
    arena: str | None = None
    moves: tuple[tuple[Any, float, float], ...] = ()
    faults: dict = field(default_factory=dict)

    def __post_init__(self):
        if self.kind not in CHANGE_KINDS:
            raise ValueError(f"change kind must be one of {', '.join(CHANGE_KINDS)}, got {self.kind!r}")
        if self.kind == "lift" and not self.arena:
            raise ValueError("a lift needs the arena to lift to")
        if self.kind == "move" and not self.moves:
            raise ValueError("a move needs at least one obstacle move")
        if self.kind == "fault":
            from cgps_sim.faults import parse_faults

            if not self.faults:
                raise ValueError("a fault change needs at least one sensor fault")
            parse_faults(self.faults)

    @property
    def label(self) -> str:
        if self.kind == "lift":
            return f"lift to {self.arena}"
        if self.kind == "move":
            return "move obstacles " + ", ".join(f"{i} by ({dx:+.0f}, {dy:+.0f}) mm" for i, dx, dy in self.moves)
        from cgps_sim.frame import PROXIMITY_NAMES

        kinds = {s: f["kind"] if isinstance(f, dict) else f for s, f in self.faults.items()}
        if len(set(kinds.values())) == 1 and sorted(kinds) == sorted(PROXIMITY_NAMES):
            return f"sensor fault ir0-ir7 {next(iter(kinds.values()))}"  # e.g. the whole wiring mirrored
        return "sensor fault " + ", ".join(f"{s} {k}" for s, k in kinds.items())

    def to_dict(self) -> dict[str, Any]:
        return {"kind": self.kind, "arena": self.arena, "moves": [list(m) for m in self.moves],
                "faults": dict(self.faults)}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> "Change":
        if not isinstance(d, dict) or "kind" not in d:
            raise ValueError(f"a change is a dict with a 'kind', got {d!r}")
        unknown = sorted(set(d) - {"kind", "arena", "moves", "faults"})
        if unknown:
            raise ValueError(f"change: unknown field {unknown[0]!r} (allowed: kind, arena, moves, faults)")
        moves = d.get("moves") or ()
        try:
            moves = tuple((m[0], float(m[1]), float(m[2])) for m in moves)
        except (TypeError, ValueError, IndexError):
            raise ValueError(f"change: moves must be [obstacle, dx_mm, dy_mm] triples, got {d.get('moves')!r}") \
                from None
        return cls(str(d["kind"]), d.get("arena"), moves, dict(d.get("faults") or {}))

    def check(self, arena: str) -> None:
        """Refuse (ValueError) a change that cannot be made after learning in ``arena``."""
        from cgps_sim.arena import load_arena

        if self.kind == "lift":
            load_arena(self.arena)  # a name or a JSON file the sim accepts
        elif self.kind == "move":
            a = load_arena(arena)
            for i, _, _ in self.moves:
                try:
                    a.solid_index(i)
                except (KeyError, IndexError) as e:
                    raise ValueError(f"move: {e.args[0]}") from None

    def apply(self, ctrl) -> None:
        """Make the change under the running robot ``ctrl``."""
        if self.kind == "lift":
            ctrl.lift_to(self.arena)
        elif self.kind == "move":
            for i, dx, dy in self.moves:
                try:
                    ctrl.move_obstacle(i, dx, dy)
                except ValueError:  # it would land on the robot: move it the other way
                    ctrl.move_obstacle(i, -dx, -dy)
        else:
            u = ctrl.env.unwrapped
            now = float(u.ticks) * float(u.tick_s)  # the env's time since its reset: from now on
            new = {s: {"kind": f["kind"] if isinstance(f, dict) else f, "at_s": now}
                   for s, f in self.faults.items()}
            u.set_faults(dict(u.faults, **new))


def _index(s: str):
    try:
        return int(s)
    except ValueError:
        return s


def parse_change(spec: str) -> Change:
    """A change from its spec (CHANGE_SPEC): ``lift:grey``, ``move``, ``move:0:0:120,1:0:-100``, ``fault:ir3=dead``."""
    if not isinstance(spec, str) or not spec:
        raise ValueError(f"a change is {CHANGE_SPEC}; got {spec!r}")
    kind, _, rest = spec.partition(":")
    if kind == "lift":
        if not rest:
            raise ValueError(f"change {spec!r}: give the arena, lift:ARENA")
        return Change("lift", arena=rest)
    if kind == "move":
        if not rest:
            return Change("move", moves=ADAPT_MOVES)
        moves = []
        for part in rest.split(","):
            bits = part.split(":")
            try:
                if len(bits) != 3 or not bits[0]:
                    raise ValueError
                moves.append((_index(bits[0]), float(bits[1]), float(bits[2])))
            except ValueError:
                raise ValueError(f"change {spec!r}: a move is I:DX:DY (obstacle, mm, mm), got {part!r}") from None
            if not all(np.isfinite(moves[-1][1:])):
                raise ValueError(f"change {spec!r}: a move's mm must be finite, got {part!r}")
        return Change("move", moves=tuple(moves))
    if kind == "fault":
        faults = {}
        for part in rest.split(","):
            name, eq, k = part.partition("=")
            if not eq or not name or not k:
                raise ValueError(f"change {spec!r}: a fault is SENSOR=KIND, got {part!r}")
            if name in faults:
                raise ValueError(f"change {spec!r}: {name} has a fault already")
            faults[name] = k
        return Change("fault", faults=faults)
    raise ValueError(f"unknown change {spec!r}; a change is {CHANGE_SPEC}")


def as_changes(changes) -> tuple[Change, ...]:
    """Changes from specs (str), dicts (results.json's) or Change objects; None: DEFAULT_CHANGES."""
    if changes is None:
        changes = DEFAULT_CHANGES
    if isinstance(changes, (str, dict, Change)):
        changes = [changes]
    out = []
    for c in changes:
        if isinstance(c, Change):
            out.append(c)
        elif isinstance(c, str):
            out.append(parse_change(c))
        else:
            out.append(Change.from_dict(c))
    if not out:
        raise ValueError("the adapt protocol needs at least one change")
    labels = [c.label for c in out]
    for lb in labels:
        if labels.count(lb) > 1:
            raise ValueError(f"change {lb!r} given twice")
    return tuple(out)


# ---------------------------------------------------------------------------
# One seed
# ---------------------------------------------------------------------------

class _Tally:
    """The honest measures (cgps.robot.measures.MEASURES) of a robot cycle by cycle, from its
    counter, whatever windows the controller closes (and so resets the counter) meanwhile."""

    def __init__(self, ctrl: OnlineController):
        self.ctrl = ctrl
        self.n = len(ctrl.windows)
        self.mark = dict(ctrl.counter.state_dict()["acc"])

    def step(self) -> dict[str, float]:
        """What the robot did since the last call."""
        now = dict(self.ctrl.counter.state_dict()["acc"])
        if len(self.ctrl.windows) > self.n:  # a window closed: it took the counter up to then
            closed = self.ctrl.windows[-1].measures
            d = {k: closed[k] - self.mark.get(k, 0.0) + now[k] for k in MEASURES}
            self.n = len(self.ctrl.windows)
        else:
            d = {k: now[k] - self.mark.get(k, 0.0) for k in MEASURES}
        self.mark = now
        return d


def _per_cycle(ctrl: OnlineController, cycles: int, frames: list | None = None,
               tournaments: list | None = None, each=None, window: int | None = None,
               measures: list | None = None) -> list[float]:
    """Run ``cycles`` cycles; the collisions of each (the env's honest counter).

    ``frames``: gets PROBE_FRAMES sensor frames spread over the run;
    ``tournaments``: gets each population's settled tournaments so far after every cycle;
    ``each()``: called after every cycle; ``measures``: gets the honest measures of every
    ``window`` cycles.
    """
    out = []
    tally = _Tally(ctrl)
    acc = dict.fromkeys(MEASURES, 0.0)
    every = max(1, cycles // PROBE_FRAMES)
    for k in range(cycles):
        ctrl.run(1)
        d = tally.step()
        out.append(round(d["collisions"], 6))
        if frames is not None and (k + 1) % every == 0 and len(frames) < PROBE_FRAMES:
            frames.append(ctrl.obs.copy())
        if tournaments is not None:
            tournaments.append([p.tournaments for p in _pops(ctrl)])
        if each is not None:
            each()
        if measures is not None:
            for m in MEASURES:
                acc[m] += d[m]
            if (k + 1) % window == 0:
                measures.append({m: round(v, 6) for m, v in acc.items()})
                acc = dict.fromkeys(MEASURES, 0.0)
    return out


def _pops(ctrl: OnlineController) -> list:
    return list(ctrl.populations) + [ctrl.select_population]


def _signatures(ctrl: OnlineController, frames: Sequence[np.ndarray]):
    """Per population, a function individual -> its behaviour on ``frames`` (the motor commands it
    gives on each; SELECT ACTION: the primitive it picks, with the primitives' last fitness)."""
    out = []
    for prim in ctrl.primitives:
        def sig(ind, prim=prim):
            return tuple(tuple(int(v) for v in prim.action(ind.fn(prim.inputs(f)))) for f in frames)
        out.append(sig)
    sel = ctrl.selector
    fits = list(ctrl.last_fitness)
    out.append(lambda ind: tuple(sel.choose(ind.fn(sel.inputs(f, fits))) for f in frames))
    return out


def _names(ctrl: OnlineController) -> list[str]:
    return [p.name for p in ctrl.primitives] + [ctrl.selector.name]


def diversity(ctrl: OnlineController, frames: Sequence[np.ndarray]) -> dict[str, dict[str, int]]:
    """Per population: its distinct programs, and its distinct behaviours on ``frames``: classes
    of individuals that give the same motor commands (SELECT ACTION: the same choices) on every
    frame.  1 behaviour: the population has converged, whatever its programs look like."""
    out = {}
    for name, pop, sig in zip(_names(ctrl), _pops(ctrl), _signatures(ctrl, frames)):
        out[name] = {"programs": len({ind.program.words.tobytes() for ind in pop.individuals}),
                     "behaviours": len({sig(ind) for ind in pop.individuals})}
    return out


class _Births:
    """Counts, per population and window, the children born and the *novel* ones: those that
    behave (on the probe frames) unlike both their parents and unlike every individual of the
    population at the change.  After convergence only novel children can make the learning
    robot act otherwise than its frozen twin."""

    def __init__(self, ctrl: OnlineController, frames: Sequence[np.ndarray], window: int):
        self.ctrl, self.window = ctrl, window
        self.sigs = _signatures(ctrl, frames)
        self.known = [{ind.id: sig(ind) for ind in pop.individuals} for pop, sig in zip(_pops(ctrl), self.sigs)]
        self.old = [set(k.values()) for k in self.known]
        self.next_id = [pop.next_id for pop in _pops(ctrl)]
        self.births: list[list[int]] = []
        self.novel: list[list[int]] = []
        self._cycles = 0

    def __call__(self) -> None:
        if self._cycles % self.window == 0:
            self.births.append([0] * len(self.known))
            self.novel.append([0] * len(self.known))
        self._cycles += 1
        for k, (pop, sig) in enumerate(zip(_pops(self.ctrl), self.sigs)):
            if pop.next_id == self.next_id[k]:
                continue
            for ind in pop.individuals:
                if ind.id >= self.next_id[k] and ind.id not in self.known[k]:
                    s = sig(ind)
                    self.known[k][ind.id] = s
                    self.births[-1][k] += 1
                    parents = {self.known[k].get(i) for i in ind.parents}
                    self.novel[-1][k] += s not in parents and s not in self.old[k]
            self.next_id[k] = pop.next_id


def _windows(pc: Sequence[float], window: int) -> list[float]:
    return [float(np.sum(pc[i:i + window])) for i in range(0, len(pc) - window + 1, window)]


def recovery(pc: Sequence[float], reference: Sequence[float], window: int, bound: float) -> dict[str, Any]:
    """The recovery rule for one run: ``pc`` the robot's collisions per cycle after the change,
    ``reference`` the frozen twin's.  ``disrupted``: the twin is above ``bound`` in the first
    window; ``cycles``: for a disrupted run, the first cycle from which ``pc`` holds the bound
    for a whole window (None: never within the run, or not disrupted)."""
    disrupted = float(np.sum(reference[:window])) > bound
    at = None
    if disrupted:
        for off in range(0, len(pc) - window + 1, ADAPT_STEP):
            if float(np.sum(pc[off:off + window])) <= bound:
                at = off
                break
    return {"disrupted": bool(disrupted), "cycles": at}


def _restore(env, state: dict, learn: bool = True) -> OnlineController:
    d = copy.deepcopy(state)
    if not learn:
        d["config"]["learn"] = False
    return OnlineController.from_state_dict(env, d)


def _arm(ctrl: OnlineController, after_cycles: int, window: int, rule: ClassRule, **kw) -> dict[str, Any]:
    """Run one robot after the change: its collisions per cycle, honest measures and class per window."""
    ms: list = []
    pc = _per_cycle(ctrl, after_cycles, window=window, measures=ms, **kw)
    return {"per_cycle": pc, "measures": ms,
            "classes": [classify("avoid", [m], ctrl.window_seconds, rule) for m in ms]}


def adapt_one(seed: int, cycles: int, arena: str, config: dict, changes: Sequence[dict] | None = None,
              after_cycles: int = AFTER_CYCLES) -> dict[str, Any]:
    """One seed: learn, then the references and each change with its three robots
    (picklable arguments, JSON-able result)."""
    t0 = time.perf_counter()
    changes = as_changes(changes)
    cfg = ControllerConfig.from_dict(config)
    env = make_env(arena)
    rule = ClassRule()
    try:
        ctrl = OnlineController(env, "avoid", cfg, seed=seed)
        before_frames: list = []
        _per_cycle(ctrl, cycles, before_frames)
        window = ctrl.config.window_cycles
        before = ctrl.windows[-1].measures if ctrl.windows else None
        learned = before is not None and classify("avoid", [before], ctrl.window_seconds, rule) == "learned"
        state = ctrl.state_dict()
        names = _names(ctrl)
        at_change = [p.tournaments for p in _pops(ctrl)]
        ref = {"unchanged": _arm(_restore(env, state), after_cycles, window, rule),
               "unchanged_frozen": _arm(_restore(env, state, learn=False), after_cycles, window, rule)}
        null = recovery(ref["unchanged"]["per_cycle"], ref["unchanged_frozen"]["per_cycle"], window,
                        rule.avoid_max_collisions)
        events = []
        for change in changes:
            arms = {}
            frames: list = []
            c = _restore(env, state, learn=False)
            change.apply(c)
            arms["frozen"] = _arm(c, after_cycles, window, rule, frames=frames)
            probe = before_frames + frames  # the situations of both worlds (the new one as the frozen robot met it)
            tourn: list = []
            c = _restore(env, state)
            change.apply(c)
            births = _Births(c, probe, window)
            arms["learning"] = _arm(c, after_cycles, window, rule, tournaments=tourn, each=births)
            learner = c
            c = _restore(env, state)  # the changed world is the learned one's
            change.apply(c)
            fresh = OnlineController(env, "avoid", cfg, seed=seed + FRESH_SEED_OFFSET, _reset=False)
            fresh.obs, fresh.counter = c.obs, c.counter
            arms["fresh"] = _arm(fresh, after_cycles, window, rule)
            gp = {"populations": names,
                  "tournaments_per_window": [
                      [t - a for t, a in zip(tourn[i + window - 1], tourn[i - 1] if i else at_change)]
                      for i in range(0, len(tourn) - window + 1, window)],
                  "births_per_window": births.births, "novel_births_per_window": births.novel,
                  "diversity_at_change": diversity(ctrl, probe),  # ctrl: as it was at the change
                  "diversity_end": diversity(learner, probe),
                  "born_after_change": {n: sum(ind.born > t for ind in pop.individuals)
                                        for n, pop, t in zip(names, _pops(learner), at_change)}}
            rec = {arm: recovery(arms[arm]["per_cycle"], arms["frozen"]["per_cycle"], window,
                                 rule.avoid_max_collisions) for arm in CHANGE_ARMS}
            events.append({"event": change.label, "change": change.to_dict(),
                           "per_cycle": {a: arms[a]["per_cycle"] for a in CHANGE_ARMS},
                           "windows": {a: _windows(arms[a]["per_cycle"], window) for a in CHANGE_ARMS},
                           "measures": {a: arms[a]["measures"] for a in CHANGE_ARMS},
                           "classes": {a: arms[a]["classes"] for a in CHANGE_ARMS},
                           "recovery": rec if learned else None, "gp": gp})
        return {"seed": seed, "learned_before": learned, "before": before, "events": events,
                "reference": {"per_cycle": {a: ref[a]["per_cycle"] for a in REFERENCE_ARMS},
                              "windows": {a: _windows(ref[a]["per_cycle"], window) for a in REFERENCE_ARMS},
                              "measures": {a: ref[a]["measures"] for a in REFERENCE_ARMS},
                              "classes": {a: ref[a]["classes"] for a in REFERENCE_ARMS},
                              "recovery": null if learned else None},
                "wall_seconds": time.perf_counter() - t0}
    finally:
        env.close()


def _adapt_star(args):
    return adapt_one(*args)


def reproduce_adapt(*, runs: int = 12, cycles: int = paper.CYCLES, seed: int = 0, arena: str = "default",
                    jobs: int = 2, executor: str = "local", scheduler: str | None = None,
                    config: ControllerConfig | None = None, show_progress: bool = True,
                    changes=None, after_cycles: int = AFTER_CYCLES):
    """The adaptation protocol over ``runs`` seeds; (results dict, raw runs).

    ``changes``: specs (``parse_change``), dicts or Change objects (None: DEFAULT_CHANGES).
    """
    import concurrent.futures as cf
    import multiprocessing as mp

    changes = as_changes(changes)
    for c in changes:
        c.check(arena)
    if not isinstance(after_cycles, int) or isinstance(after_cycles, bool):
        raise ValueError(f"after_cycles must be an int, got {after_cycles!r}")
    cconf = ControllerConfig.for_task("avoid", config)
    if after_cycles < cconf.window_cycles:
        raise ValueError(f"after_cycles must be at least one window ({cconf.window_cycles} cycles), "
                         f"got {after_cycles}")
    if executor != "local":
        raise ValueError(f"the adapt protocol runs on local processes only, not the {executor!r} executor")
    cd = [c.to_dict() for c in changes]
    args = [(s, cycles, arena, cconf.to_dict(), cd, after_cycles) for s in range(seed, seed + runs)]
    t0 = time.perf_counter()
    if jobs <= 1 or runs == 1:
        raw = [_adapt_star(a) for a in args]
    else:
        with cf.ProcessPoolExecutor(max_workers=jobs, mp_context=mp.get_context("spawn")) as pool:
            raw = list(pool.map(_adapt_star, args))
    env = make_env(arena)
    cycle_s = TOURNAMENT_SIZE * env_eval_period(env)
    env.close()
    meta = {"cycle_s": cycle_s, "arena": arena, "changes": cd, "seed": seed, "cycles_learned": cycles,
            "after_cycles": after_cycles, "controller": cconf.to_dict(), "jobs": jobs,
            "wall_seconds": round(time.perf_counter() - t0, 2), "seeds": [r["seed"] for r in raw],
            "recovery_rule": RECOVERY_RULE.format(step=ADAPT_STEP, bound=ClassRule().avoid_max_collisions)}
    return summarize_adapt(raw, meta), raw


RECOVERY_RULE = ("counted only for runs learned before the change; disrupted: the frozen robot has more than "
                 "{bound:g} collisions in the first window after the change; recovered: the first cycle "
                 "(step {step}) from which the robot holds {bound:g} or fewer for a whole window")


def _med(arr: np.ndarray, rows: list[int]) -> list[float] | None:
    return np.median(arr[rows], axis=0).tolist() if rows else None


def _sliding(pcs: list[Sequence[float]], window: int) -> dict[str, list]:
    """The median over runs of the collisions in the last ``window`` cycles, every ADAPT_STEP cycles."""
    cs = [np.concatenate([[0.0], np.cumsum(np.asarray(pc, dtype=float))]) for pc in pcs]
    ends = np.arange(window, min(len(c) for c in cs), ADAPT_STEP)
    if ends.size == 0:
        return {"ends": [], "median": []}
    return {"ends": ends.tolist(), "median": np.median([c[ends] - c[ends - window] for c in cs], axis=0).tolist()}


def _arm_summary(recs: list[dict], arm: str, learned: list[int], window: int) -> dict[str, Any]:
    """One robot's figures over the runs: collisions per window (every run, median, median of the
    learned runs), the median of every honest measure and the runs of each class, per window."""
    per = [r["windows"][arm] for r in recs]
    arr = np.asarray(per, dtype=float)
    out = {"per_run": per, "median": np.median(arr, axis=0).tolist(), "median_learned": _med(arr, learned)}
    if all("per_cycle" in r for r in recs) and recs:
        out["sliding"] = _sliding([r["per_cycle"][arm] for r in recs], window)
    if all("measures" in r for r in recs):
        ms = [r["measures"][arm] for r in recs]
        out["measures_median"] = {m: np.median([[w[m] for w in run] for run in ms], axis=0).round(3).tolist()
                                  for m in ("collisions", "contact_s", "mm_travelled")}
        cl = [r["classes"][arm] for r in recs]
        out["classes"] = cl
        out["class_counts"] = {c: [sum(run[j] == c for run in cl) for j in range(len(cl[0]))]
                               for c in ("learned", "parked", "not_learned")}
    return out


def _rec_summary(recs: list[dict | None]) -> dict[str, Any]:
    """How many of the learned runs were disrupted, recovered, and the median recovery cycle."""
    recs = [r for r in recs if r is not None]
    dis = [r for r in recs if r["disrupted"]]
    ok = [r["cycles"] for r in dis if r["cycles"] is not None]
    return {"learned_runs": len(recs), "disrupted_runs": len(dis), "recovered_runs": len(ok),
            "cycles": [r["cycles"] for r in dis],
            "median_cycles": float(np.median(ok)) if ok else None}


def _fewer_more(learning: np.ndarray, other: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """How many runs (rows; per column where there are columns) the learning robot had fewer
    collisions in than ``other``, and how many more (ties count in neither)."""
    return (learning < other).sum(axis=0), (learning > other).sum(axis=0)


def _first_window(arms: dict[str, dict], rows: list[int]) -> dict[str, Any] | None:
    """Over the runs ``rows``: each change robot's median collisions in the first window after the
    change, and how many of them the learning robot had fewer / more of than its frozen twin."""
    if not rows:
        return None
    first = {a: np.asarray(arms[a]["per_run"], dtype=float)[rows, 0] for a in CHANGE_ARMS}
    fewer, more = _fewer_more(first["learning"], first["frozen"])
    return {"runs": len(rows), **{a: float(np.median(v)) for a, v in first.items()},
            "fewer_than_frozen": int(fewer), "more_than_frozen": int(more)}


def _whole_run(arms: dict[str, dict]) -> dict[str, Any]:
    """Every run's collisions over the whole time after the change: the mean over runs per robot
    (a median hides the runs where one robot stays pressed for good), and how many runs the
    learning robot had fewer / more of than its frozen twin."""
    tot = {a: np.asarray(arms[a]["per_run"], dtype=float).sum(axis=1) for a in CHANGE_ARMS}
    fewer, more = _fewer_more(tot["learning"], tot["frozen"])
    return {**{a: round(float(v.mean()), 2) for a, v in tot.items()},
            "fewer_than_frozen": int(fewer), "more_than_frozen": int(more)}


def _class_recovery(arms: dict[str, dict], learned: list[int], window: int) -> dict[str, Any] | None:
    """The recovery rule by the class rule, window by window, for the runs ``learned`` before the
    change: *disrupted* if the frozen twin is not ``learned`` (few collisions while moving) in the
    first window after it; *recovered* at the first window a robot is ``learned`` in.  It sees
    what the collision rule cannot: a change after which the robot stops or circles on one spot
    without touching anything."""
    if not all("classes" in arms[a] for a in CHANGE_ARMS):
        return None
    dis = [i for i in learned if arms["frozen"]["classes"][i][0] != "learned"]
    out: dict[str, Any] = {"learned_runs": len(learned), "disrupted_runs": len(dis)}
    for a in CHANGE_ARMS:
        at = [next((j * window for j, c in enumerate(arms[a]["classes"][i]) if c == "learned"), None) for i in dis]
        ok = [c for c in at if c is not None]
        out[a] = {"recovered_runs": len(ok), "cycles": at, "median_cycles": float(np.median(ok)) if ok else None}
    return out


def summary_rows(results: dict[str, Any]) -> list[dict[str, Any]]:
    """One row per change: the median collisions of every robot in the first window after it (all
    runs) and the runs ``learned`` (the class rule: few collisions, moving) in it, the learned runs
    it disrupted and how many of them the learning robot recovered (and the
    frozen one: a disruption can pass by itself), the first window over the disrupted runs alone."""
    rows = []
    for ev in results["events"]:
        arms, rec = ev["arms"], ev["recovery"]
        rows.append({"event": ev["event"], **{a: arms[a]["median"][0] for a in ARMS},
                     "learned_first": {a: arms[a]["class_counts"]["learned"][0] if "class_counts" in arms[a]
                                       else None for a in ARMS},
                     "learned_runs": rec["learning"]["learned_runs"],
                     "disrupted_runs": rec["learning"]["disrupted_runs"],
                     "recovered_runs": rec["learning"]["recovered_runs"],
                     "median_cycles": rec["learning"]["median_cycles"],
                     "frozen_recovered_runs": rec["frozen"]["recovered_runs"],
                     "fresh_recovered_runs": rec["fresh"]["recovered_runs"],
                     "beats_both": ev["beats_frozen_and_fresh"][0],
                     "disrupted_first_window": ev.get("disrupted_first_window"),
                     "whole_run": ev.get("whole_run"), "class_recovery": ev.get("class_recovery")})
    return rows


def summarize_adapt(raw: list[dict], config: dict) -> dict[str, Any]:
    """results.json of ``reproduce adapt``: per change, collisions per window after it, per robot."""
    window = config["controller"]["window_cycles"]
    learned = [i for i, r in enumerate(raw) if r["learned_before"]]
    ref = {}
    for arm in REFERENCE_ARMS:
        ref[arm] = _arm_summary([r["reference"] for r in raw], arm, learned, window)
    events = []
    for k, ev in enumerate(raw[0]["events"]):
        arms = {}
        for arm in CHANGE_ARMS:
            arms[arm] = _arm_summary([r["events"][k] for r in raw], arm, learned, window)
        arms.update(ref)
        n_win = len(arms["learning"]["median"])
        lrn = np.asarray(arms["learning"]["per_run"], dtype=float)
        paired = {}
        for other in ("frozen", "fresh"):
            fewer, more = _fewer_more(lrn, np.asarray(arms[other]["per_run"], dtype=float))
            paired[other] = {"fewer": fewer.tolist(), "more": more.tolist()}
        beats = [bool(arms["learning"]["median"][j] < arms["frozen"]["median"][j]
                      and arms["learning"]["median"][j] < arms["fresh"]["median"][j]) for j in range(n_win)]
        gp = [r["events"][k]["gp"] for r in raw]
        names = gp[0]["populations"]
        gsum = {"populations": names,
                "tournaments_per_window_median": np.median(
                    [g["tournaments_per_window"] for g in gp], axis=0).tolist(),
                **{f"{what}_median": {n: {m: float(np.median([g[what][n][m] for g in gp]))
                                          for m in ("programs", "behaviours")} for n in names}
                   for what in ("diversity_at_change", "diversity_end")},
                "births_per_window_total": np.sum([g["births_per_window"] for g in gp], axis=0).tolist(),
                "novel_births_per_window_total": np.sum([g["novel_births_per_window"] for g in gp],
                                                        axis=0).tolist(),
                "born_after_change_median": {n: float(np.median([g["born_after_change"][n] for g in gp]))
                                             for n in names}}
        dis = [i for i in learned if raw[i]["events"][k]["recovery"]
               and raw[i]["events"][k]["recovery"]["learning"]["disrupted"]]
        events.append({
            "event": ev["event"], "change": ev["change"], "arms": arms,
            "disrupted_seeds": [raw[i]["seed"] for i in dis],
            "disrupted_first_window": _first_window(arms, dis),
            "whole_run": _whole_run(arms),
            "class_recovery": _class_recovery(arms, learned, window),
            "windows_after": [i * window for i in range(n_win)],
            "paired_learning_vs": paired,
            "beats_frozen_and_fresh": beats,
            "recovery": {arm: _rec_summary([raw[i]["events"][k]["recovery"][arm] if raw[i]["events"][k]["recovery"]
                                            else None for i in learned]) for arm in CHANGE_ARMS},
            "gp": gsum,
        })
    null = _rec_summary([raw[i]["reference"]["recovery"] for i in learned])
    return {"task": "adapt", "metric": "collisions", "runs": len(raw), "learned_runs": len(learned),
            "learned_seeds": [raw[i]["seed"] for i in learned], "events": events,
            "no_change_recovery": null, "bound": ClassRule().avoid_max_collisions,
            "paper_seconds": paper.ADAPT_SECONDS, "config": config,
            "before": [r["before"] for r in raw]}
