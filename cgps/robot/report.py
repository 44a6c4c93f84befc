"""Reporting an experiment: results.json, a markdown table beside the paper's, PNG plots."""

from __future__ import annotations

from pathlib import Path
from typing import Any, Sequence

import numpy as np

from .. import common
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
    """Write JSON atomically (cgps.common's one writer: temporary file, fsync, rename)."""
    return common.write_json(path, obj)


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
        for where in ("dark", "light"):
            rows = share.get(f"in_{where}")
            if rows and any(v is not None for v in rows[-1]):
                lines.append(f"- while in the {where}: " + ", ".join(
                    f"{n} {'-' if v is None else f'{100 * v:.0f} %'}" for n, v in zip(share["primitives"], rows[-1])))
    lines += _measures_section(results)
    lines += ["", f"Wall time: {results['config'].get('wall_seconds', '?')} s"]
    return "\n".join(lines) + "\n"


#: The honest measures shown per task in results.md (results.json has them all).
TASK_MEASURES = {"avoid": ("collisions", "contact_s", "mm_travelled"),
                 "dark": ("dark_s", "mm_travelled", "collisions", "contact_s"),
                 "wall": ("exits", "mm_in_band", "mm_along_band", "contact_s", "collisions")}


def _measures_section(results: dict[str, Any]) -> list[str]:
    """Medians over all runs of the honest measures, learning on and off, and the classes."""
    cfg = results["config"]
    lines = ["", f"Arena {cfg.get('arena', '?')}, seeds {_seeds(cfg.get('seeds', []))}, "
                 f"{results['runs']} runs ({results['counted_runs']} counted above)."]
    healthy = results.get("healthy", {})
    if cfg.get("faults"):
        lines += ["", "Sensor faults in every run and its control: " + ", ".join(
            f"{k} {v['kind']}" + (f" from {_fmt(v['at_s'])} s" if v.get("at_s") else "")
            for k, v in cfg["faults"].items())
                  + ("; beside them, the same seeds learning with every sensor sound (healthy)."
                     if healthy else ".")]
    st = results.get("stats")
    for label, s in (("All runs", st), ("Healthy runs", healthy.get("stats"))):
        if s:
            lines += ["", f"{label}: median of the metric per window [bootstrap 95 % interval]: " + ", ".join(
                f"{c}: {_fmt(m)} [{_fmt(lo)}, {_fmt(hi)}]" for c, m, lo, hi in
                zip(results["cycles"], s["median"], s["ci95_low"], s["ci95_high"]))]
    meas = results.get("measures")
    if not meas:
        return lines
    ctl = results.get("controls", {})
    names = [n for n in TASK_MEASURES.get(results["task"], tuple(meas)) if n in meas]  # older files: fewer
    beside = [(g["measures"], label) for g, label in ((ctl, "learning off"), (healthy, "healthy"))
              if g.get("measures")]
    head = ["Tournament cycles"] + [f"{n} (median)" for n in names]
    for _, label in beside:
        head += [f"{n}, {label}" for n in names]
    lines += ["", "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for i, c in enumerate(results["cycles"]):
        row = [str(c)] + [_fmt(round(meas[n]["median"][i], 1)) for n in names]
        for m, _ in beside:
            row += [_fmt(round(m[n]["median"][i], 1)) for n in names]
        lines.append("| " + " | ".join(row) + " |")
    if "chance_s" in ctl:
        lines += ["", f"Chance level (the dark share of the reachable floor x the window): "
                      f"{_fmt(ctl['chance_s'])} s per window."]
    cls = results.get("classes")
    if cls:
        counts = {k: cls.count(k) for k in ("learned", "parked", "not_learned")}
        others = [(label, g["classes"]) for g, label in ((ctl, "learning off"), (healthy, "healthy"))
                  if g.get("classes")]
        lines += ["", "Classes of the last window: " + ", ".join(f"{k} {v}" for k, v in counts.items())
                  + "".join(f" ({label}: " + ", ".join(f"{k} {c.count(k)}" for k in counts) + ")"
                            for label, c in others),
                  "", f"Rule: {results.get('class_rule', '')}."]
    return lines


def _seeds(seeds) -> str:
    seeds = list(seeds)
    if seeds and seeds == list(range(seeds[0], seeds[0] + len(seeds))):
        return f"{seeds[0]}-{seeds[-1]}"
    return ", ".join(map(str, seeds))


#: How results.md names the robots of ``reproduce adapt`` (cgps.robot.adapt.ARMS).
ADAPT_ARM_NAMES = {"learning": "learning (after the change)", "frozen": "frozen (learning off after it)",
                   "fresh": "fresh (random programs, learning)", "unchanged": "no change, learning",
                   "unchanged_frozen": "no change, frozen"}


def _adapt_summary(results: dict[str, Any]) -> list[str]:
    """The summary table of ``reproduce adapt``: per change, the first window after it."""
    from .adapt import summary_rows

    if not all("disrupted_first_window" in ev for ev in results["events"]):
        return []  # a results.json of before the summary
    w = results["config"]["controller"]["window_cycles"]
    lines = [f"Summary: median collisions of {results['runs']} runs in the first {w} cycles after the change "
             f"(in brackets the runs `learned` in it: few collisions while moving, the class rule); "
             f"of the {results['learned_runs']} runs learned before it, those the change disrupted (their "
             f"frozen twin above {_fmt(results.get('bound', 10.0))}) and how many of them recovered "
             f"(learning / frozen), with the first window over the disrupted runs alone; then the whole "
             f"{results['config']['after_cycles']} cycles after the change, the mean collisions per run; and the "
             f"rule by the class rule, window by window (disrupted: the frozen twin not `learned` in the first "
             f"window; recovered: a window `learned`):", "",
             "| Change | learning | frozen | fresh | no change | learning beats both | disrupted of learned "
             "| recovered, learning / frozen (median cycles) | disrupted runs: learning / frozen / fresh, "
             "learning fewer / more than frozen | whole run, mean: learning / frozen / fresh, learning fewer / "
             "more than frozen | by class: disrupted of learned, recovered learning / frozen / fresh |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in summary_rows(results):
        d = r["disrupted_first_window"]
        n = r.get("learned_first") or {}
        cell = {a: _fmt(r[a]) + ("" if n.get(a) is None else f" ({n[a]})") for a in ("learning", "frozen", "fresh",
                                                                                     "unchanged")}
        lines.append(f"| {r['event']} | {cell['learning']} | {cell['frozen']} | {cell['fresh']} | "
                     f"{cell['unchanged']} | {'yes' if r['beats_both'] else 'no'} | "
                     f"{r['disrupted_runs']} of {r['learned_runs']} | {r['recovered_runs']} / "
                     f"{r['frozen_recovered_runs']} ({_fmt(r['median_cycles'])}) | "
                     + ("-" if d is None else f"{_fmt(d['learning'])} / {_fmt(d['frozen'])} / {_fmt(d['fresh'])}, "
                                              f"{d['fewer_than_frozen']} / {d['more_than_frozen']}") + " | "
                     + ("-" if not (t := r["whole_run"]) else
                        f"{_fmt(t['learning'])} / {_fmt(t['frozen'])} / {_fmt(t['fresh'])}, "
                        f"{t['fewer_than_frozen']} / {t['more_than_frozen']}") + " | "
                     + ("-" if not (c := r.get("class_recovery")) else
                        f"{c['disrupted_runs']} of {c['learned_runs']}, {c['learning']['recovered_runs']} / "
                        f"{c['frozen']['recovered_runs']} / {c['fresh']['recovered_runs']}") + " |")
    return lines + [""]


def markdown_adapt(results: dict[str, Any]) -> str:
    cfg = results["config"]
    n = results["runs"]
    cyc_s = cfg.get("cycle_s", 1.2)
    lines = ["### adapt: collisions per 100 cycles after a change of the world", "",
             f"Learned {cfg['cycles_learned']} cycles in arena {cfg['arena']}, seeds {_seeds(cfg['seeds'])}; "
             f"{results['learned_runs']} of {n} runs learned (moving) before the changes. "
             f"Per window after the change ({cfg['after_cycles']} cycles after it, {cyc_s:g} s per cycle): "
             f"the median of the collisions over all {n} runs, and in brackets the runs `learned` in "
             f"that window (at most {_fmt(results.get('bound', 10.0))} collisions while moving):", ""]
    lines += _adapt_summary(results)
    for ev in results["events"]:
        wins = ev["windows_after"]
        lines += [f"#### {ev['event']}", "",
                  "| Robot | " + " | ".join(f"{w}-{w + cfg['controller']['window_cycles']}" for w in wins) + " |",
                  "|---|" + "---|" * len(wins)]
        for arm, d in ev["arms"].items():
            cc = d.get("class_counts", {}).get("learned")
            lines.append(f"| {ADAPT_ARM_NAMES.get(arm, arm)} | "
                         + " | ".join(_fmt(round(v, 2)) + ("" if cc is None else f" ({cc[j]})")
                                      for j, v in enumerate(d["median"])) + " |")
        pf, pr = ev["paired_learning_vs"]["frozen"], ev["paired_learning_vs"]["fresh"]
        lines += ["", "Learning beats frozen and fresh (median): "
                  + ", ".join(f"{w}-{w + 100} {'yes' if b else 'no'}" for w, b in zip(wins, ev["beats_frozen_and_fresh"]))
                  + f". Per run, learning fewer / more collisions than frozen: "
                  + ", ".join(f"{a} / {b}" for a, b in zip(pf["fewer"], pf["more"]))
                  + f"; than fresh: " + ", ".join(f"{a} / {b}" for a, b in zip(pr["fewer"], pr["more"]))
                  + f" (of {n}, per window)."]
        r = ev["recovery"]
        lr = r["learning"]
        med = lr["median_cycles"]
        lines += ["", f"Recovery ({cfg.get('recovery_rule', '')}): of {lr['learned_runs']} learned runs "
                      f"{lr['disrupted_runs']} disrupted, the learning robot recovered in {lr['recovered_runs']}, "
                      f"median {_fmt(med)} cycles"
                      + ("" if med is None else f" ({_fmt(round(med * cyc_s, 1))} s; paper about "
                                                f"{int(results['paper_seconds'])} s)")
                      + f"; the frozen robot in {r['frozen']['recovered_runs']} (median "
                        f"{_fmt(r['frozen']['median_cycles'])}), the fresh one in {r['fresh']['recovered_runs']} "
                        f"(median {_fmt(r['fresh']['median_cycles'])})."]
        g = ev.get("gp")
        if g:
            tw = g["tournaments_per_window_median"]
            lines += ["", "The learning robot's populations (medians over runs): tournaments per window after "
                          "the change " + "; ".join(f"{p} " + "/".join(_fmt(round(row[k], 1)) for row in tw)
                                                     for k, p in enumerate(g["populations"]))
                      + f"; distinct programs / behaviours of {cfg['controller']['gp']['size']} at the change -> at the end: "
                      + "; ".join(f"{p} {_fmt(g['diversity_at_change_median'][p]['programs'])}/"
                                  f"{_fmt(g['diversity_at_change_median'][p]['behaviours'])} -> "
                                  f"{_fmt(g['diversity_end_median'][p]['programs'])}/"
                                  f"{_fmt(g['diversity_end_median'][p]['behaviours'])}" for p in g["populations"])
                      + ("; children born / novel (unlike their parents and all at the change), summed over "
                         "the runs, per window: " + "; ".join(
                             f"{p} " + ", ".join(f"{int(b[k])}/{int(v[k])}" for b, v in zip(
                                 g["births_per_window_total"], g["novel_births_per_window_total"]))
                             for k, p in enumerate(g["populations"])) if "births_per_window_total" in g else "")
                      + "; born after the change: "
                      + ", ".join(f"{p} {_fmt(v)}" for p, v in g["born_after_change_median"].items()) + "."]
        lines.append("")
    nc = results.get("no_change_recovery")
    if nc:
        lines += [f"The rule with nothing changed (no change, learning vs no change, frozen): "
                  f"{nc['disrupted_runs']} of {nc['learned_runs']} learned runs disrupted, "
                  f"{nc['recovered_runs']} recovered.", ""]
    lines += [f"Wall time: {cfg.get('wall_seconds', '?')} s"]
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
    st = results.get("stats")
    if st:
        ax.plot(cyc, st["median"], color="C2", lw=1.2, label=f"median of all {results['runs']}")
    ctl = results.get("controls", {})
    if "stats" in ctl:
        ax.plot(cyc, ctl["stats"]["median"], color="k", lw=1.2, ls="-.", label="learning off (median)")
    if "chance_s" in ctl:
        ax.axhline(ctl["chance_s"], color="C1", lw=1.0, ls=":", label="chance")
    healthy = results.get("healthy", {})
    if "stats" in healthy:
        ax.plot(cyc, healthy["stats"]["median"], color="C4", lw=1.2, ls="--", label="healthy sensors (median)")
    cfg = results["config"]
    ax.set_xlabel("tournament cycles (start of the 100-cycle window)")
    ax.set_ylabel(results["metric"])
    ax.set_title(f"{results['task']}: {results['metric']} per 100 cycles\narena {cfg.get('arena', '?')}, "
                 f"seeds {_seeds(cfg.get('seeds', []))}, {results['counted_runs']} of {results['runs']} "
                 f"runs averaged", fontsize=8)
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
    """One panel per change: the median over runs of the collisions in the last 100 cycles (a
    window sliding by 10 cycles), for each robot after the change and the two without one."""
    plt = _mpl()
    evs = results["events"]
    window = results["config"]["controller"]["window_cycles"]
    cols = min(3, len(evs))
    rows = -(-len(evs) // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(4.2 * cols, 3.4 * rows), dpi=80, squeeze=False)
    for ax in axes.flat[len(evs):]:
        ax.set_visible(False)
    for k, (ax, ev) in enumerate(zip(axes.flat, evs)):
        for j, (arm, d) in enumerate(ev["arms"].items()):
            ref = arm.startswith("unchanged")
            sl = d.get("sliding")
            if sl and sl["ends"]:
                x, y = sl["ends"], sl["median"]
            else:  # a results.json of before the sliding window: the windows' medians
                x, y = np.asarray(ev["windows_after"]) + window, d["median"]
            ax.plot(x, y, lw=1.0 if ref else 1.8, ls=":" if ref else "-", color=f"C{j}",
                    label=ADAPT_ARM_NAMES.get(arm, arm))
        ax.axhline(results["bound"], color="0.5", lw=0.6, ls="--")
        ax.axvline(window, color="0.7", lw=0.6)
        rec = ev.get("recovery", {}).get("learning")
        ax.set_title(ev["event"] + ("" if not rec else f" (disrupted {rec['disrupted_runs']} of "
                                                       f"{rec['learned_runs']} learned)"), fontsize=8)
        ax.set_xlabel(f"cycles after the change (end of a {window}-cycle window)", fontsize=7)
        ax.set_ylabel(f"collisions in the last {window} cycles (median of {results['runs']})", fontsize=7)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=6)
    fig.suptitle(f"adapt: learned in arena {results['config']['arena']}, seeds {_seeds(results['config']['seeds'])}",
                 fontsize=9)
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
