"""The GP engine's own cost: a tournament cycle apart from fitness evaluation, compiles, batch fitting.

Medians, side by side in one run:

    python -m pytest benchmarks/bench_engine.py --benchmark-enable \\
        --benchmark-columns=median,iqr,rounds --benchmark-sort=name

In the normal test run (``--benchmark-disable``) each case runs once, cheaply.
``python benchmarks/bench_engine.py success --seeds 20`` counts how often
batch fitting finds ``3*x0 + x1*x1`` exactly across seeds;
``python benchmarks/bench_engine.py throughput --tournaments 5000`` gives
whole-run batch-fitting speed on 1024 cases.
"""

from __future__ import annotations

import argparse
import sys
import time
import warnings
from pathlib import Path

if __name__ == "__main__":  # run as a script: use this checkout's cgps
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np
import pytest

import cgps
from cgps.gp.fit import Fitter
from cgps.gp.population import GPConfig, Population

#: Programs of the paper's maximum length (Table 1: 256 instructions).
LONG = 256
#: Cases for the batch-fitting throughput figure.
FIT_CASES = 1024


def _backends() -> list[str]:
    return [b for b in ("numpy", "interp", "jit", "simd") if b in cgps.available_backends()]


def _long_population(backend: str, effective: bool, seed: int = 0) -> tuple[Population, np.random.Generator]:
    rng = np.random.default_rng(seed)
    cfg = GPConfig(backend=backend, effective=effective, init_length=(LONG, LONG))
    return Population(4, 1, cfg, rng), rng


CYCLES = ["engine-only", "numpy-all-code"] + [f"{b}-effective" for b in _backends()]


@pytest.mark.parametrize("case", CYCLES)
def test_tournament_cycle(benchmark, monkeypatch, case):
    """select + replace with given fitnesses: two matches, crossover, mutation, two births.

    "engine-only" births reuse one compiled stand-in (no compile at all);
    "numpy-all-code" compiles for numpy without the effective-code pass (a
    wrapper object); "<backend>-effective" is how a population compiles by
    default: effective code only, for that backend.
    """
    backend, _, mode = case.partition("-")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        pop, rng = _long_population("numpy" if backend in ("engine", "numpy") else backend,
                                    mode == "effective")
    if case == "engine-only":
        stand_in = pop.individuals[0].fn
        monkeypatch.setattr(cgps.gp.population, "compile", lambda *a, **k: stand_in)
    fits = [1.0, 2.0, 3.0, 0.5]

    def cycle():
        pop.replace(pop.select(rng), fits, rng)

    benchmark(cycle)
    lengths = [len(ind.program) for ind in pop]
    assert min(lengths) >= 1 and max(lengths) <= LONG
    benchmark.extra_info["mean_length"] = float(np.mean(lengths))


@pytest.mark.parametrize("backend", _backends())
@pytest.mark.parametrize("effective", [False, True], ids=["all-code", "effective-code"])
def test_compile_256(benchmark, backend, effective):
    """What one birth's compile costs, for a random 256-instruction program."""
    rng = np.random.default_rng(1)
    progs = [cgps.Program.random(rng, LONG) for _ in range(16)]
    it = iter(range(10**9))

    def one():
        return cgps.compile(progs[next(it) % 16], 4, 1, backend=backend, effective=effective)

    fn = benchmark(one)
    assert fn.n_inputs == 4


def test_select(benchmark):
    pop, rng = _long_population("numpy", False)
    idx = benchmark(pop.select, rng)
    assert len(set(idx)) == 4


def _fit_data(n: int, seed: int = 123) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    X = rng.integers(-10, 11, size=(n, 2))
    return X, 3 * X[:, 0] + X[:, 1] ** 2


@pytest.mark.parametrize("backend", ["auto", "numpy"])
def test_fit_throughput_1024_cases(benchmark, backend):
    """Batch fitting, tournaments per second on 1024 cases (a fixed 200-tournament slice)."""
    if backend == "auto" and not {"jit", "simd"} & set(cgps.available_backends()):
        pytest.skip("no machine-code backend here")
    X, y = _fit_data(FIT_CASES)
    n = 200
    fitter = Fitter(X, y, seed=1, backend=backend)

    def slice_of_run():
        for _ in range(n):
            fitter.step()

    benchmark.pedantic(slice_of_run, rounds=3 if benchmark.disabled is False else 1, iterations=1)
    stats = getattr(benchmark, "stats", None)
    if stats is not None and getattr(stats, "stats", None) is not None:
        benchmark.extra_info["tournaments_per_s"] = n / stats.stats.median
    assert fitter.tournaments >= n


# ---------------------------------------------------------------------------
# How often fit() finds 3*x0 + x1*x1 exactly (not a test: run this file).
# ---------------------------------------------------------------------------

def success(seeds: int, tournaments: int, backend: str, cases: int) -> None:
    X, y = _fit_data(cases)
    found = 0
    t0 = time.perf_counter()
    for seed in range(seeds):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            r = cgps.fit(X, y, seed=seed, tournaments=tournaments, backend=backend, progress=False)
        found += r.found
        print(f"seed {seed:2d}: {'exact' if r.found else 'not exact'} error {r.error:g} "
              f"after {r.tournaments} tournaments, {r.seconds:.1f} s", flush=True)
    print(f"found exactly in {found} of {seeds} seeds ({tournaments} tournaments at most, "
          f"{cases} cases, backend {backend}, {time.perf_counter() - t0:.0f} s)")


def throughput(tournaments: int, backend: str, cases: int, seeds: int = 3) -> None:
    """Whole-run batch-fitting speed on a target not found within the budget."""
    rng = np.random.default_rng(7)
    X = rng.integers(-100, 101, size=(cases, 3))
    y = X[:, 0] * X[:, 1] * X[:, 2] + 7 * X[:, 1] * X[:, 1] - 5 * X[:, 2] + 1234
    rates = []
    for seed in range(seeds):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            r = cgps.fit(X, y, seed=seed, tournaments=tournaments, backend=backend, progress=False)
        rates.append(r.tournaments / r.seconds)
        print(f"seed {seed}: {r.tournaments} tournaments in {r.seconds:.2f} s = {rates[-1]:.0f}/s "
              f"(error {r.error:g})", flush=True)
    print(f"median {np.median(rates):.0f} tournaments/s on {cases} cases, backend {backend}")


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("what", choices=["success", "throughput"])
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--tournaments", type=int, default=20000)
    ap.add_argument("--backend", default="auto")
    ap.add_argument("--cases", type=int, default=None, help="300 for success, 1024 for throughput")
    a = ap.parse_args()
    if a.what == "success":
        success(a.seeds, a.tournaments, a.backend, a.cases or 300)
    else:
        throughput(a.tournaments, a.backend, a.cases or FIT_CASES, seeds=min(a.seeds, 3))
