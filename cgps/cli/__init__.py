"""The ``cgps`` command line: one module per sub-command (``cgps/cli/<name>.py``)."""

from .main import main

__all__ = ["main"]
