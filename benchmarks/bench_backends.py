"""Benchmarks of every backend: evaluation speed, compile time, the cost of one call.

Run with ``python -m pytest benchmarks/bench_backends.py --benchmark-enable``;
in the normal test run (``--benchmark-disable``) each runs once, as a test.
GP-ops/s (instructions x cases per second) go into ``extra_info``.
"""

import numpy as np
import pytest

import cgps
from cgps.machine import native

LENGTHS = (16, 64, 256)
CASES = (1, 64, 1024, 16384)
#: The reference interpreter is plain Python: above this many instructions x
#: cases one call takes seconds, so it is left out.
PYTHON_MAX_OPS = 64 * 64
N_INPUTS, N_OUTPUTS = 4, 1
BACKENDS = [b for b in cgps.available_backends()] + ["auto"]


def runnable(backend: str, prog, n: int):
    """The compiled program, or skip when this backend cannot run here (yet)."""
    try:
        fn = cgps.compile(prog, N_INPUTS, N_OUTPUTS, backend=backend, effective=False)
        fn(np.zeros((n, N_INPUTS), np.int32))
    except cgps.BackendUnavailable as e:
        pytest.skip(f"{backend}: {e}")
    return fn


def record(benchmark, ops: int, **info):
    benchmark.extra_info.update(info)
    stats = getattr(benchmark, "stats", None)
    if stats is not None and ops:
        benchmark.extra_info["gp_ops_per_s"] = ops / stats.stats.median


@pytest.mark.parametrize("n", CASES)
@pytest.mark.parametrize("length", LENGTHS)
@pytest.mark.parametrize("backend", BACKENDS)
def test_eval(benchmark, backend, length, n):
    if backend == "python" and length * n > PYTHON_MAX_OPS:
        pytest.skip("the reference interpreter takes minutes at this size")
    rng = np.random.default_rng(length * 100_003 + n)
    prog = cgps.Program.random(rng, length=length)
    fn = runnable(backend, prog, n)
    x = rng.integers(-(2**31), 2**31, size=(n, N_INPUTS), dtype=np.int64).astype(np.int32)
    y = benchmark(fn, x)
    assert y.shape == (n, N_OUTPUTS)
    record(benchmark, length * n, backend=backend, length=length, cases=n)


@pytest.mark.parametrize("batch", [1, 64])
def test_compile_256_emit_and_seal(benchmark, batch):
    """Emit + seal a 256-instruction program, in C: sealed one by one (compile, run,
    compile, run...) or 64 at a time (one mprotect for all).  extra_info: us per program."""
    if not native.target_supported("scalar"):
        pytest.skip("no JIT here")
    prog = cgps.Program.random(np.random.default_rng(1), length=256)
    count = 1024
    benchmark(native.NativeCode.compile_many, prog.words, N_INPUTS, N_OUTPUTS, count, batch)
    stats = getattr(benchmark, "stats", None)
    if stats is not None:
        benchmark.extra_info["us_per_program"] = stats.stats.median / count * 1e6


@pytest.mark.parametrize("backend", ["jit", "auto", "numpy"])
def test_compile_256_python_api(benchmark, backend):
    """cgps.compile through the Python API (for auto: with the first call, which compiles)."""
    prog = cgps.Program.random(np.random.default_rng(2), length=256)
    runnable(backend, prog, 1)
    x = np.zeros(N_INPUTS, np.int32)
    if backend == "auto":
        benchmark(lambda: cgps.compile(prog, N_INPUTS, N_OUTPUTS, backend="auto")(x))
    else:
        benchmark(cgps.compile, prog, N_INPUTS, N_OUTPUTS, backend=backend)


@pytest.mark.parametrize("backend", BACKENDS)
def test_call_one_case(benchmark, backend):
    """fn(x) with one case x of shape (k,): the per-tick cost of a controller."""
    prog = cgps.Program.random(np.random.default_rng(3), length=16)
    fn = runnable(backend, prog, 1)
    x = np.array([1, -2, 3, 4], np.int32)
    y = benchmark(fn, x)
    assert y.shape == (N_OUTPUTS,)
    record(benchmark, 0, backend=backend)


# ---- issue 12: compiles in microseconds, seal included; small n ----

#: issue 12's goals, median us for a 256-instruction program through cgps.compile
COMPILE_GOAL_US = {"jit": 2.0, "simd": 5.0}
COMPILE_VARIANTS = [("jit", {})] + [("simd", {"simd_isa": t}) for t in ("avx2", "avx512")
                                    if native.target_supported(t)]


@pytest.mark.parametrize("backend,opts", COMPILE_VARIANTS,
                         ids=[b + "".join(f"-{v}" for v in o.values()) for b, o in COMPILE_VARIANTS])
def test_compile_256_seal_included(benchmark, backend, opts):
    """64 compiles through cgps.compile, then the first run seals them all (one mprotect
    for the pages they share): extra_info us_per_program is the median per program."""
    if not native.target_supported("scalar"):
        pytest.skip("no JIT here")
    prog = cgps.Program.random(np.random.default_rng(3), length=256)
    x = np.zeros((1, N_INPUTS), np.int32)

    def compile_64_and_seal():
        fns = [cgps.compile(prog, N_INPUTS, N_OUTPUTS, backend=backend, **opts) for _ in range(64)]
        fns[0](x)
        return fns

    fns = benchmark(compile_64_and_seal)
    assert len(fns) == 64
    stats = getattr(benchmark, "stats", None)
    if stats is not None:
        us = stats.stats.median / 64 * 1e6
        benchmark.extra_info.update(us_per_program=us, goal_us=COMPILE_GOAL_US[backend])


@pytest.mark.parametrize("n", [1, 4, 16, 64, 256])
@pytest.mark.parametrize("backend", ["jit", "auto"])
def test_small_n_auto_against_jit(benchmark, backend, n):
    """One call on n cases, auto against jit (both on the effective code)."""
    if not native.target_supported("scalar"):
        pytest.skip("no JIT here")
    rng = np.random.default_rng(4)
    prog = cgps.Program.random(rng, length=64)
    fn = cgps.compile(prog, N_INPUTS, N_OUTPUTS, backend=backend, effective=True)
    x = rng.integers(-(2**31), 2**31, size=(n, N_INPUTS), dtype=np.int64).astype(np.int32)
    y = benchmark(fn, x)
    assert y.shape == (n, N_OUTPUTS)
