"""pybullet, imported and connected without the banners its C code prints."""
from __future__ import annotations

import contextlib
import ctypes
import os
import sys


def _libc_fflush() -> None:
    try:
        ctypes.CDLL(None).fflush(None)
    except (OSError, AttributeError):  # no C library to ask
        pass


@contextlib.contextmanager
def quiet_stdout():
    """Point the process's C-level stdout and stderr at /dev/null for a moment.

    pybullet prints "pybullet build time: ..." when imported and "argv[0]="
    when a DIRECT client connects, straight to file descriptor 1 or 2 (which
    one depends on whether stdout is a terminal); that would garble every
    command's output.  Python errors are exceptions and are not affected.
    """
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(AttributeError, ValueError, OSError):
            stream.flush()
    saved = []
    try:
        for fd in (1, 2):
            with contextlib.suppress(OSError):  # a closed descriptor: nothing to protect
                saved.append((fd, os.dup(fd)))
        with open(os.devnull, "w") as null:
            for fd, _ in saved:
                os.dup2(null.fileno(), fd)
        yield
    finally:
        _libc_fflush()  # stdio buffers what was printed while the output is a pipe
        for fd, copy in saved:
            os.dup2(copy, fd)
            os.close(copy)


with quiet_stdout():
    import pybullet
    from pybullet_utils import bullet_client

__all__ = ["pybullet", "bullet_client", "quiet_stdout"]
