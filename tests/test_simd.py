"""The "simd" backend: tails, awkward input arrays, big batches, and its vector code decoded by capstone."""

import ctypes
import re
import mmap
import threading

import capstone
import numpy as np
import pytest

import cgps
from cgps.machine import isa, native
from cgps.machine.backends import reference_run

ISAS = [t for t in ("avx2", "avx512") if native.target_supported(t)]
pytestmark = pytest.mark.skipif(not ISAS, reason="this machine runs no SIMD code from cgps")
PROT_NONE = 0  # <sys/mman.h>; the mmap module does not export it
EDGE = [0, 1, -1, -(2**31), 2**31 - 1, 31, 32, 33, 63, 64, 8191]


def rand_cases(rng, n, k):
    x = rng.integers(-(2**31), 2**31, size=(n, k), dtype=np.int64).astype(np.int32)
    x.flat[: min(x.size, len(EDGE))] = EDGE[: min(x.size, len(EDGE))]
    return x


def numpy_of(prog, k, m, x):
    return cgps.compile(prog, k, m, backend="numpy")(x)


@pytest.mark.parametrize("simd_isa", ISAS)
def test_tails_1_to_40(simd_isa):
    rng = np.random.default_rng(1)
    for n in range(1, 41):
        k, m = int(rng.integers(1, 9)), int(rng.integers(1, 9))
        prog = cgps.Program.random(rng, length=int(rng.integers(1, 40)))
        x = rand_cases(rng, n, k)
        want = reference_run(prog.words, k, m, x.tolist())
        got = cgps.compile(prog, k, m, backend="simd", simd_isa=simd_isa)(x)
        assert got.tolist() == want, f"n={n} k={k} m={m}\n{prog}"


@pytest.mark.parametrize("simd_isa", ISAS)
@pytest.mark.parametrize("n", [511, 512, 513, 1000, 4099, 16384 + 5, 65536 + 17])
def test_large_non_multiples(simd_isa, n):
    rng = np.random.default_rng(n)
    for k, m in ((1, 1), (3, 2), (8, 8)):
        prog = cgps.Program.random(rng, length=64)
        x = rand_cases(rng, n, k)
        got = cgps.compile(prog, k, m, backend="simd", simd_isa=simd_isa)(x)
        np.testing.assert_array_equal(got, numpy_of(prog, k, m, x))


@pytest.mark.parametrize("simd_isa", ISAS)
def test_a_million_cases(simd_isa):
    rng = np.random.default_rng(2)
    prog = cgps.Program.random(rng, length=48)
    x = rand_cases(rng, 1_000_000, 3)
    fn = cgps.compile(prog, 3, 1, backend="simd", simd_isa=simd_isa)
    np.testing.assert_array_equal(fn(x), numpy_of(prog, 3, 1, x))


def test_strided_and_unaligned_inputs():
    rng = np.random.default_rng(3)
    prog = cgps.Program.random(rng, length=100)
    fn = cgps.compile(prog, 3, 2, backend="simd")
    base = rand_cases(rng, 2 * 777, 6)
    strided = base[::2, ::2]                       # non-contiguous in both axes
    assert not strided.flags.c_contiguous
    np.testing.assert_array_equal(fn(strided), numpy_of(prog, 3, 2, np.ascontiguousarray(strided)))
    raw = bytearray(777 * 3 * 4 + 1)
    odd = np.frombuffer(raw, dtype=np.int32, count=777 * 3, offset=1).reshape(777, 3)
    assert odd.ctypes.data % 4 == 1                # misaligned for int32
    odd_w = np.frombuffer(memoryview(raw), dtype=np.uint8)
    odd_w[1:] = rng.integers(0, 256, size=len(raw) - 1, dtype=np.uint8)
    np.testing.assert_array_equal(fn(odd), numpy_of(prog, 3, 2, odd.copy()))
    fortran = np.asfortranarray(base[:100, :3])
    np.testing.assert_array_equal(fn(fortran), numpy_of(prog, 3, 2, np.ascontiguousarray(fortran)))


def test_bad_inputs_are_clear_errors():
    fn = cgps.compile(cgps.Program.from_text("r0 = r0 + r1"), 2, 1, backend="simd")
    with pytest.raises(TypeError, match="integer"):
        fn(np.zeros((4, 2), dtype=np.float32))
    with pytest.raises(ValueError, match="shape"):
        fn(np.zeros((4, 3), dtype=np.int32))
    with pytest.raises(ValueError, match="fit in int32"):
        fn(np.full((4, 2), 2**40, dtype=np.int64))


class _Guarded:
    """DATA pages between two PROT_NONE pages: touching those is a segfault."""

    PAGE = mmap.PAGESIZE
    DATA = 16

    def __init__(self):
        total = (self.DATA + 2) * self.PAGE
        self.mm = mmap.mmap(-1, total, prot=mmap.PROT_READ | mmap.PROT_WRITE)
        self.buf = (ctypes.c_char * total).from_buffer(self.mm)
        addr = ctypes.addressof(self.buf)
        libc = ctypes.CDLL(None, use_errno=True)
        libc.mprotect.argtypes = [ctypes.c_void_p, ctypes.c_size_t, ctypes.c_int]
        for page in (0, self.DATA + 1):
            assert libc.mprotect(addr + page * self.PAGE, self.PAGE, PROT_NONE) == 0

    def array(self, n, k, at_end):
        count = n * k
        assert 4 * count <= self.DATA * self.PAGE
        off = self.PAGE + (self.DATA * self.PAGE - 4 * count if at_end else 0)
        return np.frombuffer(self.mm, dtype=np.int32, count=count, offset=off).reshape(n, k)


@pytest.mark.parametrize("simd_isa", ISAS)
def test_never_reads_or_writes_out_of_bounds(simd_isa):
    """Inputs and outputs flush against PROT_NONE pages on either side."""
    rng = np.random.default_rng(4)
    g_in, g_out = _Guarded(), _Guarded()
    prog = cgps.Program.random(rng, length=30)
    for n in (1, 7, 8, 9, 15, 16, 17, 47, 48, 49, 100, 480, 512, 513, 1000, 2065):
        for k, m in ((1, 1), (3, 2), (5, 7)):
            code = native.NativeCode(prog.words, k, m, simd_isa)
            for at_end in (True, False):
                x = g_in.array(n, k, at_end)
                x[:] = rand_cases(rng, n, k)
                y = g_out.array(n, m, at_end)
                code.run(x, y, n)
                np.testing.assert_array_equal(y, numpy_of(prog, k, m, np.array(x)))


@pytest.mark.parametrize("simd_isa", ISAS)
def test_shift_counts_are_masked(simd_isa):
    counts = np.array([0, 1, 31, 32, 33, 63, 64, -1, -(2**31), 2**31 - 1], dtype=np.int32)
    x = np.stack([np.full(len(counts), -7, dtype=np.int32), counts], axis=1)
    for text in ("r0 = r0 << r1", "r0 = r0 >> r1", "r1 = r1 >> r1\nr0 = r1 + 0",
                 "r0 = r0 << r0", "r2 = r0 >> r1\nr0 = r2 | 0"):
        prog = cgps.Program.from_text(text)
        got = cgps.compile(prog, 2, 1, backend="simd", simd_isa=simd_isa)(x)
        assert got.tolist() == reference_run(prog.words, 2, 1, x.tolist()), text


@pytest.mark.parametrize("simd_isa", ISAS)
def test_register_shift_with_rd_equal_rs_and_all_registers_live(simd_isa):
    """AVX2 has no spare ymm: rd == rs borrows a register through the red zone."""
    rng = np.random.default_rng(5)
    lines = [f"r{r} = r{r} + {r * 1000 + 1}" for r in range(8)]
    lines += ["r3 = r3 << r4", "r4 = r4 >> r4", "r0 = r0 << r1", "r1 = r1 >> r0", "r2 = r2 << r3"]
    lines += [f"r0 = r0 ^ r{r}" for r in range(1, 8)]
    prog = cgps.Program.from_text("\n".join(lines))
    x = rand_cases(rng, 100, 8)
    fn = cgps.compile(prog, 8, 8, backend="simd", simd_isa=simd_isa)
    assert fn(x).tolist() == reference_run(prog.words, 8, 8, x.tolist())
    if simd_isa == "avx2":
        assert "[rsp - 0x20]" in fn.listing


def test_empty_effective_program_copies_inputs():
    prog = cgps.Program.from_text("r5 = r1 + 1")
    fn = cgps.compile(prog, 2, 1, backend="simd", effective=True)
    assert len(fn.words) == 0
    x = np.array([[3, 4], [-5, 6]], dtype=np.int32)
    assert fn(x).tolist() == [[3], [-5]]


def test_threads_share_a_compiled_program():
    rng = np.random.default_rng(6)
    prog = cgps.Program.random(rng, length=128)
    fn = cgps.compile(prog, 4, 2, backend="simd")
    xs = [rand_cases(rng, 3001, 4) for _ in range(4)]
    outs = [None] * 4

    def work(i):
        for _ in range(5):
            outs[i] = fn(xs[i])

    threads = [threading.Thread(target=work, args=(i,)) for i in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    for x, y in zip(xs, outs):
        np.testing.assert_array_equal(y, numpy_of(prog, 4, 2, x))


def test_avx512_refused_where_the_cpu_lacks_it():
    if native.target_supported("avx512"):
        pytest.skip("this machine runs AVX-512")
    prog = cgps.Program.from_text("r0 = r0 + 1")
    with pytest.raises(cgps.BackendUnavailable, match="avx512|AVX-512"):
        cgps.compile(prog, 1, backend="simd", simd_isa="avx512")
    with pytest.raises(cgps.BackendUnavailable, match="AVX-512"):
        native.NativeCode(prog.words, 1, 1, "avx512")     # cgps_compile itself refuses


def test_unknown_simd_isa():
    with pytest.raises(ValueError, match="simd_isa"):
        cgps.compile(cgps.Program.from_text("r0 = r0 + 1"), 1, backend="simd", simd_isa="sse9")


# ---------------------------------------------------------------------------
# The emitted bytes, decoded by an independent disassembler.
# ---------------------------------------------------------------------------

def _programs(rng):
    """Random programs plus ones that force every instruction form."""
    every = [isa.encode(op, rd, rs, x, imm) for op in range(8)
             for rd, rs, x, imm in ((1, 2, 3, False), (4, 4, 5, False), (6, 6, 6, False),
                                    (7, 0, 8191, True), (0, 0, 33, True), (2, 5, 0, True))]
    yield cgps.Program(every), 3, 2
    for length, k, m in ((256, 8, 8), (200, 1, 1), (64, 4, 3), (1, 2, 1)):
        yield cgps.Program.random(rng, length=length), k, m


def _decode(code: bytes):
    md = capstone.Cs(capstone.CS_ARCH_X86, capstone.CS_MODE_64)
    return list(md.disasm(code, 0))


@pytest.mark.parametrize("which", ["avx2", "avx512"])
def test_emitted_code_decodes_to_the_listing_and_whitelist(which):
    """Every byte decodes; each instruction is whitelisted and is the listing's line."""
    allowed = native.whitelist(which)
    assert allowed and "vpsllvd" in allowed
    rng = np.random.default_rng(8)
    for prog, k, m in _programs(rng):
        code = native.emit_only(prog.words, k, m, which)
        mc = code.machine_code
        insns = _decode(mc)
        assert sum(i.size for i in insns) == len(mc), "bytes capstone could not decode"
        decoded = [f"{i.address:x}\t{i.mnemonic} {i.op_str}".rstrip() for i in insns]
        assert decoded == code.listing.splitlines()
        assert {i.mnemonic for i in insns} <= allowed
        reg = "zmm" if which == "avx512" else "ymm"
        assert reg in code.listing and ("ymm" if which == "avx512" else "zmm") not in code.listing


def test_avx512_uses_the_high_registers_and_broadcast():
    """zmm16..zmm24 need EVEX.R'/V'/X: capstone must read them back as written."""
    rng = np.random.default_rng(9)
    prog = cgps.Program.random(rng, length=256)
    text = native.emit_only(prog.words, 8, 8, "avx512").listing
    for r in (16, 20, 23, 24):
        assert f"zmm{r}" in text
    assert "{1to16}" in text
    avx2 = native.emit_only(prog.words, 8, 8, "avx2").listing
    assert "ymm15" in avx2 and "ymm16" not in avx2


def test_emit_only_checks_its_arguments():
    with pytest.raises(ValueError, match="word 0"):
        native.emit_only([1 << 30], 1, 1, "avx2")
    with pytest.raises(ValueError, match="n_inputs"):
        native.emit_only([0], 0, 1, "avx512")
    with pytest.raises(ValueError, match="isa"):
        native.emit_only([0], 1, 1, "mmx")


def test_ceiling_measures_something():
    from cgps.bench import limit as ceiling
    rate = ceiling.measure(ISAS[0], repeats=1, iterations=2000)
    assert rate > 0


def test_auto_picks_scalar_for_few_cases_and_simd_for_many(caplog):
    if "jit" not in cgps.available_backends():
        pytest.skip("no scalar JIT here")
    from cgps.machine.backends import auto_simd_min_cases
    rng = np.random.default_rng(10)
    prog = cgps.Program.random(rng, length=200)
    fn = cgps.compile(prog, 3, 1, backend="auto", effective=False)
    threshold = auto_simd_min_cases(len(fn.words))
    assert fn.chosen(1) == "jit" and fn.chosen(threshold - 1) == "jit"
    assert fn.chosen(threshold) == f"simd ({ISAS[-1]})"
    with caplog.at_level("INFO", logger="cgps"):
        for n in (1, threshold, 5000):
            x = rand_cases(rng, n, 3)
            np.testing.assert_array_equal(fn(x), numpy_of(prog, 3, 1, x))
    said = " ".join(r.getMessage() for r in caplog.records)
    assert "-> jit" in said and "-> simd" in said
    assert auto_simd_min_cases(4) > auto_simd_min_cases(20) > auto_simd_min_cases(256)


@pytest.mark.parametrize("offset", [1, 2, 3])
def test_unaligned_output_and_input_buffers_in_c(offset):
    """cgps_run and the interpreter take arrays at any byte offset (numpy views of raw bytes)."""
    rng = np.random.default_rng(offset)
    prog = cgps.Program.random(rng, length=40)
    for n, k, m in ((1000, 1, 1), (517, 3, 2), (33, 8, 8)):
        raw_x, raw_y = bytearray(n * k * 4 + 8), bytearray(n * m * 4 + 8)
        x = np.frombuffer(raw_x, dtype=np.int32, count=n * k, offset=offset).reshape(n, k)
        y = np.frombuffer(raw_y, dtype=np.int32, count=n * m, offset=offset).reshape(n, m)
        np.frombuffer(raw_x, dtype=np.uint8)[:] = rng.integers(0, 256, len(raw_x), dtype=np.uint8)
        want = numpy_of(prog, k, m, x.copy())
        native.NativeCode(prog.words, k, m, ISAS[0]).run(x, y, n)
        np.testing.assert_array_equal(y, want)
        y[:] = 0
        native.interp_run(prog.words, k, m, x, y, n)
        np.testing.assert_array_equal(y, want)


# ---------------------------------------------------------------------------
# A small emulator of the emitted vector code, run on capstone's decoding
# (not on our listing).  Checked against the CPU on AVX2, it then runs the
# AVX-512 code that this machine cannot execute.
# ---------------------------------------------------------------------------

_MEM = re.compile(r"^(dword|ymmword|zmmword) ptr \[(\w+)(?: ([+-]) (\w+))?\](\{1to16\})?$")
_VREG = re.compile(r"^[yz]mm(\d+)$")


class _VecEmu:
    IMAGE, XS, YS, STACK = 0x10000, 0x100000, 0x300000, 0x500000

    def __init__(self, image: bytes, lanes: int):
        self.lanes = lanes
        self.mem = bytearray(0x600000)
        self.mem[self.IMAGE:self.IMAGE + len(image)] = image
        self.insns = {i.address: i for i in _decode(image[:_code_len(image)])}
        self.v = [np.zeros(lanes, np.uint32) for _ in range(32)]
        self.gp = {"rdi": self.XS, "rsi": self.YS, "rdx": 0, "rsp": self.STACK}

    def _addr(self, m, next_ip):
        base = self.IMAGE + next_ip if m.group(2) == "rip" else self.gp[m.group(2)]
        disp = int(m.group(4), 0) if m.group(4) else 0
        return base + (disp if m.group(3) != "-" else -disp)

    def _read(self, op, next_ip):
        r = _VREG.match(op)
        if r:
            return self.v[int(r.group(1))].copy()
        m = _MEM.match(op)
        assert m, op
        a = self._addr(m, next_ip)
        if m.group(5):  # {1to16}: one dword, broadcast
            return np.full(self.lanes, int.from_bytes(self.mem[a:a + 4], "little"), np.uint32)
        return np.frombuffer(bytes(self.mem[a:a + 4 * self.lanes]), np.uint32).copy()

    def _write(self, op, val, next_ip):
        r = _VREG.match(op)
        if r:
            self.v[int(r.group(1))] = val.astype(np.uint32)
            return
        m = _MEM.match(op)
        a = self._addr(m, next_ip)
        self.mem[a:a + 4 * self.lanes] = val.astype(np.uint32).tobytes()

    def run(self, n_groups):
        self.gp["rdx"] = n_groups
        ip, zf = 0, False
        binop = {"vpaddd": np.add, "vpsubd": np.subtract, "vpmulld": np.multiply,
                 "vpxor": np.bitwise_xor, "vpxord": np.bitwise_xor, "vpor": np.bitwise_or,
                 "vpord": np.bitwise_or, "vpand": np.bitwise_and, "vpandd": np.bitwise_and}
        while True:
            i = self.insns[ip]
            nxt = ip + i.size
            ops = i.op_str.split(", ") if i.op_str else []
            mn = i.mnemonic
            if mn in binop:
                with np.errstate(over="ignore"):
                    self._write(ops[0], binop[mn](self._read(ops[1], nxt), self._read(ops[2], nxt)), nxt)
            elif mn in ("vpsllvd", "vpsrlvd"):
                a, c = self._read(ops[1], nxt).astype(np.uint64), self._read(ops[2], nxt)
                sh = a << c.astype(np.uint64) if mn == "vpsllvd" else a >> c.astype(np.uint64)
                self._write(ops[0], np.where(c < 32, sh & 0xFFFFFFFF, 0), nxt)
            elif mn in ("vpslld", "vpsrld"):
                a, c = self._read(ops[1], nxt).astype(np.uint64), int(ops[2], 0)
                sh = (a << np.uint64(c)) if mn == "vpslld" else (a >> np.uint64(c))
                self._write(ops[0], sh & 0xFFFFFFFF if c < 32 else 0 * a, nxt)
            elif mn in ("vmovdqu", "vmovdqu32"):
                self._write(ops[0], self._read(ops[1], nxt), nxt)
            elif mn == "add":
                self.gp[ops[0]] += int(ops[1], 0)
            elif mn == "dec":
                self.gp[ops[0]] -= 1
                zf = self.gp[ops[0]] == 0
            elif mn == "jne":
                if not zf:
                    nxt = int(ops[0], 0)
            elif mn == "vzeroupper":
                pass
            elif mn == "ret":
                return
            else:
                raise AssertionError(f"emulator does not know {mn}")
            ip = nxt


def _code_len(image: bytes) -> int:
    # the code ends with vzeroupper; ret (C5 F8 77 C3), then int3 padding and the pool
    return image.index(bytes([0xC5, 0xF8, 0x77, 0xC3])) + 4


def _emulate(prog, k, m, which, x):
    """Run emitted `which` code on x (n, k) in the emulator; n a multiple of the group."""
    lanes, blocks = (16, 3) if which == "avx512" else (8, 2)
    n = x.shape[0]
    assert n % (lanes * blocks) == 0
    code = native.emit_only(prog.words, k, m, which)
    assert code.image[:len(code.machine_code)] == code.machine_code
    emu = _VecEmu(code.image, lanes)
    # kernel layout: [block of `lanes` cases][register][lane]
    xs = x.view(np.uint32).reshape(n // lanes, lanes, k).transpose(0, 2, 1).ravel()
    emu.mem[emu.XS:emu.XS + xs.nbytes] = xs.tobytes()
    emu.run(n // (lanes * blocks))
    ys = np.frombuffer(bytes(emu.mem[emu.YS:emu.YS + 4 * n * m]), np.uint32)
    return ys.reshape(n // lanes, m, lanes).transpose(0, 2, 1).reshape(n, m).view(np.int32)


def _emu_programs(rng):
    yield from ((p, k, m) for p, k, m in _programs(rng))
    # register shifts with rd == rs and every register live (the spill path on AVX2)
    text = "\n".join([f"r{r} = r{r} + {r * 77 + 5}" for r in range(8)] +
                     ["r3 = r3 << r4", "r4 = r4 >> r4", "r5 = r5 >> r0", "r0 = r0 << r5"] +
                     [f"r0 = r0 ^ r{r}" for r in range(1, 8)])
    yield cgps.Program.from_text(text), 8, 8


@pytest.mark.parametrize("which", ["avx2", "avx512"])
def test_emulated_vector_code_matches_numpy(which):
    """The emulator, fed capstone's decoding, agrees with numpy (and, for AVX2, with the CPU)."""
    rng = np.random.default_rng(12)
    group = 48 if which == "avx512" else 16
    for prog, k, m in _emu_programs(rng):
        if len(prog) > 64:
            prog = cgps.Program(prog.words[:64])   # keep the Python emulator quick
        x = rand_cases(rng, 2 * group, k)
        want = numpy_of(prog, k, m, x)
        np.testing.assert_array_equal(_emulate(prog, k, m, which, x), want, err_msg=str(prog))
        if which == "avx2" and "avx2" in ISAS:
            np.testing.assert_array_equal(
                cgps.compile(prog, k, m, backend="simd", simd_isa="avx2")(x), want)
