"""The paper's experimental protocol: several seeded runs per task, in parallel, summarised.

"For every task six experiments were done, the best and the worst have not
been counted" (paper, Performance of the system).  A run is one robot
learning from random programs for ``cycles`` tournament cycles; its measure
is taken per window of 100 cycles.  The rows of the paper's tables are the
windows that start at cycle 0, 100, ..., 1000, so a run of "1000 cycles"
goes on for one more window (1100 cycles) to fill the last row.

Runs go to local processes (the default), to the calling process
(``jobs=1``), or to a Dask distributed cluster (``executor="dask"``).
"""

from __future__ import annotations

import concurrent.futures as cf
import dataclasses
import multiprocessing as mp
import time
from dataclasses import dataclass, field
from typing import Any, Callable, Sequence

import numpy as np

from . import paper
from .controller import (TOURNAMENT_SIZE, WINDOW_CYCLES, ControllerConfig, OnlineController,
                         make_env)
from .measures import MEASURES, RESULT_NAMES, ClassRule, CycleMeasures, classify
from .tasks import TASKS, get_task

#: Bootstrap resamples for the 95 % interval of a median (``median_ci``).
BOOTSTRAP_RESAMPLES = 2000


def _online_learner(env, task, config: dict, seed: int):
    return OnlineController(env, task, ControllerConfig.from_dict(config), seed=seed)


#: The learners a run spec can name: a factory (env, task, config dict, seed)
#: -> an object with ``run(cycles, callback)``, ``cycle``, ``windows`` (Window
#: records with ``measures``), ``primitives``, ``trace``, ``sim_seconds``,
#: ``eval_period`` and ``config.window_cycles``.  The on-line GP controller is
#: the default; others (cgps.robot.learners) add themselves with ``register_learner``.
def _memory_learner(env, task, config: dict, seed: int):
    from .learners.memory import MemoryConfig, MemoryLearner

    return MemoryLearner(env, task, MemoryConfig.from_dict(config), seed=seed)


LEARNERS: dict[str, Callable[..., Any]] = {"online": _online_learner, "memory": _memory_learner}


def register_learner(name: str, factory: Callable[..., Any]) -> None:
    """Make ``factory(env, task, config_dict, seed)`` available as ``RunSpec.learner=name``."""
    LEARNERS[name] = factory

@dataclass(frozen=True)
class RunSpec:
    """One run of the protocol (picklable: it goes to a worker process)."""

    task: str
    seed: int
    cycles: int
    arena: str = "default"
    config: dict = field(default_factory=lambda: ControllerConfig().to_dict())
    trace: bool = False
    learner: str = "online"      # a name in LEARNERS
    faults: dict = field(default_factory=dict)  # the env's sensor faults (cgps_sim.faults); {}: healthy


def _progress_hook(queue, every: int = 20):
    if queue is None:
        return None
    state = {"last": 0}

    def hook(ctrl: OnlineController):
        c = ctrl.cycle
        if c - state["last"] >= every:
            queue.put(c - state["last"])
            state["last"] = c
    return hook


def _cycle_recorder(key: str, hook):
    """(the list it fills, a run callback): the task's window measure per tournament cycle
    (CycleMeasures), then ``hook``."""
    cycles = CycleMeasures(key)

    def record(ctrl):
        cycles.record(ctrl.windows, ctrl.counter)
        if hook is not None:
            hook(ctrl)
    return cycles.per_cycle, record


def run_one(spec: RunSpec, queue=None) -> dict[str, Any]:
    """Run one robot as ``spec`` says; returns its per-window figures (JSON-able)."""
    t0 = time.perf_counter()
    env = make_env(spec.arena, faults=spec.faults or None)
    try:
        try:
            factory = LEARNERS[spec.learner]
        except KeyError:
            raise ValueError(f"unknown learner {spec.learner!r}; choose from {', '.join(LEARNERS)}") from None
        ctrl = factory(env, spec.task, spec.config, spec.seed)
        config = ctrl.config
        if spec.trace:
            ctrl.trace = []
        hook = _progress_hook(queue)
        per_cycle, record = _cycle_recorder(ctrl.task.measure_key, hook)
        ctrl.run(spec.cycles + config.window_cycles, callback=record)
        out = {}
        out.update({
            "seed": spec.seed,
            "measures": [w.measure for w in ctrl.windows],
            "window_measures": [w.measures for w in ctrl.windows],
            "window_s": ctrl.config.window_cycles * TOURNAMENT_SIZE * ctrl.eval_period,
            "secondary": [w.secondary for w in ctrl.windows],
            "primitive_share": [w.primitive_share for w in ctrl.windows],
            "primitives": [p.name for p in ctrl.primitives],
            "sim_seconds": ctrl.sim_seconds,
            "wall_seconds": time.perf_counter() - t0,
            "trace": ctrl.trace,
            "cycle_measures": per_cycle,
        })
        if hasattr(ctrl, "tournaments_per_step"):  # the memory learner's learning per 0.3 s step
            out["learner_stats"] = {"tournaments": ctrl.tournaments,
                                    "tournaments_per_step": ctrl.tournaments_per_step(),
                                    "tournaments_min": ctrl.tournaments_min,
                                    "tournaments_max": ctrl.tournaments_max,
                                    "worst_step_s": ctrl.worst_step_s}
        if queue is not None:
            queue.put(None)
        return out
    finally:
        env.close()


# ---------------------------------------------------------------------------
# Executors
# ---------------------------------------------------------------------------

def _run_local(specs: Sequence[RunSpec], jobs: int, progress: Callable[[int], None],
               on_done: Callable[[], None]) -> list[dict]:
    if jobs <= 1 or len(specs) == 1:
        out = []
        for s in specs:
            out.append(run_one(s, _CallQueue(progress)))
            on_done()
        return out
    ctx = mp.get_context("spawn")
    with ctx.Manager() as manager:
        queue = manager.Queue()
        with cf.ProcessPoolExecutor(max_workers=jobs, mp_context=ctx) as pool:
            futures = [pool.submit(run_one, s, queue) for s in specs]
            pending = set(futures)
            while pending:
                done, pending = cf.wait(pending, timeout=0.2)
                _drain(queue, progress, on_done)
                for f in done:
                    f.result()  # raise a worker's error here
            _drain(queue, progress, on_done)
        return [f.result() for f in futures]


class _CallQueue:
    """A queue stand-in that reports progress at once (in-process runs)."""

    def __init__(self, progress):
        self.progress = progress

    def put(self, v):
        if v is not None:
            self.progress(v)


def _drain(queue, progress, on_done) -> None:
    while True:
        try:
            v = queue.get_nowait()
        except Exception:
            return
        if v is None:
            on_done()
        else:
            progress(v)


def _run_dask(specs: Sequence[RunSpec], scheduler: str, on_done: Callable[[], None]) -> list[dict]:
    try:
        from dask.distributed import Client, as_completed
    except ImportError:
        raise RuntimeError("the dask executor needs the 'dask' extra: pip install 'cgps[dask]'") \
            from None
    with Client(scheduler, timeout=30) as client:
        futures = client.map(run_one, list(specs), pure=False)
        for _ in as_completed(futures):
            on_done()
        return client.gather(futures)


def run_specs(specs: Sequence[RunSpec], *, executor: str = "local", jobs: int = 2,
              scheduler: str | None = None, show_progress: bool = True,
              desc: str = "runs") -> list[dict]:
    """Run every spec on the chosen executor; results in the order of ``specs``."""
    from tqdm import tqdm

    per_run = [s.cycles + int(s.config.get("window_cycles", WINDOW_CYCLES)) for s in specs]
    with tqdm(total=sum(per_run), desc=desc, unit="cycle", disable=not show_progress,
              smoothing=0.1) as bar:
        done = {"n": 0}

        def on_done():
            done["n"] += 1
            bar.set_postfix(runs=f"{done['n']}/{len(specs)}")

        if executor == "local":
            return _run_local(specs, jobs, bar.update, on_done)
        if executor == "dask":
            if not scheduler:
                raise ValueError("the dask executor needs a scheduler address (--scheduler)")
            out = _run_dask(specs, scheduler, lambda: (on_done(), bar.update(0)))
            bar.update(bar.total - bar.n)
            return out
    raise ValueError(f"unknown executor {executor!r}; choose 'local' or 'dask'")


# ---------------------------------------------------------------------------
# The protocol and its summary
# ---------------------------------------------------------------------------

def counted(scores: Sequence[float], lower_is_better: bool) -> list[int]:
    """Indices of the runs that count: all but the best and the worst (with 3 or more runs)."""
    n = len(scores)
    if n < 3:
        return list(range(n))
    order = sorted(range(n), key=lambda i: (scores[i], i))
    best, worst = (order[0], order[-1]) if lower_is_better else (order[-1], order[0])
    return [i for i in range(n) if i not in (best, worst)]


def median_ci(values: Sequence[float], rng: np.random.Generator | None = None,
              resamples: int = BOOTSTRAP_RESAMPLES) -> tuple[float, float, float]:
    """The median of ``values`` and a percentile-bootstrap 95 % interval for it."""
    v = np.asarray(values, dtype=float)
    if v.size == 0:
        return (float("nan"),) * 3
    rng = rng or np.random.default_rng(0)
    meds = np.median(rng.choice(v, size=(resamples, v.size), replace=True), axis=1)
    lo, hi = np.percentile(meds, [2.5, 97.5])
    return float(np.median(v)), float(lo), float(hi)


def _window_measures(runs: list[dict], n_win: int) -> dict[str, Any]:
    """``measures`` of results.json: per name, every run's value per window and the median over runs."""
    out = {}
    for k in MEASURES:
        per = [[float(w[k]) for w in r["window_measures"][:n_win]] for r in runs]
        arr = np.asarray(per, dtype=float)
        out[RESULT_NAMES.get(k, k)] = {"per_run": per, "average": arr.mean(axis=0).round(3).tolist(),
                                       "median": np.median(arr, axis=0).round(3).tolist()}
    return out


def _shares_by_light(runs: list[dict], n_win: int) -> dict[str, Any]:
    """Each primitive's share of control while the robot was in the dark and in the light:
    per window, the mean over the runs that were there at all (None: no run was)."""
    out = {}
    for where in ("dark", "light"):
        rows = []
        for j in range(n_win):
            row = []
            for name in runs[0]["primitives"]:
                v = [r["window_measures"][j].get(f"share_{where}_{name}", -1.0) for r in runs]
                v = [x for x in v if x >= 0]
                row.append(round(float(np.mean(v)), 3) if v else None)
            rows.append(row)
        out[f"in_{where}"] = rows
    return out


def _stats(per_run: list[list[float]]) -> dict[str, list[float]]:
    """Median over all runs and its bootstrap 95 % interval, per window."""
    arr = np.asarray(per_run, dtype=float)
    rows = [median_ci(arr[:, j], np.random.default_rng(j)) for j in range(arr.shape[1])]
    return {"median": [round(r[0], 3) for r in rows], "ci95_low": [round(r[1], 3) for r in rows],
            "ci95_high": [round(r[2], 3) for r in rows]}


def _beside(task: str, runs: list[dict], n_win: int, rule: ClassRule) -> dict[str, Any]:
    """The figures of a group of runs shown beside the main ones (``controls``, ``healthy``)."""
    per = [r["measures"][:n_win] for r in runs]
    out = {"seeds": [r["seed"] for r in runs], "per_run": per,
           "average": np.mean(per, axis=0).round(3).tolist(), "stats": _stats(per)}
    if all("window_measures" in r for r in runs):
        out["measures"] = _window_measures(runs, n_win)
        out["classes"] = [classify(task, r["window_measures"][:n_win], r["window_s"], rule) for r in runs]
    return out


def summarize(task: str, runs: list[dict], cycles: int, config: dict,
              controls: list[dict] | None = None, chance_s: float | None = None,
              rule: ClassRule = ClassRule(), healthy: list[dict] | None = None) -> dict[str, Any]:
    """results.json for one task (docs/design.md, "Results of an experiment").

    ``controls``: the same seeds with learning off; ``chance_s``: the dark
    task's chance level (seconds in the dark per window, see measures.dark_share);
    ``healthy``: with sensor faults (``config["faults"]``), the same seeds
    learning with every sensor sound.
    """
    t = get_task(task)
    per_run = [r["measures"] for r in runs]
    n_win = min(len(m) for m in per_run)
    per_run_cut = [m[:n_win] for m in per_run]
    scores = [float(np.mean(m)) for m in per_run_cut]
    keep = counted(scores, t.lower_is_better)
    arr = np.array([per_run_cut[i] for i in keep], dtype=float)
    window = config["controller"]["window_cycles"]
    best = arr.min(axis=0) if t.lower_is_better else arr.max(axis=0)
    worst = arr.max(axis=0) if t.lower_is_better else arr.min(axis=0)
    sec = np.array([runs[i]["secondary"][:n_win] for i in keep], dtype=float)
    has_measures = all("window_measures" in r for r in runs)
    out = {
        "task": task,
        "metric": t.metric,
        "runs": len(runs),
        "counted_runs": len(keep),
        "cycles": [i * window for i in range(n_win)],
        "average": [round(float(v), 4) for v in arr.mean(axis=0)],
        "best": [float(v) for v in best],
        "worst": [float(v) for v in worst],
        "per_run": per_run_cut,
        "stats": _stats(per_run_cut),
        "config": dict(config, seeds=[r["seed"] for r in runs], counted=keep,
                       lower_is_better=t.lower_is_better),
        "secondary": {"metric": t.secondary,
                      "average": [round(float(v), 2) for v in sec.mean(axis=0)],
                      "per_run": [r["secondary"][:n_win] for r in runs]},
        "primitive_share": {
            "primitives": runs[0]["primitives"],
            "average": np.mean([runs[i]["primitive_share"][:n_win] for i in keep],
                               axis=0).round(3).tolist()},
    }
    if has_measures:
        out["primitive_share"].update(_shares_by_light(runs, n_win))
        out["measures"] = _window_measures(runs, n_win)
        out["classes"] = [classify(task, r["window_measures"][:n_win], r["window_s"], rule) for r in runs]
        out["class_rule"] = rule.describe()
    if controls:
        out["controls"] = dict({"learning": "off (the random initial programs kept)"},
                               **_beside(task, controls, n_win, rule))
    if healthy:
        out["healthy"] = dict({"faults": {}, "learning": "on, every sensor sound"},
                              **_beside(task, healthy, n_win, rule))
    if chance_s is not None:
        out.setdefault("controls", {})["chance_s"] = round(float(chance_s), 2)
    return out


def run_seeds(seed: int, runs: int) -> list[int]:
    """The seeds of a protocol's runs: seed, seed+1, ..."""
    return [seed + i for i in range(runs)]


def dark_chance_s(arena: str, window_s: float) -> float:
    """Seconds in the dark per window that a robot wandering at random would score in ``arena``."""
    from .measures import dark_share

    env = make_env(arena)
    try:
        env.reset(seed=0)
        return dark_share(env) * window_s
    finally:
        env.close()


def reproduce(tasks: str | Sequence[str], *, runs: int = paper.RUNS, cycles: int = paper.CYCLES,
              seed: int = 0, arena: str = "default", jobs: int = 2, executor: str = "local",
              scheduler: str | None = None, config: ControllerConfig | None = None,
              show_progress: bool = True, trace: bool = True, controls: bool = True,
              learner: str = "online", faults: dict | None = None, changes=None,
              after_cycles: int | None = None) -> dict[str, tuple[dict, list]]:
    """The paper's protocol for each task; {task: (results dict, raw runs)}.

    All the runs of all the tasks go to the executor together, so that the
    workers stay busy.  ``tasks``: "avoid", "dark", "wall", "adapt", "all"
    (the three tasks of the paper) or a list of them.  ``controls``: also run
    the same seeds with learning off (results.json's ``controls``).
    ``faults``: the env's sensor faults (``cgps_sim.faults``, e.g. ``{"ir3": "dead"}``) for
    the runs and their controls; the same seeds also learn healthy (results.json's ``healthy``).
    ``changes``, ``after_cycles``: the adapt protocol's changes of the world and the cycles run
    after each (cgps.robot.adapt; None: its defaults).
    """
    if isinstance(tasks, str):
        tasks = list(TASKS) if tasks == "all" else [tasks]
    for task in tasks:
        if task not in TASKS and task != "adapt":
            raise ValueError(f"unknown task {task!r}; choose from {', '.join(TASKS)}, adapt, all")
    if runs < 1 or cycles < 0:
        raise ValueError(f"runs must be >= 1 and cycles >= 0, got runs={runs}, cycles={cycles}")
    if learner not in LEARNERS:
        raise ValueError(f"unknown learner {learner!r}; choose from {', '.join(LEARNERS)}")
    faults = dict(faults or {})
    if faults:
        from cgps_sim.faults import faults_to_json, parse_faults  # a bad spec fails before any run
        faults = faults_to_json(parse_faults(faults))
    if "adapt" in tasks:
        if faults:
            raise ValueError("the adapt protocol learns with sound sensors; a sensor fault after learning "
                             "is one of its changes (fault:SENSOR=KIND)")
        if learner != "online":
            raise ValueError(f"the adapt protocol runs the on-line learner only, not {learner!r}")
        from .adapt import as_changes, reproduce_adapt  # its own protocol, with its own controls

        changes = as_changes(changes)  # a bad change fails before any run
        for c in changes:
            c.check(arena)

    if config is None:
        from .learners import default_config
        config = default_config(learner)
    base = config
    specs: list[RunSpec] = []
    groups = []
    for task in tasks:
        if task == "adapt":
            continue
        cconf = type(base).for_task(task, base)
        seeds = run_seeds(seed, runs)
        learn = [RunSpec(task, s, cycles, arena, cconf.to_dict(), trace=trace, learner=learner,
                         faults=faults) for s in seeds]
        ctl = [RunSpec(task, s, cycles, arena, dataclasses.replace(cconf, learn=False).to_dict(),
                       learner=learner, faults=faults) for s in seeds] if controls else []
        sound = [RunSpec(task, s, cycles, arena, cconf.to_dict(), learner=learner) for s in seeds] \
            if faults else []
        groups.append((task, cconf, len(specs), len(learn), len(ctl), len(sound)))
        specs += learn + ctl + sound
    t0 = time.perf_counter()
    raw = run_specs(specs, executor=executor, jobs=jobs, scheduler=scheduler,
                    show_progress=show_progress, desc="+".join(tasks)) if specs else []
    wall = time.perf_counter() - t0
    out = {}
    for task, cconf, at, n_learn, n_ctl, n_sound in groups:
        mine = raw[at:at + n_learn]
        ctl = raw[at + n_learn:at + n_learn + n_ctl]
        sound = raw[at + n_learn + n_ctl:at + n_learn + n_ctl + n_sound]
        meta = {"arena": arena, "seed": seed, "cycles_learned": cycles, "executor": executor,
                "jobs": jobs, "wall_seconds": round(wall, 2), "learner": learner,
                "run_wall_seconds": [round(r["wall_seconds"], 2) for r in mine],
                "controller": cconf.to_dict(), "eval_period_s": mine[0]["window_s"] / (
                    cconf.window_cycles * TOURNAMENT_SIZE),
                "evaluations_per_cycle": TOURNAMENT_SIZE, "faults": faults}
        chance = dark_chance_s(arena, mine[0]["window_s"]) if task == "dark" else None
        out[task] = (summarize(task, mine, cycles, meta, controls=ctl, chance_s=chance,
                                healthy=sound), mine)
    if "adapt" in tasks:
        out["adapt"] = reproduce_adapt(runs=runs, cycles=cycles, seed=seed, arena=arena, jobs=jobs,
                                       executor=executor, scheduler=scheduler, config=base,
                                       show_progress=show_progress, changes=changes,
                                       **({} if after_cycles is None else {"after_cycles": after_cycles}))
    elif changes is not None or after_cycles is not None:
        raise ValueError("changes and after_cycles belong to the adapt protocol; the tasks here are "
                         + ", ".join(tasks))
    return out
