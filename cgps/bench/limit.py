"""The machine's limit for the GP instruction mix, per instruction set, measured here.

The kernels (``cgps_limit`` in csrc/limit.c) are the back ends' own code for
256 GP instructions (the same instruction selection, registers, constant
pool and masked variable shifts) in a loop with no loads or stores, in the
mix of a random program (each operator equally often, half with an
immediate) and arranged with enough independent chains that no latency
limits it (vpmulld's 10 cycles included): what is left is the processor's
throughput for that mix.  benchmarks/limit_asm.c writes the same mix by hand
in inline assembly; benchmarks/bench_simd.py checks the two agree within
5 %.  Benchmarks state every backend as a share of this limit.
"""

from __future__ import annotations

from ..machine import native

#: The instruction sets with a limit kernel (csrc/cgps.h targets).
ISAS = ("scalar", "avx2", "avx512")

#: Loop iterations of the 256-instruction kernel per timed run, per ISA: about
#: a quarter of a millisecond each on a 3.6 GHz core, short enough to fit
#: between the time slices of a shared machine.
DEFAULT_ITERATIONS = {"scalar": 12_000, "avx2": 4_000, "avx512": 2_000}


def measure(isa: str = "avx2", *, repeats: int = 21, iterations: int | None = None) -> float:
    """The limit, in G GP-ops/s (10^9 instructions x cases): the fastest of ``repeats`` runs.

    The fastest, not the median: an interruption or a lowered clock can only slow a run down,
    and the limit is what the processor can do.  With the median of 21 runs of a quarter of a
    millisecond, one `cgps bench --quick` on this VM measured the scalar limit at 7.8-10.4 G
    GP-ops/s, below the scalar JIT's 11.2 in the same run (144 % of its "limit"); the median of
    21 runs taken six times in a row ranged 12.2-15.4, the fastest run 13.0-15.9 (2026-12-15,
    Xeon family 6 model 167).

    Raises BackendUnavailable when this machine cannot run ``isa``.
    """
    if isa not in ISAS:
        raise ValueError(f"isa must be one of {ISAS}, got {isa!r}")
    if repeats < 1:
        raise ValueError(f"repeats must be >= 1, got {repeats}")
    iters = DEFAULT_ITERATIONS[isa] if iterations is None else iterations
    native.limit_run(isa, max(1, iters // 10))   # warm up (clocks, caches)
    rates = []
    for _ in range(repeats):
        secs, ops = native.limit_run(isa, iters, seed=1)
        rates.append(ops / secs / 1e9)
    return max(rates)


def available() -> list[str]:
    """The instruction sets whose limit can be measured on this machine."""
    return [i for i in ISAS if native.target_supported(i)]
