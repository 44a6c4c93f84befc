"""The machine's ceiling for generated vector code of the GP instruction mix, measured here.

The kernel (``cgps_simd_ceiling`` in csrc/simd_emit.c) is built from the
same instruction forms the "simd" back end emits (same registers, same
constant pool, the same masked variable shifts), in the mix of a random
program (each operator equally often, half with an immediate), but arranged
so that no dependency chain limits it: what is left is the processor's
throughput for that mix.  Benchmarks divide a backend's G GP-ops/s by it.
"""

from __future__ import annotations

import statistics

from ..machine import native

#: Loop iterations of the 256-instruction kernel per timed run: at 2 blocks
#: x 8 lanes about 8 M GP operations, a third of a millisecond on a 2017
#: core: short enough to fit between the time slices of a shared machine
#: (runs ten times longer were measured at half the rate there).
DEFAULT_ITERATIONS = 2_000


def measure(isa: str = "avx2", *, repeats: int = 21, iterations: int = DEFAULT_ITERATIONS) -> float:
    """The median over ``repeats`` runs of the ceiling, in G GP-ops/s (10^9 instructions x cases).

    Raises BackendUnavailable when this machine cannot run ``isa``.
    """
    if repeats < 1:
        raise ValueError(f"repeats must be >= 1, got {repeats}")
    native.ceiling_run(isa, max(1, iterations // 10))   # warm up (clocks, caches)
    rates = []
    for _ in range(repeats):
        secs, ops = native.ceiling_run(isa, iterations, seed=1)
        rates.append(ops / secs / 1e9)
    return statistics.median(rates)
