"""Program: validation, text form, random programs, effective code."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import cgps
from cgps.machine import isa


def test_bad_words_name_index_and_reason():
    good = isa.encode(isa.ADD, 0, 1, 5, True)
    with pytest.raises(ValueError, match=r"word 1 .*bits 23-31"):
        cgps.Program([good, 1 << 23])
    with pytest.raises(ValueError, match=r"word 2 .*register operand 9"):
        cgps.Program([good, good, 9 << 10])
    with pytest.raises(ValueError, match=r"word 0 .*32-bit"):
        cgps.Program([-1])
    with pytest.raises(ValueError, match="1 to 256"):
        cgps.Program([])
    with pytest.raises(ValueError, match="1 to 256"):
        cgps.Program([good] * 257)
    with pytest.raises(TypeError):
        cgps.Program(np.array([1.5]))


def test_immutable():
    p = cgps.Program([isa.encode(isa.ADD, 0, 1, 5, True)])
    with pytest.raises(ValueError):
        p.words[0] = 0


@given(st.integers(0, 2**32 - 1))
def test_word_validity_matches_isa(word):
    err = isa.word_error(word)
    if err is None:
        assert cgps.Program([word]).words[0] == word
    else:
        with pytest.raises(ValueError):
            cgps.Program([word])


@given(st.integers(0, 2**31 - 1), st.integers(1, 256))
def test_text_round_trip(seed, length):
    p = cgps.Program.random(np.random.default_rng(seed), length=length)
    assert cgps.Program.from_text(str(p)) == p


def test_text_form_and_errors():
    p = cgps.Program.from_text("r3 = r1 * 817\n  # a comment\nr0 = r0 >> r5  # shift\n")
    assert str(p) == "r3 = r1 * 817\nr0 = r0 >> r5"
    with pytest.raises(ValueError, match="line 2"):
        cgps.Program.from_text("r0 = r0 + 1\nr0 = r0 % 3")
    with pytest.raises(ValueError, match="immediate 8192"):
        cgps.Program.from_text("r0 = r0 + 8192")
    with pytest.raises(ValueError, match="r8"):
        cgps.Program.from_text("r8 = r0 + 1")


def test_random_respects_limits():
    rng = np.random.default_rng(0)
    p = cgps.Program.random(rng, length=(5, 9), n_registers=3, imm_max=100)
    assert 5 <= len(p) <= 9
    for ins in p:
        assert ins.rd < 3 and ins.rs < 3 and (ins.x <= 100 if ins.imm else ins.x < 3)
    assert cgps.Program.random(np.random.default_rng(1), 50) == cgps.Program.random(np.random.default_rng(1), 50)


def test_effective_code():
    p = cgps.Program.from_text(
        "r2 = r1 + 1\n"   # effective: r2 feeds r0
        "r3 = r1 * 2\n"   # dead: r3 never read later
        "r0 = r0 + r2\n"  # effective
        "r2 = r2 + 5\n"   # dead: r2 overwritten? no, never read after
    )
    assert p.effective_mask(1).tolist() == [True, False, True, False]
    assert p.effective_mask(3).tolist() == [True, False, True, True]


@given(st.integers(0, 2**31 - 1))
def test_effective_code_gives_same_outputs(seed):
    rng = np.random.default_rng(seed)
    p = cgps.Program.random(rng, length=40, n_registers=4)
    x = rng.integers(-1000, 1000, size=(5, 3)).astype(np.int32)
    full = cgps.compile(p, 3, 2, "numpy", effective=False)(x)
    eff = cgps.compile(p, 3, 2, "numpy", effective=True)(x)
    np.testing.assert_array_equal(full, eff)


def test_compile_argument_errors():
    p = cgps.Program.from_text("r0 = r0 + 1")
    with pytest.raises(ValueError, match="n_inputs"):
        cgps.compile(p, 0)
    with pytest.raises(ValueError, match="n_outputs"):
        cgps.compile(p, 1, 9)
    with pytest.raises(ValueError, match="unknown backend"):
        cgps.compile(p, 1, backend="fortran")
    with pytest.raises(TypeError):
        cgps.compile([1, 2], 1)
    fn = cgps.compile(p, 2, backend="numpy")
    with pytest.raises(ValueError, match=r"shape \(n, 2\)"):
        fn(np.zeros((3, 3), np.int32))
    with pytest.raises(TypeError, match="integer"):
        fn(np.zeros((3, 2), np.float64))
    with pytest.raises(ValueError, match="int32"):
        fn(np.array([[2**40, 0]], dtype=np.int64))
    assert fn(np.array([[4, 0]], dtype=np.int64)).tolist() == [[5]]
    assert fn(np.array([[2**32 - 1, 0]], dtype=np.uint32)).tolist() == [[0]]


@given(st.integers(0, 2**31 - 1), st.integers(1, 8), st.sampled_from([2, 4, 8]))
def test_effective_mask_native_matches_reference(seed, m, n_regs):
    from cgps.machine.program import effective_mask, effective_mask_reference
    p = cgps.Program.random(np.random.default_rng(seed), length=(1, 256), n_registers=n_regs)
    np.testing.assert_array_equal(effective_mask(p.words, m), effective_mask_reference(p.words, m))
