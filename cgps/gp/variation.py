"""Genetic operators on instruction-word arrays: two-point crossover and one-field mutation.

Plain functions on ``np.uint32`` word arrays (the ``words`` of a
``cgps.Program``), with the ``np.random.Generator`` passed in.  Both operators
keep programs valid by construction: crossover moves whole instructions and
keeps lengths within 1..max_length, mutation writes one field of one
instruction with a value from its legal range.  The paper's rates (Table 1:
crossover 100 %, mutation 5 %) are applied by ``cgps.gp.population``.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from ..machine import isa
from ..machine.program import Program, effective_mask

_U32 = np.dtype(np.uint32)

#: The fields that mutation may change, in the order of ``FIELD`` draws.
FIELDS = ("op", "rd", "rs", "operand", "kind")
_OP, _RD, _RS, _OPERAND, _KIND = range(5)

_X_MASK = 0x1FFF << 10
_IMM = 1 << 9


def _pick(u: float, n: int) -> int:
    """floor(u * n) for a uniform u in [0, 1), clamped to n-1 against rounding."""
    k = int(u * n)
    return k if k < n else n - 1


def crossover_points(la: int, lb: int, u: Sequence[float],
                     max_length: int = isa.MAX_LENGTH) -> tuple[int, int, int, int]:
    """Segments ``a[i0:i1]`` and ``b[j0:j1]`` to swap, from four uniforms ``u``.

    Each segment holds at least one instruction; the length of a's segment is
    uniform in 1..la, that of b's uniform among the lengths that keep both
    children within 1..max_length (never empty: see the bounds below); each
    segment's start is uniform among its possible starts.
    """
    if not (1 <= la <= max_length and 1 <= lb <= max_length):
        raise ValueError(f"parent lengths must be 1..{max_length}, got {la} and {lb}")
    u0, u1, u2, u3 = u
    # int(u * m) < m for u in [0, 1): floor(u * m) (the product rounds below m)
    sa = 1 + int(u0 * la)
    # child 1 = la - sa + sb and child 2 = lb - sb + sa must both lie in 1..max_length;
    # lo <= hi always holds since sa <= la <= max_length and 1 <= lb <= max_length
    lo = lb + sa - max_length
    if lo < 1:
        lo = 1
    hi = max_length - la + sa
    if hi > lb:
        hi = lb
    if hi > lb + sa - 1:
        hi = lb + sa - 1
    sb = lo + int(u1 * (hi - lo + 1))
    i0 = int(u2 * (la - sa + 1))
    j0 = int(u3 * (lb - sb + 1))
    return i0, i0 + sa, j0, j0 + sb


def crossover(a: np.ndarray, b: np.ndarray, rng: np.random.Generator, *,
              max_length: int = isa.MAX_LENGTH) -> tuple[np.ndarray, np.ndarray]:
    """Two-point crossover at instruction boundaries: two children of parents a and b.

    A segment of a and a segment of b change places: child 1 is a with b's
    segment in place of its own, child 2 is b with a's.  Both children are new
    arrays of 1..max_length words.
    """
    i0, i1, j0, j1 = crossover_points(a.shape[0], b.shape[0], rng.random(4), max_length)
    c1 = np.concatenate((a[:i0], b[j0:j1], a[i1:]))
    c2 = np.concatenate((b[:j0], a[i0:i1], b[j1:]))
    return c1, c2


def mutate_word(word: int, u: Sequence[float], *, n_registers: int = isa.N_REGISTERS,
                imm_max: int = isa.IMM_MAX, ops: Sequence[int] = tuple(range(8))) -> int:
    """``word`` with one field changed to a different legal value, from three uniforms ``u``.

    The field is uniform among those that can change (op, rd, rs, the operand's
    value, the operand's kind); its new value is uniform among the other legal
    values.  Flipping the kind draws a fresh operand of the new kind: a
    register r0..r(n_registers-1) or a constant 0..imm_max.
    """
    op, rd, rs = word & 7, (word >> 3) & 7, (word >> 6) & 7
    imm = bool(word & _IMM)
    x = (word >> 10) & 0x1FFF
    fields = []
    if len(ops) > 1 or op not in ops:
        fields.append(_OP)
    if n_registers > 1 or rd >= n_registers:
        fields.append(_RD)
    if n_registers > 1 or rs >= n_registers:
        fields.append(_RS)
    if (imm and (imm_max > 0 or x > imm_max)) or (not imm and (n_registers > 1 or x >= n_registers)):
        fields.append(_OPERAND)
    fields.append(_KIND)
    field = fields[_pick(u[0], len(fields))]

    def other(cur: int, n: int, uu: float) -> int:
        """Uniform in 0..n-1 but not cur (any of 0..n-1 when cur is out of range)."""
        if not 0 <= cur < n:
            return _pick(uu, n)
        v = _pick(uu, n - 1)
        return v + 1 if v >= cur else v

    if field == _OP:
        choices = [o for o in ops if o != op]
        return (word & ~7) | int(choices[_pick(u[1], len(choices))])
    if field == _RD:
        return (word & ~(7 << 3)) | other(rd, n_registers, u[1]) << 3
    if field == _RS:
        return (word & ~(7 << 6)) | other(rs, n_registers, u[1]) << 6
    if field == _OPERAND:
        new = other(x, imm_max + 1, u[1]) if imm else other(x, n_registers, u[1])
        return (word & ~_X_MASK) | new << 10
    # _KIND: register <-> immediate, with a fresh operand of the new kind
    if imm:
        return (word & ~(_X_MASK | _IMM)) | _pick(u[2], n_registers) << 10
    return (word & ~_X_MASK) | _IMM | _pick(u[2], imm_max + 1) << 10


def mutate(words: np.ndarray, rng: np.random.Generator, *, n_registers: int = isa.N_REGISTERS,
           imm_max: int = isa.IMM_MAX, ops: Sequence[int] = tuple(range(8)),
           effective_outputs: int | None = None) -> np.ndarray:
    """A copy of ``words`` with one field of one instruction changed.

    The instruction is uniform over the program or, with
    ``effective_outputs=m``, over its effective instructions for m outputs
    (when it has some): the "effective mutation" of linear GP, which never
    wastes itself on code that cannot change the outputs.
    """
    u = rng.random(4)
    out = words.copy()
    if effective_outputs is not None:
        where = np.flatnonzero(effective_mask(out, effective_outputs))
        k = int(where[_pick(u[0], where.shape[0])]) if where.shape[0] else _pick(u[0], out.shape[0])
    else:
        k = _pick(u[0], out.shape[0])
    out[k] = mutate_word(int(out[k]), u[1:], n_registers=n_registers, imm_max=imm_max, ops=ops)
    return out


def crossover_programs(a: Program, b: Program, rng: np.random.Generator, *,
                       max_length: int = isa.MAX_LENGTH) -> tuple[Program, Program]:
    """``crossover`` on Programs; the children are Programs (valid by construction)."""
    c1, c2 = crossover(a.words, b.words, rng, max_length=max_length)
    return Program._trusted(c1), Program._trusted(c2)


def mutate_program(p: Program, rng: np.random.Generator, *, n_registers: int = isa.N_REGISTERS,
                   imm_max: int = isa.IMM_MAX, ops: Sequence[int] = tuple(range(8))) -> Program:
    """``mutate`` on a Program; the result is a new Program (valid by construction)."""
    return Program._trusted(mutate(p.words, rng, n_registers=n_registers, imm_max=imm_max, ops=ops))
