"""The one error a sub-command raises for bad input from the user."""


class UsageError(Exception):
    """Bad input from the user: printed as one line, exit code 2, no traceback."""
