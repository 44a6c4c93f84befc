"""The measured rows of ``cgps bench``: what is timed, on what, checked against what.

Each section takes the run's configuration (``BenchConfig``) and the
backends under test (``Runner``), checks every output against the reference
before timing it (a backend that disagrees is refused, never timed) and
returns JSON-ready rows: the machine's limit, throughput, the DEAP peer,
effective code, compile time, call overhead, one control decision, the
simulation and the on-line loop.  A section whose piece is missing here is
reported as unavailable with the reason, never estimated.
"""

from __future__ import annotations

import contextlib
import dataclasses
import os
import sys
import time
from dataclasses import dataclass
from typing import Any, Callable, Sequence

import numpy as np

from ..machine import backends, isa, native
from ..machine.program import Program
from . import limit as ceiling
from .timing import rates as _rates, time_interleaved

#: One simulation tick: "The Khepera regulates its wheel speeds every 10 ms"
#: (docs/design.md, time model), so real time = ticks x 10 ms.
from ..robot.controller import TICK_S  # noqa: E402  (the simulator's definition, via the robot layer)

#: The 20 ints of a sensor frame (docs/design.md, the robot): ambient[0..7],
#: proximity[0..7], speed_left, speed_right, distance_left, distance_right.
FRAME_LEN = 20
#: Khepera IR readings are 10 bits, 0..1023 (docs/design.md, the robot).
IR_MAX = 1023
#: Motor commands are clipped to +-20 speed units by default (docs/design.md).
SPEED_MAX = 20

SCHEMA = "cgps-bench/1"

#: A backend as the harness sees it: (program, n_inputs, n_outputs) -> fn(x) -> y.
Factory = Callable[[Program, int, int], Callable[[np.ndarray], np.ndarray]]


@dataclass(frozen=True)
class BenchConfig:
    """What to measure and how hard; QUICK and FULL are the two of ``cgps bench``."""

    lengths: tuple[int, ...] = (16, 64, 256)
    """program lengths in instructions"""
    cases: tuple[int, ...] = (1, 64, 1024, 16384)
    """numbers of fitness cases per call"""
    programs: int = 4
    """random programs per length, the same for every backend"""
    n_inputs: int = 4
    """input registers (the paper's programs take 3 to 6, Table 1)"""
    repeats: int = 7
    """timing samples per measurement; the median is reported"""
    sample_s: float = 0.02
    """target duration of one timing sample (calls are looped to reach it)"""
    check_cases: int = 64
    """cases on which every backend is checked against the reference itself"""
    python_max_ops: int = 1 << 20
    """largest instructions x cases per call timed on "python"; bigger: skipped (too slow)"""
    deap_max_nodes: int = 50_000
    """largest expression tree built for the DEAP peer"""
    deap_max_ops: int = 1 << 21
    """largest tree nodes x cases per call timed on per-case DEAP; bigger: skipped (too slow)"""
    compile_programs: int = 64
    """distinct programs compiled per compile-time sample"""
    decision_length: int = 64
    """instructions of the program timed in the control-decision section"""
    sim_seconds: float = 2.0
    """wall time spent stepping the simulation per setting"""
    online_seconds: float = 3.0
    """wall time spent running tournament cycles"""
    seed: int = 2026
    """seed of every random program, case and frame"""
    backends: tuple[str, ...] | None = None
    """backend names to run (None: every available one)"""
    deap: bool = True
    """run the DEAP peer when deap is installed"""
    sim: bool = True
    """run the simulation section"""
    online: bool = True
    """run the on-line controller section"""
    ceiling: bool = True
    """measure the machine's limit per instruction set with the microbenchmark (cgps.bench.limit)"""
    prepared_shapes: tuple[tuple[int, int], ...] = ((256, 16384), (64, 1024))
    """(instructions, cases) at which fn(cases) (prepared, cgps.Cases) is timed beside fn(x)"""
    batch_programs: int = 36
    """programs run together by cgps.compile_many (Table 1's population)"""
    batch_length: int = 64
    """instructions of each program of the batch"""
    batch_cases: int = 1024
    """cases of the batch section"""
    quick: bool = False
    """recorded in the JSON: which preset this is"""

    def replace(self, **kw) -> "BenchConfig":
        return dataclasses.replace(self, **kw)


FULL = BenchConfig()
QUICK = BenchConfig(programs=3, repeats=5, sample_s=0.008, python_max_ops=1 << 16,
                    deap_max_nodes=20_000, deap_max_ops=1 << 19, compile_programs=32,
                    sim_seconds=1.0, online_seconds=2.0, quick=True)


@dataclass
class Runner:
    """A backend under test: a name, how to compile for it, whether compiling means anything."""

    name: str
    make: Factory
    compiles: bool = True
    """False when "compile" only wraps the program (python, numpy, interp)"""
    make_effective: Factory | None = None
    """the same backend running only the effective instructions, where it can"""


def _cgps_factory(backend: str, simd_isa: str | None = None, effective: bool = False) -> Factory:
    def make(program: Program, n_inputs: int, n_outputs: int):
        kw = {"simd_isa": simd_isa} if simd_isa else {}
        # effective=False (the default here): every instruction runs, so GP-ops
        # are the same work on each backend; the effective section turns it on
        return backends.compile(program, n_inputs, n_outputs, backend=backend,
                                effective=effective, **kw)
    return make


def default_runners() -> list[Runner]:
    """Every backend this machine offers; "simd" once per vector ISA it supports."""
    out = []
    for name in backends.available_backends():
        if name == "simd":
            for t in ("avx2", "avx512"):
                if native.target_supported(t):
                    out.append(Runner(f"simd:{t}", _cgps_factory("simd", t),
                                      make_effective=_cgps_factory("simd", t, effective=True)))
        elif name == "jit":
            out.append(Runner(name, _cgps_factory(name),
                              make_effective=_cgps_factory(name, effective=True)))
        elif name == "interp":
            out.append(Runner(name, _cgps_factory(name), compiles=False,
                              make_effective=_cgps_factory(name, effective=True)))
        else:
            out.append(Runner(name, _cgps_factory(name), compiles=False))
    return out


def probe(runner: Runner, n_inputs: int) -> str | None:
    """None when the backend compiles and runs a program here, else why not."""
    p = Program.from_text("r0 = r0 + 1")
    try:
        fn = runner.make(p, n_inputs, 1)
        fn(np.zeros((3, n_inputs), dtype=np.int32))
    except Exception as e:  # noqa: BLE001 - any failure means "not available here"
        return f"{type(e).__name__}: {e}"
    return None


def make_cases(rng: np.random.Generator, n: int, k: int) -> np.ndarray:
    """``n`` random int32 cases of ``k`` inputs; the first rows hold the edge values."""
    x = rng.integers(backends.INT32_MIN, backends.INT32_MAX + 1, size=(n, k), dtype=np.int64)
    edges = np.array([0, 1, -1, backends.INT32_MIN, backends.INT32_MAX], dtype=np.int64)
    for i in range(min(n, len(edges))):
        x[i] = np.roll(edges, i)[:k] if k <= len(edges) else np.resize(np.roll(edges, i), k)
    return np.ascontiguousarray(x.astype(np.int32))


class Truth:
    """Outputs every backend must match: the reference on a slice, numpy (checked) on the rest."""

    def __init__(self, x: np.ndarray, n_outputs: int, check_cases: int):
        self.x = x
        self.n_outputs = n_outputs
        self.check_cases = min(check_cases, len(x))
        self._cache: dict[tuple, np.ndarray] = {}
        self.numpy_agrees: dict[tuple, bool] = {}

    def outputs(self, program: Program) -> np.ndarray:
        key = (program.words.tobytes(), self.n_outputs)
        if key not in self._cache:
            k = self.x.shape[1]
            s = self.check_cases
            # the reference on the first cases (edge values among them) and on as
            # many spread over the rest, where numpy must agree with it
            idx = np.unique(np.concatenate([np.arange(s),
                                            np.linspace(0, len(self.x) - 1, s).astype(np.int64)]))
            ref = np.array(backends.reference_run(program.words, k, self.n_outputs,
                                                  self.x[idx].tolist()), dtype=np.int64).astype(np.int32)
            full = backends.numpy_run(program.words, k, self.n_outputs, self.x)
            ok = np.array_equal(full[idx], ref)
            self.numpy_agrees[key] = ok
            if not ok:  # numpy is wrong: take the reference on every case (slow, but true)
                full = np.array(backends.reference_run(program.words, k, self.n_outputs,
                                                       self.x.tolist()), dtype=np.int64).astype(np.int32)
            self._cache[key] = full
        return self._cache[key]


    def describe(self, n: int) -> str:
        if n <= self.check_cases:
            return f"equal to the reference on all {n} cases"
        return (f"equal to numpy on all {n} cases, numpy equal to the reference on "
                f"{2 * self.check_cases} of {len(self.x)}")


def _checked(rec: dict[str, Any], build: Callable[[], tuple[Any, str | None]]) -> Any:
    """``build()`` makes what is to be timed and says what is wrong with its outputs:
    (value, why).  An exception marks ``rec`` "error", a ``why`` marks it "refused"; the value
    when it passed, else None."""
    try:
        value, why = build()
    except Exception as e:  # noqa: BLE001
        rec.update(status="error", reason=f"{type(e).__name__}: {e}")
        return None
    if why:
        rec.update(status="refused", reason=why)
        return None
    return value


def _programs_mismatch(progs: Sequence[Program], fns: Sequence[Any],
                       check: Callable[[Program, Any], str | None]) -> str | None:
    """The first program whose fn fails ``check(program, fn)``, and why (None: all passed)."""
    for i, (p, fn) in enumerate(zip(progs, fns)):
        why = check(p, fn)
        if why:
            return f"program {i}: {why}"
    return None


def _time_kinds(ready: list[tuple[dict, Callable[[], object], str]], cfg: BenchConfig,
                per: Sequence[int] | None = None, ops: int | None = None) -> list[tuple[dict, str]]:
    """Time the (rec, call, kind) entries of ``ready`` side by side: each rec gets
    ``{kind}_call_s`` (and ``{kind}_gops`` for ``ops`` operations a call) and ``repeats``;
    returns the (rec, kind) pairs in order."""
    times = time_interleaved([c for _, c, _ in ready], cfg.repeats, cfg.sample_s,
                             per) if ready else []
    out = []
    for (rec, _, kind), t in zip(ready, times):
        rec[f"{kind}_call_s"] = t["median_s"]
        if ops is not None:
            rec[f"{kind}_gops"] = ops / t["median_s"] / 1e9
        rec["repeats"] = t["repeats"]
        out.append((rec, kind))
    return out


def _mismatch(y, want: np.ndarray) -> str | None:
    y = np.asarray(y)
    if y.shape != want.shape:
        return f"output shape {y.shape}, expected {want.shape}"
    if y.dtype != want.dtype:
        return f"output dtype {y.dtype}, expected {want.dtype}"
    bad = np.flatnonzero((y != want).any(axis=1) if y.ndim == 2 else y != want)
    if bad.size:
        i = int(bad[0])
        return (f"outputs differ from the reference on {bad.size} of {len(want)} cases "
                f"(first: case {i}, got {y[i].tolist()}, expected {want[i].tolist()})")
    return None



def limit_row(cfg: BenchConfig) -> dict[str, Any]:
    """The machine's limit for this instruction mix per instruction set (cgps.bench.limit), or why not."""
    if not cfg.ceiling:
        return {"status": "skipped", "reason": "not asked for"}
    out: dict[str, Any] = {"status": "ok", "gops": {}, "details": {}}
    for t in ceiling.ISAS:
        if not native.target_supported(t):
            continue
        try:
            gops = ceiling.measure(t)  # G GP-ops/s; its own repeats: it is short, many cost nothing
        except Exception as e:  # noqa: BLE001 - reported, not hidden
            out["details"][t] = f"failed: {type(e).__name__}: {e}"
            continue
        out["gops"][t] = gops
        out["details"][t] = gops
    if not out["gops"]:
        return {"status": "unavailable", "reason": "the microbenchmark measured nothing here",
                "details": out["details"]}
    out["isa"] = max(out["gops"], key=out["gops"].get)
    out["machine_gops"] = out["gops"][out["isa"]]
    return out


def limit_again(first: dict[str, Any], again: dict[str, Any]) -> dict[str, Any]:
    """The limit from two measurements taken apart in time (before and after the throughput runs):
    per instruction set the faster, as ``limit.measure`` takes the fastest of its runs, since a
    busy neighbour or a lowered clock only slows a measurement down; ``sittings`` keeps both.
    On this VM one ``cgps bench --quick`` measured the AVX-512 limit at 64.8 G GP-ops/s, under
    the AVX-512 code's 67.6 in the same run (104 %), where the runs before and after gave 72.1
    and 86.0 (2026-12-15)."""
    if first.get("status") != "ok":
        return again if again.get("status") == "ok" else first
    if again.get("status") != "ok":
        return first
    out = dict(first, gops=dict(first["gops"]), details=dict(first["details"]))
    out["sittings"] = {t: [first["gops"].get(t), again["gops"].get(t)]
                       for t in sorted(set(first["gops"]) | set(again["gops"]))}
    for t, g in again["gops"].items():
        out["gops"][t] = max(g, out["gops"].get(t, g))
        out["details"][t] = out["gops"][t]
    out["isa"] = max(out["gops"], key=out["gops"].get)
    out["machine_gops"] = out["gops"][out["isa"]]
    return out


def limit_isa(backend: str, limit: dict[str, Any]) -> str | None:
    """The instruction set whose limit a backend is a share of: scalar for jit (and the per-case
    Python peers), its width for simd, the interpreter's own variant for interp, the widest
    measured for numpy (and anything else); None when that limit was not measured."""
    gops = limit.get("gops", {}) if limit.get("status") == "ok" else {}
    name = backend.split("*")[0]
    if name in ("jit", "python", "deap"):
        isa_ = "scalar"
    elif name.startswith("simd:"):
        isa_ = name.split(":", 1)[1]
    elif name == "interp":
        try:
            isa_ = native.interp_variant()
        except Exception:  # noqa: BLE001 - no interpreter here: no limit to compare with
            isa_ = None
    else:
        isa_ = limit.get("isa")
    return isa_ if isa_ in gops else None


def limit_share(rec: dict[str, Any], backend: str, gops: float, limit: dict[str, Any]) -> None:
    """Add ``limit_isa`` and ``limit_fraction`` (gops over that ISA's measured limit) to ``rec``."""
    isa_ = limit_isa(backend, limit)
    rec["limit_isa"] = isa_
    rec["limit_fraction"] = gops / limit["gops"][isa_] if isa_ else None


def throughput_block(runners: Sequence[Runner], progs: list[Program], x: np.ndarray,
                      truth: Truth, cfg: BenchConfig, length: int) -> list[dict[str, Any]]:
    """One (length, cases) cell for every runner: check each, then time those that passed together."""
    n = len(x)
    recs, ready = [], []
    for runner in runners:
        rec: dict[str, Any] = {"backend": runner.name, "length": length, "cases": n,
                               "programs": len(progs)}
        recs.append(rec)
        if runner.name == "python" and length * n > cfg.python_max_ops:
            rec.update(status="skipped", reason="too slow (not measured, not extrapolated)")
            continue
        try:
            fns = [runner.make(p, cfg.n_inputs, 1) for p in progs]
        except Exception as e:  # noqa: BLE001
            rec.update(status="error", reason=f"compile failed: {type(e).__name__}: {e}")
            continue
        why = None
        for i, (p, fn) in enumerate(zip(progs, fns)):
            try:
                y = fn(x)
            except Exception as e:  # noqa: BLE001
                why = f"run failed on program {i}: {type(e).__name__}: {e}"
                rec["status"] = "error"
                break
            why = _mismatch(y, truth.outputs(p)[:n])
            if why:
                why = f"program {i}: {why}"
                rec["status"] = "refused"
                break
        if why:
            rec["reason"] = why
            continue

        def call(fns=fns):
            for fn in fns:
                fn(x)

        ready.append((rec, call, len(fns)))
    if ready:
        times = time_interleaved([c for _, c, _ in ready], cfg.repeats, cfg.sample_s,
                                 [k for _, _, k in ready])
        for (rec, _, _), t in zip(ready, times):
            rec.update(status="ok", **_rates(t, length * n),
                       checked=truth.describe(n))
    return recs


def deap_cells(progs_by_len: dict[int, list[Program]], x: np.ndarray, truth: Truth,
                cfg: BenchConfig) -> tuple[list[dict], dict[str, Any]]:
    """The DEAP peer's throughput cells ("deap": per case; "deap+numpy": one vectorised call)."""
    from . import peer_deap as pd

    pset = pd.primitive_set(cfg.n_inputs)
    cells: list[dict] = []
    trees: dict[str, Any] = {}
    xu = x.view(np.uint32)
    for length, progs in progs_by_len.items():
        shapes = [pd.tree_shape(p, cfg.n_inputs) for p in progs]
        built = []
        info = []
        for i, (p, shape) in enumerate(zip(progs, shapes)):
            entry = dataclasses.asdict(shape)
            try:
                tree = pd.to_tree(p, cfg.n_inputs, pset, cfg.deap_max_nodes)
                t0 = time.perf_counter()
                func = pd.compile_tree(tree, pset)
                entry["deap_compile_s"] = time.perf_counter() - t0
                built.append((i, p, func, shape))
                entry["status"] = "ok"
            except (pd.TreeTooLarge, MemoryError, RecursionError, SyntaxError) as e:
                entry["status"] = "skipped"
                entry["reason"] = str(e).splitlines()[0]
            info.append(entry)
        trees[str(length)] = info
        for n in cfg.cases:
            rows = [tuple(r) for r in xu[:n].tolist()]
            cols = [np.ascontiguousarray(xu[:n, j]) for j in range(cfg.n_inputs)]
            ready = []
            for name in ("deap", "deap+numpy"):
                rec = {"backend": name, "length": length, "cases": n, "programs": len(built),
                       "of_programs": len(progs), "peer": True}
                if not built:
                    cells.append({**rec, "status": "skipped", "reason":
                                  f"no tree fits (nodes {min(s.tree_nodes for s in shapes):.3g}.."
                                  f"{max(s.tree_nodes for s in shapes):.3g} > cap {cfg.deap_max_nodes}"
                                  f" or depth > {pd.DEAP_MAX_DEPTH})"})
                    continue
                nodes = sum(s.tree_nodes for _, _, _, s in built)
                if name == "deap" and nodes * n > cfg.deap_max_ops * len(built):
                    cells.append({**rec, "status": "skipped",
                                  "reason": "too slow (not measured, not extrapolated)"})
                    continue
                if name == "deap":
                    run1 = lambda f: pd.signed(pd.run_cases(f, rows))  # noqa: E731
                else:
                    run1 = lambda f: pd.signed(pd.run_vectorised(f, cols, n))  # noqa: E731
                why = None
                for i, p, f, _ in built:
                    why = _mismatch(run1(f).reshape(n, 1), truth.outputs(p)[:n])
                    if why:
                        why = f"program {i}: {why}"
                        break
                if why:
                    cells.append({**rec, "status": "refused", "reason": why})
                    continue
                funcs = [f for _, _, f, _ in built]
                if name == "deap":
                    def call(funcs=funcs, rows=rows):
                        for f in funcs:
                            pd.run_cases(f, rows)
                else:
                    def call(funcs=funcs, cols=cols, n=n):
                        for f in funcs:
                            pd.run_vectorised(f, cols, n)
                rec.update(tree_nodes_mean=nodes / len(built))
                cells.append(rec)
                ready.append((rec, call, len(funcs)))
            times = time_interleaved([c for _, c, _ in ready], cfg.repeats, cfg.sample_s,
                                     [k for _, _, k in ready]) if ready else []
            for (rec, _, _), t in zip(ready, times):
                rec.update(status="ok", **_rates(t, length * n),
                           checked=truth.describe(n))
    return cells, trees


def effective_code(runners: list[Runner], progs_by_len: dict[int, list[Program]], x: np.ndarray,
               truth: Truth, cfg: BenchConfig) -> list[dict[str, Any]]:
    """Effective-code compilation, apart: a speed-up from skipped work, never mixed with the rest.

    For each runner that can, the same programs over the largest batch with
    only the effective instructions compiled, timed beside the full code.
    """
    n = len(x)
    out = []
    for L, progs in progs_by_len.items():
        eff = [int(p.effective_mask(1).sum()) for p in progs]
        ready = []
        for r in runners:
            if r.make_effective is None:
                continue
            rec: dict[str, Any] = {"backend": r.name, "length": L, "cases": n,
                                   "effective_instructions": eff}
            out.append(rec)

            def build(r=r):
                full = [r.make(p, cfg.n_inputs, 1) for p in progs]
                short = [r.make_effective(p, cfg.n_inputs, 1) for p in progs]
                return (full, short), _programs_mismatch(
                    progs, short, lambda p, fn: _mismatch(fn(x), truth.outputs(p)[:n]))

            built = _checked(rec, build)
            if built is None:
                continue
            full, short = built
            ready.append((rec, lambda fs=full: [f(x) for f in fs], "full"))
            ready.append((rec, lambda fs=short: [f(x) for f in fs], "effective"))
        for rec, kind in _time_kinds(ready, cfg, [len(progs)] * len(ready)):
            if kind == "effective":
                rec["status"] = "ok"
                rec["speedup"] = rec["full_call_s"] / rec["effective_call_s"]
                rec["ns_per_executed_op"] = rec["effective_call_s"] / (
                    float(np.mean(eff)) * n) * 1e9 if sum(eff) else None
    return out


def add_ratios(cells: list[dict], ceiling: dict) -> None:
    by = {(c["backend"], c["length"], c["cases"]): c for c in cells if c["status"] == "ok"}
    top = ceiling.get("machine_gops") if ceiling.get("status") == "ok" else None
    for c in cells:
        if c["status"] != "ok":
            continue
        # a peer that ran only some of the programs is not compared with those that ran all
        partial = c.get("peer") and c["programs"] < c["of_programs"]
        for base in ("python", "interp"):
            b = by.get((base, c["length"], c["cases"]))
            c[f"ratio_{base}"] = c["gops"] / b["gops"] if b and not partial else None
        c["ceiling_fraction"] = c["gops"] / top if top else None
        limit_share(c, c["backend"], c["gops"], ceiling)


def compile_times(runners: list[Runner], cfg: BenchConfig, rng: np.random.Generator) -> list[dict]:
    """Compile ``compile_programs`` distinct programs per sample (all kept alive, then dropped)."""
    out = []
    progs = {L: [Program.random(rng, L) for _ in range(cfg.compile_programs)] for L in cfg.lengths}
    for L, ps in progs.items():
        ready = []
        for r in runners:
            rec = {"backend": r.name, "length": L, "programs": len(ps),
                   "meaning": "emit + seal machine code" if r.compiles else
                   "wrapper only (nothing is compiled)"}
            out.append(rec)

            def call(ps=ps, r=r):
                return [r.make(p, cfg.n_inputs, 1) for p in ps]

            try:
                call()
            except Exception as e:  # noqa: BLE001
                rec.update(status="error", reason=f"{type(e).__name__}: {e}")
                continue
            ready.append((rec, call))
        times = time_interleaved([c for _, c in ready], cfg.repeats, cfg.sample_s,
                                 [len(ps)] * len(ready)) if ready else []
        for (rec, _), t in zip(ready, times):
            rec.update(status="ok", us_per_program=t["median_s"] * 1e6, repeats=t["repeats"])
    return out


def deap_compile_times(trees: dict[str, Any]) -> list[dict]:
    out = []
    for L, info in trees.items():
        ts = [e["deap_compile_s"] for e in info if e.get("status") == "ok"]
        rec = {"backend": "deap", "length": int(L), "programs": len(ts),
               "meaning": "deap.gp.compile of the tree (building the tree excluded)"}
        if ts:
            out.append({**rec, "status": "ok", "us_per_program": float(np.median(ts)) * 1e6,
                        "repeats": 1})
        else:
            out.append({**rec, "status": "skipped", "reason": "no tree fits the cap"})
    return out


def call_overhead(runners: list[Runner], cfg: BenchConfig, x: np.ndarray) -> list[dict]:
    """One call on one case of a one-instruction program: what calling costs."""
    p = Program.from_text("r0 = r0 + 1")
    one = np.ascontiguousarray(x[0])
    want = np.array([[(int(one[0]) + 1) & isa.MASK32]], dtype=np.uint32).view(np.int32)
    out, ready = [], []
    for r in runners:
        rec = {"backend": r.name, "program": str(p)}
        out.append(rec)
        try:
            fn = r.make(p, cfg.n_inputs, 1)
            why = _mismatch(np.asarray(fn(one)).reshape(1, 1), want)
        except Exception as e:  # noqa: BLE001
            rec.update(status="error", reason=f"{type(e).__name__}: {e}")
            continue
        if why:
            rec.update(status="refused", reason=why)
            continue
        ready.append((rec, lambda fn=fn: fn(one)))
    times = time_interleaved([c for _, c in ready], cfg.repeats, cfg.sample_s) if ready else []
    for (rec, _), t in zip(ready, times):
        rec.update(status="ok", ns_per_call=t["median_s"] * 1e9, repeats=t["repeats"])
    return out


def make_frames(rng: np.random.Generator, n: int) -> np.ndarray:
    """``n`` plausible sensor frames (docs/design.md's 20 ints), int32."""
    f = np.empty((n, FRAME_LEN), dtype=np.int32)
    f[:, 0:8] = rng.integers(50, 501, size=(n, 8))        # ambient: about 50 (bright) .. 500 (dark)
    f[:, 8:16] = rng.integers(0, IR_MAX + 1, size=(n, 8))  # proximity 0..1023
    f[:, 16:18] = rng.integers(-SPEED_MAX, SPEED_MAX + 1, size=(n, 2))
    f[:, 18:20] = rng.integers(0, 100_000, size=(n, 2))
    return f


#: The inputs of the harness's own decision (when cgps.robot.behaviours is not
#: here): the four front proximity sensors, frame indices 9..12.
DECISION_INPUTS = (9, 10, 11, 12)


def speeds_from_output(r0: int) -> tuple[int, int]:
    """One output register "interpreted as a vector" (paper, Table 1): two motor speeds.

    The high and low 16 bits, as signed numbers, scaled to +-SPEED_MAX.
    Used only when the behaviours' own mapping (cgps.robot.behaviours) is not here.
    """
    u = int(r0) & isa.MASK32
    hi, lo = (u >> 16) & 0xFFFF, u & 0xFFFF
    hi -= (hi & 0x8000) << 1
    lo -= (lo & 0x8000) << 1
    return hi * SPEED_MAX // 32768, lo * SPEED_MAX // 32768


@dataclass(frozen=True)
class _Decision:
    """How a sensor frame becomes motor speeds: inputs, outputs, speeds."""

    how: str
    n_inputs: int
    n_outputs: int
    inputs: Callable[[np.ndarray], np.ndarray]
    action: Callable[[np.ndarray], object]


def decision_mapping() -> _Decision:
    """AVOID OBSTACLE's own decision when cgps.robot.behaviours is here, else the harness's."""
    try:
        from ..robot.behaviours import get_primitive
        prim = get_primitive("avoid_obstacle")
        return _Decision(f"cgps.robot.behaviours {type(prim).__name__}: inputs(frame), fn on one case, "
                         f"action(outputs)", prim.n_inputs, prim.n_outputs, prim.inputs, prim.action)
    except (ImportError, ValueError):
        idx = np.array(DECISION_INPUTS)
        return _Decision("bench: inputs = frame[9:13], fn on one case, r0 split into two speeds",
                         len(DECISION_INPUTS), 1, lambda f: f[idx],
                         lambda y: speeds_from_output(y[0]))


def control_decision(runners: list[Runner], cfg: BenchConfig, rng: np.random.Generator) -> dict:
    """One control decision per call: sensor frame in, motor speeds out, checked first."""
    d = decision_mapping()
    prog = Program.random(rng, cfg.decision_length)
    frames = make_frames(rng, 64)
    inputs = np.array([d.inputs(f) for f in frames], dtype=np.int32)
    want = np.array(backends.reference_run(prog.words, d.n_inputs, d.n_outputs, inputs.tolist()),
                    dtype=np.int64).astype(np.int32)
    rows, ready = [], []
    for r in runners:
        rec = {"backend": r.name}
        try:
            fn = r.make(prog, d.n_inputs, d.n_outputs)
            # the program's outputs on each frame (one case a call, as in the loop) must be right
            got = np.array([np.asarray(fn(d.inputs(f))).reshape(-1) for f in frames])
        except Exception as e:  # noqa: BLE001
            rows.append({**rec, "status": "error", "reason": f"{type(e).__name__}: {e}"})
            continue
        why = _mismatch(got.astype(np.int32) if got.dtype.kind == "i" else got, want)
        if why:
            rows.append({**rec, "status": "refused", "reason": why})
            continue

        def call(fn=fn):
            for f in frames:
                d.action(fn(d.inputs(f)))

        rows.append(rec)
        ready.append((rec, call))
    times = time_interleaved([c for _, c in ready], cfg.repeats, cfg.sample_s,
                             [len(frames)] * len(ready)) if ready else []
    for (rec, _), t in zip(ready, times):
        rec.update(status="ok", us_per_decision=t["median_s"] * 1e6,
                   fraction_of_tick=t["median_s"] / TICK_S, repeats=t["repeats"])
    return {"how": d.how, "program_length": cfg.decision_length, "n_inputs": d.n_inputs,
            "n_outputs": d.n_outputs, "rows": rows}


def simulation(cfg: BenchConfig) -> dict[str, Any]:
    if not cfg.sim:
        return {"status": "skipped", "reason": "not asked for"}
    try:
        import cgps_sim
        make_env = cgps_sim.KheperaEnv
    except (ImportError, AttributeError) as e:
        return {"status": "unavailable", "reason": f"no Khepera simulation here ({e})"}
    rows = []
    for tps in (30, 1):
        rec: dict[str, Any] = {"ticks_per_step": tps, "arena": "default"}
        try:
            with _quiet_stdout():
                env = make_env(arena="default", ticks_per_step=tps)
            try:
                env.reset(seed=cfg.seed)
                env.action_space.seed(cfg.seed)
                steps = resets = 0
                elapsed = 0.0
                while elapsed < cfg.sim_seconds:
                    a = env.action_space.sample()
                    t0 = time.perf_counter()
                    _, _, term, trunc, _ = env.step(a)
                    elapsed += time.perf_counter() - t0
                    steps += 1
                    if term or trunc:
                        env.reset()
                        resets += 1
            finally:
                env.close()
        except Exception as e:  # noqa: BLE001
            rows.append({**rec, "status": "error", "reason": f"{type(e).__name__}: {e}"})
            continue
        ticks_per_s = steps * tps / elapsed
        rows.append({**rec, "status": "ok", "steps": steps, "resets": resets, "seconds": elapsed,
                     "ticks_per_s": ticks_per_s, "real_time_factor": ticks_per_s * TICK_S})
    return {"status": "ok", "rows": rows, "tick_s": TICK_S,
            "policy": "random actions (action_space.sample, seeded); step time only"}


@contextlib.contextmanager
def _quiet_stdout():
    """Silence what C libraries print on file descriptor 1 (pybullet's banner) meanwhile."""
    sys.stdout.flush()
    try:
        saved = os.dup(1)
    except OSError:  # no real fd 1 (e.g. captured): nothing to silence
        yield
        return
    try:
        with open(os.devnull, "wb") as null:
            os.dup2(null.fileno(), 1)
            yield
    finally:
        sys.stdout.flush()
        os.dup2(saved, 1)
        os.close(saved)


class _TimedEnv:
    """An env whose ``step`` is timed, everything else passed through."""

    def __init__(self, env):
        self._env = env
        self.step_s = 0.0
        self.steps = 0

    def step(self, action):
        t0 = time.perf_counter()
        out = self._env.step(action)
        self.step_s += time.perf_counter() - t0
        self.steps += 1
        return out

    def __getattr__(self, name):
        return getattr(self._env, name)


def online(cfg: BenchConfig, backend_names: Sequence[str]) -> dict[str, Any]:
    """Tournament cycles per second of the whole on-line system, per backend, on the simulation."""
    if not cfg.online:
        return {"status": "skipped", "reason": "not asked for"}
    try:
        from ..robot.controller import ControllerConfig, OnlineController, make_env
        from ..gp.population import GPConfig
    except ImportError as e:
        return {"status": "unavailable", "reason": f"no on-line controller here ({e})"}
    names = [b for b in dict.fromkeys(n.split(":")[0] for n in backend_names)
             if b in backends.BACKENDS] + ["auto"]
    task = "avoid"
    rows, live = [], []
    for b in names:
        rec: dict[str, Any] = {"backend": b, "task": task}
        rows.append(rec)
        try:
            with _quiet_stdout():
                env = _TimedEnv(make_env(arena="default"))
            t0 = time.perf_counter()
            ctl = OnlineController(env, task, ControllerConfig(gp=GPConfig(backend=b)), seed=cfg.seed)
            rec["setup_s"] = time.perf_counter() - t0
            next(ctl.cycles())  # warm-up: the first cycle is not timed
        except Exception as e:  # noqa: BLE001
            rec.update(status="error", reason=f"{type(e).__name__}: {e}")
            continue
        live.append((rec, env, ctl, ctl.cycles(), [0, 0.0, 0.0]))  # cycles, seconds, sim seconds
    # the controllers take turns, a slice of time each, so that load hits them alike
    rounds = 4
    try:
        for _ in range(rounds):
            for rec, env, ctl, gen, acc in live:
                step0 = env.step_s
                t0 = time.perf_counter()
                while True:
                    try:
                        next(gen)
                    except Exception as e:  # noqa: BLE001
                        rec.update(status="error", reason=f"{type(e).__name__}: {e}")
                        break
                    acc[0] += 1
                    if time.perf_counter() - t0 >= cfg.online_seconds / rounds:
                        break
                acc[1] += time.perf_counter() - t0
                acc[2] += env.step_s - step0
    finally:
        for _, env, *_ in live:
            env.close()
    for rec, env, ctl, gen, (cycles, elapsed, sim_s) in live:
        if rec.get("status") == "error" or not cycles:
            rec.setdefault("status", "error")
            rec.setdefault("reason", "no cycle completed")
            continue
        rec.update(status="ok", cycles=cycles, seconds=elapsed, cycles_per_s=cycles / elapsed,
                   sim_share=sim_s / elapsed, gp_us_per_cycle=(elapsed - sim_s) / cycles * 1e6,
                   robot_seconds_per_s=cycles * ctl.eval_period * 4 / elapsed)
    return {"status": "ok", "rows": rows,
            "note": "OnlineController on cgps_sim.KheperaEnv (default arena, 30 ticks per evaluation); "
                    "a cycle is 4 evaluations; the GP's own time is the total minus env.step"}




# --- issue 12's rows: prepared cases, many programs per call ------------------------------------

#: The machine-code and interpreter backends, the ones that take prepared cases and batches.
_NATIVE = ("jit", "interp", "simd:avx2", "simd:avx512")


def _backend_opts(name: str) -> tuple[str, dict[str, Any]]:
    """(backend, options) of cgps.compile / compile_many for a runner's name ("simd:avx2", ...)."""
    if name.startswith("simd:"):
        return "simd", {"simd_isa": name.split(":", 1)[1]}
    return name, {}


def _cases_class():
    """cgps.Cases where this version has it, else None (the rows then say so)."""
    try:
        from ..machine.cases import Cases
    except ImportError:
        return None
    return Cases


def prepared(runners: Sequence[Runner], cfg: BenchConfig, rng: np.random.Generator,
             limit: dict[str, Any]) -> dict[str, Any]:
    """fn(cases) on cases prepared once (cgps.Cases) beside fn(x) on the plain array, checked first."""
    Cases = _cases_class()
    if Cases is None:
        return {"status": "unavailable", "reason": "this cgps has no cgps.Cases"}
    rows = []
    for L, n in cfg.prepared_shapes:
        progs = [Program.random(rng, L) for _ in range(cfg.programs)]
        x = make_cases(rng, n, cfg.n_inputs)
        truth = Truth(x, 1, cfg.check_cases)
        cases = Cases(x)
        ready = []
        for r in runners:
            if r.name not in _NATIVE:
                continue
            rec: dict[str, Any] = {"backend": r.name, "length": L, "cases": n, "programs": len(progs)}
            rows.append(rec)

            def check(p, fn):
                want = truth.outputs(p)
                return _mismatch(fn(cases), want) or _mismatch(fn(x), want)

            def build(r=r):
                fns = [r.make(p, cfg.n_inputs, 1) for p in progs]
                return fns, _programs_mismatch(progs, fns, check)

            fns = _checked(rec, build)
            if fns is None:
                continue
            ready.append((rec, lambda fs=fns: [f(x) for f in fs], "array"))
            ready.append((rec, lambda fs=fns: [f(cases) for f in fs], "cases"))
        for rec, kind in _time_kinds(ready, cfg, [len(progs)] * len(ready), ops=L * n):
            if kind == "cases":
                rec["status"] = "ok"
                rec["speedup"] = rec["array_call_s"] / rec["cases_call_s"]
                limit_share(rec, rec["backend"], rec["cases_gops"], limit)
                rec["array_limit_fraction"] = (rec["array_gops"] / limit["gops"][rec["limit_isa"]]
                                               if rec["limit_isa"] else None)
    return {"status": "ok", "rows": rows,
            "note": "random programs, every instruction run (effective-code off: the work of "
                    "intron-free programs); per program call, median"}


def batch(runners: Sequence[Runner], cfg: BenchConfig, rng: np.random.Generator,
          limit: dict[str, Any]) -> dict[str, Any]:
    """cgps.compile_many: all programs in one call (outputs, and sums of absolute errors) beside
    the loop of one fn(x) call per program; every output and error checked first."""
    compile_many = getattr(backends, "compile_many", None)
    Cases = _cases_class()
    if compile_many is None or Cases is None:
        return {"status": "unavailable", "reason": "this cgps has no cgps.compile_many / cgps.Cases"}
    P, L, n = cfg.batch_programs, cfg.batch_length, cfg.batch_cases
    progs = [Program.random(rng, L) for _ in range(P)]
    x = make_cases(rng, n, cfg.n_inputs)
    target = rng.integers(backends.INT32_MIN, backends.INT32_MAX + 1, size=(n, 1)).astype(np.int32)
    truth = Truth(x, 1, cfg.check_cases)
    want = np.stack([truth.outputs(p) for p in progs])  # (P, n, 1)
    want_err = np.abs(want.astype(np.int64) - target.astype(np.int64)).sum(axis=(1, 2)).astype(np.uint64)
    cases = Cases(x)
    rows, ready = [], []
    for r in runners:
        if r.name not in _NATIVE:
            continue
        rec: dict[str, Any] = {"backend": r.name, "programs": P, "length": L, "cases": n}
        rows.append(rec)
        b, opts = _backend_opts(r.name)

        def build(b=b, opts=opts, r=r):
            many = compile_many(progs, cfg.n_inputs, 1, backend=b, effective=False, **opts)
            fns = [r.make(p, cfg.n_inputs, 1) for p in progs]
            why = _mismatch(np.asarray(many(cases)).reshape(P * n, 1), want.reshape(P * n, 1))
            err = np.asarray(many.error(cases, target))
            if why is None and not np.array_equal(err.astype(np.uint64), want_err):
                bad = int(np.flatnonzero(err.astype(np.uint64) != want_err)[0])
                why = f"batch.error: program {bad}: {int(err[bad])}, expected {int(want_err[bad])}"
            return (many, fns), why

        built = _checked(rec, build)
        if built is None:
            continue
        many, fns = built
        ready.append((rec, lambda fs=fns: [f(x) for f in fs], "loop"))
        ready.append((rec, lambda m=many: m(cases), "batch"))
        ready.append((rec, lambda m=many: m.error(cases, target), "error"))
    for rec, kind in _time_kinds(ready, cfg, ops=P * L * n):
        if kind == "error":
            rec["status"] = "ok"
            rec["batch_speedup"] = rec["loop_call_s"] / rec["batch_call_s"]
            rec["error_speedup"] = rec["loop_call_s"] / rec["error_call_s"]
            limit_share(rec, rec["backend"], rec["batch_gops"], limit)
            rec["error_limit_fraction"] = (rec["error_gops"] / limit["gops"][rec["limit_isa"]]
                                           if rec["limit_isa"] else None)
    return {"status": "ok", "rows": rows,
            "note": f"{P} random programs of {L} instructions (every instruction run), {n} cases; "
                    f"loop = {P} separate fn(x) calls on the plain array; batch = one "
                    f"compile_many(...)(cases) call; error = batch.error(cases, target)"}
