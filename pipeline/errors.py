"""The one error family of jumplab.

Every problem caused by the user's input (a file, a manifest, a command-line value) is raised
as :class:`JumplabError`. Its ``str()`` is one sentence naming the file, the place in it and
what was expected; the CLI prints it and exits with status 2, never a traceback.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any


class JumplabError(Exception):
    """Bad input or an impossible request, described for a person.

    Parameters
    ----------
    problem
        What is wrong and what was expected, e.g. ``"expected 32 joints, found 25"``.
    path
        The file or folder concerned, if any.
    where
        The place in it: ``"line 12"``, ``"frame 301"``, ``"t = 3.52 s"``, ``"field mass_kg"``.
    """

    def __init__(self, problem: str, *, path: str | Path | None = None, where: str | None = None):
        self.problem = problem.rstrip(".")
        self.path = None if path is None else Path(path)
        self.where = where
        super().__init__(str(self))

    def __str__(self) -> str:
        head = ""
        if self.path is not None:
            head = f"{self.path}"
            if self.where:
                head += f", {self.where}"
            head += ": "
        elif self.where:
            head = f"{self.where}: "
        return f"{head}{self.problem}."


def quote(value: Any, limit: int = 80) -> str:
    """``repr(value)``, cut to about ``limit`` characters: an error sentence quotes a bad
    value, never a whole 50 MB cell."""
    text = repr(value)
    return text if len(text) <= limit else f"{text[: limit - 20]}... ({len(text)} characters)"
