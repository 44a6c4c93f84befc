"""Programs: immutable, validated sequences of instruction words."""

from __future__ import annotations

from typing import Iterable, Iterator, Sequence

import numpy as np

from . import isa, native

_U32 = np.dtype(np.uint32)


class Program:
    """A linear GP program of 1 to 256 instruction words (docs/design.md).

    Immutable: the words are a read-only ``np.uint32`` array, so a program can
    be hashed, shared between populations and compiled once.
    """

    __slots__ = ("_words", "_hash")

    def __init__(self, words: Iterable[int] | np.ndarray):
        if isinstance(words, np.ndarray):
            arr = words
        else:
            if isinstance(words, (str, bytes, bytearray, memoryview)) or not isinstance(words, Iterable):
                raise TypeError(f"a program takes a sequence of integer words, got {type(words).__name__}")
            ws = list(words)
            for i, w in enumerate(ws):
                # exact integers only: 1.0, '5', True, Decimal and Fraction are refused, not rounded
                if not isinstance(w, (int, np.integer)) or isinstance(w, (bool, np.bool_)):
                    raise TypeError(f"word {i}: instruction words must be integers, got {type(w).__name__} {w!r}")
                if not 0 <= w <= isa.MASK32:
                    raise ValueError(f"word {i} ({int(w)}): {isa.word_error(int(w))}")
            arr = np.array([int(w) for w in ws], dtype=np.int64)
        if arr.ndim != 1:
            raise ValueError(f"a program is a 1-D sequence of words, got shape {arr.shape}")
        if arr.dtype.kind not in "iu":
            raise TypeError(f"instruction words must be integers, got dtype {arr.dtype}")
        n = arr.shape[0]
        if not 1 <= n <= isa.MAX_LENGTH:
            raise ValueError(f"a program has 1 to {isa.MAX_LENGTH} instructions, got {n}")
        wide = arr.astype(np.int64)
        bad = np.flatnonzero((wide < 0) | (wide > isa.MASK32) | (wide >> 23 != 0) | (
            ((wide >> 9) & 1 == 0) & ((wide >> 10) > 7)))
        if bad.size:
            i = int(bad[0])
            raise ValueError(f"word {i} (0x{int(wide[i]) & isa.MASK32:08x}): {isa.word_error(int(wide[i]))}")
        w = wide.astype(_U32)
        w.flags.writeable = False
        self._words = w
        self._hash = None

    # ---- construction -------------------------------------------------
    @classmethod
    def _trusted(cls, words: np.ndarray) -> "Program":
        """A program from words that are valid by construction, without validating.

        Private: for offspring made by cgps.gp.variation from valid parents (their
        words are copies of valid words or fresh valid words, and their length
        is kept in 1..256).  ``words`` must be a fresh 1-D uint32 array that
        nobody else holds (or a read-only one); it is made read-only.  tests/test_variation.py
        checks that such offspring pass the full validation anyway.
        """
        self = object.__new__(cls)
        if words.flags.writeable:  # np.frombuffer(bytes) is read-only already
            words.flags.writeable = False
        self._words = words
        self._hash = None
        return self

    @classmethod
    def random(
        cls,
        rng: np.random.Generator,
        length: int | tuple[int, int] = 64,
        *,
        n_registers: int = isa.N_REGISTERS,
        p_immediate: float = 0.5,
        imm_max: int = isa.IMM_MAX,
        ops: Sequence[int] = tuple(range(8)),
    ) -> "Program":
        """A random program; ``length`` is a count or an inclusive (lo, hi) range.

        Registers are drawn from r0..r(n_registers-1), constants from
        0..imm_max (the paper's 0..8191), operators from ``ops``.
        """
        if not isinstance(rng, np.random.Generator):
            raise TypeError(f"rng must be a np.random.Generator, got {type(rng).__name__}")
        if isinstance(length, tuple):
            lo, hi = length
            length = int(rng.integers(lo, hi + 1))
        if not 1 <= length <= isa.MAX_LENGTH:
            raise ValueError(f"length must be 1..{isa.MAX_LENGTH}, got {length}")
        if not 1 <= n_registers <= isa.N_REGISTERS:
            raise ValueError(f"n_registers must be 1..{isa.N_REGISTERS}, got {n_registers}")
        if not 0 <= imm_max <= isa.IMM_MAX:
            raise ValueError(f"imm_max must be 0..{isa.IMM_MAX}, got {imm_max}")
        return cls(random_words(rng, length, n_registers=n_registers, p_immediate=p_immediate,
                                imm_max=imm_max, ops=ops))

    @classmethod
    def from_text(cls, text: str) -> "Program":
        """Parse the text form (one ``rD = rS OP x`` a line; ``#`` starts a comment).

        ``text`` is a str of ASCII characters (a digit of another script is refused).
        """
        if not isinstance(text, str):
            raise TypeError(f"Program.from_text takes a str, got {type(text).__name__}")
        words = []
        for lineno, raw in enumerate(text.splitlines(), 1):
            line = raw.split("#", 1)[0].strip()
            if not line:
                continue
            if not line.isascii():
                bad = next(c for c in line if not c.isascii())
                raise ValueError(f"line {lineno}: {bad!r} (U+{ord(bad):04X}) is not ASCII")
            try:
                words.append(isa.parse_line(line))
            except ValueError as e:
                raise ValueError(f"line {lineno}: {e}") from None
        return cls(words)

    # ---- access -------------------------------------------------------
    @property
    def words(self) -> np.ndarray:
        """The instruction words (read-only ``np.uint32``)."""
        return self._words

    def __len__(self) -> int:
        return self._words.shape[0]

    def __iter__(self) -> Iterator[isa.Instruction]:
        return (isa.decode(int(w)) for w in self._words)

    def __getitem__(self, i: int) -> isa.Instruction:
        return isa.decode(int(self._words[i]))

    def __str__(self) -> str:
        return "\n".join(str(ins) for ins in self)

    def __repr__(self) -> str:
        return f"Program(<{len(self)} instructions>)"

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Program) and np.array_equal(self._words, other._words)

    def __hash__(self) -> int:
        if self._hash is None:
            self._hash = hash(self._words.tobytes())
        return self._hash

    def __reduce__(self):
        return (Program, (self._words.tolist(),))

    # ---- analysis -----------------------------------------------------
    def effective_mask(self, n_outputs: int = 1) -> np.ndarray:
        """Which instructions can reach the outputs r0..r(n_outputs-1).

        A backward pass over the program: an instruction is effective when it
        writes a register that is read later by an effective instruction (or
        is an output at the end).  Removing the others changes no output.
        """
        return effective_mask(self._words, n_outputs)

    def effective_words(self, n_outputs: int = 1) -> np.ndarray:
        """The effective instructions alone (possibly none), in order."""
        return self._words[self.effective_mask(n_outputs)]


def effective_mask_reference(words: np.ndarray, n_outputs: int = 1) -> np.ndarray:
    """The backward liveness pass in plain Python (the definition; C does it faster)."""
    live = (1 << n_outputs) - 1          # registers whose value is read later
    ws = [int(w) for w in words]
    mask = np.zeros(len(ws), dtype=bool)
    for i in range(len(ws) - 1, -1, -1):
        w = ws[i]
        rd = (w >> 3) & 7
        if not live >> rd & 1:
            continue
        mask[i] = True
        live = (live & ~(1 << rd)) | 1 << ((w >> 6) & 7)
        if not (w >> 9) & 1:
            live |= 1 << ((w >> 10) & 7)
    return mask


def effective_mask(words: np.ndarray, n_outputs: int = 1) -> np.ndarray:
    """Which of ``words`` can reach the outputs r0..r(n_outputs-1) (valid words assumed)."""
    if not 1 <= n_outputs <= isa.N_REGISTERS:
        raise ValueError(f"n_outputs must be 1..{isa.N_REGISTERS}, got {n_outputs}")
    if native.available():
        return native.effective_mask(words, n_outputs)
    return effective_mask_reference(words, n_outputs)


def random_words(
    rng: np.random.Generator,
    length: int,
    *,
    n_registers: int = isa.N_REGISTERS,
    p_immediate: float = 0.5,
    imm_max: int = isa.IMM_MAX,
    ops: Sequence[int] = tuple(range(8)),
) -> np.ndarray:
    """``length`` random valid words (vectorised; used by Program.random and mutation)."""
    ops_arr = np.asarray(ops, dtype=np.uint32)
    op = ops_arr[rng.integers(0, len(ops_arr), length)]
    rd = rng.integers(0, n_registers, length, dtype=np.uint32)
    rs = rng.integers(0, n_registers, length, dtype=np.uint32)
    imm = rng.random(length) < p_immediate
    x = np.where(imm, rng.integers(0, imm_max + 1, length, dtype=np.uint32),
                 rng.integers(0, n_registers, length, dtype=np.uint32)).astype(np.uint32)
    return (op | rd << 3 | rs << 6 | imm.astype(np.uint32) << 9 | x << 10).astype(np.uint32)
