"""Held-out evaluation: the paper's protocol on generated arenas nobody tuned on, one table.

    python scripts/held_out.py                                   # gen:9000..9005, avoid dark wall, 12 runs
    python scripts/held_out.py --arenas gen:9000..9002 --runs 6 --jobs 2 --json held_out.json

Generator seeds 9000-9099 (`cgps_sim.arenagen.RESERVED_SEEDS`) are reserved for
this report: tune on any other seed (scripts/sweep.py refuses them).  Each
arena runs `cgps.robot.experiments.reproduce` for the tasks, with the
learning-off controls on the same seeds; one row per arena and task:

- the metric (collisions / seconds in the dark / exits from the wall band per
  100 cycles) at cycle 0 and at 800 / 900 / 1000, averaged over the runs with
  the best and the worst left out (the paper's protocol: 10 of 12);
- the median at 1000, and the classes of the last window (learned / parked /
  not_learned, `cgps.robot.measures.classify`);
- the same protocol's average at 1000 with learning off (the random initial
  programs kept) and its classes, and for dark the chance level (the dark
  share of the reachable floor x the window);
- beside, the median in the last window of what a trivial behaviour would
  miss: seconds in contact (avoid: pressed against a wall scores few
  collisions), mm travelled (dark), mm along the band (wall: spinning in
  the band leaves it rarely).

A last row per task pools the arenas (the mean of their averages, the classes summed).
"""
from __future__ import annotations

import argparse
import json
import re
import sys
import time

TASKS = ("avoid", "dark", "wall")
#: Per task, a measure shown beside the metric (its median in the last window) and its label:
#: what a trivial behaviour would also score well on the metric without.
BESIDE = {"avoid": ("contact_s", "s in contact"), "dark": ("mm_travelled", "mm travelled"),
          "wall": ("mm_along_band", "mm along the band")}
DEFAULT_ARENAS = "gen:9000..9005"
_RANGE = re.compile(r"^(gen:(?:[a-z]+:)?)(\d+)\.\.(\d+)$")


def arenas_of(text: str) -> list[str]:
    """``gen:9000..9005,gen:grey:9010,default`` -> the arena names (ranges inclusive)."""
    out = []
    for item in filter(None, (s.strip() for s in text.split(","))):
        m = _RANGE.match(item)
        if m:
            lo, hi = int(m.group(2)), int(m.group(3))
            if hi < lo:
                raise ValueError(f"empty range {item!r}")
            out += [f"{m.group(1)}{s}" for s in range(lo, hi + 1)]
        else:
            out.append(item)
    return out


def _at(res: dict, series: list, cycle: int):
    cycles = res["cycles"]
    return series[cycles.index(cycle)] if cycle in cycles else None


def _fmt(v) -> str:
    return "-" if v is None else f"{v:.1f}"


def _protocol_average(per_run: list[list[float]], lower_is_better: bool) -> list[float]:
    """Per window, the mean over the runs that count (best and worst run by their mean left out)."""
    from cgps.robot.experiments import counted

    keep = counted([sum(m) / len(m) for m in per_run], lower_is_better)
    return [sum(per_run[i][j] for i in keep) / len(keep) for j in range(len(per_run[0]))]


def row(arena: str, task: str, res: dict, late: tuple[int, ...]) -> dict:
    ctl = dict(res.get("controls", {}))
    if ctl.get("per_run"):  # the controls by the same protocol as the learning runs
        ctl["average"] = _protocol_average(ctl["per_run"], res["config"]["lower_is_better"])
    last = res["cycles"][-1]
    cls = res["classes"]
    beside = res.get("measures", {}).get(BESIDE[task][0])
    return {
        "arena": arena, "task": task, "metric": res["metric"],
        "runs": res["runs"], "counted": res["counted_runs"],
        "at_0": _at(res, res["average"], 0),
        "late": [_at(res, res["average"], c) for c in late],
        "median_last": _at(res, res["stats"]["median"], last),
        "classes": [cls.count(k) for k in ("learned", "parked", "not_learned")],
        "off_last": _at(res, ctl["average"], last) if "average" in ctl else None,
        "off_classes": [ctl.get("classes", []).count(k) for k in ("learned", "parked", "not_learned")],
        "chance_s": ctl.get("chance_s"),
        "beside": _at(res, beside["median"], last) if beside else None,
    }


def _beside(r: dict) -> str:
    return "" if r.get("beside") is None else f"{r['beside']:.0f} {BESIDE[r['task']][1]}"


def table(rows: list[dict], late: tuple[int, ...]) -> str:
    late_h = " / ".join(str(c) for c in late)
    lines = [f"| arena | task | at 0 | at {late_h} | median at {late[-1]} | learned / parked / not_learned "
             f"| learning off at {late[-1]} (l/p/n) | chance | beside, median at {late[-1]} |",
             "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['arena']} | {r['task']} | {_fmt(r['at_0'])} | {' / '.join(_fmt(v) for v in r['late'])} "
                     f"| {_fmt(r['median_last'])} | {' / '.join(map(str, r['classes']))} "
                     f"| {_fmt(r['off_last'])} ({'/'.join(map(str, r['off_classes']))}) "
                     f"| {_fmt(r['chance_s']) if r['chance_s'] is not None else ''} "
                     f"| {_beside(r)} |")
    return "\n".join(lines)


def pooled(rows: list[dict], task: str) -> dict | None:
    mine = [r for r in rows if r["task"] == task]
    if not mine:
        return None

    def mean(vals):
        vals = [v for v in vals if v is not None]
        return sum(vals) / len(vals) if vals else None

    return {"arena": f"all {len(mine)}", "task": task, "metric": mine[0]["metric"], "runs": None, "counted": None,
            "at_0": mean(r["at_0"] for r in mine),
            "late": [mean(r["late"][i] for r in mine) for i in range(len(mine[0]["late"]))],
            "median_last": mean(r["median_last"] for r in mine),
            "classes": [sum(r["classes"][i] for r in mine) for i in range(3)],
            "off_last": mean(r["off_last"] for r in mine),
            "off_classes": [sum(r["off_classes"][i] for r in mine) for i in range(3)],
            "chance_s": mean(r["chance_s"] for r in mine), "beside": mean(r.get("beside") for r in mine)}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--arenas", default=DEFAULT_ARENAS,
                    help="comma-separated arena names; gen:A..B is a range of generator seeds")
    ap.add_argument("--tasks", default=",".join(TASKS), help="comma-separated, of avoid, dark, wall")
    ap.add_argument("--runs", type=int, default=12, help="runs per arena and task (seeds SEED, SEED+1, ...)")
    ap.add_argument("--seed", type=int, default=0, help="the first run's seed")
    ap.add_argument("--cycles", type=int, default=1000)
    ap.add_argument("--jobs", type=int, default=2, help="local worker processes (at most 2 on a shared machine)")
    ap.add_argument("--json", default=None, metavar="FILE", help="also write the rows and each arena's results")
    a = ap.parse_args(argv)
    from cgps_sim import ArenaError, load_arena
    from cgps_sim.arenagen import RESERVED_SEEDS, parse_spec

    try:
        arenas = arenas_of(a.arenas)
        for name in arenas:
            load_arena(name)  # a bad name fails before any run
    except (ValueError, ArenaError) as e:
        ap.error(str(e))
    tasks = [t for t in a.tasks.split(",") if t]
    bad = [t for t in tasks if t not in TASKS]
    if bad or not tasks:
        ap.error(f"--tasks: choose from {', '.join(TASKS)}, got {a.tasks!r}")
    if a.runs < 3 or a.cycles < 100:
        ap.error("--runs must be >= 3 (best and worst are left out) and --cycles >= 100")
    for name in arenas:
        if not name.startswith("gen:") or parse_spec(name)[1] not in RESERVED_SEEDS:
            print(f"# note: {name} is not a reserved held-out arena (gen:{RESERVED_SEEDS.start}.."
                  f"{RESERVED_SEEDS.stop - 1}); it may have been tuned on", file=sys.stderr)
    from cgps.robot.experiments import reproduce

    late = tuple(c for c in (a.cycles - 200, a.cycles - 100, a.cycles) if c >= 0)
    rows, full = [], {}
    t0 = time.perf_counter()
    for name in arenas:
        t1 = time.perf_counter()
        out = reproduce(tasks, runs=a.runs, cycles=a.cycles, seed=a.seed, arena=name, jobs=a.jobs,
                        show_progress=False, trace=False, controls=True)
        for task in tasks:
            res, _ = out[task]
            rows.append(row(name, task, res, late))
            full[f"{name}/{task}"] = res
        print(f"# {name}: {load_arena(name).description} ({time.perf_counter() - t1:.0f} s)", file=sys.stderr,
              flush=True)
    wall = time.perf_counter() - t0
    rows.sort(key=lambda r: (tasks.index(r["task"]), arenas.index(r["arena"])))
    shown = []
    for task in tasks:
        shown += [r for r in rows if r["task"] == task] + [pooled(rows, task)]
    print(f"Held-out arenas {a.arenas} ({len(arenas)}), seeds {a.seed}-{a.seed + a.runs - 1}, "
          f"{a.cycles} cycles; averages of {a.runs - 2} of {a.runs} runs (best and worst left out); "
          f"per 100 cycles: avoid collisions, dark seconds in the dark (of 120), wall exits from the band")
    print(table(shown, late))
    print(f"Wall time: {wall:.0f} s with --jobs {a.jobs}")
    if a.json:
        with open(a.json, "w", encoding="utf-8") as f:
            json.dump({"rows": shown, "results": full, "argv": sys.argv[1:] if argv is None else list(argv)}, f,
                      indent=1)
        print(f"written: {a.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
