"""Three learners side by side on one task: the paper's on-line GP, the memory-based GP and PPO.

One call runs them all on the same seeds, arena and robot time (``cycles``
tournament cycles plus the measured last window, 0.3 s per step) and writes
one table, one plot and each learner's own results.json (the same format,
measures, classes and controls as ``cgps reproduce``).  The figures:

- **robot time to learn**: the robot time at which a run's first stretch of
  RUNNING windows in a row, each at or below the threshold, begins (avoid: 3
  collisions per 100 cycles; wall: a third of the run's band exits in its
  first window); the median over the runs (a run that never gets there counts
  as never, so the median is "never" when half of them do not).  The issue's
  figure looks at the windows of the results (cycles 0-100, 100-200, ...), so
  it comes in steps of a window (120 s) and cannot tell 0 from 119 s;
- **robot time to learn, finer**: the same criterion (RUNNING windows of 100
  cycles in a row, each at or below the same threshold: the same rate, held
  over the same 300 cycles) with the stretch allowed to start at any multiple
  of SLIDE_CYCLES cycles (12 s), counted on the run's measure per tournament
  cycle (``cycle_measures``: the same counter as the windows', so the cycles
  of a window sum to its measure, which ``summarize_learner`` checks).  It is
  never later than the issue's figure (whose starts are among its own);
- **from cycle 200 on**: the task's measure per window averaged over the
  windows that start at cycle 200 and after, and over the runs;
- **final**: the last window's measure (mean over the runs);
- **learned**: the runs classed ``learned`` (cgps.robot.measures.classify);
- **wall time**: the median seconds of one run on one core;
- **tournaments per step** (the memory learner): its world models' tournaments
  per 0.3 s evaluation period, mean of each run, the median over the runs (and
  the fewest and most in one period over all runs).
"""

from __future__ import annotations

import concurrent.futures as cf
import dataclasses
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
#: The finer time to learn: the RUNNING windows in a row may start at any multiple of this many
#: tournament cycles (12 s of robot time), not only at the results' window starts.
SLIDE_CYCLES = 10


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


def _window_sums(per_cycle: Sequence[float], window: int, step: int) -> np.ndarray:
    """The measure summed over ``window`` cycles starting at 0, step, 2 step, ... (whole windows)."""
    c = np.concatenate([[0.0], np.cumsum(np.asarray(per_cycle, dtype=float))])
    starts = np.arange(0, len(per_cycle) - window + 1, step)
    return c[starts + window] - c[starts]


def time_to_learn_fine(per_cycle: Sequence[float], cycle_s: float, limit: float,
                       window: int = WINDOW_CYCLES, step: int = SLIDE_CYCLES,
                       running: int = RUNNING) -> float | None:
    """Robot seconds to the first start (a multiple of ``step`` cycles) of ``running`` windows of
    ``window`` cycles in a row, each summing to at most ``limit`` (``per_cycle``: the measure per
    tournament cycle; ``cycle_s``: robot seconds per cycle)."""
    if window % step:
        raise ValueError(f"the window ({window} cycles) must be a multiple of the step ({step})")
    sums = _window_sums(per_cycle, window, step)
    k = window // step  # the next window in a row starts k steps later
    ok = sums <= limit + 1e-9
    for i in range(len(ok) - (running - 1) * k):
        if all(ok[i + j * k] for j in range(running)):
            return i * step * cycle_s
    return None


def sliding_curve(per_cycle: Sequence[float], window: int = WINDOW_CYCLES,
                  step: int = SLIDE_CYCLES) -> list[float]:
    """The measure per ``window`` cycles starting every ``step`` cycles (the finer curve)."""
    return _window_sums(per_cycle, window, step).round(6).tolist()


def _median_time(times: list[float | None]) -> float | None:
    t = sorted(float("inf") if x is None else x for x in times)
    m = float(np.median(t)) if t else float("inf")
    return None if not np.isfinite(m) else m


def _fine(task: str, per: list[list[float]], raw: Sequence[dict] | None, window: int,
          window_s: float) -> dict[str, Any]:
    """The finer time to learn of each run, from its per-cycle records ({} without them)."""
    if not raw or any(r.get("cycle_measures") is None for r in raw) or window % SLIDE_CYCLES:
        return {}
    times, curves = [], []
    for p, r in zip(per, raw):
        pc = r["cycle_measures"][:len(p) * window]
        sums = _window_sums(pc, window, window)
        if len(pc) < len(p) * window or not np.allclose(sums, p, atol=1e-4):
            raise ValueError(f"seed {r.get('seed')}: the per-cycle records do not sum to the window "
                             f"measures ({sums[:4].tolist()} against {list(p[:4])})")
        times.append(time_to_learn_fine(pc, window_s / window, threshold(task, p), window))
        curves.append(sliding_curve(pc, window))
    return {"time_to_learn_fine_s": times, "median_time_to_learn_fine_s": _median_time(times),
            "reached_fine": sum(t is not None for t in times),
            "fine_curve_cycles": [i * SLIDE_CYCLES for i in range(len(curves[0]))],
            "median_fine_curve": np.median(np.asarray(curves), axis=0).round(3).tolist()}


def _learner_stats(raw: Sequence[dict] | None) -> dict[str, Any]:
    """The memory learner's tournaments per step and worst step over its runs ({} for the others)."""
    stats = [r["learner_stats"] for r in raw or [] if r.get("learner_stats")]
    if not stats or len(stats) != len(raw):
        return {}
    mins = [s["tournaments_min"] for s in stats if s["tournaments_min"] is not None]
    return {"tournaments_per_step": [round(s["tournaments_per_step"], 3) for s in stats],
            "median_tournaments_per_step": round(float(np.median([s["tournaments_per_step"] for s in stats])), 2),
            "tournaments_min": min(mins) if mins else None,
            "tournaments_max": max(s["tournaments_max"] for s in stats),
            "worst_step_ms": round(1000 * max(s["worst_step_s"] for s in stats), 1)}


def summarize_learner(task: str, results: dict[str, Any], window_s: float,
                      raw: Sequence[dict] | None = None) -> dict[str, Any]:
    """The comparison's row for one learner's results.json (and its raw runs, in the same order:
    the per-cycle records and the learner's statistics)."""
    per = results["per_run"]
    window = results["cycles"][1] - results["cycles"][0] if len(results["cycles"]) > 1 else WINDOW_CYCLES
    times = [time_to_learn(p, window_s, threshold(task, p)) for p in per]
    arr = np.asarray(per, dtype=float)
    k = FROM_CYCLE // window
    walls = results["config"].get("run_wall_seconds", [])
    ctl = results.get("controls", {})
    return _fine(task, per, raw, window, window_s) | _learner_stats(raw) | {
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
    task, seed, cycles, arena, window, config = args
    return peer_ppo.run_ppo(task, seed=seed, cycles=cycles, arena=arena, window_cycles=window,
                            config=peer_ppo.PPOConfig.from_dict(config))


def run_ppo_runs(task: str, seeds: Sequence[int], cycles: int, arena: str, jobs: int,
                 window_cycles: int = WINDOW_CYCLES, config: "peer_ppo.PPOConfig | None" = None) -> list[dict]:
    """PPO runs for ``seeds`` (one torch thread each, ``jobs`` processes)."""
    conf = (config or peer_ppo.PPOConfig()).to_dict()
    work = [(task, s, cycles, arena, window_cycles, conf) for s in seeds]
    if jobs <= 1 or len(work) == 1:
        return [_ppo_one(w) for w in work]
    with cf.ProcessPoolExecutor(max_workers=jobs, mp_context=mp.get_context("spawn")) as pool:
        return list(pool.map(_ppo_one, work))


def compare(task: str = "avoid", *, runs: int = 12, cycles: int = 1000, seed: int = 0,
            arena: str = "default", jobs: int = 2, learners: Sequence[str] = LEARNERS,
            ppo_runs: int | None = None, show_progress: bool = True,
            ppo_config: "peer_ppo.PPOConfig | None" = None) -> dict[str, Any]:
    """Run each learner on the same seeds; {"rows": {learner: row}, "results": {learner: results.json}}."""
    ppo_config = ppo_config or peer_ppo.PPOConfig()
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
            raw = run_ppo_runs(task, seeds, cycles, arena, jobs, config=ppo_config)
            ctl = run_ppo_runs(task, seeds, cycles, arena, jobs,
                               config=dataclasses.replace(ppo_config, learn=False))
            meta = {"arena": arena, "seed": seed, "cycles_learned": cycles, "learner": "ppo",
                    "jobs": jobs, "wall_seconds": round(time.perf_counter() - t0, 2),
                    "run_wall_seconds": [round(r["wall_seconds"], 2) for r in raw],
                    "controller": dict(ppo_config.to_dict(), window_cycles=WINDOW_CYCLES,
                                       policy="MlpPolicy"),
                    "eval_period_s": raw[0]["window_s"] / (WINDOW_CYCLES * TOURNAMENT_SIZE)}
            res = X.summarize(task, raw, cycles, meta, controls=ctl)
        else:
            res, raw = X.reproduce(task, runs=runs, cycles=cycles, seed=seed, arena=arena, jobs=jobs,
                                   learner=name, show_progress=show_progress, trace=False)[task]
        window_s = raw[0]["window_s"]
        results[name], raws[name] = res, raw
        rows[name] = summarize_learner(task, res, window_s, raw)
    for key, out in (("median_time_to_learn_s", "speedup_vs_online"),
                     ("median_time_to_learn_fine_s", "speedup_fine_vs_online")):
        base = rows.get("online", {}).get(key)
        for name, row in rows.items():
            t = row.get(key)
            row[out] = None if base is None or t is None else (None if t == 0 else round(base / t, 2))
    return {"task": task, "runs": runs, "cycles": cycles, "seed": seed, "arena": arena,
            "window_s": window_s, "rows": rows, "skipped": skipped, "results": results, "raw": raws}


def _t(s: float | None) -> str:
    return "never" if s is None else f"{s:.0f} s"


def _d(v) -> str:
    return "-" if v is None else str(v)


def _tournaments(r: dict[str, Any]) -> str:
    if "median_tournaments_per_step" not in r:
        return "-"
    return f"{r['median_tournaments_per_step']:g} ({r['tournaments_min']}-{r['tournaments_max']})"


def markdown(cmp: dict[str, Any], command: str = "") -> str:
    """The comparison table (and the command that made it)."""
    task = cmp["task"]
    metric = get_task(task).metric
    thr = "3 collisions" if task == "avoid" else "a third of the first window's exits"
    cycle_s = cmp["window_s"] / WINDOW_CYCLES
    lines = [f"# {task}: on-line GP, memory GP and PPO, the same robot time", "",
             f"{cmp['runs']} runs (seeds {cmp['seed']}..{cmp['seed'] + cmp['runs'] - 1}), arena "
             f"{cmp['arena']!r}, {cmp['cycles']} cycles + the last window ({cmp['window_s']:.0f} s "
             f"of robot time per window of {WINDOW_CYCLES} cycles). Robot time to learn: the start of "
             f"the first {RUNNING} windows of {WINDOW_CYCLES} cycles in a row, each at or below {thr}, "
             f"median over the runs (a run that never gets there counts as never). "
             f"**Windows 0-100, 100-200, ...** (the issue's figure): the windows of the results, so it "
             f"comes in steps of {cmp['window_s']:.0f} s. **Finer, every {SLIDE_CYCLES} cycles**: the "
             f"same criterion (the same rate held over the same {RUNNING * WINDOW_CYCLES} cycles) with "
             f"the windows allowed to start at any multiple of {SLIDE_CYCLES} cycles "
             f"({SLIDE_CYCLES * cycle_s:.0f} s), counted on each run's measure per tournament cycle.", ""]
    if command:
        lines += [f"Command: `{command}`", ""]
    lines += [f"| learner | runs | learned | reached | robot time to learn, windows 0-100, 100-200, ... | "
              f"x faster than on-line | robot time to learn, finer (every {SLIDE_CYCLES} cycles) | "
              f"x faster than on-line, finer | {metric}: first window | from cycle {FROM_CYCLE} on | final | "
              f"learning off, final | tournaments per 0.3 s step (fewest-most) | wall time per run |",
              "|" + "---|" * 14]
    for name, r in cmp["rows"].items():
        fine = _t(r["median_time_to_learn_fine_s"]) + f" ({r['reached_fine']} reached)" \
            if "median_time_to_learn_fine_s" in r else "-"
        lines.append(f"| {name} | {r['runs']} | {r['learned']} | {r['reached']} | "
                     f"{_t(r['median_time_to_learn_s'])} | {_d(r['speedup_vs_online'])} | {fine} | "
                     f"{_d(r.get('speedup_fine_vs_online'))} | {r['first']:g} | {_d(r['from_cycle_200'])} | "
                     f"{r['final']:g} | {_d(r['control_final'])} | {_tournaments(r)} | "
                     f"{'-' if r['median_wall_s'] is None else str(r['median_wall_s']) + ' s'} |")
    per_run = [(name, r) for name, r in cmp["rows"].items() if "time_to_learn_fine_s" in r]
    if per_run:
        lines += ["", "Robot time to learn per run (seconds; windows 0-100, ... / finer; - never):", ""]
        for name, r in per_run:
            lines.append(f"- {name}: " + ", ".join(
                f"{'-' if a is None else f'{a:.0f}'}/{'-' if b is None else f'{b:.0f}'}"
                for a, b in zip(r["time_to_learn_s"], r["time_to_learn_fine_s"])))
    mem = [(name, r) for name, r in cmp["rows"].items() if "median_tournaments_per_step" in r]
    for name, r in mem:
        lines += ["", f"{name}: {r['median_tournaments_per_step']:g} world-model tournaments per 0.3 s step "
                      f"(median of the runs' means; fewest {r['tournaments_min']}, most "
                      f"{r['tournaments_max']} in one step), worst step {r['worst_step_ms']:g} ms of wall time."]
    for s in cmp["skipped"]:
        lines.append(f"\nskipped: {s}")
    return "\n".join(lines) + "\n"


def plot(cmp: dict[str, Any], path: str | Path) -> Path:
    """The learners' median curves (and each run faintly) in one plot: per window (markers) and
    per 100 cycles every SLIDE_CYCLES cycles (the finer curve, thin), with each learner's median
    finer time to learn as a dotted line."""
    from ..robot.report import _mpl, _save

    plt = _mpl()
    fig, ax = plt.subplots(figsize=(7.5, 4.2))
    colours = {"online": "#1f77b4", "memory": "#d62728", "ppo": "#2ca02c"}
    cycle_s = cmp["window_s"] / WINDOW_CYCLES
    for name, res in cmp["results"].items():
        col = colours.get(name, "k")
        row = cmp["rows"][name]
        cyc = res["cycles"]
        for p in res["per_run"]:
            ax.plot(cyc, p, color=col, alpha=0.12, lw=0.8)
        ax.plot(cyc, row["median_curve"], color=col, lw=2.2, marker="o",
                label=f"{name}, windows 0-100, 100-200, ... (median)")
        if "median_fine_curve" in row:
            ax.plot(row["fine_curve_cycles"], row["median_fine_curve"], color=col, lw=0.9, alpha=0.8,
                    label=f"{name}, 100 cycles every {SLIDE_CYCLES} (median)")
            t = row["median_time_to_learn_fine_s"]
            if t is not None:
                ax.axvline(t / cycle_s, color=col, ls=":", lw=1.2)
    if cmp["task"] == "avoid":
        ax.axhline(AVOID_THRESHOLD, color="grey", ls="--", lw=1, label="3 per 100 cycles")
    ax.set_xlabel("tournament cycles (x 1.2 s of robot time), at a window's start; "
                  "dotted: median finer time to learn")
    ax.set_ylabel(get_task(cmp["task"]).metric + " per 100 cycles")
    ax.set_yscale("symlog", linthresh=5)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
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
    write_json(paths["json"], {k: v for k, v in cmp.items() if k not in ("raw",)} | {
        "command": command,
        "cycle_measures": {name: [r.get("cycle_measures") for r in raw] for name, raw in cmp["raw"].items()}})
    paths["png"] = plot(cmp, out / "compare.png")
    for name, res in cmp["results"].items():
        write_report(out / name, res, cmp["raw"][name])
    return paths
