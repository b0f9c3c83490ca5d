"""Errors meshbake raises on purpose.

The command-line front end turns these into one-line messages and exit codes:
``UsageError`` -> exit 2 (the user asked for something invalid),
``MeshbakeError`` and other subclasses -> exit 1 (the job failed).
"""


class MeshbakeError(Exception):
    """A failure with a message fit to show a user as one line."""


class UsageError(MeshbakeError, ValueError):
    """Invalid arguments or options (exit code 2); also a ``ValueError``, as Python code expects."""


class InputError(MeshbakeError):
    """An input file is missing, unreadable or unusable (exit code 1)."""
