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


def test_fork_while_threads_compile():
    """A child forked while other threads compile (and hold the code-memory lock now and
    then) can always compile and run: pthread_atfork keeps the lock out of the fork."""
    script = textwrap.dedent("""
        import os, sys, threading, time
        import numpy as np
        import cgps
        rng = np.random.default_rng(3)
        progs = [cgps.Program.random(rng, length=int(rng.integers(1, 257))) for _ in range(20)]
        backends = [b for b in ("jit", "simd") if b in cgps.available_backends()]
        stop = False
        def work(b):
            i = 0
            while not stop:
                fn = cgps.compile(progs[i % 20], 3, 1, backend=b)
                fn(np.ones((5, 3), np.int32))
                i += 1
        threads = [threading.Thread(target=work, args=(b,)) for b in backends * 2]
        for t in threads:
            t.start()
        x = np.arange(30, dtype=np.int32).reshape(10, 3)
        want = cgps.compile(progs[7], 3, 1, backend="numpy")(x)
        hung = bad = 0
        for trial in range(40):
            time.sleep(0.002)
            pid = os.fork()
            if pid == 0:
                ok = all(np.array_equal(cgps.compile(progs[7], 3, 1, backend=b)(x), want)
                         for b in backends)
                ok = ok and np.array_equal(cgps.compile_many([progs[7]], 3, 1, backend="auto")(x)[0], want)
                os._exit(0 if ok else 1)
            deadline = time.monotonic() + 10
            while True:
                done, status = os.waitpid(pid, os.WNOHANG)
                if done:
                    bad += os.waitstatus_to_exitcode(status) != 0
                    break
                if time.monotonic() > deadline:
                    os.kill(pid, 9)
                    os.waitpid(pid, 0)
                    hung += 1
                    break
                time.sleep(0.005)
        stop = True
        for t in threads:
            t.join()
        print(f"hung {hung} bad {bad}")
    """)
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                         timeout=300, cwd=os.path.dirname(os.path.dirname(__file__)))
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.strip() == "hung 0 bad 0", out.stdout


def test_long_lived_programs_do_not_pin_their_chunks():
    """Keep every 50th of 100,000 programs, each run once (sealed on its own pages):
    the dropped programs' pages go back to the OS, so memory holds what is kept
    (2,000 programs), not every chunk one of them lives in (128 MiB before)."""
    rng = np.random.default_rng(11)
    progs = [cgps.Program.random(rng, length=int(rng.integers(1, 129))) for _ in range(50)]
    x = np.ones(3, np.int32)
    for i in range(2000):   # warm up: allocator arenas, caches
        cgps.compile(progs[i % 50], 3, 1, backend="jit")(x)
    before = rss_bytes()
    kept = []
    for i in range(100_000):
        fn = cgps.compile(progs[i % 49], 3, 1, backend="jit")
        fn(x)
        if i % 50 == 0:
            kept.append(fn)
    grown = rss_bytes() - before
    assert len(kept) == 2000
    assert all(f(x).shape == (1,) for f in kept[::97]), "the kept programs still run"
    assert grown < 24 * 2**20, f"RSS grew by {grown / 2**20:.1f} MiB keeping 2,000 programs"


def test_native_layer_checks_buffers():
    """cgps.machine.native refuses what C cannot check: n past the buffers, other dtypes,
    read-only outputs, bytes; never a crash."""
    code = native.NativeCode(cgps.Program.from_text("r0 = r0 + r1").words, 2, 1, "scalar")
    x = np.ones((4, 2), np.int32)
    y = np.empty((4, 1), np.int32)
    code.run(x, y, 4)
    assert y.ravel().tolist() == [2] * 4
    for args, err in (((x, y, 5), ValueError),                                  # n too large
                      ((x.astype(np.float64), y, 4), TypeError),               # float64 in
                      ((x, y.astype(np.float64), 4), TypeError),
                      ((x, np.frombuffer(b"\0" * 16, np.int32), 4), ValueError),  # read-only
                      ((b"\1" * 32, y, 4), TypeError),                          # bytes
                      ((x, y, -1), ValueError), ((x, y, 2.0), TypeError)):
        with pytest.raises(err):
            code.run(*args)
    with pytest.raises((TypeError, ValueError)):
        code.run_one(np.ones(2, np.float64))
    with pytest.raises(ValueError):
        code.run_one(np.ones(1, np.int32))
    words = cgps.Program.from_text("r0 = r0 + 1").words
    with pytest.raises(ValueError):
        native.interp_run(words, 2, 1, x, y, 5)
    with pytest.raises(ValueError):
        native.interp_run(words, 2, 1, x, np.frombuffer(b"\0" * 16, np.int32), 4)
    with pytest.raises(TypeError):
        native.emit_only([1.5], 1, 1, "avx2")
