"""``python -m cgps`` is the ``cgps`` command."""
import sys

from .cli import main

sys.exit(main())
