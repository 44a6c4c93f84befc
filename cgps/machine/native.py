"""The one door to the compiled C core: argument passing and C errors as exceptions.

Nothing else in cgps imports ``cgps.machine._native``; everything native goes
through the functions and the class here.
"""

from __future__ import annotations

import operator
import os
import threading

import numpy as np

try:  # the module csrc/build_ffi.py builds at install time
    from ._native import ffi, lib
except ImportError as _e:  # pragma: no cover - exercised only on a broken install
    ffi = lib = None
    IMPORT_ERROR: ImportError | None = _e
else:
    IMPORT_ERROR = None


class BackendUnavailable(RuntimeError):
    """The requested backend or instruction set cannot run on this machine."""


#: Machine-code targets of cgps_compile, by name (csrc/cgps.h).
TARGETS = {"scalar": 0, "avx2": 1, "avx512": 2}


def available() -> bool:
    """True when the native module was built and imports."""
    return lib is not None


def _require() -> None:
    if lib is None:
        raise BackendUnavailable(f"the native module cgps.machine._native is not built: {IMPORT_ERROR}")


def _raise(rc: int):
    msg = ffi.string(lib.cgps_last_error()).decode("utf-8", "replace") or f"error {rc}"
    if rc in (lib.CGPS_ERR_ARG, lib.CGPS_ERR_WORD):
        raise ValueError(msg)
    if rc == lib.CGPS_ERR_NOMEM:
        raise MemoryError(msg)
    if rc == lib.CGPS_ERR_OS:
        raise OSError(lib.cgps_last_errno(), msg)
    if rc == lib.CGPS_ERR_UNSUPPORTED:
        raise BackendUnavailable(msg)
    raise RuntimeError(f"native error {rc}: {msg}")


def target_supported(target: str) -> bool:
    """Whether machine code for ``target`` ("scalar", "avx2", "avx512") runs here."""
    if lib is None:
        return False
    if target not in TARGETS:
        raise ValueError(f"unknown target {target!r}; choose from {sorted(TARGETS)}")
    # cpuid and xgetbv trap to the hypervisor on a VM (microseconds each), and
    # the answer cannot change while the process lives: ask once.
    ok = _SUPPORTED.get(target)
    if ok is None:
        ok = _SUPPORTED[target] = bool(lib.cgps_target_supported(TARGETS[target]))
    return ok


_SUPPORTED: dict[str, bool] = {}


def _words_buffer(words: np.ndarray):
    # words come from Program (validated, contiguous uint32) or its effective slice;
    # anything else must be integers that fit 32 bits (C checks each word's fields)
    if type(words) is not np.ndarray or words.dtype != np.uint32:
        w = np.asarray(words)
        if w.dtype.kind not in "iu" or w.dtype == np.bool_:
            raise TypeError(f"instruction words must be integers, got dtype {w.dtype}")
        if w.ndim != 1:
            raise ValueError(f"instruction words must be 1-D, got shape {w.shape}")
        if w.size and (int(w.min()) < 0 or int(w.max()) > 0xFFFFFFFF):
            raise ValueError("instruction words must fit in 32 bits")
        words = w.astype(np.uint32)
    w = words if words.flags.c_contiguous else np.ascontiguousarray(words)
    return w, _from_buffer(_U32_ARRAY, w)


# The per-call path is hot (an on-line robot calls a program once a tick):
# look the cffi pieces up once.
_get_ident = threading.get_ident
_claim_lock = [threading.Lock()]
# A forked child must not inherit the lock held by a thread that no longer exists.
os.register_at_fork(after_in_child=lambda: _claim_lock.__setitem__(0, threading.Lock()))
if ffi is not None:
    _from_buffer = ffi.from_buffer
    _I32_ARRAY = ffi.typeof("int32_t[]")
    _U32_ARRAY = ffi.typeof("uint32_t[]")
    _compile_fn, _gc, _fn_free = lib.cgps_compile_fn, ffi.gc, lib.cgps_fn_free


def _new_fn(entry, words: np.ndarray, n_inputs: int, n_outputs: int, target: int):
    """A cgps_fn made by ``entry`` (cgps_compile or cgps_simd_emit_only), freed with its owner."""
    w, buf = _words_buffer(words)
    out = ffi.new("cgps_fn **")
    rc = entry(buf, len(w), n_inputs, n_outputs, target, out)
    if rc < 0:
        _raise(rc)
    return ffi.gc(out[0], lib.cgps_fn_free)


def _check_isa(isa: str) -> None:
    if isa not in ("avx2", "avx512"):
        raise ValueError(f"isa must be 'avx2' or 'avx512', got {isa!r}")


class _CodeView:
    """What every compiled cgps_fn shows: its bytes and their listing."""

    __slots__ = ()

    @property
    def machine_code(self) -> bytes:
        size = ffi.new("size_t *")
        p = lib.cgps_fn_code(self._fn, size)
        return bytes(ffi.buffer(p, size[0]))

    @property
    def listing(self) -> str:
        """Intel-syntax listing of the emitted code ("offset<TAB>instruction" lines)."""
        rc = lib.cgps_fn_render_listing(self._fn)
        if rc < 0:
            _raise(rc)
        return ffi.string(lib.cgps_fn_listing(self._fn)).decode()


class NativeCode(_CodeView):
    """A program compiled to machine code by csrc/ (freed when this object goes)."""

    __slots__ = ("_fn", "_cfn", "n_inputs", "n_outputs", "target", "_y1", "_y1_c", "_y1_owner",
                 "__weakref__")

    def __init__(self, words: np.ndarray, n_inputs: int, n_outputs: int, target: str):
        if lib is None:
            _require()
        t = TARGETS.get(target)
        if t is None:
            raise ValueError(f"unknown target {target!r}; choose from {sorted(TARGETS)}")
        w, buf = _words_buffer(words)
        fn = _compile_fn(buf, len(w), n_inputs, n_outputs, t)
        if fn == ffi.NULL:
            _raise(lib.cgps_last_code())
        self._fn = _gc(fn, _fn_free)
        self._cfn = lib.cgps_run
        self.n_inputs = n_inputs
        self.n_outputs = n_outputs
        self.target = target
        # run_one's output: one buffer made at the first call (its cffi pointer
        # too), used only by the thread that made it: a thread is in one call
        # at a time, while cffi lets other threads run during it.
        self._y1 = self._y1_c = self._y1_owner = None

    def run(self, x: np.ndarray, y: np.ndarray, n: int) -> None:
        """Evaluate on n cases: x C-contiguous int32 (n, k) -> y C-contiguous int32 (n, m).

        Checked: the C side trusts sizes, so x and y must be int32 ndarrays of
        at least n*k and n*m values and y writable, or a TypeError/ValueError.
        """
        n = _check_count(n)
        _check_i32(x, n * self.n_inputs, "x")
        _check_i32(y, n * self.n_outputs, "y", writable=True)
        self._run_trusted(x, y, n)

    def _run_trusted(self, x: np.ndarray, y: np.ndarray, n: int) -> None:
        # for backends.MachineCodeProgram, which has checked the arrays (as_cases)
        rc = self._cfn(self._fn, _from_buffer(_I32_ARRAY, x),
                       _from_buffer(_I32_ARRAY, y, require_writable=True), n)
        if rc:
            _raise(rc)

    def run_one(self, x: np.ndarray) -> np.ndarray | None:
        """One case: x int32 (k,) -> a new int32 array (m,); None if x is not contiguous."""
        if type(x) is not np.ndarray or x.dtype != np.int32 or x.size != self.n_inputs:
            _check_i32(x, self.n_inputs, "x")   # says what is wrong
            raise ValueError(f"one case has {self.n_inputs} inputs, got shape {np.shape(x)}")
        try:
            xb = _from_buffer(_I32_ARRAY, x)
        except ValueError:  # "ndarray is not C-contiguous": the caller copies it
            return None
        ident = _get_ident()
        if ident != self._y1_owner and (self._y1_owner is not None or not self._claim_y1(ident)):
            y = np.empty(self.n_outputs, np.int32)  # another thread's: a fresh output
            self._run_trusted(x, y, 1)
            return y
        rc = self._cfn(self._fn, xb, self._y1_c, 1)
        if rc:
            _raise(rc)
        return self._y1.copy()

    def _claim_y1(self, ident: int) -> bool:
        y1 = np.empty(self.n_outputs, np.int32)
        y1_c = _from_buffer(_I32_ARRAY, y1)
        with _claim_lock[0]:
            if self._y1_owner is not None:
                return False
            self._y1, self._y1_c = y1, y1_c
            self._y1_owner = ident
        return True

    @staticmethod
    def compile_many(words: np.ndarray, n_inputs: int, n_outputs: int, count: int,
                     batch: int) -> None:
        """Benchmark support: compile ``words`` count times for the scalar JIT, sealing
        each batch of ``batch`` programs ready to run, then freeing it (all in C)."""
        _require()
        w, buf = _words_buffer(words)
        rc = lib.cgps_x64_compile_many(buf, len(w), n_inputs, n_outputs, count, batch)
        if rc < 0:
            _raise(rc)

    def run_cases(self, c) -> np.ndarray:
        """Run on prepared cases (``native.cases_struct``): a new int32 (n, m)."""
        n = int(c.n)
        y = np.empty((n, self.n_outputs), np.int32)
        rc = lib.cgps_run_cases(self._fn, c, _from_buffer(_I32_ARRAY, y, require_writable=True))
        if rc:
            _raise(rc)
        return y

    @property
    def address(self) -> int:
        return int(lib.cgps_fn_address(self._fn))


# ---- prepared cases and many programs per call ----
def cases_blocks(rows: np.ndarray, lanes: int) -> np.ndarray:
    """The rows as column blocks of ``lanes`` (8 or 16), padded (csrc: cgps_cases_blocks)."""
    _require()
    rows = _check_i32(rows, None, "rows")
    n, k = rows.shape
    pad = lib.CGPS_CASES_PAD
    out = np.empty(((n + pad - 1) // pad * pad) * k, np.int32)
    rc = lib.cgps_cases_blocks(_from_buffer(_I32_ARRAY, rows), n, k, lanes,
                               _from_buffer(_I32_ARRAY, out, require_writable=True))
    if rc < 0:
        _raise(rc)
    out.flags.writeable = False
    return out


def cases_struct(rows: np.ndarray, blocks8, blocks16):
    """A ``cgps_cases`` pointing into the arrays, and what must stay alive with it."""
    _require()
    c = ffi.new("cgps_cases *")
    keep = [rows]
    c.rows = _from_buffer(_I32_ARRAY, rows)
    keep.append(c.rows)
    for name, arr in (("blocks8", blocks8), ("blocks16", blocks16)):
        if arr is not None:
            p = _from_buffer(_I32_ARRAY, arr)
            setattr(c, name, p)
            keep += [arr, p]
    c.n, c.k = rows.shape
    return c, tuple(keep)


class NativeBatch:
    """Several NativeCode programs of one shape, run on the same cases in one C call."""

    __slots__ = ("codes", "_fns", "n_outputs")

    def __init__(self, codes: list[NativeCode]):
        self.codes = list(codes)
        self._fns = ffi.new("cgps_fn *[]", [c._fn for c in self.codes] or 1)
        self.n_outputs = self.codes[0].n_outputs if self.codes else 1

    def run(self, c) -> np.ndarray:
        """int32 (P, n, m)."""
        y = np.empty((len(self.codes), int(c.n), self.n_outputs), np.int32)
        rc = lib.cgps_batch_run(self._fns, len(self.codes), c,
                                _from_buffer(_I32_ARRAY, y, require_writable=True))
        if rc:
            _raise(rc)
        return y

    def error(self, c, target: np.ndarray) -> np.ndarray:
        """uint64 (P,): each program's exact sum of |y - target|; target int32 (n, m)."""
        target = _check_i32(target, int(c.n) * self.n_outputs, "target")
        err = np.empty(len(self.codes), np.uint64)
        rc = lib.cgps_batch_error(self._fns, len(self.codes), c, _from_buffer(_I32_ARRAY, target),
                                  ffi.from_buffer("uint64_t[]", err, require_writable=True))
        if rc:
            _raise(rc)
        return err


def _check_i32(a, need: int | None, what: str, writable: bool = False) -> np.ndarray:
    """``a`` must be a C-contiguous int32 ndarray of at least ``need`` values (and writable):
    the C side trusts sizes, so nothing else may pass."""
    if type(a) is not np.ndarray:
        raise TypeError(f"{what} must be a numpy int32 array, got {type(a).__name__}")
    if a.dtype != np.int32:
        raise TypeError(f"{what} must have dtype int32, got {a.dtype}")
    if not a.flags.c_contiguous:
        raise ValueError(f"{what} must be C-contiguous")
    if need is not None and a.size < need:
        raise ValueError(f"{what} holds {a.size} values, the call needs {need}")
    if writable and not a.flags.writeable:
        raise ValueError(f"{what} is read-only")
    return a


def effective_mask(words: np.ndarray, n_outputs: int) -> np.ndarray:
    """Which instructions can reach the outputs (csrc/analysis.c)."""
    w, buf = _words_buffer(words)
    mask = np.empty(len(w), dtype=np.bool_)
    rc = lib.cgps_effective_mask(buf, len(w), n_outputs, ffi.from_buffer("uint8_t[]", mask))
    if rc < 0:
        _raise(rc)
    return mask


def interp_run(words: np.ndarray, n_inputs: int, n_outputs: int, x: np.ndarray,
               y: np.ndarray, n: int) -> None:
    """The C interpreter: same layout (and checks) as NativeCode.run."""
    _require()
    n = _check_count(n)
    for name, v in (("n_inputs", n_inputs), ("n_outputs", n_outputs)):
        if not 1 <= v <= 8:
            raise ValueError(f"{name} must be 1..8, got {v}")
    _check_i32(x, n * n_inputs, "x")
    _check_i32(y, n * n_outputs, "y", writable=True)
    w, buf = _words_buffer(words)
    rc = lib.cgps_interp_run(buf, len(w), n_inputs, n_outputs, ffi.from_buffer("int32_t[]", x),
                             ffi.from_buffer("int32_t[]", y, require_writable=True), n)
    if rc < 0:
        _raise(rc)


def _check_count(n) -> int:
    if isinstance(n, bool):
        raise TypeError("n must be an int, got bool")
    n = operator.index(n)
    if n < 0:
        raise ValueError(f"n must be >= 0, got {n}")
    return n


def interp_variant() -> str:
    """Which vector width the C interpreter chose on this CPU."""
    _require()
    return ffi.string(lib.cgps_interp_variant()).decode()


def encode_gp(op: int, hw_rd: int, hw_rs: int, is_imm: bool, x: int) -> bytes:
    """The emitter's bytes for one GP instruction on hardware registers (golden tests)."""
    _require()
    buf = ffi.new("uint8_t[64]")
    n = lib.cgps_x64_encode_gp(op, hw_rd, hw_rs, int(is_imm), x, buf, 64)
    if n < 0:
        _raise(n)
    return bytes(ffi.buffer(buf, n))


# ---- the SIMD back end's extras: emit-only code, whitelist; the limit kernels ----
class EmittedCode(_CodeView):
    """Vector code emitted into plain memory for inspection (never executed)."""

    __slots__ = ("_fn",)

    def __init__(self, words: np.ndarray, n_inputs: int, n_outputs: int, isa: str):
        _require()
        _check_isa(isa)
        self._fn = _new_fn(lib.cgps_simd_emit_only, words, n_inputs, n_outputs, TARGETS[isa])

    @property
    def image(self) -> bytes:
        """The code, then padding and the constant pool its rip-relative operands read."""
        size = ffi.new("size_t *")
        p = lib.cgps_simd_image(self._fn, size)
        return bytes(ffi.buffer(p, size[0]))


def emit_only(words, n_inputs: int, n_outputs: int, isa: str) -> EmittedCode:
    """Emit ``isa`` code for ``words`` without running it (works on any CPU)."""
    return EmittedCode(np.asarray(words), n_inputs, n_outputs, isa)


def whitelist(isa: str) -> frozenset[str]:
    """The mnemonics the SIMD emitter may ever emit for ``isa``."""
    _require()
    _check_isa(isa)
    return frozenset(ffi.string(lib.cgps_simd_whitelist(TARGETS[isa])).decode().split())


def limit_run(isa: str, iterations: int, seed: int = 1) -> tuple[float, int]:
    """Run the limit kernel of ``isa`` ("scalar", "avx2", "avx512"; csrc/limit.c):
    (seconds, GP operations done)."""
    _require()
    if isa not in TARGETS:
        raise ValueError(f"unknown target {isa!r}; choose from {sorted(TARGETS)}")
    if iterations < 1:
        raise ValueError(f"iterations must be >= 1, got {iterations}")
    secs = ffi.new("double *")
    ops = ffi.new("uint64_t *")
    rc = lib.cgps_limit(TARGETS[isa], iterations, seed & 0xFFFFFFFF, secs, ops)
    if rc < 0:
        _raise(rc)
    return float(secs[0]), int(ops[0])
