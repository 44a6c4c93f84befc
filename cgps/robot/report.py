"""Reporting an experiment: results.json, a markdown table beside the paper's, PNG plots."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from . import paper

#: Colours of the primitives in trajectory plots (and the sim's trail), by index.
PRIMITIVE_COLOURS = ("#1f77b4", "#2ca02c", "#d62728", "#9467bd", "#ff7f0e", "#8c564b")


def _save(fig, path) -> Path:
    """Lay out, write and close a figure; returns its path."""
    plt = _mpl()
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    plt.close(fig)
    return path


def write_json(path: str | Path, obj: Any) -> Path:
    """Write JSON atomically (a temporary file renamed over the target)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(json.dumps(obj, indent=1) + "\n")
    os.replace(tmp, path)
    return path


def _fmt(v) -> str:
    if v is None:
        return "-"
    if isinstance(v, float):
        return f"{v:.2f}".rstrip("0").rstrip(".") if v != int(v) else f"{int(v)}"
    return str(v)


def markdown_table(results: dict[str, Any]) -> str:
    """The results laid out like the paper's Table 2/3, the paper's figures beside ours."""
    task = results["task"]
    if task == "adapt":
        return markdown_adapt(results)
    ref = paper.table(task)
    lines = [f"### {task}: {results['metric']} per {results['cycles'][1] - results['cycles'][0] if len(results['cycles']) > 1 else 100} tournament cycles",
             "",
             f"{results['runs']} runs, {results['counted_runs']} counted (best and worst left out)"
             + (f"; paper: {ref['title']}" if ref else "; the paper prints no table for this task"),
             ""]
    head = ["Tournament cycles", "Average", "Best", "Worst"]
    if ref:
        head += ["Paper average"] + (["Paper best", "Paper worst"] if ref["best"] else [])
    head += [results.get("secondary", {}).get("metric", "")]
    lines.append("| " + " | ".join(head) + " |")
    lines.append("|" + "---|" * len(head))
    sec = results.get("secondary", {}).get("average", [])
    for i, c in enumerate(results["cycles"]):
        row = [str(c), _fmt(results["average"][i]), _fmt(results["best"][i]),
               _fmt(results["worst"][i])]
        if ref:
            j = ref["cycles"].index(c) if c in ref["cycles"] else None
            row.append(_fmt(ref["average"][j]) if j is not None else "-")
            if ref["best"]:
                row += [_fmt(ref["best"][j]) if j is not None else "-",
                        _fmt(ref["worst"][j]) if j is not None else "-"]
        row.append(_fmt(round(sec[i], 1)) if i < len(sec) else "-")
        lines.append("| " + " | ".join(row) + " |")
    share = results.get("primitive_share")
    if share:
        last = share["average"][-1]
        lines += ["", "Primitive in control in the last window: " + ", ".join(
            f"{n} {100 * s:.0f} %" for n, s in zip(share["primitives"], last))]
    lines += ["", f"Wall time: {results['config'].get('wall_seconds', '?')} s"]
    return "\n".join(lines) + "\n"


def markdown_adapt(results: dict[str, Any]) -> str:
    lines = [f"### adapt: recovery after a change of the world ({results['runs']} runs, "
             f"{results['counted_runs']} counted)", "",
             f"Baseline (collisions per 100 cycles, learned, first arena), per run: "
             + ", ".join(_fmt(round(b, 2)) for b in results["baseline"]), "",
             "| Change | Recovered runs | Average cycles | Average simulated s | Paper |",
             "|---|---|---|---|---|"]
    for ev in results["events"]:
        lines.append(f"| {ev['event']} | {ev['recovered_runs']}/{results['runs']} | "
                     f"{_fmt(ev['average_cycles'])} | {_fmt(ev['average_seconds'])} | "
                     f"about {int(results['paper_seconds'])} s |")
    lines += ["", "Per run (cycles to recover; '-' never within the budget):", ""]
    for ev in results["events"]:
        lines.append(f"- {ev['event']}: " + ", ".join(_fmt(c) for c in ev["per_run_cycles"]))
    lines += ["", f"Wall time: {results['config'].get('wall_seconds', '?')} s"]
    return "\n".join(lines) + "\n"


def _mpl():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_learning_curve(results: dict[str, Any], path: str | Path) -> Path:
    """Every run (thin), the counted average (bold) with best..worst, the paper's average."""
    plt = _mpl()
    fig, ax = plt.subplots(figsize=(6, 3.6), dpi=80)
    cyc = np.asarray(results["cycles"])
    for i, m in enumerate(results["per_run"]):
        ax.plot(cyc, m, color="0.75", lw=0.8, label="runs" if i == 0 else None)
    ax.fill_between(cyc, results["best"], results["worst"], color="C0", alpha=0.15,
                    label="best..worst counted")
    ax.plot(cyc, results["average"], color="C0", lw=2.2, marker="o", ms=3,
            label=f"ours (average of {results['counted_runs']})")
    ref = paper.table(results["task"])
    if ref:
        ax.plot(ref["cycles"], ref["average"], color="C3", lw=1.5, ls="--", marker="s", ms=3,
                label="paper average")
    if results["task"] == "dark":
        ax.axhline(paper.TABLE3_MAX, color="0.5", lw=0.6, ls=":")
    ax.set_xlabel("tournament cycles (start of the 100-cycle window)")
    ax.set_ylabel(results["metric"])
    ax.set_title(f"{results['task']}: {results['metric']} per 100 cycles")
    ax.legend(fontsize=7, loc="best")
    ax.grid(alpha=0.3)
    return _save(fig, path)


def plot_trajectories(trace: Sequence[Sequence[float]], primitives: Sequence[str], path: str | Path,
                      *, segments: Sequence[tuple[int, int, str]], walls=None,
                      title: str = "") -> Path:
    """The robot's path, coloured by the primitive in control, in a few time segments.

    ``trace``: (x_mm, y_mm, primitive) per evaluation; ``segments``: (first
    evaluation, end, label) per panel; ``walls``: optional arena drawing,
    {"solids": [polygon (n, 2) in mm, ...], "dark": [polygon, ...],
    "size": (w, h)} (see arena_drawing).
    """
    plt = _mpl()
    tr = np.asarray(trace, dtype=float).reshape(-1, 3)
    fig, axes = plt.subplots(1, len(segments), figsize=(3.3 * len(segments), 3.4), dpi=80,
                             squeeze=False)
    for ax, (a, b, label) in zip(axes[0], segments):
        if walls:
            for poly in walls.get("dark", ()):
                ax.fill(poly[:, 0], poly[:, 1], color="0.85", zorder=0)
            for poly in walls.get("solids", ()):
                ax.fill(poly[:, 0], poly[:, 1], color="0.35", zorder=1)
            w, h = walls.get("size", (None, None))
            if w:
                ax.set_xlim(0, w)
                ax.set_ylim(0, h)
        part = tr[a:b]
        if len(part) > 1:
            for k in range(len(primitives)):
                m = part[:, 2] == k
                ax.scatter(part[m, 0], part[m, 1], s=3, color=PRIMITIVE_COLOURS[k % 6],
                           label=primitives[k])
            ax.plot(part[:, 0], part[:, 1], color="0.8", lw=0.4, zorder=0)
        ax.set_title(label, fontsize=8)
        ax.set_aspect("equal")
        ax.tick_params(labelsize=6)
    axes[0][0].legend(fontsize=6, markerscale=3, loc="upper left")
    if title:
        fig.suptitle(title, fontsize=9)
    return _save(fig, path)


def arena_drawing(arena) -> dict | None:
    """Outlines of an arena's solids and dark areas (mm) for plots, from the sim's Arena."""
    try:
        from cgps_sim.arena import load_arena, solid_outline
    except ImportError:
        return None
    a = load_arena(arena)
    dark = []
    for d in a.dark_areas:
        if d.shape == "circle":
            t = np.linspace(0, 2 * np.pi, 48)
            dark.append(np.stack([d.center[0] + d.radius * np.cos(t),
                                  d.center[1] + d.radius * np.sin(t)], axis=1))
        else:
            dark.append(np.asarray(d.points, dtype=float))
    return {"solids": [solid_outline(s) for s in a.solids], "dark": dark, "size": tuple(a.size)}


def plot_adapt(results: dict[str, Any], raw: list[dict], path: str | Path) -> Path:
    """Collisions per 100 cycles (sliding) around the changes of the world, one line a run."""
    plt = _mpl()
    fig, ax = plt.subplots(figsize=(6.5, 3.6), dpi=80)
    for i, r in enumerate(raw):
        pc = np.asarray(r.get("per_cycle", []), dtype=float)
        if pc.size < 100:
            continue
        sl = np.convolve(pc, np.ones(100), mode="valid")
        ax.plot(np.arange(sl.size), sl, lw=0.9, label=f"seed {r['seed']}")
        for ev in r["events"]:
            ax.axvline(ev["at_cycle"], color="0.4", lw=0.6, ls=":")
    ax.set_xlabel("tournament cycle (start of a sliding 100-cycle window)")
    ax.set_ylabel("collisions per 100 cycles")
    ax.set_title("adapt: lifted to another arena, then obstacles moved (dotted)")
    ax.legend(fontsize=6)
    ax.grid(alpha=0.3)
    return _save(fig, path)


def median_counted_run(results: dict[str, Any]) -> int:
    """Index of the counted run whose overall score is the median (the one to show)."""
    keep = results["config"].get("counted", list(range(results["runs"])))
    scores = sorted((float(np.mean(results["per_run"][i])), i) for i in keep)
    return scores[len(scores) // 2][1]


def write_report(out: str | Path, results: dict[str, Any], raw: list[dict],
                 walls=None) -> dict[str, Path]:
    """results.json, results.md and the PNGs of one task into ``out``; returns their paths."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    paths = {"json": write_json(out / "results.json", results)}
    md = markdown_table(results)
    (out / "results.md").write_text(md)
    paths["md"] = out / "results.md"
    if results["task"] == "adapt":
        paths["adapt"] = plot_adapt(results, raw, out / "adapt.png")
        return paths
    paths["curve"] = plot_learning_curve(results, out / "learning_curve.png")
    i = median_counted_run(results)
    trace = raw[i].get("trace")
    if trace:
        n = len(trace)
        w = 4 * results["config"]["controller"]["window_cycles"]
        segs = [(0, min(w, n), "cycles 0-100 (random programs)"),
                (max(0, n // 2 - w // 2), n // 2 + w // 2, "middle window"),
                (max(0, n - w), n, "last window")]
        paths["trajectory"] = plot_trajectories(
            trace, raw[i]["primitives"], out / "trajectory.png", segments=segs, walls=walls,
            title=f"{results['task']}: seed {raw[i]['seed']}, coloured by the primitive in control")
    return paths
