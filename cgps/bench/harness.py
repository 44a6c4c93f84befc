"""The benchmark harness: every backend side by side in one process, checked, then timed.

``run(config)`` measures, on this machine and in this process, what
compiling buys: throughput of every available backend on the same random
programs and fitness cases (after its outputs were checked equal to the
reference), compile time, call overhead, the latency of one control
decision, the simulation's speed, the on-line loop's speed, and the DEAP
peer.  ``format_report`` prints the result, ``write_chart`` draws it;
``cgps bench`` (cgps/cli/bench.py) does all three.

The pieces, by role: timing.py (the side-by-side sampling and the machine's
description), sections.py (each measured row), report.py (text, JSON,
chart), peer_deap.py (the DEAP peer), limit.py (the machine's limit).
"""

from __future__ import annotations

import dataclasses
import os
import time
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np

from ..machine.program import Program
from .report import format_report, write_chart, write_json
from .sections import (FULL, QUICK, SCHEMA, BenchConfig, Runner, Truth, add_ratios, batch, call_overhead,
                       compile_times, control_decision, deap_cells, deap_compile_times, default_runners,
                       effective_code, limit_again, limit_row, make_cases, make_frames, online, prepared, probe,
                       simulation, speeds_from_output, throughput_block)
from .sections import _mismatch  # noqa: F401 (the tests check it)
from .timing import machine_info, time_interleaved

__all__ = ["BenchConfig", "FULL", "QUICK", "Runner", "SCHEMA", "run", "main_run", "format_report",
           "write_json", "write_chart", "time_interleaved", "machine_info", "make_cases", "make_frames",
           "speeds_from_output", "Truth"]


def run(cfg: BenchConfig = FULL, *, extra_runners: Sequence[Runner] = (),
        progress: Callable[[str], None] | None = None) -> dict[str, Any]:
    """Measure everything ``cfg`` asks for; returns the JSON-ready result.

    ``extra_runners`` are timed like the backends (tests inject a wrong one to
    see it refused).
    """
    say = progress or (lambda s: None)
    t_start = time.perf_counter()
    rng = np.random.default_rng(cfg.seed)
    result: dict[str, Any] = {"schema": SCHEMA, "machine": machine_info(),
                              "config": dataclasses.asdict(cfg)}
    # 1. backends and their availability
    runners, unavailable = [], {}
    for r in [*default_runners(), *extra_runners]:
        if cfg.backends is not None and r.name not in cfg.backends and r not in extra_runners:
            continue
        why = probe(r, cfg.n_inputs)
        if why:
            unavailable[r.name] = why
        else:
            runners.append(r)
    if cfg.backends is not None:
        known = {r.name for r in default_runners()} | {r.name for r in extra_runners}
        for b in cfg.backends:
            if b not in known:
                unavailable[b] = "not a backend of this machine"
    result["backends"] = [r.name for r in runners]
    result["unavailable"] = unavailable
    # 2. the ceiling
    say("ceiling")
    result["ceiling"] = limit_row(cfg)
    # 3. throughput: the same programs and cases for everyone
    progs = {L: [Program.random(rng, L) for _ in range(cfg.programs)] for L in cfg.lengths}
    x_all = make_cases(rng, max(cfg.cases), cfg.n_inputs)
    truth = Truth(x_all, 1, cfg.check_cases)
    cells = []
    for L in cfg.lengths:
        for n in cfg.cases:
            say(f"throughput {L} x {n}")
            cells.extend(throughput_block(runners, progs[L], x_all[:n], truth, cfg, L))
    from . import peer_deap

    trees: dict[str, Any] = {}
    if not cfg.deap:
        result["peer"] = {"status": "skipped", "reason": "not asked for"}
    elif not peer_deap.available():
        result["peer"] = {"status": "unavailable",
                          "reason": f"deap is not installed (pip install 'cgps[bench]')"}
    else:
        say("deap peer")
        peer_cells, trees = deap_cells(progs, x_all, truth, cfg)
        cells.extend(peer_cells)
        result["peer"] = {"status": "ok", "deap": peer_deap.version(), "trees": trees,
                          "max_nodes": cfg.deap_max_nodes}
    say("effective code")
    result["effective"] = effective_code(runners, progs, x_all[:max(cfg.cases)], truth, cfg)
    say("ceiling again")
    result["ceiling"] = limit_again(result["ceiling"], limit_row(cfg))
    add_ratios(cells, result["ceiling"])
    result["numpy_checked_against_reference"] = all(truth.numpy_agrees.values())
    result["throughput"] = cells
    # 4. compile time, call overhead, control decision
    say("prepared cases")
    result["prepared"] = prepared(runners, cfg, rng, result["ceiling"])
    say("many programs per call")
    result["batch"] = batch(runners, cfg, rng, result["ceiling"])
    say("compile time")
    result["compile"] = compile_times(runners, cfg, rng) + deap_compile_times(trees)
    say("call overhead")
    result["call_overhead"] = call_overhead(runners, cfg, x_all)
    say("control decision")
    result["control_decision"] = control_decision(runners, cfg, rng)
    # 5. the robot
    say("simulation")
    result["simulation"] = simulation(cfg)
    say("on-line loop")
    result["online"] = online(cfg, [r.name for r in runners])
    result["machine"]["loadavg_after"] = list(os.getloadavg()) if hasattr(os, "getloadavg") else None
    result["seconds"] = time.perf_counter() - t_start
    return result




def main_run(cfg: BenchConfig, out_dir: Path, *, extra_runners: Sequence[Runner] = (),
             echo: Callable[[str], None] = print, progress=None) -> dict[str, Any]:
    """Run, print the report, write DIR/bench.json and DIR/bench.png."""
    res = run(cfg, extra_runners=extra_runners, progress=progress)
    out_dir.mkdir(parents=True, exist_ok=True)
    write_json(res, out_dir / "bench.json")
    write_chart(res, out_dir / "bench.png")
    echo(format_report(res))
    echo(f"wrote {out_dir / 'bench.json'} and {out_dir / 'bench.png'}")
    return res

