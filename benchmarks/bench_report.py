"""pytest-benchmark suites for what ``cgps bench`` reports beyond raw throughput.

The control decision (sensor frame in, motor speeds out) per backend and the
DEAP peer on the same programs; each checks its outputs against the
reference before it is timed.  (``cgps bench --show runs/bench/bench.json``
prints the report of a saved run again.)
"""

import numpy as np
import pytest

from cgps import Program, available_backends, compile

from cgps.bench import harness as bench, peer_deap, sections
from cgps.machine.backends import reference_run

BACKENDS = available_backends()


@pytest.mark.parametrize("backend", BACKENDS)
def test_control_decision(benchmark, backend):
    d = sections.decision_mapping()
    rng = np.random.default_rng(7)
    prog = Program.random(rng, 64)
    frames = bench.make_frames(rng, 16)
    fn = compile(prog, d.n_inputs, d.n_outputs, backend=backend)
    for f in frames:
        want = reference_run(prog.words, d.n_inputs, d.n_outputs, [d.inputs(f).tolist()])[0]
        assert fn(d.inputs(f)).tolist() == want

    def decide_all():
        for f in frames:
            d.action(fn(d.inputs(f)))

    benchmark(decide_all)


@pytest.mark.skipif(not peer_deap.available(), reason="deap is not installed")
@pytest.mark.parametrize("vectorised", [False, True], ids=["per-case", "numpy"])
@pytest.mark.parametrize("length", [16, 64])
def test_deap_peer(benchmark, length, vectorised):
    rng = np.random.default_rng(length)
    k, n = 4, 1024
    pset = peer_deap.primitive_set(k)
    prog = Program.random(rng, length)
    f = peer_deap.compile_tree(peer_deap.to_tree(prog, k, pset, max_nodes=50_000), pset)
    x = bench.make_cases(rng, n, k)
    xu = x.view(np.uint32)
    want = np.array(reference_run(prog.words, k, 1, x.tolist()), dtype=np.int64).astype(np.int32)[:, 0]
    if vectorised:
        cols = [xu[:, i].copy() for i in range(k)]
        run = lambda: peer_deap.run_vectorised(f, cols, n)  # noqa: E731
    else:
        rows = [tuple(r) for r in xu.tolist()]
        run = lambda: peer_deap.run_cases(f, rows)  # noqa: E731
    np.testing.assert_array_equal(peer_deap.signed(run()), want)
    benchmark(run)

