"""The toolkit's one exception family: every user-facing failure is a ToolkitError.

The CLI turns a ToolkitError into a single ``toolkit: error: ...`` line; everything else is a bug
and keeps its traceback.
"""

from __future__ import annotations

import os


class ToolkitError(Exception):
    """A failure caused by the user's input (bad file, unknown name, missing root ...)."""

    def __init__(self, message: str, path: str | os.PathLike | None = None, line: int | None = None):
        self.message = message
        self.path = None if path is None else os.fspath(path)
        self.line = line
        super().__init__(str(self))

    def __str__(self) -> str:
        where = ""
        if self.path is not None:
            where = self.path if self.line is None else f"{self.path}:{self.line}"
            where += ": "
        return where + self.message


class UnknownNameError(ToolkitError, KeyError):
    """A plug-in name that no registry entry carries."""

    __str__ = ToolkitError.__str__


class DuplicateNameError(ToolkitError):
    """A plug-in registered under a name that is already taken."""
