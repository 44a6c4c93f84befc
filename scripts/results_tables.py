"""The tables of docs/results.md ("Tables, seeds 0-11") from the results.json files of reproduce runs.

usage: python scripts/results_tables.py [--every N] DIR [DIR ...]

Each DIR is the --out of `cgps reproduce all` (task folders avoid/, dark/, wall/ inside) or of a
single task (a results.json inside).  Prints one markdown table per task and arena: the paper's
protocol (average of the counted runs, best, worst), the median of all runs with its bootstrap
95 % interval, learning off (median, same seeds), the task's second measure (median) and the
paper's figure; then the last window's classes and, for dark, the chance level.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from cgps.robot import paper

#: The measure shown beside each task's metric (a key of results.json "measures").
SECOND = {"avoid": "contact_s", "dark": "mm_travelled", "wall": "mm_along_band"}


def _fmt(x) -> str:
    if x is None:
        return "-"
    return (f"{x:.1f}".rstrip("0").rstrip(".") or "0") if isinstance(x, float) else str(x)


def table(path: Path, every: int = 100) -> str:
    d = json.loads(path.read_text())
    task, cycles, arena = d["task"], d["cycles"], d["config"]["arena"]
    ctrl = d.get("controls", {})
    st, cst = d["stats"], ctrl.get("stats", {})
    second = SECOND.get(task)
    sec = d.get("measures", {}).get(second, {}).get("median", []) if second else []
    pap = paper.table(task)
    head = ["cycles", f"average ({d['counted_runs']} counted)", "best", "worst",
            f"median of {d['runs']} [95 % CI]", f"learning off (median of {d['runs']})"]
    if sec:
        head.append(f"{second} (median)")
    if pap:
        head.append("paper")
    lines = [f"#### {arena}, {task}: {d['metric']} per 100 cycles", "",
             "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for i, c in enumerate(cycles):
        if c % every and i != len(cycles) - 1:
            continue
        row = [c, d["average"][i], d["best"][i], d["worst"][i],
               f"{_fmt(st['median'][i])} [{_fmt(st['ci95_low'][i])}, {_fmt(st['ci95_high'][i])}]",
               cst["median"][i] if cst.get("median") and i < len(cst["median"]) else None]
        if sec:
            row.append(round(sec[i], 1))
        if pap:
            row.append(str(pap["average"][pap["cycles"].index(c)]) if c in pap["cycles"] else None)
        lines.append("| " + " | ".join(_fmt(x) for x in row) + " |")
    cl, ccl = d.get("classes", []), ctrl.get("classes", [])
    note = (f"Last window: learned {cl.count('learned')}, parked {cl.count('parked')}, "
            f"not_learned {cl.count('not_learned')} of {len(cl)} (learning off: learned "
            f"{ccl.count('learned')}, parked {ccl.count('parked')})")
    if "chance_s" in ctrl:
        note += f"; chance level {ctrl['chance_s']:.1f} s"
    lines += ["", note + "."]
    return "\n".join(lines)


def main(argv: list[str]) -> int:
    if not argv:
        print(__doc__.strip().splitlines()[2], file=sys.stderr)
        return 2
    every = 100
    if argv[0] == "--every":
        if len(argv) < 3 or not argv[1].isdigit() or int(argv[1]) % 100 or int(argv[1]) == 0:
            print("results_tables: --every takes a positive multiple of 100 and then DIRs", file=sys.stderr)
            return 2
        every, argv = int(argv[1]), argv[2:]
    out = []
    for a in argv:
        p = Path(a)
        files = [p / "results.json"] if (p / "results.json").exists() else sorted(p.glob("*/results.json"))
        if not files:
            print(f"results_tables: {p}: no results.json in it nor in its task folders", file=sys.stderr)
            return 2
        out += [table(f, every) for f in files if json.loads(f.read_text()).get("task") in SECOND]
    print("\n\n".join(out))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
