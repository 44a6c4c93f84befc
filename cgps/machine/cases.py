"""Prepared fitness cases: converted once into the layouts the backends read.

``Cases(X)`` keeps a private, read-only copy of the cases as rows (int32
``(n, k)``, what the reference, numpy, the interpreter and the scalar JIT
read) and, when this machine runs vector code, the same cases as column
blocks of 8 (AVX2) and 16 (AVX-512) lanes, padded with zero cases
(csrc/cgps.h, ``cgps_cases``).  Every compiled function accepts a Cases
wherever it accepts an array, with bit-identical results; a population that
meets the same cases again and again pays for the conversion once.
"""

from __future__ import annotations

import numpy as np

from . import isa, native

_I32 = np.dtype(np.int32)
_U32 = np.dtype(np.uint32)
INT32_MIN, INT32_MAX = -(2**31), 2**31 - 1


def as_int32(x, what: str = "inputs") -> np.ndarray:
    """``x`` as an int32 array: int32 as it is, uint32 bit for bit, other integers
    when they fit int32; anything else is a clear error."""
    if not isinstance(x, np.ndarray):
        if isinstance(x, (bytes, bytearray, memoryview, str)):
            raise TypeError(f"{what} must be an integer array (int32), got {type(x).__name__}")
        x = np.asarray(x)
    dt = x.dtype
    if dt == _I32:
        return x
    if dt == _U32:
        return x.view(_I32)
    if dt.kind in "iu" and dt != np.bool_:
        if x.size and (x.min() < INT32_MIN or x.max() > INT32_MAX):
            raise ValueError(f"{what} must fit in int32; got values {x.min()}..{x.max()}")
        return x.astype(_I32)
    raise TypeError(f"{what} must be an integer array (int32), got dtype {dt}")


class Cases:
    """Fitness cases ``X`` (int32, shape (n, k)) prepared once for every backend."""

    __slots__ = ("rows", "n", "k", "_blocks", "_c", "_keep", "__weakref__")

    def __init__(self, X):
        if isinstance(X, Cases):
            X = X.rows
        x = as_int32(X)
        if x.ndim != 2:
            raise ValueError(f"cases must have shape (n, k), got {x.shape}")
        n, k = x.shape
        if not 1 <= k <= isa.N_REGISTERS:
            raise ValueError(f"cases have 1..{isa.N_REGISTERS} inputs, got {k}")
        rows = np.array(x, dtype=_I32, order="C", copy=True)
        rows.flags.writeable = False
        self.rows = rows
        self.n, self.k = int(n), int(k)
        self._blocks = {}
        self._c = None
        self._keep = ()
        if native.available():
            for lanes, target in ((8, "avx2"), (16, "avx512")):
                if native.target_supported(target):
                    self._blocks[lanes] = native.cases_blocks(rows, lanes)
            self._c, self._keep = native.cases_struct(rows, self._blocks.get(8),
                                                       self._blocks.get(16))

    def __len__(self) -> int:
        return self.n

    @property
    def shape(self) -> tuple[int, int]:
        return (self.n, self.k)

    def __repr__(self) -> str:
        lanes = "/".join(str(v) for v in sorted(self._blocks)) or "none"
        return f"<Cases n={self.n} k={self.k} vector blocks: {lanes}>"
