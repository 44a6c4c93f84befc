"""Executable memory: code pages are never writable while executable, are shared, and go back to the OS."""

import os
import subprocess
import sys
import tempfile
import textwrap

import numpy as np
import pytest

import cgps
from cgps.machine import native

pytestmark = [
    pytest.mark.skipif(not native.target_supported("scalar"), reason="no executable memory here"),
    pytest.mark.skipif(not os.path.exists("/proc/self/maps"), reason="needs Linux /proc"),
]

PAGE = os.sysconf("SC_PAGESIZE")


def mapping_of(addr: int) -> str:
    """The permissions ("r-xp", ...) of the mapping that holds addr."""
    with open("/proc/self/maps") as f:
        for line in f:
            span, perms = line.split()[:2]
            lo, hi = (int(v, 16) for v in span.split("-"))
            if lo <= addr < hi:
                return perms
    raise AssertionError(f"{addr:#x} is in no mapping")


def code_pages(fn) -> list[int]:
    start, size = fn.address, len(fn.machine_code)
    return list(range(start // PAGE * PAGE, start + size, PAGE))


def test_code_is_never_writable_and_executable():
    rng = np.random.default_rng(5)
    fns = [cgps.compile(cgps.Program.random(rng, length=int(rng.integers(1, 257))), 3, 1,
                        backend="jit") for _ in range(60)]
    x = np.ones((2, 3), np.int32)
    for i, fn in enumerate(fns):
        if i % 3 == 0:
            fn(x)                       # sealed now (with the finished code around it)
        for page in code_pages(fn):
            perms = mapping_of(page)
            assert not ("w" in perms and "x" in perms), f"{page:#x} is {perms}"
    for fn in fns:
        fn(x)
        for page in code_pages(fn):
            assert mapping_of(page).startswith("r-x"), "code that has run is read+execute"


def test_sealing_is_batched_and_lazy():
    """Finished code waits read-write (not executable) and shares pages; the first run seals the batch."""
    rng = np.random.default_rng(6)
    for attempt in range(3):  # a batch may straddle two chunks: then take another
        fns = [cgps.compile(cgps.Program.random(rng, length=8), 2, 1, backend="jit")
               for _ in range(8)]
        addrs = [fn.address for fn in fns]
        if addrs == sorted(addrs) and addrs[-1] - addrs[0] < 64 * 1024:
            break
    else:
        pytest.fail("no batch of 8 small programs landed in one chunk")
    pages = sorted({p for fn in fns for p in code_pages(fn)})
    assert len(pages) <= 2, "small programs share pages"
    assert all(mapping_of(p).startswith("rw-") for p in pages), "not run yet: not executable"
    fns[0](np.ones(2, np.int32))
    assert all(mapping_of(p).startswith("r-x") for p in pages), "one mprotect sealed the batch"
    assert [fn(np.array([i, 1], np.int32)).shape for i, fn in enumerate(fns)] == [(1,)] * 8


def rss_bytes() -> int:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * PAGE


def test_compile_and_drop_many_programs_leaves_rss_flat():
    """100,000 programs compiled, sealed and freed in C, and 10,000 more through the
    Python API (run once, dropped): resident memory stays where it was after a warm-up."""
    rng = np.random.default_rng(7)
    progs = [cgps.Program.random(rng, length=int(rng.integers(1, 257))) for _ in range(50)]
    x = np.ones(3, np.int32)

    def cycle(n_c, n_py):
        for p in progs[:10]:
            native.NativeCode.compile_many(p.words, 3, 1, n_c // 10, 64)
        for i in range(n_py):
            fn = cgps.compile(progs[i % 50], 3, 1, backend="jit")
            if i % 2:
                fn(x)  # sealed, then freed with the object

    cycle(10_000, 2_000)  # warm-up: allocator arenas, caches
    before = rss_bytes()
    cycle(100_000, 10_000)
    grown = rss_bytes() - before
    assert grown < 2 * 2**20, f"RSS grew by {grown / 2**20:.1f} MiB over 110,000 programs"


def test_mmap_failure_is_an_oserror_with_errno():
    """Out of address space: the error carries ENOMEM up from mmap (in a subprocess)."""
    script = textwrap.dedent("""
        import ctypes, errno, resource
        import cgps
        from cgps.machine import native
        words = cgps.Program.random(__import__("numpy").random.default_rng(1), length=256).words
        native.NativeCode.compile_many(words, 1, 1, 10, 10)      # warm up
        # Let malloc (the small allocations of each program) grow its heap now,
        # by a lot and for good, so that under the limit only mmap of code fails.
        libc = ctypes.CDLL(None)
        libc.malloc.restype = ctypes.c_void_p
        libc.free.argtypes = [ctypes.c_void_p]
        libc.mallopt(-1, 1 << 30)   # M_TRIM_THRESHOLD: never give the heap back
        libc.mallopt(-2, 64 << 20)  # M_TOP_PAD: grow it 64 MiB at a time
        libc.mallopt(-3, 32 << 20)  # M_MMAP_THRESHOLD: big blocks from the heap too
        libc.free(libc.malloc(8 << 20))
        with open("/proc/self/statm") as f:
            vm = int(f.read().split()[0]) * resource.getpagesize()
        resource.setrlimit(resource.RLIMIT_AS, (vm + (1 << 20), resource.RLIM_INFINITY))
        try:
            native.NativeCode.compile_many(words, 1, 1, 100_000, 1024)  # 1024 live at once
        except OSError as e:
            assert e.errno == errno.ENOMEM and "mmap" in str(e), e
            print("ok")
    """)
    # run outside the source tree, so that it imports the installed cgps (an unpacked sdist
    # has the sources without the built module)
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                         timeout=120, cwd=tempfile.gettempdir())
    assert out.returncode == 0 and out.stdout.startswith("ok"), out.stderr[-2000:]
