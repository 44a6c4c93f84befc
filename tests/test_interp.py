"""The C interpreter ("interp"): its run-time variant, odd batch sizes, big batches, bad arguments."""

import numpy as np
import pytest

import cgps
from cgps.machine import native
from cgps.machine.backends import reference_run

pytestmark = pytest.mark.skipif(not native.available(), reason="the native module is not built")


def test_variant_matches_the_cpu():
    v = native.interp_variant()
    assert v in ("avx512", "avx2", "sse2", "generic")
    if native.target_supported("avx512"):
        assert v == "avx512"
    elif native.target_supported("avx2"):
        assert v == "avx2"
    assert native.interp_variant() == v      # chosen once


@pytest.mark.parametrize("n", list(range(1, 34)) + [255, 511, 512, 513, 1023, 1025, 1536])
def test_odd_sizes(n):
    rng = np.random.default_rng(n)
    k, m = int(rng.integers(1, 9)), int(rng.integers(1, 9))
    prog = cgps.Program.random(rng, length=int(rng.integers(1, 60)))
    x = rng.integers(-(2**31), 2**31, size=(n, k), dtype=np.int64).astype(np.int32)
    got = cgps.compile(prog, k, m, backend="interp")(x)
    if n <= 40:
        assert got.tolist() == reference_run(prog.words, k, m, x.tolist())
    else:
        np.testing.assert_array_equal(got, cgps.compile(prog, k, m, backend="numpy")(x))


def test_big_batch():
    rng = np.random.default_rng(11)
    prog = cgps.Program.random(rng, length=256)
    x = rng.integers(-(2**31), 2**31, size=(200_003, 5), dtype=np.int64).astype(np.int32)
    np.testing.assert_array_equal(cgps.compile(prog, 5, 3, backend="interp")(x),
                                  cgps.compile(prog, 5, 3, backend="numpy")(x))


def test_registers_start_at_zero_in_every_block():
    """r(k).. are 0 at the start of each block of cases, not what the last block left."""
    prog = cgps.Program.from_text("r0 = r7 + r0\nr7 = r7 + 1000")
    x = np.arange(2000, dtype=np.int32).reshape(2000, 1)
    assert cgps.compile(prog, 1, 1, backend="interp")(x)[:, 0].tolist() == list(range(2000))


def test_empty_program_and_zero_cases():
    y = np.empty((0, 1), dtype=np.int32)
    native.interp_run(np.zeros(0, np.uint32), 1, 1, np.zeros((0, 1), np.int32), y, 0)
    x = np.array([[5, 6, 7]], dtype=np.int32)
    y = np.empty((1, 2), dtype=np.int32)
    native.interp_run(np.zeros(0, np.uint32), 3, 2, x, y, 1)
    assert y.tolist() == [[5, 6]]


def test_bad_arguments_are_clear_errors():
    x = np.zeros((2, 1), dtype=np.int32)
    y = np.empty((2, 1), dtype=np.int32)
    with pytest.raises(ValueError, match="word 1 .*bits 23-31"):
        native.interp_run(np.array([0, 1 << 23], np.uint32), 1, 1, x, y, 2)
    with pytest.raises(ValueError, match="register operand"):
        native.interp_run(np.array([9 << 10], np.uint32), 1, 1, x, y, 2)
    with pytest.raises(ValueError, match="n_inputs"):
        native.interp_run(np.zeros(1, np.uint32), 9, 1, x, y, 2)
    with pytest.raises(ValueError, match="at most 256"):
        native.interp_run(np.zeros(257, np.uint32), 1, 1, x, y, 2)
