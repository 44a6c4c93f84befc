"""The door to the SIMD back end's extras in the compiled core: emit-only code, whitelist, ceiling.

A module of native.py's one role (C calls and C errors as exceptions), kept
apart so that the SIMD work did not edit native.py; the lead may fold it in.
"""

from __future__ import annotations

import numpy as np

from . import native
from .native import TARGETS, _raise, _require, _words_buffer


class EmittedCode:
    """Vector code emitted into plain memory for inspection (never executed)."""

    __slots__ = ("_fn",)

    def __init__(self, words: np.ndarray, n_inputs: int, n_outputs: int, isa: str):
        _require()
        if isa not in ("avx2", "avx512"):
            raise ValueError(f"isa must be 'avx2' or 'avx512', got {isa!r}")
        lib, ffi = native.lib, native.ffi
        w, buf = _words_buffer(words)
        out = ffi.new("cgps_fn **")
        rc = lib.cgps_simd_emit_only(buf, len(w), n_inputs, n_outputs, TARGETS[isa], out)
        if rc < 0:
            _raise(rc)
        self._fn = ffi.gc(out[0], lib.cgps_fn_free)

    @property
    def machine_code(self) -> bytes:
        size = native.ffi.new("size_t *")
        p = native.lib.cgps_fn_code(self._fn, size)
        return bytes(native.ffi.buffer(p, size[0]))

    @property
    def listing(self) -> str:
        return native.ffi.string(native.lib.cgps_fn_listing(self._fn)).decode()

    @property
    def image(self) -> bytes:
        """The code, then padding and the constant pool its rip-relative operands read."""
        size = native.ffi.new("size_t *")
        p = native.lib.cgps_simd_image(self._fn, size)
        return bytes(native.ffi.buffer(p, size[0]))


def emit_only(words, n_inputs: int, n_outputs: int, isa: str) -> EmittedCode:
    """Emit ``isa`` code for ``words`` without running it (works on any CPU)."""
    return EmittedCode(np.asarray(words, dtype=np.uint32), n_inputs, n_outputs, isa)


def whitelist(isa: str) -> frozenset[str]:
    """The mnemonics the SIMD emitter may ever emit for ``isa``."""
    _require()
    if isa not in ("avx2", "avx512"):
        raise ValueError(f"isa must be 'avx2' or 'avx512', got {isa!r}")
    return frozenset(native.ffi.string(native.lib.cgps_simd_whitelist(TARGETS[isa])).decode().split())


def ceiling_run(isa: str, iterations: int, seed: int = 1) -> tuple[float, int]:
    """Run the ceiling kernel (csrc/simd_emit.c): (seconds, GP operations done)."""
    _require()
    if isa not in ("avx2", "avx512"):
        raise ValueError(f"isa must be 'avx2' or 'avx512', got {isa!r}")
    if iterations < 1:
        raise ValueError(f"iterations must be >= 1, got {iterations}")
    secs = native.ffi.new("double *")
    ops = native.ffi.new("uint64_t *")
    rc = native.lib.cgps_simd_ceiling(TARGETS[isa], iterations, seed & 0xFFFFFFFF, secs, ops)
    if rc < 0:
        _raise(rc)
    return float(secs[0]), int(ops[0])
