"""Every backend agrees bit for bit with the reference interpreter ("python")."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import cgps
from cgps.machine import isa
from cgps.machine.backends import best_simd_target
from cgps.machine import native

EDGE = [0, 1, -1, -(2**31), 2**31 - 1, 31, 32, 33, 63, 64, 8191, -8192]

# Every (backend, options) pair that runs here, the SIMD ISAs forced one by one.
VARIANTS = [(b, {}) for b in cgps.available_backends() if b != "python"]
VARIANTS += [("simd", {"simd_isa": t}) for t in ("avx2", "avx512") if native.target_supported(t)]
VARIANTS += [("auto", {}), ("auto", {"effective": False})]
IDS = [b + "".join(f"-{v}" for v in o.values()) for b, o in VARIANTS]


@st.composite
def words(draw, max_len=256, n_regs=8):
    """Random valid programs; small register counts force rd/rs/rt aliasing."""
    n = draw(st.integers(1, max_len))
    regs = st.integers(0, n_regs - 1)
    out = []
    for _ in range(n):
        op, rd, rs = draw(st.integers(0, 7)), draw(regs), draw(regs)
        if draw(st.booleans()):
            x = draw(st.one_of(st.integers(0, isa.IMM_MAX), st.sampled_from([0, 31, 32, 33, 63, 64, 8191])))
            out.append(isa.encode(op, rd, rs, x, True))
        else:
            out.append(isa.encode(op, rd, rs, draw(regs), False))
    return out


def cases(draw, n_inputs, n_cases):
    vals = st.one_of(st.sampled_from(EDGE), st.integers(-(2**31), 2**31 - 1))
    return np.array([[draw(vals) for _ in range(n_inputs)] for _ in range(n_cases)],
                     dtype=np.int32).reshape(n_cases, n_inputs)


@pytest.mark.parametrize("backend,opts", VARIANTS, ids=IDS)
@given(data=st.data())
def test_backend_matches_reference(backend, opts, data):
    n_regs = data.draw(st.sampled_from([2, 3, 8]), label="registers used")
    prog = cgps.Program(data.draw(words(n_regs=n_regs), label="words"))
    k = data.draw(st.integers(1, 8), label="n_inputs")
    m = data.draw(st.integers(1, 8), label="n_outputs")
    n = data.draw(st.sampled_from([1, 2, 7, 8, 9, 15, 16, 17, 33, 64, 100]), label="n_cases")
    x = cases(data.draw, k, n)
    want = cgps.compile(prog, k, m, backend="python")(x)
    got = cgps.compile(prog, k, m, backend=backend, **opts)(x)
    assert got.dtype == np.int32 and got.shape == (n, m)
    np.testing.assert_array_equal(got, want)


@pytest.mark.parametrize("backend,opts", VARIANTS, ids=IDS)
def test_large_batches_match_numpy(backend, opts):
    """Long programs over many cases (tails included), against numpy (itself checked above)."""
    rng = np.random.default_rng(7)
    for length, n in ((256, 16384 + 5), (64, 1000), (3, 4099)):
        prog = cgps.Program.random(rng, length=length)
        x = rng.integers(-(2**31), 2**31, size=(n, 4), dtype=np.int64).astype(np.int32)
        x[:12, 0] = EDGE
        want = cgps.compile(prog, 4, 2, backend="numpy")(x)
        np.testing.assert_array_equal(cgps.compile(prog, 4, 2, backend=backend, **opts)(x), want)


@pytest.mark.parametrize("backend,opts", VARIANTS, ids=IDS)
def test_single_case_shape(backend, opts):
    prog = cgps.Program.from_text("r0 = r1 + 42\nr0 = r0 * r2\nr1 = r0 ^ 7")
    fn = cgps.compile(prog, 3, 2, backend=backend, **opts)
    y = fn(np.array([5, 6, 7], dtype=np.int32))
    assert y.shape == (2,) and y.tolist() == [(6 + 42) * 7, ((6 + 42) * 7) ^ 7]


def test_reference_semantics_by_hand():
    """The reference itself, against arithmetic worked out by hand."""
    run = lambda text, *x: cgps.compile(cgps.Program.from_text(text), len(x), 1, "python")(
        np.array(x, dtype=np.int32))[0]
    assert run("r0 = r0 + r1", 2**31 - 1, 1) == -(2**31)          # ADD wraps
    assert run("r0 = r0 - 1", -(2**31)) == 2**31 - 1               # SUB wraps
    assert run("r0 = r0 * r1", 65536, 65536) == 0                  # MUL keeps low 32 bits
    assert run("r0 = r0 * r1", -3, 5) == -15
    assert run("r0 = r0 << 33", 1) == 2                            # count & 31
    assert run("r0 = r0 >> 1", -2) == 2**31 - 1                    # SHR is logical
    assert run("r0 = r0 >> r1", -1, 32) == -1                      # count 32 -> 0
    assert run("r0 = r1 ^ r2", 0, 0b1100, 0b1010) == 0b0110
    assert run("r0 = r1 | 8191", 0, 1) == 8191
    assert run("r0 = r3 & r3\nr0 = r0 + 5", 9) == 5                # r3 starts at 0


# ---- prepared cases and many programs per call ----

@pytest.mark.parametrize("backend,opts", VARIANTS, ids=IDS)
@given(data=st.data())
def test_cases_match_arrays(backend, opts, data):
    """fn(Cases(X)) == fn(X) bit for bit, every backend and ISA, tails and padding included."""
    prog = cgps.Program(data.draw(words(max_len=64, n_regs=data.draw(st.sampled_from([2, 8]))),
                                  label="words"))
    k = data.draw(st.integers(1, 8), label="n_inputs")
    m = data.draw(st.integers(1, 8), label="n_outputs")
    n = data.draw(st.sampled_from([0, 1, 7, 16, 47, 48, 49, 95, 97, 600]), label="n_cases")
    x = cases(data.draw, k, n)
    fn = cgps.compile(prog, k, m, backend=backend, **opts)
    want = cgps.compile(prog, k, m, backend="numpy")(x)
    got = fn(cgps.Cases(x))
    assert got.dtype == np.int32 and got.shape == (n, m)
    np.testing.assert_array_equal(got, want)


@pytest.mark.parametrize("backend,opts", VARIANTS, ids=IDS)
@given(data=st.data())
def test_compile_many_matches_one_by_one(backend, opts, data):
    """batch(cases)[p] == programs[p] run alone; batch.error == the exact sum of |y - t|."""
    k = data.draw(st.integers(1, 8), label="n_inputs")
    m = data.draw(st.integers(1, 4), label="n_outputs")
    progs = [cgps.Program(w) for w in data.draw(st.lists(words(max_len=32), min_size=1,
                                                         max_size=5), label="programs")]
    n = data.draw(st.sampled_from([1, 5, 48, 50, 130, 1000]), label="n_cases")
    x = cases(data.draw, k, n)
    t = cases(data.draw, m, n)
    batch = cgps.compile_many(progs, k, m, backend=backend, **opts)
    y = batch(cgps.Cases(x))
    assert y.dtype == np.int32 and y.shape == (len(progs), n, m)
    for p, yp in zip(progs, y):
        np.testing.assert_array_equal(yp, cgps.compile(p, k, m, backend="numpy")(x))
    err = batch.error(cgps.Cases(x), t)
    want = [int(np.abs(yp.astype(np.int64) - t.astype(np.int64)).sum()) for yp in y]
    assert err.dtype == np.uint64 and [int(e) for e in err] == want
    np.testing.assert_array_equal(batch(x), y)   # an array is prepared on the way


@pytest.mark.parametrize("backend,opts", VARIANTS, ids=IDS)
def test_batch_error_is_exact_on_extreme_values(backend, opts):
    """Outputs and targets at the ends of int32: every term is up to 2^32 - 1 and the
    sum passes 2^63 when it may; computed exactly (Python integers as the judge)."""
    # r0 = r0 | 0 keeps the input, so the outputs are the inputs themselves
    ident = cgps.Program.from_text("r0 = r0 | 0")
    neg = cgps.Program.from_text("r0 = r0 ^ r0\nr0 = r0 - 1\nr0 = r0 << 31")  # -2^31
    n = 4099
    x = np.full((n, 1), 2**31 - 1, np.int32)
    x[::3] = -(2**31)
    t = np.where(x == -(2**31), 2**31 - 1, -(2**31)).astype(np.int32)
    batch = cgps.compile_many([ident, neg, ident], 1, 1, backend=backend, **opts)
    err = batch.error(cgps.Cases(x), t)
    want = [sum(abs(int(a) - int(b)) for a, b in zip(y.ravel(), t.ravel()))
            for y in (x, np.full_like(x, -(2**31)), x)]
    assert [int(e) for e in err] == want and want[0] == n * (2**32 - 1)


def test_batch_error_refuses_targets_outside_int32():
    batch = cgps.compile_many([cgps.Program.from_text("r0 = r0 + 1")], 1, 1, backend="numpy")
    with pytest.raises(ValueError, match="int32"):
        batch.error(np.zeros((2, 1), np.int32), np.array([2**31, 0]))
    with pytest.raises(ValueError, match="shape"):
        batch.error(np.zeros((2, 1), np.int32), np.zeros(3, np.int32))
    with pytest.raises(ValueError, match="inputs"):
        batch(np.zeros((2, 2), np.int32))


def test_cases_is_a_private_copy():
    x = np.arange(12, dtype=np.int32).reshape(6, 2)
    c = cgps.Cases(x)
    x[:] = 0
    fn = cgps.compile(cgps.Program.from_text("r0 = r0 + r1"), 2, 1, backend="numpy")
    assert fn(c).ravel().tolist() == [1, 5, 9, 13, 17, 21]
    assert (c.n, c.k, len(c)) == (6, 2, 6)
    with pytest.raises(ValueError):
        c.rows[0, 0] = 1
    for bad, err in ((np.zeros((3,), np.int32), ValueError), (np.zeros((3, 9), np.int32), ValueError),
                     (np.zeros((3, 2)), TypeError), (b"\0" * 8, TypeError)):
        with pytest.raises(err):
            cgps.Cases(bad)
