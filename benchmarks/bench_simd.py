"""Benchmarks of vector machine code ("simd") against the C interpreter and scalar code.

256 random instructions x 16384 cases through the Python API, effective-code
compilation off, so every backend executes every instruction; a separate
entry runs "simd" with effective=True, so that skipped work is never taken
for faster execution.  As pytest benchmarks (disabled in the normal run:
each then runs once as a test) and as a report that times the backends
side by side, round-robin in one process, and prints medians, ratios and the
fraction of the machine's ceiling (cgps.bench.limit.measure) each one reaches:

    python benchmarks/bench_simd.py [--repeats 41] [--inputs 4]
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
import pytest

import cgps
from cgps.machine import backends, native
from cgps.bench import limit as ceiling

#: The workload of issues 2 and 3: "256 random instructions x 16384 cases".
N_INSTRUCTIONS = 256
N_CASES = 16384
#: Inputs per case: the robot's behaviours take 3 to 6 (docs/design.md).
N_INPUTS = 4
SEED = 2024

#: Targets of issue 3 in G GP-ops/s (AVX-512 is not measurable without avx512f).
TARGET_AVX2 = 60.0
TARGET_AVX512 = 170.0
TARGET_RATIO_VS_INTERP = 4.0


def workload(rng: np.random.Generator, n_inputs: int = N_INPUTS, n_cases: int = N_CASES):
    prog = cgps.Program.random(rng, length=N_INSTRUCTIONS)
    x = rng.integers(-(2**31), 2**31, size=(n_cases, n_inputs), dtype=np.int64).astype(np.int32)
    return prog, x


def variants() -> list[tuple[str, str, dict]]:
    """(label, backend, options) of everything that compiles here."""
    out = [("interp", "interp", {})]
    for t in ("avx2", "avx512"):
        out.append((f"simd-{t}", "simd", {"simd_isa": t}))
        out.append((f"simd-{t} effective", "simd", {"simd_isa": t, "effective": True}))
    out.insert(1, ("jit", "jit", {}))
    probe = cgps.Program.from_text("r0 = r0 + 1")
    ok = []
    for label, b, o in out:
        try:
            cgps.compile(probe, 1, 1, backend=b, **o)
        except cgps.BackendUnavailable:
            continue
        ok.append((label, b, o))
    return ok


VARIANTS = variants()


@pytest.mark.parametrize("label,backend,opts", VARIANTS, ids=[v[0] for v in VARIANTS])
def test_256_instructions_16384_cases(benchmark, label, backend, opts):
    prog, x = workload(np.random.default_rng(SEED))
    fn = cgps.compile(prog, N_INPUTS, 1, backend=backend, **{"effective": False, **opts})
    y = benchmark(fn, x)
    assert y.shape == (N_CASES, 1)
    benchmark.extra_info["gp_ops"] = N_INSTRUCTIONS * N_CASES


@pytest.mark.skipif(not backends.best_simd_target(), reason="no SIMD target here")
def test_ceiling(benchmark):
    isa = backends.best_simd_target()
    rate = benchmark(ceiling.measure, isa, repeats=1, iterations=2000)
    assert rate > 0


def _time(fn, x, repeats: int) -> list[float]:
    return [_once(fn, x) for _ in range(repeats)]


def _once(fn, x) -> float:
    t = time.perf_counter()
    fn(x)
    return time.perf_counter() - t


def report(repeats: int = 41, n_inputs: int = N_INPUTS) -> dict[str, float]:
    """Time every variant round-robin; print and return G GP-ops/s medians."""
    rng = np.random.default_rng(SEED)
    prog, x = workload(rng, n_inputs)
    fns = {label: cgps.compile(prog, n_inputs, 1, backend=b, **{"effective": False, **o})
           for label, b, o in VARIANTS}
    want = fns["interp"](x)
    for label, fn in fns.items():           # warm up, and a check that they agree
        assert np.array_equal(fn(x), want), label
    isa = backends.best_simd_target()
    ceilings = [ceiling.measure(isa)] if isa else []
    times: dict[str, list[float]] = {label: [] for label in fns}
    for _ in range(repeats):
        for label, fn in fns.items():
            times[label].append(_once(fn, x))
    if isa:
        ceilings.append(ceiling.measure(isa))
    ops = N_INSTRUCTIONS * x.shape[0]
    rates = {label: ops / statistics.median(t) / 1e9 for label, t in times.items()}
    ceil = statistics.median(ceilings) if ceilings else float("nan")
    eff = len(prog.effective_words(1))
    print(f"{N_INSTRUCTIONS} random instructions ({eff} effective) x {x.shape[0]} cases, "
          f"{n_inputs} inputs, 1 output; medians of {repeats} runs, round-robin")
    print(f"ceiling of this machine for the mix ({isa}): {ceil:.1f} G GP-ops/s "
          f"(runs: {', '.join(f'{c:.1f}' for c in ceilings)})")
    print(f"{'backend':24s} {'G GP-ops/s':>11s} {'x interp':>9s} {'of ceiling':>11s} {'median us':>10s}")
    for label, r in rates.items():
        print(f"{label:24s} {r:11.2f} {r / rates['interp']:9.2f} {r / ceil:10.0%} "
              f"{statistics.median(times[label]) * 1e6:10.1f}")
    print(f"targets (issue 3): AVX2 >= {TARGET_AVX2:.0f} and >= {TARGET_RATIO_VS_INTERP:.0f} x interp;"
          f" AVX-512 >= {TARGET_AVX512:.0f}" + ("" if native.target_supported("avx512") else
                                               " (not measurable: this CPU has no avx512f)"))
    rates["ceiling"] = ceil
    return rates


def crossover(repeats: int = 201, sizes=(1, 2, 4, 8, 12, 16, 24, 32, 48, 64, 128, 256)) -> None:
    """Median time of one call of "jit" and "simd" per batch size (for AUTO_SIMD_MIN_CASES)."""
    avail = {b for _, b, _ in VARIANTS}
    if "jit" not in avail or "simd" not in avail:
        print("crossover: needs both 'jit' and 'simd' here")
        return
    rng = np.random.default_rng(SEED)
    for length in (16, 64, 256):
        prog = cgps.Program.random(rng, length=length)
        jit = cgps.compile(prog, N_INPUTS, 1, backend="jit")
        simd = cgps.compile(prog, N_INPUTS, 1, backend="simd")
        print(f"length {length}: n, jit us, simd us")
        for n in sizes:
            x = rng.integers(-(2**31), 2**31, size=(n, N_INPUTS), dtype=np.int64).astype(np.int32)
            tj, ts = [], []
            for _ in range(repeats):
                tj.append(_once(jit, x))
                ts.append(_once(simd, x))
            print(f"  {n:5d} {statistics.median(tj) * 1e6:8.2f} {statistics.median(ts) * 1e6:8.2f}")


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=41)
    ap.add_argument("--inputs", type=int, default=N_INPUTS)
    ap.add_argument("--crossover", action="store_true", help="also time jit vs simd per batch size")
    a = ap.parse_args()
    report(a.repeats, a.inputs)
    if a.crossover:
        crossover()
