"""cffi build script for cgps.machine._native: reads csrc/cgps.h as the cdef.

Lives outside the package (pynacl/cryptography style); setup.py names it in
cffi_modules.  Only cgps/machine/native.py imports the module it builds.
"""

from pathlib import Path

from cffi import FFI

HERE = Path(__file__).resolve().parent
SOURCES = sorted(str(p.relative_to(HERE.parent)) for p in HERE.glob("*.c"))

ffibuilder = FFI()
ffibuilder.cdef((HERE / "cgps.h").read_text())
ffibuilder.set_source(
    "cgps.machine._native",
    '#include "internal.h"\n',
    sources=SOURCES,
    include_dirs=[str(HERE.relative_to(HERE.parent))],
    # No -march: the installed module must run on any x86-64; the interpreter
    # picks its vector width at run time and the JIT asks cpuid.
    extra_compile_args=["-O2", "-std=gnu11", "-fno-strict-aliasing", "-Wall", "-Wextra"],
)

if __name__ == "__main__":
    ffibuilder.compile(verbose=True)
