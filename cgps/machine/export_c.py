"""Programs as C99 source: the machine's semantics in portable C, for a robot's microcontroller.

Each program becomes one function ``void NAME(const int32_t in[K], int32_t out[M])``
that obeys docs/design.md, "The machine", exactly as the reference interpreter
does (cgps.machine.backends.reference_run):

- the registers are ``uint32_t``: ADD, SUB and MUL wrap modulo 2^32 (unsigned
  arithmetic is defined to wrap in C; MUL goes through ``1u *`` so that a
  platform whose ``int`` is wider than 32 bits still multiplies unsigned);
- a shift's count is masked with 31; SHR is logical (unsigned);
- r0..r(K-1) start as the inputs (converted to uint32_t, which C defines
  modulo 2^32), the others as 0; the outputs are r0..r(M-1) converted back
  to int32_t by ``cgps_i32``, which avoids C's implementation-defined
  conversion of an out-of-range unsigned value.

Only instructions that can reach an output are emitted (the same effective
code the JIT runs; Program.effective_words), each with its text form as a
comment.  The robot-specific input and output mapping is not the machine's
business: the caller passes it as C text (cgps.robot.export).
"""

from __future__ import annotations

import re
from typing import Iterable

import numpy as np

from . import isa
from .program import Program

#: The helper every generated file defines once.
PRELUDE = """\
#include <stdint.h>

/* int32_t from uint32_t without implementation-defined behaviour (two's complement). */
static int32_t cgps_i32(uint32_t v)
{
    return v <= 0x7FFFFFFFu ? (int32_t)v : (int32_t)(v - 0x80000000u) - 0x7FFFFFFF - 1;
}
"""

_C_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")
_C_OPS = ("+", "-", "*", "<<", ">>", "^", "|", "&")


def c_identifier(name: str) -> str:
    """``name`` made a C identifier (other characters become ``_``)."""
    s = re.sub(r"[^A-Za-z0-9_]", "_", name)
    if not s or s[0].isdigit():
        s = "_" + s
    return s


def instruction_c(ins: isa.Instruction) -> str:
    """One instruction as a C statement on uint32_t registers r0..r7."""
    a = f"r{ins.rs}"
    b = f"{ins.x}u" if ins.imm else f"r{ins.x}"
    if ins.op == isa.MUL:
        expr = f"(uint32_t)(1u * {a} * {b})"
    elif ins.op in (isa.SHL, isa.SHR):
        count = f"{ins.x & 31}u" if ins.imm else f"({b} & 31u)"
        expr = f"(uint32_t)({a} {_C_OPS[ins.op]} {count})"
    else:
        expr = f"(uint32_t)({a} {_C_OPS[ins.op]} {b})"
    return f"r{ins.rd} = {expr};"


def program_c(program: Program | Iterable[int], n_inputs: int, n_outputs: int, name: str,
              comment: str = "", effective: bool = True) -> str:
    """The C99 function ``name`` that runs ``program`` on one case."""
    if not _C_NAME.match(name):
        raise ValueError(f"{name!r} is not a C identifier")
    if not 1 <= n_inputs <= isa.N_REGISTERS or not 1 <= n_outputs <= isa.N_REGISTERS:
        raise ValueError(f"inputs and outputs must be 1..{isa.N_REGISTERS}, got {n_inputs}, {n_outputs}")
    prog = program if isinstance(program, Program) else Program(np.asarray(list(program), dtype=np.int64))
    words = prog.effective_words(n_outputs) if effective else prog.words
    used = sorted({i for w in words for i in _registers(isa.decode(int(w)))} | set(range(n_outputs)))
    lines = []
    if comment:
        lines += [f"/* {line} */" if line else "/* */" for line in comment.splitlines()]
    lines.append(f"void {name}(const int32_t in[{n_inputs}], int32_t out[{n_outputs}])")
    lines.append("{")
    decl = ", ".join(f"r{i} = (uint32_t)in[{i}]" if i < n_inputs else f"r{i} = 0u" for i in used)
    lines.append(f"    uint32_t {decl};")
    unused_inputs = [i for i in range(n_inputs) if i not in used]
    if unused_inputs:
        lines.append("    (void)in;" if len(unused_inputs) == n_inputs else
                     f"    /* inputs {', '.join(f'r{i}' for i in unused_inputs)} are not read */")
    for w in words:
        ins = isa.decode(int(w))
        lines.append(f"    {instruction_c(ins):<44} /* {ins} */")
    read = {r for w in words for r in _read(isa.decode(int(w)))} | set(range(n_outputs))
    unread = [i for i in used if i not in read]
    if unread:  # written, never read (a program exported whole): no compiler warning
        lines.append("    " + " ".join(f"(void)r{i};" for i in unread))
    for i in range(n_outputs):
        lines.append(f"    out[{i}] = cgps_i32(r{i});")
    lines.append("}")
    return "\n".join(lines) + "\n"


def _registers(ins: isa.Instruction) -> tuple[int, ...]:
    return (ins.rd,) + _read(ins)


def _read(ins: isa.Instruction) -> tuple[int, ...]:
    return (ins.rs,) + (() if ins.imm else (ins.x,))


def module_c(functions: Iterable[str], header: str = "", extra: str = "") -> str:
    """A C99 file: a header comment, PRELUDE, the functions, then ``extra`` (e.g. a mapping)."""
    parts = []
    if header:
        parts.append("/*\n" + "\n".join(f" * {line}".rstrip() for line in header.splitlines()) + "\n */\n")
    parts.append(PRELUDE)
    parts += list(functions)
    if extra:
        parts.append(extra)
    return "\n".join(parts)
