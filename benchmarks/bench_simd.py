"""Benchmarks of vector machine code ("simd") against the C interpreter and scalar code,
and of every backend as a share of the machine's limit (cgps.bench.limit, issue 12).

256 random instructions x 16384 cases through the Python API, effective-code
compilation off, so every backend executes every instruction; a separate
entry runs "simd" with effective=True, so that skipped work is never taken
for faster execution.  As pytest benchmarks (disabled in the normal run:
each then runs once as a test) and as a report that times the backends
side by side, round-robin in one process, and prints medians, ratios and the
fraction of the machine's ceiling (cgps.bench.limit.measure) each one reaches:

    python benchmarks/bench_simd.py [--repeats 41] [--inputs 4] [--limits]

``--limits`` prints the figures of issue 12 side by side in one run: the
limit per ISA against the inline-assembly microbenchmark (benchmarks/limit_asm.c),
``fn(cases)`` and ``fn(x)`` at 256 x 16384, ``batch(cases)`` against a loop of
``fn(x)`` at 36 x 64 x 1024, jit and interp against their limits, compile times.
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import subprocess
import tempfile
import time
from pathlib import Path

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


# ---------------------------------------------------------------------------
# Issue 12: the limit measured right, and every backend as a share of it.
# ---------------------------------------------------------------------------

HERE = Path(__file__).resolve().parent
LIMIT_ISAS = [i for i in ceiling.ISAS if native.target_supported(i)]
SIMD_ISAS = [i for i in ("avx2", "avx512") if native.target_supported(i)]
#: issue 12's workloads
BIG = (256, 16384, 6)          # instructions, cases, inputs: fn(cases)
BATCH = (36, 64, 1024, 6)      # programs, instructions, cases, inputs: batch(cases)
#: issue 12's targets (shares of the limit, ratios)
SHARE_FN_CASES = 0.90
SHARE_BATCH = 0.80
BATCH_VS_LOOP = 3.0
SHARE_JIT = 0.90
SHARE_INTERP_OF_AVX2 = 1 / 3
LIMIT_AGREEMENT = 0.05


def asm_limits() -> dict[str, float]:
    """G GP-ops/s of the hand-written inline-assembly mix (benchmarks/limit_asm.c), per ISA."""
    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        pytest.skip("no C compiler for benchmarks/limit_asm.c")
    with tempfile.TemporaryDirectory() as d:
        exe = os.path.join(d, "limit_asm")
        subprocess.run([cc, "-O2", "-o", exe, str(HERE / "limit_asm.c")], check=True,
                       capture_output=True)
        out = subprocess.run([exe], check=True, capture_output=True, text=True).stdout
    return {isa: float(v) for isa, v in (line.split() for line in out.splitlines())}


def intron_free(rng: np.random.Generator, length: int, n_outputs: int = 1) -> cgps.Program:
    """A random program whose every instruction can reach an output (built backwards from
    the live registers), so that effective-code elimination has nothing to skip."""
    from cgps.machine import isa
    live = set(range(n_outputs))
    words = []
    for _ in range(length):
        rd = int(rng.choice(sorted(live)))
        op, rs = int(rng.integers(8)), int(rng.integers(8))
        imm = bool(rng.integers(2))
        x = int(rng.integers(isa.IMM_MAX + 1)) if imm else int(rng.integers(8))
        words.append(isa.encode(op, rd, rs, x, imm))
        live.discard(rd)
        live.add(rs)
        if not imm:
            live.add(x)
    prog = cgps.Program(words[::-1])
    assert prog.effective_mask(n_outputs).all()
    return prog


def _cases(rng, n, k):
    return rng.integers(-(2**31), 2**31, size=(n, k), dtype=np.int64).astype(np.int32)


@pytest.mark.parametrize("isa", LIMIT_ISAS)
def test_limit_agrees_with_inline_asm(benchmark, isa):
    """cgps.bench.limit against the same mix in inline assembly, side by side."""
    asm = asm_limits()
    rate = benchmark(ceiling.measure, isa)
    asm.update({k: v for k, v in asm_limits().items() if k == isa})   # and once more after
    benchmark.extra_info.update(limit_gops=rate, asm_gops=asm[isa])
    assert rate > 0 and asm[isa] > 0
    if benchmark.enabled:
        assert abs(rate / asm[isa] - 1) <= LIMIT_AGREEMENT, (rate, asm[isa])


@pytest.mark.parametrize("prepared", [True, False], ids=["cases", "array"])
@pytest.mark.parametrize("isa", SIMD_ISAS)
def test_simd_256x16384_share_of_limit(benchmark, isa, prepared):
    length, n, k = BIG
    rng = np.random.default_rng(SEED)
    fn = cgps.compile(intron_free(rng, length), k, 1, backend="simd", simd_isa=isa)
    x = _cases(rng, n, k)
    arg = cgps.Cases(x) if prepared else x
    y = benchmark(fn, arg)
    assert y.shape == (n, 1)
    if benchmark.enabled:
        gops = length * n / benchmark.stats.stats.median / 1e9
        lim = ceiling.measure(isa)
        benchmark.extra_info.update(gops=gops, limit=lim, share=gops / lim)
        if prepared:
            assert gops / lim >= SHARE_FN_CASES, (gops, lim)


@pytest.mark.parametrize("how", ["batch", "loop"])
@pytest.mark.parametrize("isa", SIMD_ISAS)
def test_batch_36x64x1024(benchmark, isa, how):
    P, length, n, k = BATCH
    rng = np.random.default_rng(SEED + 1)
    progs = [intron_free(rng, length) for _ in range(P)]
    x = _cases(rng, n, k)
    if how == "batch":
        batch = cgps.compile_many(progs, k, 1, backend="simd", simd_isa=isa)
        cases = cgps.Cases(x)
        y = benchmark(batch, cases)
    else:
        fns = [cgps.compile(p, k, 1, backend="simd", simd_isa=isa) for p in progs]
        y = np.stack(benchmark(lambda: [f(x) for f in fns]))
    assert y.shape == (P, n, 1)
    if benchmark.enabled:
        gops = P * length * n / benchmark.stats.stats.median / 1e9
        benchmark.extra_info.update(gops=gops, share=gops / ceiling.measure(isa))


@pytest.mark.parametrize("backend", ["jit", "interp"])
def test_scalar_and_interp_share_of_limit(benchmark, backend):
    length, n, k = BIG
    if backend == "jit" and not native.target_supported("scalar"):
        pytest.skip("no JIT here")
    rng = np.random.default_rng(SEED + 2)
    fn = cgps.compile(cgps.Program.random(rng, length=length), k, 1, backend=backend)
    x = _cases(rng, n, k)
    benchmark(fn, x)
    if benchmark.enabled:
        gops = length * n / benchmark.stats.stats.median / 1e9
        lim_isa = "scalar" if backend == "jit" else "avx2"
        if native.target_supported(lim_isa):
            benchmark.extra_info.update(gops=gops, share=gops / ceiling.measure(lim_isa))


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


def _median_time(f, repeats: int, number: int = 1) -> float:
    ts = []
    for _ in range(repeats):
        t = time.perf_counter()
        for _ in range(number):
            f()
        ts.append((time.perf_counter() - t) / number)
    return statistics.median(ts)


def report_limits(repeats: int = 41) -> None:
    """Issue 12's figures, side by side in one run (medians of ``repeats``)."""
    rng = np.random.default_rng(SEED)
    asm = asm_limits()
    lim = {i: ceiling.measure(i) for i in LIMIT_ISAS}
    print("limit (G GP-ops/s)   cgps.bench.limit   inline asm   ratio")
    for i in LIMIT_ISAS:
        print(f"  {i:8s}            {lim[i]:8.1f}      {asm.get(i, float('nan')):8.1f}   "
              f"{lim[i] / asm.get(i, float('nan')):6.3f}")
    length, n, k = BIG
    x = _cases(rng, n, k)
    cases = cgps.Cases(x)
    prog = intron_free(rng, length)
    ops = length * n / 1e9
    print(f"fn at {length} x {n}, {k} inputs, intron-free:   G GP-ops/s   share of limit")
    for i in SIMD_ISAS:
        fn = cgps.compile(prog, k, 1, backend="simd", simd_isa=i)
        for label, arg in (("fn(cases)", cases), ("fn(x)", x)):
            g = ops / _median_time(lambda: fn(arg), repeats)
            print(f"  simd {i:6s} {label:10s}        {g:8.1f}      {g / lim[i]:6.1%}")
    rprog = cgps.Program.random(rng, length=length)
    for b, li in (("jit", "scalar"), ("interp", "avx2")):
        if li in lim and b in cgps.available_backends():
            fn = cgps.compile(rprog, k, 1, backend=b)
            g = ops / _median_time(lambda: fn(x), repeats)
            print(f"  {b:6s} (random)  fn(x)           {g:8.1f}      {g / lim[li]:6.1%} of {li}")
    P, length, n, k = BATCH
    progs = [intron_free(rng, length) for _ in range(P)]
    x = _cases(rng, n, k)
    cases = cgps.Cases(x)
    t = _cases(rng, n, 1)
    ops = P * length * n / 1e9
    print(f"{P} programs x {length} x {n}:   G GP-ops/s   share   x loop of fn(x)")
    for i in SIMD_ISAS:
        batch = cgps.compile_many(progs, k, 1, backend="simd", simd_isa=i)
        fns = [cgps.compile(p, k, 1, backend="simd", simd_isa=i) for p in progs]
        tl = _median_time(lambda: [f(x) for f in fns], repeats)
        tb = _median_time(lambda: batch(cases), repeats)
        te = _median_time(lambda: batch.error(cases, t), repeats)
        for label, tt in (("batch(cases)", tb), ("batch.error", te), ("loop fn(x)", tl)):
            print(f"  simd {i:6s} {label:13s} {ops / tt:8.1f}   {ops / tt / lim[i]:6.1%}   "
                  f"{tl / tt:5.2f}")


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=41)
    ap.add_argument("--inputs", type=int, default=N_INPUTS)
    ap.add_argument("--crossover", action="store_true", help="also time jit vs simd per batch size")
    ap.add_argument("--limits", action="store_true", help="issue 12's figures against the limit")
    a = ap.parse_args()
    if a.limits:
        report_limits(a.repeats)
        raise SystemExit(0)
    report(a.repeats, a.inputs)
    if a.crossover:
        crossover()
