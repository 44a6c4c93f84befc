"""Regenerate tests/golden/x64_gp.txt: the bytes GNU as assembles for each GP instruction.

For every operation, every (rd, rs, rt) triple of the hardware registers the
JIT keeps the GP registers in, and every (rd, rs) pair with a set of
immediates, this script writes the instructions the JIT is meant to select
(a Python restatement of emit_gp in csrc/x64_emit.c, in the context where rs
and rt stay live) as Intel-syntax assembly, assembles them with GNU as, and
writes one line per case: the case, the bytes, the assembly.
tests/test_jit.py checks that cgps.machine.native.encode_gp produces the same bytes.

    python scripts/gen_x64_golden.py [--out tests/golden/x64_gp.txt]
"""

from __future__ import annotations

import argparse
import subprocess
import tempfile
from pathlib import Path

#: The hardware registers that hold r0..r7 (csrc/x64_emit.c, gp_hw).
GP_HW = (0, 2, 3, 5, 6, 7, 8, 9)
NAME32 = ("eax", "ecx", "edx", "ebx", "esp", "ebp", "esi", "edi",
          "r8d", "r9d", "r10d", "r11d", "r12d", "r13d", "r14d", "r15d")
NAME64 = ("rax", "rcx", "rdx", "rbx", "rsp", "rbp", "rsi", "rdi",
          "r8", "r9", "r10", "r11", "r12", "r13", "r14", "r15")
OPS = ("add", "sub", "imul", "shl", "shr", "xor", "or", "and")  # GP opcode order
ADD, SUB, MUL, SHL, SHR, XOR, OR, AND = range(8)
#: Immediates that hit every encoding choice: identities, 1 (MUL, `shl r, 1`),
#: the shift mask (31, 32), the imm8/imm32 boundary (127, 128), the maximum.
IMMEDIATES = (0, 1, 2, 31, 32, 127, 128, 8191)

ROOT = Path(__file__).resolve().parent.parent


def select(bmi2: bool, op: int, d: int, s: int, imm: bool, x: int) -> list[str]:
    """The instructions for `rd = rs OP x` on hardware registers d, s (and t = x)."""
    D, S = NAME32[d], NAME32[s]
    copy = [] if d == s else [f"mov {D}, {S}"]
    zero = [f"xor {D}, {D}"]
    if imm:
        if op == MUL:
            return zero if x == 0 else copy if x == 1 else [f"imul {D}, {S}, {x}"]
        if op == AND and x == 0:
            return zero
        if op in (SHL, SHR):
            return copy + ([f"{OPS[op]} {D}, {x & 31}"] if x & 31 else [])
        if x == 0:
            return copy
        if op in (ADD, SUB) and d != s:
            return [f"lea {D}, [{NAME64[s]}{'+' if op == ADD else '-'}{x}]"]
        return copy + [f"{OPS[op]} {D}, {x}"]
    t = x
    T = NAME32[t]
    if op in (SUB, XOR) and s == t:
        return zero
    if op in (AND, OR) and s == t:
        return copy
    if op in (SHL, SHR):
        if bmi2:
            return [f"{OPS[op]}x {D}, {S}, {T}"]
        return [f"mov ecx, {T}"] + copy + [f"{OPS[op]} {D}, cl"]
    if op == SUB:
        if d == s:
            return [f"sub {D}, {T}"]
        if d == t:
            return [f"neg {D}", f"add {D}, {S}"]
        return copy + [f"sub {D}, {T}"]
    if d == s:
        return [f"{OPS[op]} {D}, {T}"]
    if d == t:
        return [f"{OPS[op]} {D}, {S}"]
    if op == ADD:
        return [f"lea {D}, [{NAME64[s]}+{NAME64[t]}]"]
    return copy + [f"{OPS[op]} {D}, {T}"]


def cases():
    """(bmi2, op, hw_rd, hw_rs, is_imm, x) for every case in the table."""
    for op in range(8):
        for d in GP_HW:
            for s in GP_HW:
                for t in GP_HW:
                    yield (0, op, d, s, 0, t)
                    if op in (SHL, SHR):
                        yield (1, op, d, s, 0, t)
                for x in IMMEDIATES:
                    yield (0, op, d, s, 1, x)


def assemble(blocks: list[list[str]]) -> tuple[str, list[bytes]]:
    """Assemble each block with GNU as; returns its version line and each block's bytes."""
    version = subprocess.run(["as", "--version"], capture_output=True, text=True,
                             check=True).stdout.splitlines()[0]
    lines = [".intel_syntax noprefix", ".text"]
    for i, block in enumerate(blocks):
        lines.append(f"c{i}:")
        lines += [f"    {ins}" for ins in block]
    lines.append(f"c{len(blocks)}:")
    with tempfile.TemporaryDirectory() as tmp:
        src, obj, raw = Path(tmp, "g.s"), Path(tmp, "g.o"), Path(tmp, "g.bin")
        src.write_text("\n".join(lines) + "\n")
        subprocess.run(["as", "--64", "-o", str(obj), str(src)], check=True)
        subprocess.run(["objcopy", "-O", "binary", "-j", ".text", str(obj), str(raw)], check=True)
        syms = subprocess.run(["nm", str(obj)], capture_output=True, text=True, check=True).stdout
        text = raw.read_bytes() if raw.exists() else b""
    at = {}
    for line in syms.splitlines():
        addr, _, name = line.split()
        if name.startswith("c") and name[1:].isdigit():
            at[int(name[1:])] = int(addr, 16)
    return version, [text[at[i]:at[i + 1]] for i in range(len(blocks))]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=ROOT / "tests" / "golden" / "x64_gp.txt")
    args = ap.parse_args()
    all_cases = list(cases())
    blocks = [select(bool(c[0]), *c[1:]) for c in all_cases]
    version, codes = assemble(blocks)
    out = [f"# x86-64 encodings of GP instructions; bytes assembled by: {version}",
           "# regenerate: python scripts/gen_x64_golden.py",
           "# bmi2 op hw_rd hw_rs is_imm x <TAB> bytes (hex) <TAB> assembly ('; ' between instructions)"]
    for c, block, code in zip(all_cases, blocks, codes):
        out.append(f"{' '.join(map(str, c))}\t{code.hex()}\t{'; '.join(block)}")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text("\n".join(out) + "\n")
    print(f"{len(all_cases)} cases -> {args.out}")


if __name__ == "__main__":
    main()
