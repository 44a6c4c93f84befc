"""Invariants of the genetic operators: lengths, validity, conservation, one field per mutation."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from cgps import Program

from cgps.machine import isa
from cgps.gp import variation as V

unit = st.floats(min_value=0.0, max_value=1.0, exclude_max=True)


def fields(word: int) -> dict:
    ins = isa.decode(word)
    return {"op": ins.op, "rd": ins.rd, "rs": ins.rs, "kind": ins.imm, "x": ins.x}


@given(la=st.integers(1, 256), lb=st.integers(1, 256), u=st.tuples(unit, unit, unit, unit),
       max_length=st.sampled_from([256, 64, 8]))
def test_crossover_points_keep_children_in_range(la, lb, u, max_length):
    la, lb = min(la, max_length), min(lb, max_length)
    i0, i1, j0, j1 = V.crossover_points(la, lb, u, max_length)
    assert 0 <= i0 < i1 <= la and 0 <= j0 < j1 <= lb  # each parent gives a non-empty segment
    n1 = la - (i1 - i0) + (j1 - j0)
    n2 = lb - (j1 - j0) + (i1 - i0)
    assert 1 <= n1 <= max_length and 1 <= n2 <= max_length


def test_crossover_points_extremes():
    # the largest uniform below 1 must not step out of range
    top = np.nextafter(1.0, 0.0)
    for la, lb in [(1, 1), (256, 256), (1, 256), (256, 1)]:
        for u in [(0.0,) * 4, (top,) * 4, (top, 0.0, top, 0.0)]:
            i0, i1, j0, j1 = V.crossover_points(la, lb, u)
            assert 0 <= i0 < i1 <= la and 0 <= j0 < j1 <= lb
            assert 1 <= la - (i1 - i0) + (j1 - j0) <= 256
            assert 1 <= lb - (j1 - j0) + (i1 - i0) <= 256
    with pytest.raises(ValueError):
        V.crossover_points(0, 3, (0.5,) * 4)
    with pytest.raises(ValueError):
        V.crossover_points(257, 3, (0.5,) * 4)


def test_crossover_swaps_segments_and_conserves_instructions():
    rng = np.random.default_rng(1)
    for _ in range(300):
        a = Program.random(rng, (1, 256)).words
        b = Program.random(rng, (1, 256)).words
        c1, c2 = V.crossover(a, b, np.random.default_rng(7))
        i0, i1, j0, j1 = V.crossover_points(len(a), len(b), np.random.default_rng(7).random(4))
        assert c1.tolist() == a[:i0].tolist() + b[j0:j1].tolist() + a[i1:].tolist()
        assert c2.tolist() == b[:j0].tolist() + a[i0:i1].tolist() + b[j1:].tolist()
        assert sorted(c1.tolist() + c2.tolist()) == sorted(a.tolist() + b.tolist())
        assert 1 <= len(c1) <= 256 and 1 <= len(c2) <= 256
        Program(c1), Program(c2)  # full validation


def test_crossover_lengths_with_a_small_limit():
    rng = np.random.default_rng(2)
    for _ in range(500):
        a = Program.random(rng, (1, 8)).words
        b = Program.random(rng, (1, 8)).words
        c1, c2 = V.crossover(a, b, rng, max_length=8)
        assert 1 <= len(c1) <= 8 and 1 <= len(c2) <= 8


def test_crossover_lengths_reach_the_whole_range():
    rng = np.random.default_rng(3)
    a = Program.random(rng, 100).words
    b = Program.random(rng, 150).words
    lengths = set()
    for _ in range(3000):
        c1, c2 = V.crossover(a, b, rng)
        assert len(c1) + len(c2) == 250
        lengths.update((len(c1), len(c2)))
    assert min(lengths) < 10 and max(lengths) > 240
    # two long parents: both children stay within 256, so neither gets very short
    a = Program.random(rng, 200).words
    for _ in range(300):
        c1, c2 = V.crossover(a, a, rng)
        assert 144 <= len(c1) <= 256 and len(c1) + len(c2) == 400


@given(seed=st.integers(0, 2**32 - 1), n_registers=st.integers(1, 8),
       imm_max=st.sampled_from([0, 1, 7, 8191]), length=st.integers(1, 256))
def test_mutation_changes_exactly_one_field_and_stays_valid(seed, n_registers, imm_max, length):
    rng = np.random.default_rng(seed)
    w = Program.random(rng, length, n_registers=n_registers, imm_max=imm_max).words
    w0 = w.copy()
    m = V.mutate(w, rng, n_registers=n_registers, imm_max=imm_max)
    assert np.array_equal(w, w0)  # the parent is not touched
    assert m.dtype == np.uint32 and len(m) == len(w)
    diff = np.flatnonzero(m != w)
    assert len(diff) == 1  # always a change, in one instruction
    before, after = fields(int(w[diff[0]])), fields(int(m[diff[0]]))
    changed = {k for k in before if before[k] != after[k]}
    assert changed in ({"op"}, {"rd"}, {"rs"}, {"x"}, {"kind"}, {"kind", "x"})
    ins = isa.decode(int(m[diff[0]]))
    assert ins.rd < n_registers and ins.rs < n_registers
    assert ins.x <= imm_max if ins.imm else ins.x < n_registers
    Program(m)


def test_mutation_reaches_every_field_and_value():
    rng = np.random.default_rng(4)
    word = isa.encode(isa.ADD, 1, 2, 3, imm=False)
    seen = {"op": set(), "rd": set(), "rs": set(), "x": set(), "kind": set()}
    for _ in range(4000):
        new = V.mutate_word(word, rng.random(3))
        b, a = fields(word), fields(new)
        for k in seen:
            if a[k] != b[k]:
                seen[k].add(a[k])
    assert seen["op"] == set(range(8)) - {isa.ADD}
    assert seen["rd"] == set(range(8)) - {1}
    assert seen["rs"] == set(range(8)) - {2}
    assert seen["kind"] == {True}
    # constants after a kind flip span the range (0..8191)
    imm_word = isa.encode(isa.MUL, 0, 0, 5, imm=True)
    consts = {fields(V.mutate_word(imm_word, rng.random(3)))["x"] for _ in range(4000)}
    assert max(consts) > 7000 and min(consts) < 1000


def test_mutation_respects_the_operator_set():
    rng = np.random.default_rng(5)
    w = Program.random(rng, 50, ops=(isa.ADD, isa.SUB)).words
    for _ in range(300):
        w = V.mutate(w, rng, ops=(isa.ADD, isa.SUB))
        assert set((w & 7).tolist()) <= {isa.ADD, isa.SUB}


def test_effective_mutation_hits_effective_code():
    rng = np.random.default_rng(7)
    hits = 0
    for _ in range(300):
        p = Program.random(rng, (8, 64))
        eff = p.effective_mask(1)
        m = V.mutate(p.words, rng, effective_outputs=1)
        k = int(np.flatnonzero(m != p.words)[0])
        if eff.any():
            assert eff[k]
            hits += 1
    assert hits > 100


def test_program_wrappers_give_valid_programs():
    rng = np.random.default_rng(8)
    a, b = Program.random(rng, 30), Program.random(rng, 40)
    c1, c2 = V.crossover_programs(a, b, rng)
    assert len(c1) + len(c2) == 70
    m = V.mutate_program(c1, rng)
    for p in (c1, c2, m):
        assert isinstance(p, Program) and not p.words.flags.writeable
        assert Program(p.words) == p
