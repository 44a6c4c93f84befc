"""The scalar x86-64 JIT: encodings against GNU as, decoded code against the listing and the whitelist, errors."""

import threading
from pathlib import Path

import numpy as np
import pytest

import cgps
from cgps.machine import isa, native

capstone = pytest.importorskip("capstone")

pytestmark = pytest.mark.skipif(not native.target_supported("scalar"),
                                reason="this machine cannot run the JIT's code")

GOLDEN = Path(__file__).parent / "golden" / "x64_gp.txt"
#: The hardware registers the JIT holds r0..r7 in (csrc/x64_emit.c).
GP_HW = [0, 2, 3, 5, 6, 7, 8, 9]
HAS_BMI2 = native.available() and native.lib.cgps_x64_set_bmi2(2) == 1
BMI2_MODES = [0, 1] if HAS_BMI2 else [0]


@pytest.fixture
def bmi2_mode():
    """Set the shift encoding (BMI2 or not) for a test; restores the default afterwards."""
    def set_mode(mode):
        assert native.lib.cgps_x64_set_bmi2(mode) == mode
    yield set_mode
    native.lib.cgps_x64_set_bmi2(-1)


def whitelist() -> set[str]:
    return set(native.ffi.string(native.lib.cgps_x64_whitelist()).decode().split())


def random_words(rng, length, n_regs):
    """Random programs; few registers force rd/rs/rt aliasing, edge immediates hit every form."""
    out = []
    for _ in range(length):
        op, rd, rs = (int(v) for v in rng.integers(0, [8, n_regs, n_regs]))
        if rng.random() < 0.5:
            x = int(rng.choice([0, 1, 2, 31, 32, 33, 127, 128, 8191, int(rng.integers(0, 8192))]))
            out.append(isa.encode(op, rd, rs, x, True))
        else:
            out.append(isa.encode(op, rd, rs, int(rng.integers(n_regs)), False))
    return out


def decode(code: bytes):
    md = capstone.Cs(capstone.CS_ARCH_X86, capstone.CS_MODE_64)
    return list(md.disasm(code, 0))


# ---------------------------------------------------------------------------
# Encodings: the golden table from GNU as.
# ---------------------------------------------------------------------------

def golden_cases():
    rows = []
    for line in GOLDEN.read_text().splitlines():
        if line.startswith("#"):
            continue
        case, hexbytes, asm = line.split("\t")
        rows.append((tuple(int(v) for v in case.split()), bytes.fromhex(hexbytes), asm))
    return rows


def test_golden_table_covers_every_op_and_register_combination():
    rows = golden_cases()
    header = GOLDEN.read_text().splitlines()[0]
    assert "GNU assembler" in header
    reg = {(op, d, s, t) for (b, op, d, s, imm, t), _, _ in rows if not imm and b == 0}
    assert len(reg) == 8 * 8 ** 3
    pairs = {(op, d, s) for (b, op, d, s, imm, _), _, _ in rows if imm}
    assert len(pairs) == 8 * 8 ** 2


@pytest.mark.parametrize("mode", BMI2_MODES)
def test_encode_gp_matches_gnu_as(mode, bmi2_mode):
    bmi2_mode(mode)
    # rows with bmi2 = 1 are the shifts by a register in that mode; the rest hold in both
    shift_by_reg = lambda case: case[1] in (isa.SHL, isa.SHR) and not case[4]
    rows = [r for r in golden_cases() if r[0][0] == (mode if shift_by_reg(r[0]) else 0)]
    assert len(rows) == 8 * 8 ** 3 + 8 * 8 ** 2 * 8
    wrong = []
    for (b, op, d, s, imm, x), want, asm in rows:
        got = native.encode_gp(op, d, s, bool(imm), x)
        if got != want:
            wrong.append(f"{op} {d} {s} {imm} {x}: {got.hex()} != {want.hex()} ({asm})")
    assert not wrong, "\n".join(wrong[:10])


def test_encode_gp_rejects_bad_arguments():
    with pytest.raises(ValueError, match="op 8"):
        native.encode_gp(8, 0, 0, True, 1)
    with pytest.raises(ValueError, match="rd: hardware register 1 "):   # rcx is scratch
        native.encode_gp(0, 1, 0, True, 1)
    with pytest.raises(ValueError, match="rs: hardware register 4 "):   # rsp
        native.encode_gp(0, 0, 4, True, 1)
    with pytest.raises(ValueError, match="rt: hardware register 10 "):  # the x pointer
        native.encode_gp(0, 0, 0, False, 10)
    with pytest.raises(ValueError, match="immediate 8192"):
        native.encode_gp(0, 0, 0, True, 8192)


# ---------------------------------------------------------------------------
# Generated programs: decoded, whitelisted, and what the listing says.
# ---------------------------------------------------------------------------

@pytest.mark.parametrize("mode", BMI2_MODES)
def test_every_decoded_instruction_is_whitelisted_and_listed(mode, bmi2_mode):
    bmi2_mode(mode)
    allowed = whitelist()
    rng = np.random.default_rng(2024 + mode)
    seen = set()
    for i in range(80):
        length = int(rng.integers(1, isa.MAX_LENGTH + 1))
        prog = cgps.Program(random_words(rng, length, int(rng.choice([2, 3, 8]))))
        k, m = (int(v) for v in rng.integers(1, 9, size=2))
        fn = cgps.compile(prog, k, m, backend="jit")
        code = fn.machine_code
        ins = decode(code)
        assert sum(len(i.bytes) for i in ins) == len(code), "capstone stopped early"
        names = {i.mnemonic for i in ins}
        assert names <= allowed, names - allowed
        seen |= names
        want = "".join(f"{i.address:x}\t{i.mnemonic} {i.op_str}".rstrip() + "\n" for i in ins)
        assert fn.listing == want
    assert {"lea", "imul", "mov", "ret", "jne"} <= seen
    assert ({"shlx", "shrx"} <= seen) if mode else ({"shl", "shr"} <= seen and "shlx" not in seen)


def test_whitelist_is_what_the_table_holds():
    assert whitelist() == {"add", "or", "and", "sub", "xor", "mov", "imul", "shl", "shr", "dec",
                           "push", "pop", "jne", "ret", "lea", "shlx", "shrx", "neg"}


def test_listing_of_a_known_program():
    """Inputs only where read; r0 computed in place of r1 (dead there); outputs from where they are."""
    prog = cgps.Program.from_text("r0 = r1 + r2\nr0 = r0 * 817\nr1 = r0 >> 33")
    fn = cgps.compile(prog, 3, 2, backend="jit")
    body = [line.split("\t")[1] for line in fn.listing.splitlines()][6:]
    assert body == [
        "mov edx, dword ptr [r10 + 4]",   # r1 (r0 is written before it is read: not loaded)
        "mov ebx, dword ptr [r10 + 8]",   # r2
        "add edx, ebx",                   # r0 = r1 + r2, in r1's register: r1 is dead
        "imul edx, edx, 0x331",           # r0 = r0 * 817
        "mov eax, edx",                   # r1 = r0 >> 33: r0 lives on
        "shr eax, 1",                     # 33 & 31
        "mov dword ptr [r11], edx",       # y[0] = r0
        "mov dword ptr [r11 + 4], eax",   # y[1] = r1
        "add r10, 0xc", "add r11, 8", "dec r12", "jne 0xd",
        "pop r12", "pop rbp", "pop rbx", "ret"]
    assert fn(np.array([5, 6, 7], np.int32)).tolist() == [(6 + 7) * 817, ((6 + 7) * 817) >> 1]


@pytest.mark.parametrize("mode", BMI2_MODES)
def test_results_match_numpy_with_each_shift_encoding(mode, bmi2_mode):
    bmi2_mode(mode)
    rng = np.random.default_rng(99 + mode)
    edge = np.array([0, 1, -1, -(2**31), 2**31 - 1, 31, 32, 33, 63, 64], dtype=np.int32)
    for _ in range(60):
        prog = cgps.Program(random_words(rng, int(rng.integers(1, 80)), int(rng.choice([2, 3, 8]))))
        k, m = (int(v) for v in rng.integers(1, 9, size=2))
        x = rng.integers(-(2**31), 2**31, size=(23, k), dtype=np.int64).astype(np.int32)
        x[:10, 0] = edge
        want = cgps.compile(prog, k, m, backend="numpy")(x)
        np.testing.assert_array_equal(cgps.compile(prog, k, m, backend="jit")(x), want)


def test_empty_program_copies_inputs():
    fn = native.NativeCode(np.zeros(0, np.uint32), 3, 4, "scalar")
    x = np.array([[1, 2, 3], [-1, -2, -3]], np.int32)
    y = np.empty((2, 4), np.int32)
    fn.run(x, y, 2)
    assert y.tolist() == [[1, 2, 3, 0], [-1, -2, -3, 0]]


def test_threads_compile_and_run_at_once():
    """cffi releases the GIL: compiles, runs and frees from several threads agree with numpy."""
    errors = []

    def work(seed):
        rng = np.random.default_rng(seed)
        try:
            for _ in range(40):
                prog = cgps.Program.random(rng, length=int(rng.integers(1, 257)))
                x = rng.integers(-1000, 1000, size=(50, 4)).astype(np.int32)
                got = cgps.compile(prog, 4, 2, backend="jit")(x)
                np.testing.assert_array_equal(got, cgps.compile(prog, 4, 2, backend="numpy")(x))
        except Exception as e:  # noqa: BLE001 - reported below
            errors.append(e)

    threads = [threading.Thread(target=work, args=(s,)) for s in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors, errors


def test_one_program_called_from_several_threads():
    """The one-case fast path keeps one output buffer per program: other threads must not share it."""
    prog = cgps.Program.random(np.random.default_rng(8), length=200)
    fn = cgps.compile(prog, 3, 2, backend="jit")
    ref = cgps.compile(prog, 3, 2, backend="numpy")
    rng = np.random.default_rng(9)
    xs = rng.integers(-(2**31), 2**31, size=(400, 3), dtype=np.int64).astype(np.int32)
    want = ref(xs)
    results, errors = {}, []

    def work(t):
        try:
            results[t] = np.array([fn(x) for x in xs])
        except Exception as e:  # noqa: BLE001 - reported below
            errors.append(e)

    threads = [threading.Thread(target=work, args=(t,)) for t in range(4)]
    for t in threads:
        t.start()
    work("main")
    for t in threads:
        t.join()
    assert not errors, errors
    for got in results.values():
        np.testing.assert_array_equal(got, want)


# ---------------------------------------------------------------------------
# Clear errors.
# ---------------------------------------------------------------------------

def test_bad_words_name_their_index():
    good = isa.encode(isa.ADD, 0, 1, 5, True)
    with pytest.raises(ValueError, match=r"word 1 .*bits 23-31"):
        native.NativeCode(np.array([good, 1 << 23], np.uint32), 2, 1, "scalar")
    with pytest.raises(ValueError, match=r"word 0 .*register operand 9"):
        native.NativeCode(np.array([9 << 10], np.uint32), 2, 1, "scalar")
    with pytest.raises(ValueError, match="at most 256"):
        native.NativeCode(np.full(257, good, np.uint32), 2, 1, "scalar")


@pytest.mark.parametrize("k,m", [(0, 1), (9, 1), (1, 0), (1, 9), (-1, 1)])
def test_shape_out_of_range(k, m):
    prog = cgps.Program.from_text("r0 = r0 + 1")
    with pytest.raises(ValueError, match="n_(in|out)puts must be 1..8"):
        cgps.compile(prog, k, m, backend="jit")
    with pytest.raises(ValueError, match="n_(in|out)puts must be 1..8"):
        native.NativeCode(prog.words, k, m, "scalar")


def test_bad_input_arrays():
    fn = cgps.compile(cgps.Program.from_text("r0 = r0 + r1"), 2, 1, backend="jit")
    with pytest.raises(TypeError, match="integer array"):
        fn(np.zeros((3, 2), np.float64))
    with pytest.raises(ValueError, match=r"shape \(n, 2\)"):
        fn(np.zeros((3, 3), np.int32))
    with pytest.raises(ValueError, match="one case has 2 inputs"):
        fn(np.zeros(3, np.int32))
    with pytest.raises(ValueError, match=r"shape \(n, 2\)"):
        fn(np.zeros((2, 2, 2), np.int32))
    with pytest.raises(ValueError, match="fit in int32"):
        fn(np.array([2**31, 0], np.int64))
    # what passes must be right: strided, Fortran-ordered, uint32, lists, int64
    x = np.arange(12, dtype=np.int32).reshape(6, 2)
    want = x[:, 0] + x[:, 1]
    np.testing.assert_array_equal(fn(np.asfortranarray(x))[:, 0], want)
    np.testing.assert_array_equal(fn(np.repeat(x, 2, axis=1)[:, ::2])[:, 0], want)
    np.testing.assert_array_equal(fn(x.astype(np.int64))[:, 0], want)
    assert fn([3, 4]).tolist() == [7]
    assert fn(np.array([2**32 - 1, 1], np.uint32)).tolist() == [0]
    assert fn(np.zeros((0, 2), np.int32)).shape == (0, 1)


def test_run_refuses_non_buffers():
    code = native.NativeCode(cgps.Program.from_text("r0 = r0 + 1").words, 1, 1, "scalar")
    with pytest.raises(TypeError):
        code.run([1], np.empty((1, 1), np.int32), 1)
