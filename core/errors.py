"""The project's one exception type.

Every reader, writer and numerical entry point raises :class:`BRDFSlicesError` for bad
input, with a message for people that names the file (when there is one) and the problem.
Callers (the CLI, the Blender operators) catch exactly this type and report its message.
"""

import os


class BRDFSlicesError(Exception):
    """Bad input or a failed step; ``str(error)`` is the message to show the user."""

    def __init__(self, problem, path=None):
        self.problem = str(problem)
        self.path = None if path is None else str(path)
        super().__init__(self.problem if self.path is None else f"{self.path}: {self.problem}")


class BRDFSlicesWarning(UserWarning):
    """A non-fatal problem with data that looks usable (negative values, NaNs, ...)."""


def existing_file(path):
    """``path`` as a string when it names an existing file; BRDFSlicesError ("file not found",
    "is a folder, not a file") naming it otherwise.  The first check of every reader."""
    path = os.fspath(path)
    if not os.path.exists(path):
        raise BRDFSlicesError("file not found", path)
    if os.path.isdir(path):
        raise BRDFSlicesError("is a folder, not a file", path)
    return path
