"""The report of a ``cgps bench`` result: the text table, the JSON file, the PNG chart."""

from __future__ import annotations

from pathlib import Path
from typing import Any, Callable

from .. import common


def _f(v, fmt: str, na: str = "n/a") -> str:
    return na if v is None else format(v, fmt)


def _ratio(v) -> str:
    """A ratio with about three significant digits."""
    if v is None:
        return "n/a"
    if v >= 100:
        return f"{v:.0f}"
    if v >= 10:
        return f"{v:.1f}"
    if v >= 0.1:
        return f"{v:.2f}"
    return f"{v:.2g}"


def _pct(v) -> str:
    if v is None:
        return "n/a"
    v *= 100
    return f"{v:.0f}%" if v >= 10 else f"{v:.1f}%" if v >= 1 else f"{v:.2g}%"


def _share(frac, isa_) -> str:
    """A share of a limit and its ISA ("94% avx512"), or n/a."""
    return "n/a" if frac is None else f"{_pct(frac)} {isa_}"


def _g(v: float) -> str:
    """G GP-ops/s, readable from 1e-5 to 1e3."""
    return f"{v:.3f}" if v >= 0.01 else f"{v:.2e}"


def _header(res: dict[str, Any]) -> list[str]:
    """The machine, the software, the backends and the limit."""
    m, cfg = res["machine"], res["config"]
    L: list[str] = []
    w = L.append
    git = m["git"]
    L = []
    w = L.append
    w(f"cgps bench{' --quick' if cfg.get('quick') else ''}  ({m['date_utc']})")
    widest = next((t for t in ("avx512", "avx2", "scalar") if m["targets"].get(t)), "none")
    w(f"machine : {m['host']}  {m['cpu']} (family {m['cpu_family']} model {m['cpu_model']}, "
      f"{m['cores']} cores; widest ISA {widest})")
    w(f"flags   : {' '.join(m['cpu_flags_simd']) or '-'}   targets: "
      f"{', '.join(t for t, ok in m['targets'].items() if ok) or 'none'}   "
      f"interp variant: {m['interp_variant']}")
    w(f"software: {m['os']}; Python {m['python']}, numpy {m['numpy']}, cffi {m['cffi']}, "
      f"deap {m['deap'] or 'not installed'}")
    w(f"cgps    : {m['cgps']}  commit {git['commit'] or 'unknown'}"
      f"{' (+ uncommitted changes)' if git['dirty'] else ''}")
    w(f"load    : {' '.join(f'{v:.2f}' for v in m['loadavg'] or [])} (shared machine: medians "
      f"of {cfg['repeats']} repeats, all backends side by side in one process)")
    w(f"backends: {', '.join(res['backends'])}")
    for b, why in res["unavailable"].items():
        w(f"  {b}: not available: {why}")
    ce = res["ceiling"]
    if ce["status"] == "ok":
        w("limit   : " + ", ".join(f"{t} {g:.1f}" for t, g in ce["gops"].items())
          + " G GP-ops/s (the GP mix, measured here by cgps.bench.limit); each backend below is")
        w("          a share of its own ISA's: jit, python and deap of scalar, simd of its width, "
          "interp of its variant, numpy of the widest")
        if ce.get("sittings"):
            w("          the faster of two measurements, before and after the throughput runs: "
              + ", ".join(f"{t} {a:.1f} / {b:.1f}" for t, (a, b) in ce["sittings"].items()
                          if a is not None and b is not None))
    else:
        w(f"limit   : n/a ({ce['reason']})")
    w("")
    return L


def _throughput(res: dict[str, Any]) -> list[str]:
    """Throughput per backend, length and batch size."""
    cfg = res["config"]
    L: list[str] = []
    w = L.append
    w(f"Throughput: {cfg['programs']} random programs per length, {cfg['n_inputs']} inputs, "
      f"1 output, all instructions run (effective-code off).")
    w(f"Outputs checked before timing: equal to the reference on the first {cfg['check_cases']} "
      f"cases and {cfg['check_cases']} spread over the rest,")
    w("and to numpy (which agreed with the reference there) on every case."
      if res.get("numpy_checked_against_reference", True) else
      "and to the reference on every case: NUMPY DISAGREED WITH THE REFERENCE (see the JSON).")
    w("(spread: the interquartile range of the samples over their median, the noise of this run)")
    w(f"{'backend':<12} {'instr':>5} {'cases':>6} {'ns/(i*c)':>10} {'spread':>7} {'G ops/s':>9} "
      f"{'x python':>9} {'x interp':>9} {'of limit':>15}")
    cells = res["throughput"]
    for Ln in cfg["lengths"]:
        for n in cfg["cases"]:
            for c in cells:
                if c["length"] != Ln or c["cases"] != n:
                    continue
                name = c["backend"] + ("*" if c.get("peer") else "")
                if c["status"] == "ok":
                    frac = _share(c.get("limit_fraction"), c.get("limit_isa"))
                    subset = (f"  ({c['programs']} of {c['of_programs']} programs: the others' "
                              f"trees are too large)" if c.get("peer")
                              and c["programs"] < c["of_programs"] else "")
                    w(f"{name:<12} {Ln:>5} {n:>6} {c['ns_per_op']:>10.3f} "
                      f"{_pct(c.get('spread')):>7} {_g(c['gops']):>9} "
                      f"{_ratio(c.get('ratio_python')):>9} {_ratio(c.get('ratio_interp')):>9} "
                      f"{frac:>15}{subset}")
                else:
                    w(f"{name:<12} {Ln:>5} {n:>6}   {c['status']}: {c['reason']}")
        w("")
    return L


def _peer(res: dict[str, Any]) -> list[str]:
    """How the DEAP peer ran (trees, like-for-like)."""
    cells = res["throughput"]
    L: list[str] = []
    w = L.append
    if any(c.get("peer") for c in cells):
        w("* DEAP peer: the same programs as expression trees (effective instructions only, shared "
          "subexpressions expanded),")
        w("  G ops/s counts the linear program's instructions x cases (the same work for the same "
          "outputs). 'deap': its")
        w("  compiled lambda called per case; 'deap+numpy': called once on uint32 columns.")
        w("  Tree sizes (nodes; effective instructions; depth) per length:")
        for Ln, info in res["peer"]["trees"].items():
            parts = [f"{e['tree_nodes']:.3g}n/{e['effective']}e/d{e['depth']}"
                     + ("" if e["status"] == "ok" else " (not built)") for e in info]
            w(f"    {Ln:>3}: " + "; ".join(parts))
        for line in _peer_vs_effective(res):
            w(line)
        w("")
    elif res["peer"]["status"] != "ok":
        w(f"DEAP peer: {res['peer']['status']}: {res['peer']['reason']}")
        w("")
    return L


def _effective(res: dict[str, Any]) -> list[str]:
    """Effective-code compilation, apart."""
    L: list[str] = []
    w = L.append
    eff = [e for e in res.get("effective", []) if e["status"] == "ok"]
    if eff:
        w(f"Effective-code compilation, apart (the same programs, only the instructions that reach "
          f"r0; {eff[0]['cases']} cases):")
        for e in res["effective"]:
            if e["status"] == "ok":
                w(f"  {e['backend']:<10} {e['length']:>4} instr (effective {e['effective_instructions']}):"
                  f" full {e['full_call_s'] * 1e6:.1f} us, effective {e['effective_call_s'] * 1e6:.1f} us"
                  f" per call: x{e['speedup']:.2f} from skipped work")
            else:
                w(f"  {e['backend']:<10} {e['length']:>4} instr: {e['status']}: {e['reason']}")
        w("")
    return L


def _rows_section(res: dict[str, Any], key: str, name: str, head: Callable[[dict], list[str]],
                  ok_line: Callable[[dict], str], bad_line: Callable[[dict], str]) -> list[str]:
    """A section of rows ``res[key]``: nothing when the run has none, one line when it did not
    run, else ``head(section)``, a line a row (``ok_line`` for a row that is ok, ``bad_line`` for
    the others) and a blank line."""
    sec = res.get(key)
    if sec is None:
        return []
    if sec["status"] != "ok":
        return [f"{name}: {sec['status']}: {sec['reason']}", ""]
    return head(sec) + [ok_line(r) if r["status"] == "ok" else bad_line(r) for r in sec["rows"]] + [""]


def _prepared(res: dict[str, Any]) -> list[str]:
    """Prepared cases (cgps.Cases) against the plain array."""
    def head(p):
        return ["Prepared cases: fn(cases), cases = cgps.Cases(x) made once, against fn(x) on the int32 array "
                f"({p['note']}):",
                f"{'backend':<12} {'instr':>5} {'cases':>6} {'fn(x) G/s':>10} {'fn(cases) G/s':>14} "
                f"{'x':>6} {'fn(x) of limit':>15} {'fn(cases) of limit':>19}"]

    def ok_line(r):
        isa_ = r["limit_isa"]
        return (f"{r['backend']:<12} {r['length']:>5} {r['cases']:>6} {_g(r['array_gops']):>10} "
                f"{_g(r['cases_gops']):>14} {_ratio(r['speedup']):>6} "
                f"{_share(r['array_limit_fraction'], isa_):>15} {_share(r['limit_fraction'], isa_):>19}")

    return _rows_section(res, "prepared", "Prepared cases", head, ok_line, lambda r: (
        f"{r['backend']:<12} {r['length']:>5} {r['cases']:>6}   {r['status']}: {r['reason']}"))


def _batch(res: dict[str, Any]) -> list[str]:
    """Many programs per call (cgps.compile_many) against the loop of single calls."""
    def head(b):
        return [f"Many programs per call ({b['note']}); us per call of all of them, median:",
                f"{'backend':<12} {'loop us':>9} {'batch us':>9} {'error us':>9} {'batch x loop':>13} "
                f"{'error x loop':>13} {'batch of limit':>15} {'error of limit':>15}"]

    def ok_line(r):
        isa_ = r["limit_isa"]
        return (f"{r['backend']:<12} {r['loop_call_s'] * 1e6:>9.1f} {r['batch_call_s'] * 1e6:>9.1f} "
                f"{r['error_call_s'] * 1e6:>9.1f} {_ratio(r['batch_speedup']):>13} "
                f"{_ratio(r['error_speedup']):>13} {_share(r['limit_fraction'], isa_):>15} "
                f"{_share(r['error_limit_fraction'], isa_):>15}")

    return _rows_section(res, "batch", "Many programs per call", head, ok_line,
                         lambda r: f"{r['backend']:<12}   {r['status']}: {r['reason']}")


def _compile(res: dict[str, Any]) -> list[str]:
    """Compile time per program."""
    cfg = res["config"]
    L: list[str] = []
    w = L.append
    w("Compile time per program (us, median, through cgps.compile: emit and seal, programs kept alive):")
    by_b: dict[str, dict[int, dict]] = {}
    for c in res["compile"]:
        by_b.setdefault(c["backend"], {})[c["length"]] = c
    w(f"{'backend':<12} " + " ".join(f"{f'{Ln} instr':>10}" for Ln in cfg["lengths"]) + "  meaning")
    for b, row in by_b.items():
        vals = [(f"{row[Ln]['us_per_program']:.2f}" if row.get(Ln, {}).get("status") == "ok"
                 else row.get(Ln, {}).get("status", "-")) for Ln in cfg["lengths"]]
        meaning = next(iter(row.values()))["meaning"]
        w(f"{b:<12} " + " ".join(f"{v:>10}" for v in vals) + f"  {meaning}")
    w("")
    return L


def _calls(res: dict[str, Any]) -> list[str]:
    """Call overhead and one control decision."""
    L: list[str] = []
    w = L.append
    cd = res["control_decision"]
    w("Call overhead (one call fn(x), one case of shape (k,), program 'r0 = r0 + 1') and the latency")
    w(f"of one control decision ({cd['how']};")
    w(f"a random {cd['program_length']}-instruction program, {cd['n_inputs']} inputs, "
      f"{cd['n_outputs']} outputs), medians:")
    w(f"{'backend':<12} {'call ns':>9} {'decision us':>12} {'of a 10 ms tick':>16}")
    calls = {c["backend"]: c for c in res["call_overhead"]}
    for c in cd["rows"]:
        o = calls.get(c["backend"], {})
        call = f"{o['ns_per_call']:.0f}" if o.get("status") == "ok" else o.get("status", "-")
        if c["status"] == "ok":
            w(f"{c['backend']:<12} {call:>9} {c['us_per_decision']:>12.2f} "
              f"{_pct(c['fraction_of_tick']):>16}")
        else:
            w(f"{c['backend']:<12} {call:>9}   {c['status']}: {c['reason']}")
    w("")
    return L


def _robot(res: dict[str, Any]) -> list[str]:
    """The simulation and the on-line loop."""
    L: list[str] = []
    w = L.append
    s = res["simulation"]
    if s["status"] == "ok":
        for r in s["rows"]:
            if r["status"] == "ok":
                w(f"Simulation (ticks_per_step={r['ticks_per_step']}): {r['ticks_per_s']:.0f} ticks/s, "
                  f"real-time factor {r['real_time_factor']:.1f} ({r['steps']} steps)")
            else:
                w(f"Simulation (ticks_per_step={r['ticks_per_step']}): {r['status']}: {r['reason']}")
    else:
        w(f"Simulation: {s['status']}: {s['reason']}")
    o = res["online"]
    if o["status"] == "ok":
        w("On-line loop (OnlineController, task avoid, on the simulation; a cycle = 4 evaluations):")
        for r in o["rows"]:
            if r["status"] == "ok":
                w(f"  {r['backend']:<8} {r['cycles_per_s']:8.1f} tournament cycles/s "
                  f"({r['robot_seconds_per_s']:.0f} robot s/s; {100 * r['sim_share']:.0f}% in the "
                  f"simulation; GP {r['gp_us_per_cycle']:.0f} us/cycle; {r['cycles']} cycles)")
            else:
                w(f"  {r['backend']:<8} {r['status']}: {r['reason']}")
    else:
        w(f"On-line loop: {o['status']}: {o['reason']}")
    return L


def _footer(res: dict[str, Any]) -> list[str]:
    """Duration and load."""
    m = res["machine"]
    L: list[str] = []
    w = L.append
    after = m.get("loadavg_after")
    w(f"\n({res['seconds']:.1f} s; load average after: "
      f"{' '.join(f'{v:.2f}' for v in after) if after else 'n/a'})")
    return L


REPORT_PARTS = (_header, _throughput, _peer, _effective, _prepared, _batch, _compile, _calls, _robot, _footer)


def format_report(res: dict[str, Any]) -> str:
    """The text report of a ``run`` result (or of its saved JSON): REPORT_PARTS in order."""
    return "\n".join(line for part in REPORT_PARTS for line in part(res))


def _peer_vs_effective(res: dict[str, Any]) -> list[str]:
    """DEAP against cgps both running only the effective code, per call, at the largest batch.

    Only when DEAP ran every program of the length (else the programs differ).
    """
    n = max(res["config"]["cases"])
    eff = [e for e in res.get("effective", []) if e["status"] == "ok" and e["cases"] == n]
    out = []
    for c in res["throughput"]:
        if not (c.get("peer") and c["status"] == "ok" and c["cases"] == n
                and c["programs"] == c["of_programs"]):
            continue
        same = [e for e in eff if e["length"] == c["length"]]
        if not same:
            continue
        best = min(same, key=lambda e: e["effective_call_s"])
        out.append(f"  like for like ({c['length']} instr, {n} cases, effective code on both sides): "
                   f"{c['backend']} {c['call_s'] * 1e6:.1f} us per call, {best['backend']} "
                   f"{best['effective_call_s'] * 1e6:.1f} us ({c['backend']} takes "
                   f"{c['call_s'] / best['effective_call_s']:.3g} x the time)")
    return out


def write_json(res: dict[str, Any], path: Path) -> None:
    common.write_json(path, res, fallback=repr)


def write_chart(res: dict[str, Any], path: Path) -> None:
    """G GP-ops/s per backend against cases, one panel per program length, log scales."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cfg = res["config"]
    lengths = cfg["lengths"]
    fig, axes = plt.subplots(1, len(lengths), figsize=(4.6 * len(lengths), 4.2), sharey=True,
                             squeeze=False)
    names = list(dict.fromkeys(c["backend"] for c in res["throughput"]))
    colours = {b: plt.cm.tab10(i % 10) for i, b in enumerate(names)}
    ce = res["ceiling"]
    for ax, Ln in zip(axes[0], lengths):
        for b in names:
            # a peer that ran only some of the programs stays in the table, not on the chart
            pts = sorted((c["cases"], c["gops"]) for c in res["throughput"]
                         if c["backend"] == b and c["length"] == Ln and c["status"] == "ok"
                         and c.get("programs") == c.get("of_programs", c.get("programs")))
            if pts:
                xs, ys = zip(*pts)
                ax.plot(xs, ys, marker="o", color=colours[b],
                        label=f"{b} (tree of the effective code)" if b.startswith("deap") else b,
                        linestyle="--" if b.startswith("deap") else "-")
        if ce.get("status") == "ok":
            ax.axhline(ce["machine_gops"], color="k", linestyle=":", linewidth=1,
                       label=f"ceiling ({ce['isa']})")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_title(f"{Ln} instructions")
        ax.set_xlabel("fitness cases per call")
        ax.grid(True, which="both", alpha=0.3)
    axes[0][0].set_ylabel("G GP-ops/s (instructions x cases / s)")
    handles: dict[str, Any] = {}
    for ax in axes[0]:
        for h, lab in zip(*ax.get_legend_handles_labels()):
            handles.setdefault(lab, h)
    fig.legend(list(handles.values()), list(handles.keys()), fontsize=8, loc="lower center",
               ncol=min(4, len(handles)), frameon=False)
    m = res["machine"]
    fig.suptitle(f"cgps backends side by side: {m['cpu']}, commit {(m['git']['commit'] or '?')[:10]}",
                 fontsize=10)
    rows = (len(handles) + 3) // 4
    fig.tight_layout(rect=(0, 0.04 + 0.05 * rows, 1, 1))
    fig.savefig(path, dpi=110)
    plt.close(fig)
