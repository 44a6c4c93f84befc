"""Three learners side by side on one task: the paper's on-line GP, the memory-based GP and PPO.

One call runs them all on the same seeds, arena and robot time (``cycles``
tournament cycles plus the measured last window, 0.3 s per step) and writes
one table, one plot and each learner's own results.json (the same format,
measures, classes and controls as ``cgps reproduce``).  The figures:

- **robot time to learn**: the robot time at which a run's first stretch of
  RUNNING windows in a row, each at or below the threshold, begins (avoid: 3
  collisions per 100 cycles; wall: a third of the run's band exits in its
  first window); the median over the runs (a run that never gets there counts
  as never, so the median is "never" when half of them do not);
- **from cycle 200 on**: the task's measure per window averaged over the
  windows that start at cycle 200 and after, and over the runs;
- **final**: the last window's measure (mean over the runs);
- **learned**: the runs classed ``learned`` (cgps.robot.measures.classify);
- **wall time**: the median seconds of one run on one core.
"""

from __future__ import annotations

import concurrent.futures as cf
import multiprocessing as mp
import time
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from ..robot import experiments as X
from ..robot.controller import TOURNAMENT_SIZE, WINDOW_CYCLES
from ..robot.tasks import get_task
from . import peer_ppo

#: The learners compared, in the table's order.
LEARNERS = ("online", "memory", "ppo")
#: avoid: at most this many collisions per window counts as learned (the issue's target).
AVOID_THRESHOLD = 3.0
#: wall: at most this share of the first window's exits (the issue: "a third of those at 0").
WALL_SHARE = 1.0 / 3.0
#: Windows in a row that must all be at or below the threshold.
RUNNING = 3
#: The cycle from which the "from cycle 200 on" average is taken (the issue's four minutes).
FROM_CYCLE = 200


def threshold(task: str, per_window: Sequence[float]) -> float:
    """The measure at or below which a window counts as learned, for one run."""
    if task == "avoid":
        return AVOID_THRESHOLD
    if task == "wall":
        return WALL_SHARE * float(per_window[0])
    raise ValueError(f"no learning threshold for task {task!r} (avoid, wall)")


def time_to_learn(per_window: Sequence[float], window_s: float, limit: float,
                  running: int = RUNNING) -> float | None:
    """Robot seconds to the start of the first ``running`` windows in a row at or below ``limit``."""
    v = list(per_window)
    for w in range(len(v) - running + 1):
        if all(x <= limit for x in v[w:w + running]):
            return w * window_s
    return None


def _median_time(times: list[float | None]) -> float | None:
    t = sorted(float("inf") if x is None else x for x in times)
    m = float(np.median(t)) if t else float("inf")
    return None if not np.isfinite(m) else m


def summarize_learner(task: str, results: dict[str, Any], window_s: float) -> dict[str, Any]:
    """The comparison's row for one learner's results.json."""
    per = results["per_run"]
    window = results["cycles"][1] - results["cycles"][0] if len(results["cycles"]) > 1 else WINDOW_CYCLES
    times = [time_to_learn(p, window_s, threshold(task, p)) for p in per]
    arr = np.asarray(per, dtype=float)
    k = FROM_CYCLE // window
    walls = results["config"].get("run_wall_seconds", [])
    ctl = results.get("controls", {})
    return {
        "runs": len(per),
        "learned": sum(c == "learned" for c in results.get("classes", [])),
        "classes": results.get("classes", []),
        "time_to_learn_s": times,
        "median_time_to_learn_s": _median_time(times),
        "reached": sum(t is not None for t in times),
        "from_cycle_200": round(float(arr[:, k:].mean()), 3) if arr.shape[1] > k else None,
        "first": round(float(arr[:, 0].mean()), 3),
        "final": round(float(arr[:, -1].mean()), 3),
        "median_curve": np.median(arr, axis=0).round(3).tolist(),
        "control_final": None if not ctl.get("per_run") else
        round(float(np.mean([c[-1] for c in ctl["per_run"]])), 3),
        "median_wall_s": round(float(np.median(walls)), 2) if walls else None,
    }


def _ppo_one(args):
    task, seed, cycles, arena, window = args
    return peer_ppo.run_ppo(task, seed=seed, cycles=cycles, arena=arena, window_cycles=window)


def run_ppo_runs(task: str, seeds: Sequence[int], cycles: int, arena: str, jobs: int,
                 window_cycles: int = WINDOW_CYCLES) -> list[dict]:
    """PPO runs for ``seeds`` (one torch thread each, ``jobs`` processes)."""
    work = [(task, s, cycles, arena, window_cycles) for s in seeds]
    if jobs <= 1 or len(work) == 1:
        return [_ppo_one(w) for w in work]
    with cf.ProcessPoolExecutor(max_workers=jobs, mp_context=mp.get_context("spawn")) as pool:
        return list(pool.map(_ppo_one, work))


def compare(task: str = "avoid", *, runs: int = 12, cycles: int = 1000, seed: int = 0,
            arena: str = "default", jobs: int = 2, learners: Sequence[str] = LEARNERS,
            ppo_runs: int | None = None, show_progress: bool = True) -> dict[str, Any]:
    """Run each learner on the same seeds; {"rows": {learner: row}, "results": {learner: results.json}}."""
    get_task(task)
    threshold(task, [0.0])
    unknown = [name for name in learners if name not in LEARNERS]
    if unknown:
        raise ValueError(f"unknown learners {unknown}; choose from {', '.join(LEARNERS)}")
    if "ppo" in learners and not peer_ppo.available():
        learners = [name for name in learners if name != "ppo"]
        skipped = ["ppo (stable-baselines3 is not installed: pip install 'cgps[ppo]')"]
    else:
        skipped = []
    results, raws, rows = {}, {}, {}
    window_s = WINDOW_CYCLES * TOURNAMENT_SIZE * 0.3
    for name in learners:
        t0 = time.perf_counter()
        if name == "ppo":
            seeds = X.run_seeds(seed, runs if ppo_runs is None else ppo_runs)
            raw = run_ppo_runs(task, seeds, cycles, arena, jobs)
            meta = {"arena": arena, "seed": seed, "cycles_learned": cycles, "learner": "ppo",
                    "jobs": jobs, "wall_seconds": round(time.perf_counter() - t0, 2),
                    "run_wall_seconds": [round(r["wall_seconds"], 2) for r in raw],
                    "controller": {"window_cycles": WINDOW_CYCLES, "n_steps": peer_ppo.PPO_N_STEPS,
                                   "batch_size": peer_ppo.PPO_BATCH, "policy": "MlpPolicy"},
                    "eval_period_s": raw[0]["window_s"] / (WINDOW_CYCLES * TOURNAMENT_SIZE)}
            res = X.summarize(task, raw, cycles, meta)
        else:
            res, raw = X.reproduce(task, runs=runs, cycles=cycles, seed=seed, arena=arena, jobs=jobs,
                                   learner=name, show_progress=show_progress, trace=False)[task]
        window_s = raw[0]["window_s"]
        results[name], raws[name] = res, raw
        rows[name] = summarize_learner(task, res, window_s)
    base = rows.get("online", {}).get("median_time_to_learn_s")
    for name, row in rows.items():
        t = row["median_time_to_learn_s"]
        row["speedup_vs_online"] = None if base is None or t is None else (
            None if t == 0 else round(base / t, 2))
    return {"task": task, "runs": runs, "cycles": cycles, "seed": seed, "arena": arena,
            "window_s": window_s, "rows": rows, "skipped": skipped, "results": results, "raw": raws}


def _t(s: float | None) -> str:
    return "never" if s is None else f"{s:.0f} s"


def markdown(cmp: dict[str, Any], command: str = "") -> str:
    """The comparison table (and the command that made it)."""
    task = cmp["task"]
    metric = get_task(task).metric
    thr = "3 collisions" if task == "avoid" else "a third of the first window's exits"
    lines = [f"# {task}: on-line GP, memory GP and PPO, the same robot time", "",
             f"{cmp['runs']} runs (seeds {cmp['seed']}..{cmp['seed'] + cmp['runs'] - 1}), arena "
             f"{cmp['arena']!r}, {cmp['cycles']} cycles + the last window ({cmp['window_s']:.0f} s "
             f"of robot time per window). Robot time to learn: the start of the first {RUNNING} windows "
             f"in a row at or below {thr}, median over the runs.", ""]
    if command:
        lines += [f"Command: `{command}`", ""]
    lines += [f"| learner | runs | learned | reached | robot time to learn | x faster than on-line | "
              f"{metric}: first window | from cycle {FROM_CYCLE} on | final | learning off, final | "
              f"wall time per run |", "|" + "---|" * 11]
    for name, r in cmp["rows"].items():
        sp = r["speedup_vs_online"]
        lines.append(f"| {name} | {r['runs']} | {r['learned']} | {r['reached']} | "
                     f"{_t(r['median_time_to_learn_s'])} | {'-' if sp is None else sp} | {r['first']:g} | "
                     f"{'-' if r['from_cycle_200'] is None else r['from_cycle_200']} | {r['final']:g} | "
                     f"{'-' if r['control_final'] is None else r['control_final']} | "
                     f"{'-' if r['median_wall_s'] is None else str(r['median_wall_s']) + ' s'} |")
    for s in cmp["skipped"]:
        lines.append(f"\nskipped: {s}")
    return "\n".join(lines) + "\n"


def plot(cmp: dict[str, Any], path: str | Path) -> Path:
    """The learners' median curves (and each run faintly) in one plot."""
    from ..robot.report import _mpl, _save

    plt = _mpl()
    fig, ax = plt.subplots(figsize=(7, 4))
    colours = {"online": "#1f77b4", "memory": "#d62728", "ppo": "#2ca02c"}
    for name, res in cmp["results"].items():
        cyc = res["cycles"]
        for p in res["per_run"]:
            ax.plot(cyc, p, color=colours.get(name, "k"), alpha=0.12, lw=0.8)
        ax.plot(cyc, cmp["rows"][name]["median_curve"], color=colours.get(name, "k"), lw=2.2,
                marker="o", label=f"{name} (median)")
    if cmp["task"] == "avoid":
        ax.axhline(AVOID_THRESHOLD, color="grey", ls="--", lw=1, label="3 per 100 cycles")
    ax.set_xlabel("tournament cycles (x 1.2 s of robot time)")
    ax.set_ylabel(get_task(cmp["task"]).metric + " per 100 cycles")
    ax.set_yscale("symlog", linthresh=5)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return _save(fig, path)


def write(cmp: dict[str, Any], out: str | Path, command: str = "") -> dict[str, Path]:
    """compare.md, compare.json, compare.png and each learner's own report under out/LEARNER/."""
    from ..common import write_json
    from ..robot.report import write_report

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    paths = {"md": out / "compare.md", "json": out / "compare.json"}
    paths["md"].write_text(markdown(cmp, command))
    write_json(paths["json"], {k: v for k, v in cmp.items() if k not in ("raw",)} | {"command": command})
    paths["png"] = plot(cmp, out / "compare.png")
    for name, res in cmp["results"].items():
        write_report(out / name, res, cmp["raw"][name])
    return paths
