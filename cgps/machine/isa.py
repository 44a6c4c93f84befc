"""The instruction set of the GP machine: word layout, operators, text form.

The contract is docs/design.md, "The machine"; every backend obeys it.  A word is
a uint32: op bits 0-2, rd bits 3-5, rs bits 6-8, immediate flag bit 9, x bits
10-22 (register index when the flag is clear), bits 23-31 zero.
"""

from __future__ import annotations

import re
from typing import NamedTuple

#: Registers r0..r7, 32 bits each (docs/design.md).
N_REGISTERS = 8
#: Largest constant: the paper's terminal set is "Integers from 0 to 8191" (Table 1).
IMM_MAX = 8191
#: Longest program: "Maximum number of instructions: 256" (Table 1).
MAX_LENGTH = 256

#: The function set of Table 1, in the opcode order of docs/design.md.
OPS = ("ADD", "SUB", "MUL", "SHL", "SHR", "XOR", "OR", "AND")
ADD, SUB, MUL, SHL, SHR, XOR, OR, AND = range(8)
#: The operator symbols of the text form, by opcode.
SYMBOLS = ("+", "-", "*", "<<", ">>", "^", "|", "&")

MASK32 = 0xFFFFFFFF

_OP_SHIFT, _RD_SHIFT, _RS_SHIFT, _IMM_BIT, _X_SHIFT = 0, 3, 6, 9, 10


class Instruction(NamedTuple):
    """One decoded instruction: ``rd = rs OP x`` (x an immediate when ``imm``)."""

    op: int
    rd: int
    rs: int
    imm: bool
    x: int

    def __str__(self) -> str:
        operand = str(self.x) if self.imm else f"r{self.x}"
        return f"r{self.rd} = r{self.rs} {SYMBOLS[self.op]} {operand}"


def encode(op: int, rd: int, rs: int, x: int, imm: bool) -> int:
    """The word for ``rd = rs OP x``; raises ValueError on a field out of range."""
    if not 0 <= op < 8:
        raise ValueError(f"op {op} is not 0..7")
    for name, reg in (("rd", rd), ("rs", rs)):
        if not 0 <= reg < N_REGISTERS:
            raise ValueError(f"{name} r{reg} is not r0..r7")
    if imm:
        if not 0 <= x <= IMM_MAX:
            raise ValueError(f"immediate {x} is not 0..{IMM_MAX}")
    elif not 0 <= x < N_REGISTERS:
        raise ValueError(f"register operand r{x} is not r0..r7")
    return op | rd << _RD_SHIFT | rs << _RS_SHIFT | int(bool(imm)) << _IMM_BIT | x << _X_SHIFT


def word_error(word: int) -> str | None:
    """Why ``word`` is not a valid instruction, or None if it is."""
    if not 0 <= word <= MASK32:
        return "not a 32-bit unsigned value"
    if word >> 23:
        return "bits 23-31 must be zero"
    if not (word >> _IMM_BIT) & 1 and (word >> _X_SHIFT) > 7:
        return f"register operand {word >> _X_SHIFT} is not r0..r7"
    return None


def decode(word: int) -> Instruction:
    """Split a (valid) word into its fields."""
    return Instruction(
        op=word & 7,
        rd=(word >> _RD_SHIFT) & 7,
        rs=(word >> _RS_SHIFT) & 7,
        imm=bool((word >> _IMM_BIT) & 1),
        x=(word >> _X_SHIFT) & 0x1FFF,
    )


_SYMBOL_OPS = {s: i for i, s in enumerate(SYMBOLS)}
_LINE = re.compile(
    r"^\s*r(?P<rd>\d+)\s*=\s*r(?P<rs>\d+)\s*(?P<sym><<|>>|[-+*^|&])\s*"
    r"(?:r(?P<rt>\d+)|(?P<imm>\d+))\s*$"
)


def parse_line(line: str) -> int:
    """The word for one text line such as ``r3 = r1 * 817``; ValueError if malformed."""
    m = _LINE.match(line)
    if not m:
        raise ValueError(f"cannot parse {line.strip()!r}: expected 'rD = rS OP rT' or 'rD = rS OP N'")
    imm = m["imm"] is not None
    x = int(m["imm"] if imm else m["rt"])
    return encode(_SYMBOL_OPS[m["sym"]], int(m["rd"]), int(m["rs"]), x, imm)
