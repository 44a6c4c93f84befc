"""Backends: one program, many ways to run it, all bit-identical.

``compile(program, n_inputs, n_outputs, backend)`` returns a callable that
maps int32 cases ``(n, k)`` to int32 outputs ``(n, m)`` (a single case ``(k,)``
to ``(m,)``).  "python" is the reference, the definition of truth; the others
(numpy, the C interpreter, scalar and SIMD machine code) must agree with it
on every input, which tests/test_differential.py checks.
"""

from __future__ import annotations

import logging
import warnings
import numpy as np

from . import isa, native
from .cases import Cases
from .native import BackendUnavailable
from .program import Program

log = logging.getLogger("cgps")

_I32 = np.dtype(np.int32)
_U32 = np.dtype(np.uint32)
INT32_MIN, INT32_MAX = -(2**31), 2**31 - 1

#: "auto" runs SIMD code for a batch of at least this many cases and at least
#: AUTO_SIMD_MIN_WORK instructions x cases, scalar code below.  Measured on
#: the 2-core AVX-512 Xeon (issue 12; min of 15 x 500 calls through the Python
#: API, effective code of random programs of 4..256 instructions, n 1..1024):
#: AVX-512 code works in groups of 64 cases, so below a few thousand
#: instruction-cases its fixed cost (~0.4 us) outweighs what it saves;
#: e.g. 80 effective instructions break even at 64 cases, 20 between 256
#: and 1024, 5 at about 1024.  (On the Zen 1 EPYC, AVX2 in groups of 16,
#: the crossover was lower: 8-48 cases.)
AUTO_SIMD_MIN_CASES = 32
AUTO_SIMD_MIN_WORK = 8192


def auto_simd_min_cases(n_words: int) -> int:
    """The batch size from which "auto" prefers SIMD code for a program of n_words."""
    return max(AUTO_SIMD_MIN_CASES, -(-AUTO_SIMD_MIN_WORK // max(1, n_words)))

BACKENDS = ("python", "numpy", "interp", "jit", "simd")


# ---------------------------------------------------------------------------
# The reference: plain and obvious.
# ---------------------------------------------------------------------------

def _to_signed(v: int) -> int:
    return v - (1 << 32) if v & 0x80000000 else v


def reference_run(words, n_inputs: int, n_outputs: int, cases) -> list[list[int]]:
    """Run a program on each case with Python integers, the machine's definition.

    ``cases`` is a sequence of rows of ``n_inputs`` integers; returns one row
    of ``n_outputs`` signed 32-bit integers per case.
    """
    program = [isa.decode(int(w)) for w in words]
    results = []
    for row in cases:
        r = [int(v) & isa.MASK32 for v in row] + [0] * (isa.N_REGISTERS - n_inputs)
        for ins in program:
            a = r[ins.rs]
            b = ins.x if ins.imm else r[ins.x]
            if ins.op == isa.ADD:
                v = a + b
            elif ins.op == isa.SUB:
                v = a - b
            elif ins.op == isa.MUL:
                v = a * b
            elif ins.op == isa.SHL:
                v = a << (b & 31)
            elif ins.op == isa.SHR:
                v = a >> (b & 31)  # a is unsigned here: a logical shift
            elif ins.op == isa.XOR:
                v = a ^ b
            elif ins.op == isa.OR:
                v = a | b
            else:
                v = a & b
            r[ins.rd] = v & isa.MASK32
        results.append([_to_signed(r[i]) for i in range(n_outputs)])
    return results


_31 = np.uint32(31)
#: The operators on uint32 arrays, by opcode: numpy's uint32 arithmetic wraps.
_NUMPY_OPS = (
    np.add, np.subtract, np.multiply,
    lambda a, b: a << (b & _31), lambda a, b: a >> (b & _31),  # >> on uint32 is logical
    np.bitwise_xor, np.bitwise_or, np.bitwise_and,
)


def numpy_run(words, n_inputs: int, n_outputs: int, x: np.ndarray) -> np.ndarray:
    """The same machine vectorised over cases with numpy's wrapping uint32."""
    n = x.shape[0]
    zero = np.zeros(n, dtype=_U32)
    xu = x.view(_U32)
    regs = [xu[:, i].copy() if i < n_inputs else zero for i in range(isa.N_REGISTERS)]
    for w in words:
        ins = isa.decode(int(w))
        b = np.uint32(ins.x) if ins.imm else regs[ins.x]
        regs[ins.rd] = _NUMPY_OPS[ins.op](regs[ins.rs], b)
    out = np.empty((n, n_outputs), dtype=_U32)
    for i in range(n_outputs):
        out[:, i] = regs[i]
    return out.view(_I32)


# ---------------------------------------------------------------------------
# Input checking shared by every backend.
# ---------------------------------------------------------------------------

def as_cases(x, n_inputs: int) -> tuple[np.ndarray, bool]:
    """``x`` as a C-contiguous int32 ``(n, n_inputs)`` array, and whether it was one case.

    int32 passes as it is; uint32 is taken bit for bit; other integer arrays
    must hold values that fit int32.  Anything else is a clear error.
    """
    if not isinstance(x, np.ndarray):
        x = np.asarray(x)
    dt = x.dtype
    if dt != _I32:
        if dt == _U32:
            x = x.view(_I32)
        elif dt.kind in "iu":
            if x.size and (x.min() < INT32_MIN or x.max() > INT32_MAX):
                raise ValueError(f"input values must fit in int32; got {x.min()}..{x.max()}")
            x = x.astype(_I32)
        else:
            raise TypeError(f"inputs must be an integer array (int32), got dtype {dt}")
    if x.ndim == 1:
        if x.shape[0] != n_inputs:
            raise ValueError(f"one case has {n_inputs} inputs, got shape {x.shape}")
        return np.ascontiguousarray(x).reshape(1, n_inputs), True
    if x.ndim != 2 or x.shape[1] != n_inputs:
        raise ValueError(f"cases must have shape (n, {n_inputs}) or ({n_inputs},), got {x.shape}")
    return np.ascontiguousarray(x), False


def _check_shape(n_inputs: int, n_outputs: int) -> None:
    for name, v in (("n_inputs", n_inputs), ("n_outputs", n_outputs)):
        if not isinstance(v, (int, np.integer)) or isinstance(v, bool):
            raise TypeError(f"{name} must be an int, got {type(v).__name__}")
        if not 1 <= v <= isa.N_REGISTERS:
            raise ValueError(f"{name} must be 1..{isa.N_REGISTERS}, got {v}")


# ---------------------------------------------------------------------------
# Compiled programs.
# ---------------------------------------------------------------------------

class CompiledProgram:
    """A program ready to run on one backend; call it on cases."""

    backend = "?"
    machine_code: bytes | None = None
    listing: str | None = None

    def __init__(self, program: Program, n_inputs: int, n_outputs: int, words: np.ndarray):
        self.program = program
        self.n_inputs = n_inputs
        self.n_outputs = n_outputs
        self.words = words  # what is actually run (all, or only the effective ones)

    def __call__(self, x) -> np.ndarray:
        if type(x) is Cases:
            return self._run_cases(self._check_cases(x))
        cases, single = as_cases(x, self.n_inputs)
        y = self._run(cases)
        return y[0] if single else y

    def _check_cases(self, cases: Cases) -> Cases:
        if cases.k != self.n_inputs:
            raise ValueError(f"the cases have {cases.k} inputs, the program {self.n_inputs}")
        return cases

    def _run(self, cases: np.ndarray) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError

    def _run_cases(self, cases: Cases) -> np.ndarray:
        """Prepared cases: the backends without a layout of their own read the rows."""
        return self._run(cases.rows)

    def __repr__(self) -> str:
        return (f"<{type(self).__name__} backend={self.backend} {len(self.words)}/{len(self.program)}"
                f" instructions, {self.n_inputs} -> {self.n_outputs}>")


class PythonProgram(CompiledProgram):
    backend = "python"

    def _run(self, cases):
        return np.array(reference_run(self.words, self.n_inputs, self.n_outputs, cases.tolist()),
                        dtype=np.int64).astype(_I32).reshape(-1, self.n_outputs)


class NumpyProgram(CompiledProgram):
    backend = "numpy"

    def _run(self, cases):
        return numpy_run(self.words, self.n_inputs, self.n_outputs, cases)


class InterpProgram(CompiledProgram):
    backend = "interp"

    def __init__(self, *a):
        super().__init__(*a)
        native._require()

    def _run(self, cases):
        n = cases.shape[0]
        y = np.empty((n, self.n_outputs), dtype=_I32)
        native.interp_run(self.words, self.n_inputs, self.n_outputs, cases, y, n)
        return y


class MachineCodeProgram(CompiledProgram):
    """Scalar ("jit") or vector ("simd") machine code generated by csrc/."""

    def __init__(self, program, n_inputs, n_outputs, words, target: str):
        super().__init__(program, n_inputs, n_outputs, words)
        self.backend = "jit" if target == "scalar" else "simd"
        self.target = target
        self._code = native.NativeCode(words, n_inputs, n_outputs, target)
        self._run_native = self._code._run_trusted
        self._run_one = self._code.run_one
        self._one_case = (n_inputs,)

    def __call__(self, x) -> np.ndarray:
        # Fast path for what a controller passes every tick: an int32 array of
        # one case (k,) (contiguous: else run_one says None) or C-contiguous
        # cases (n, k).  Anything else takes the checked path of as_cases.
        if type(x) is np.ndarray and x.dtype is _I32:
            shape = x.shape
            if shape == self._one_case:
                y = self._run_one(x)
                if y is not None:
                    return y
            elif len(shape) == 2 and shape[1] == self.n_inputs and x.flags.c_contiguous:
                y = np.empty((shape[0], self.n_outputs), _I32)
                self._run_native(x, y, shape[0])
                return y
        elif type(x) is Cases and x.k == self.n_inputs and x._c is not None:
            return self._code.run_cases(x._c)
        return CompiledProgram.__call__(self, x)

    def _run_cases(self, cases: Cases) -> np.ndarray:
        return self._code.run_cases(cases._c)

    @property
    def machine_code(self) -> bytes:  # type: ignore[override]
        return self._code.machine_code

    @property
    def listing(self) -> str:  # type: ignore[override]
        return self._code.listing

    @property
    def address(self) -> int:
        return self._code.address

    def _run(self, cases):
        n = cases.shape[0]
        y = np.empty((n, self.n_outputs), dtype=_I32)
        self._run_native(cases, y, n)
        return y


class AutoProgram(CompiledProgram):
    """Chooses, per call, the fastest backend for the batch at hand.

    Scalar machine code for a few cases, SIMD code for many; each is compiled
    on first need.  ``chosen(n)`` says which runs a batch of n cases.
    """

    backend = "auto"

    def __init__(self, program, n_inputs, n_outputs, words):
        super().__init__(program, n_inputs, n_outputs, words)
        self._small = self._large = None
        self._simd_target = best_simd_target()
        self.simd_min_cases = auto_simd_min_cases(len(words))
        if not native.target_supported("scalar"):
            _warn_no_jit()
            self._fallback = InterpProgram(program, n_inputs, n_outputs, words) \
                if native.available() else NumpyProgram(program, n_inputs, n_outputs, words)
        else:
            self._fallback = None

    def chosen(self, n: int) -> str:
        if self._fallback is not None:
            return self._fallback.backend
        if self._simd_target and n >= self.simd_min_cases:
            return f"simd ({self._simd_target})"
        return "jit"

    def _impl(self, n: int) -> CompiledProgram:
        if self._fallback is not None:
            return self._fallback
        if self._simd_target and n >= self.simd_min_cases:
            if self._large is None:
                self._large = MachineCodeProgram(self.program, self.n_inputs, self.n_outputs,
                                                 self.words, self._simd_target)
                log.info("cgps auto: %d cases -> simd (%s)", n, self._simd_target)
            return self._large
        if self._small is None:
            self._small = MachineCodeProgram(self.program, self.n_inputs, self.n_outputs,
                                             self.words, "scalar")
            log.info("cgps auto: %d cases -> jit", n)
        return self._small

    @property
    def machine_code(self) -> bytes | None:  # type: ignore[override]
        return self._impl(1).machine_code

    @property
    def listing(self) -> str | None:  # type: ignore[override]
        return self._impl(1).listing

    def __call__(self, x) -> np.ndarray:
        # The chosen program checks x itself, on its own fast path.
        if type(x) is np.ndarray and x.dtype is _I32 and 1 <= x.ndim <= 2:
            return self._impl(1 if x.ndim == 1 else x.shape[0])(x)
        if type(x) is Cases:
            return self._impl(x.n)(x)
        return CompiledProgram.__call__(self, x)

    def _run(self, cases):
        return self._impl(cases.shape[0])._run(cases)

    def _run_cases(self, cases):
        return self._impl(cases.n)._run_cases(cases)


_warned_no_jit = False


def _warn_no_jit() -> None:
    global _warned_no_jit
    if not _warned_no_jit:
        _warned_no_jit = True
        why = "the native module is not built" if not native.available() else \
            "this machine cannot run x86-64 machine code from cgps"
        fallback = "the C interpreter" if native.available() else "numpy"
        warnings.warn(f"cgps: {why}; backend 'auto' uses {fallback}", RuntimeWarning, stacklevel=4)


def best_simd_target() -> str | None:
    """The widest vector instruction set this machine runs, or None."""
    for t in ("avx512", "avx2"):
        if native.target_supported(t):
            return t
    return None


def available_backends() -> list[str]:
    """The backends that run on this machine, reference first."""
    names = ["python", "numpy"]
    if native.available():
        names.append("interp")
        if native.target_supported("scalar"):
            names.append("jit")
        if best_simd_target():
            names.append("simd")
    return names


def compile(program: Program, n_inputs: int, n_outputs: int = 1, backend: str = "auto", *,
            effective: bool | None = None, simd_isa: str | None = None) -> CompiledProgram:
    """Make ``program`` runnable on ``backend``.

    ``effective`` runs only the instructions that can reach the outputs (the
    outputs are the same); it defaults to True for "auto" and False for the
    others, so that benchmarks of one backend measure execution, not skipped
    work.  ``simd_isa`` ("avx2" or "avx512") forces the vector width of "simd".
    """
    if not isinstance(program, Program):
        raise TypeError(f"compile takes a cgps.Program, got {type(program).__name__}")
    if not (type(n_inputs) is int and type(n_outputs) is int and 1 <= n_inputs <= 8
            and 1 <= n_outputs <= 8):   # (the common case, checked fast)
        _check_shape(n_inputs, n_outputs)
        n_inputs, n_outputs = int(n_inputs), int(n_outputs)
    if effective is None:
        effective = backend == "auto"
    words = program.effective_words(n_outputs) if effective else program.words
    if simd_isa is not None and backend != "simd":
        raise ValueError("simd_isa applies only to backend='simd'")
    if backend == "python":
        return PythonProgram(program, n_inputs, n_outputs, words)
    if backend == "numpy":
        return NumpyProgram(program, n_inputs, n_outputs, words)
    if backend == "interp":
        return InterpProgram(program, n_inputs, n_outputs, words)
    if backend == "jit":
        if not native.target_supported("scalar"):
            raise BackendUnavailable("backend 'jit' needs an x86-64 CPU and an OS that allows "
                                     "executable memory; use 'interp' or 'auto'")
        return MachineCodeProgram(program, n_inputs, n_outputs, words, "scalar")
    if backend == "simd":
        if simd_isa is None:
            target = best_simd_target()
            if target is None:
                raise BackendUnavailable("backend 'simd' needs AVX2 or AVX-512, which this "
                                         "machine does not run")
        elif simd_isa in ("avx2", "avx512"):
            target = simd_isa
            if not native.target_supported(target):
                raise BackendUnavailable(f"simd_isa={simd_isa!r} is not supported by this CPU/OS")
        else:
            raise ValueError(f"simd_isa must be 'avx2' or 'avx512', got {simd_isa!r}")
        return MachineCodeProgram(program, n_inputs, n_outputs, words, target)
    if backend == "auto":
        return AutoProgram(program, n_inputs, n_outputs, words)
    raise ValueError(f"unknown backend {backend!r}; choose from {list(BACKENDS) + ['auto']}")



# ---------------------------------------------------------------------------
# Many programs, the same cases.
# ---------------------------------------------------------------------------

def as_target(target, n: int, n_outputs: int) -> np.ndarray:
    """The targets as a C-contiguous int32 (n, n_outputs) array ((n,) for one output)."""
    from .cases import as_int32
    t = as_int32(target, "targets")
    if t.ndim == 1 and n_outputs == 1:
        t = t.reshape(-1, 1)
    if t.shape != (n, n_outputs):
        raise ValueError(f"targets must have shape ({n}, {n_outputs}), got {t.shape}")
    return np.ascontiguousarray(t)


class Batch:
    """Programs of one shape compiled for one backend, run together on the same cases.

    ``batch(cases)`` is int32 (P, n, m); ``batch.error(cases, target)`` is each
    program's sum of absolute errors, uint64 (P,), computed exactly (the
    machine-code backends do it in C, in one call, without storing outputs).
    """

    def __init__(self, programs, n_inputs: int, n_outputs: int, backend: str,
                 effective: bool | None, simd_isa: str | None):
        self.programs = list(programs)
        if not self.programs:
            raise ValueError("compile_many needs at least one program")
        self.n_inputs, self.n_outputs, self.backend = n_inputs, n_outputs, backend
        self._opts = {"effective": effective, "simd_isa": simd_isa}
        self._by_backend: dict[str, tuple[list[CompiledProgram], native.NativeBatch | None]] = {}
        if backend == "auto":
            self._longest = max(len(p) for p in self.programs)
        else:
            self._get(backend)   # compile now: errors show here

    def __len__(self) -> int:
        return len(self.programs)

    def _get(self, backend: str):
        got = self._by_backend.get(backend)
        if got is None:
            opts = dict(self._opts)
            if backend == "auto-jit" or backend == "auto-simd":
                backend = backend[5:]
                opts["effective"] = True if opts["effective"] is None else opts["effective"]
            fns = [compile(p, self.n_inputs, self.n_outputs, backend, **opts)
                   for p in self.programs]
            nb = native.NativeBatch([f._code for f in fns]) \
                if isinstance(fns[0], MachineCodeProgram) else None
            got = self._by_backend[backend] = (fns, nb)
        return got

    def _pick(self, n: int):
        if self.backend != "auto":
            return self._get(self.backend)
        if not native.target_supported("scalar"):
            return self._get("interp" if native.available() else "numpy")
        if best_simd_target() and n >= auto_simd_min_cases(self._longest):
            return self._get("auto-simd")
        return self._get("auto-jit")

    def _cases(self, x) -> Cases:
        cases = x if type(x) is Cases else Cases(x)
        if cases.k != self.n_inputs:
            raise ValueError(f"the cases have {cases.k} inputs, the programs {self.n_inputs}")
        return cases

    def __call__(self, x) -> np.ndarray:
        cases = self._cases(x)
        fns, nb = self._pick(cases.n)
        if nb is not None:
            return nb.run(cases._c)
        out = np.empty((len(fns), cases.n, self.n_outputs), _I32)
        for i, f in enumerate(fns):
            out[i] = f._run_cases(cases)
        return out

    def error(self, x, target) -> np.ndarray:
        cases = self._cases(x)
        t = as_target(target, cases.n, self.n_outputs)
        fns, nb = self._pick(cases.n)
        if nb is not None:
            return nb.error(cases._c, t)
        y = self(cases).astype(np.int64)
        return np.abs(y - t.astype(np.int64)).reshape(len(fns), -1).astype(np.uint64).sum(
            axis=1, dtype=np.uint64)

    def __repr__(self) -> str:
        return (f"<Batch of {len(self)} programs, backend={self.backend}, "
                f"{self.n_inputs} -> {self.n_outputs}>")


def _native_codes(fns, n: int):
    """The NativeCode behind each compiled program for n cases, or None if any has none."""
    codes = []
    for f in fns:
        if isinstance(f, AutoProgram):
            f = f._impl(n)
        if not isinstance(f, MachineCodeProgram):
            return None
        codes.append(f._code)
    return codes


def run_many(fns: list[CompiledProgram], cases: Cases) -> np.ndarray:
    """Already compiled programs of one shape on the same prepared cases: int32 (P, n, m),
    in one native call when they are all machine code."""
    codes = _native_codes(fns, cases.n) if cases._c is not None else None
    if codes:
        return native.NativeBatch(codes).run(cases._c)
    return np.stack([f(cases) for f in fns]) if fns else np.empty((0, cases.n, 1), _I32)


def errors_of_many(fns: list[CompiledProgram], cases: Cases, target) -> np.ndarray:
    """Each program's exact sum of |y - target| (uint64 (P,)); target int32 (n, m)."""
    m = fns[0].n_outputs if fns else 1
    t = as_target(target, cases.n, m)
    codes = _native_codes(fns, cases.n) if cases._c is not None else None
    if codes:
        return native.NativeBatch(codes).error(cases._c, t)
    y = run_many(fns, cases).astype(np.int64)
    return np.abs(y - t.astype(np.int64)).reshape(len(fns), -1).astype(np.uint64).sum(
        axis=1, dtype=np.uint64)


def compile_many(programs, n_inputs: int, n_outputs: int = 1, backend: str = "auto", *,
                 effective: bool | None = None, simd_isa: str | None = None) -> Batch:
    """Compile several programs for ``backend`` to run together on the same cases.

    Same options as :func:`compile`; ``backend="auto"`` picks scalar or vector
    code per call by the number of cases.
    """
    _check_shape(n_inputs, n_outputs)
    if backend not in BACKENDS and backend != "auto":
        raise ValueError(f"unknown backend {backend!r}; choose from {list(BACKENDS) + ['auto']}")
    for p in programs if isinstance(programs, (list, tuple)) else ():
        if not isinstance(p, Program):
            raise TypeError(f"compile_many takes cgps.Program objects, got {type(p).__name__}")
    return Batch(programs, int(n_inputs), int(n_outputs), backend, effective, simd_isa)
