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
import multiprocessing as mp
import time
from dataclasses import dataclass, field
from typing import Any, Callable, Sequence

import numpy as np

from . import paper
from .controller import (TICK_S, TICKS_PER_EVAL, TOURNAMENT_SIZE, ControllerConfig, OnlineController,
                         make_env)

#: One evaluation (s): the period an individual is in control (DESIGN.md, time model).
EVAL_PERIOD_S = TICKS_PER_EVAL * TICK_S
from .tasks import TASKS, get_task
from .learners import config_from_dict, default_config, make_learner

#: The arena the robot is lifted to in ``reproduce adapt``, and the obstacle
#: moves made there afterwards (index, dx mm, dy mm).
ADAPT_ARENA = "cluttered"
ADAPT_MOVES = ((0, 0.0, 120.0), (1, 0.0, -100.0))
#: Sliding-window step (cycles) when looking for the recovery after a change.
ADAPT_STEP = 10
#: After a change, at most this many cycles are run while waiting for recovery.
ADAPT_MAX_CYCLES = 1000


@dataclass(frozen=True)
class RunSpec:
    """One run of the protocol (picklable: it goes to a worker process)."""

    task: str
    seed: int
    cycles: int
    arena: str = "default"
    config: dict = field(default_factory=lambda: ControllerConfig().to_dict())
    trace: bool = False
    kind: str = "learn"          # "learn" or "adapt"
    adapt_arena: str = ADAPT_ARENA
    learner: str = "online"      # cgps.robot.learners.LEARNERS; ``config`` is its configuration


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


def run_one(spec: RunSpec, queue=None) -> dict[str, Any]:
    """Run one robot as ``spec`` says; returns its per-window figures (JSON-able)."""
    t0 = time.perf_counter()
    config = config_from_dict(spec.learner, spec.config)
    env = make_env(spec.arena)
    try:
        ctrl = make_learner(spec.learner, env, spec.task, config, seed=spec.seed)
        if spec.trace:
            ctrl.trace = []
        hook = _progress_hook(queue)
        if spec.kind == "adapt":
            out = _adapt(ctrl, spec, hook)
        else:
            total = spec.cycles + config.window_cycles
            ctrl.run(total, callback=hook)
            out = {}
        out.update({
            "seed": spec.seed,
            "measures": [w.measure for w in ctrl.windows],
            "secondary": [w.secondary for w in ctrl.windows],
            "primitive_share": [w.primitive_share for w in ctrl.windows],
            "primitives": [p.name for p in ctrl.primitives],
            "sim_seconds": ctrl.sim_seconds,
            "wall_seconds": time.perf_counter() - t0,
            "trace": ctrl.trace,
        })
        if queue is not None:
            queue.put(None)
        return out
    finally:
        env.close()


def _adapt(ctrl: OnlineController, spec: RunSpec, hook) -> dict[str, Any]:
    """Learn, then lift the robot to another arena, then move obstacles; time the recoveries."""
    ctrl.cycle_measures = per_cycle = []
    record = hook
    window = ctrl.config.window_cycles
    ctrl.run(spec.cycles, callback=record)
    events = [("lift to " + spec.adapt_arena, lambda: ctrl.lift_to(spec.adapt_arena))]
    def move(i, x, y):
        try:
            ctrl.move_obstacle(i, x, y)
        except ValueError:  # it would land on the robot: move it the other way
            ctrl.move_obstacle(i, -x, -y)

    for idx, dx, dy in ADAPT_MOVES:
        events.append((f"move obstacle {idx} by ({dx:+.0f}, {dy:+.0f}) mm",
                       lambda i=idx, x=dx, y=dy: move(i, x, y)))
    # One baseline, the learned performance in the first arena; every change
    # after it is timed against that.
    baseline = float(np.sum(per_cycle[-3 * window:])) / 3.0
    threshold = max(baseline, 1.0)
    results = []
    for name, change in events:
        start = ctrl.cycle
        change()
        recovered = None
        while ctrl.cycle - start < ADAPT_MAX_CYCLES + window:
            ctrl.run(ADAPT_STEP, callback=record)
            done = ctrl.cycle - start
            # slide a window of `window` cycles over what came after the change
            for off in range(0, done - window + 1, ADAPT_STEP):
                s = float(np.sum(per_cycle[start + off:start + off + window]))
                if s <= threshold:
                    recovered = off
                    break
            if recovered is not None:
                break
        first = float(np.sum(per_cycle[start:start + window]))
        results.append({"event": name, "at_cycle": start, "first_window": first,
                        "recovery_cycles": recovered,
                        "recovery_seconds": None if recovered is None
                        else recovered * TOURNAMENT_SIZE * ctrl.eval_period})
        # let the learned behaviour settle in the new world before the next change
        ctrl.run(window, callback=record)
    return {"baseline": baseline, "threshold": threshold, "events": results,
            "per_cycle": per_cycle}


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

    per_run = [s.cycles + (0 if s.kind == "adapt" else config_from_dict(s.learner, s.config)
                           .window_cycles) for s in specs]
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


def summarize(task: str, runs: list[dict], cycles: int, config: dict) -> dict[str, Any]:
    """results.json for one task (DESIGN.md, "Results of an experiment")."""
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
    return {
        "task": task,
        "metric": t.metric,
        "runs": len(runs),
        "counted_runs": len(keep),
        "cycles": [i * window for i in range(n_win)],
        "average": [round(float(v), 4) for v in arr.mean(axis=0)],
        "best": [float(v) for v in best],
        "worst": [float(v) for v in worst],
        "per_run": per_run_cut,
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


def run_seeds(seed: int, runs: int) -> list[int]:
    """The seeds of a protocol's runs: seed, seed+1, ..."""
    return [seed + i for i in range(runs)]


def reproduce(tasks: str | Sequence[str], *, runs: int = paper.RUNS, cycles: int = paper.CYCLES,
              seed: int = 0, arena: str = "default", jobs: int = 2, executor: str = "local",
              scheduler: str | None = None, config: ControllerConfig | None = None,
              show_progress: bool = True, trace: bool = True,
              learner: str = "online") -> dict[str, tuple[dict, list]]:
    """The paper's protocol for each task; {task: (results dict, raw runs)}.

    All the runs of all the tasks go to the executor together, so that the
    workers stay busy.  ``tasks``: "avoid", "dark", "wall", "adapt", "all"
    (the three tasks of the paper) or a list of them.
    """
    if isinstance(tasks, str):
        tasks = list(TASKS) if tasks == "all" else [tasks]
    for task in tasks:
        if task not in TASKS and task != "adapt":
            raise ValueError(f"unknown task {task!r}; choose from {', '.join(TASKS)}, adapt, all")
    if runs < 1 or cycles < 0:
        raise ValueError(f"runs must be >= 1 and cycles >= 0, got runs={runs}, cycles={cycles}")
    cconf = (config or default_config(learner)).to_dict()
    specs: list[RunSpec] = []
    for task in tasks:
        kind = "adapt" if task == "adapt" else "learn"
        base_task = "avoid" if task == "adapt" else task
        specs += [RunSpec(base_task, s, cycles, arena, cconf, trace=trace, kind=kind, learner=learner)
                  for s in run_seeds(seed, runs)]
    t0 = time.perf_counter()
    raw = run_specs(specs, executor=executor, jobs=jobs, scheduler=scheduler,
                    show_progress=show_progress, desc="+".join(tasks))
    wall = time.perf_counter() - t0
    out = {}
    for k, task in enumerate(tasks):
        mine = raw[k * runs:(k + 1) * runs]
        meta = {"arena": arena, "seed": seed, "cycles_learned": cycles, "executor": executor,
                "jobs": jobs, "wall_seconds": round(wall, 2),
                "run_wall_seconds": [round(r["wall_seconds"], 2) for r in mine],
                "controller": cconf, "learner": learner, "eval_period_s": EVAL_PERIOD_S,
                "evaluations_per_cycle": TOURNAMENT_SIZE}
        if task == "adapt":
            out[task] = (summarize_adapt(mine, meta), mine)
        else:
            out[task] = (summarize(task, mine, cycles, meta), mine)
    return out


def summarize_adapt(runs: list[dict], config: dict) -> dict[str, Any]:
    """results.json of ``reproduce adapt``: recovery time after each change of the world."""
    events = []
    for k, ev in enumerate(runs[0]["events"]):
        cyc = [r["events"][k]["recovery_cycles"] for r in runs]
        secs = [r["events"][k]["recovery_seconds"] for r in runs]
        ok = [c for c in cyc if c is not None]
        # best and worst not counted, as in the paper (never-recovered counts as worst)
        scores = [c if c is not None else float("inf") for c in cyc]
        keep = counted(scores, lower_is_better=True)
        kc = [scores[i] for i in keep]
        avg = float(np.mean(kc)) if kc and all(np.isfinite(kc)) else None
        events.append({
            "event": ev["event"],
            "per_run_cycles": cyc,
            "per_run_seconds": secs,
            "first_window": [r["events"][k]["first_window"] for r in runs],
            "recovered_runs": len(ok),
            "average_cycles": avg,
            "average_seconds": None if avg is None else avg * TOURNAMENT_SIZE * EVAL_PERIOD_S,
            "counted": keep,
        })
    return {
        "task": "adapt",
        "metric": "collisions",
        "runs": len(runs),
        "counted_runs": len(runs) - 2 if len(runs) >= 3 else len(runs),
        "baseline": [r["baseline"] for r in runs],
        "events": events,
        "paper_seconds": paper.ADAPT_SECONDS,
        "per_run": [r["measures"] for r in runs],
        "config": dict(config, seeds=[r["seed"] for r in runs]),
    }
