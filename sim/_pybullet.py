"""pybullet, imported and connected without the banners its C code prints on stdout."""
from __future__ import annotations

import contextlib
import ctypes
import os
import sys


def _libc_fflush(stream) -> None:
    try:
        ctypes.CDLL(None).fflush(stream)
    except (OSError, AttributeError):  # no C library to ask (not on Linux/macOS)
        pass


@contextlib.contextmanager
def quiet_stdout():
    """Point the process's C-level stdout at /dev/null for a moment.

    pybullet prints "pybullet build time: ..." when imported and "argv[0]="
    when a DIRECT client connects, straight to file descriptor 1, which
    would garble every command's output and any JSON written to stdout.
    """
    fd = 1  # the C library's stdout, whatever sys.stdout is now
    with contextlib.suppress(AttributeError, ValueError):
        sys.stdout.flush()
    try:
        saved = os.dup(fd)
    except OSError:  # no stdout at all: nothing to protect
        yield
        return
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), fd)
        yield
    finally:
        _libc_fflush(None)  # stdio buffers what it printed when stdout is a pipe
        os.dup2(saved, fd)
        os.close(saved)


with quiet_stdout():
    import pybullet
    from pybullet_utils import bullet_client

__all__ = ["pybullet", "bullet_client", "quiet_stdout"]
