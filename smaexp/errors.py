"""Errors a user can cause. The CLI prints each as one line and exits with its ``exit_code``: 2
(a user error), or 1 for :class:`RunFilesError` (the system's doing: a run's files could not be
written).

A traceback reaching the user is always a bug: anything a user can get wrong (a spec, a data
file, a model file, a command-line value) raises a subclass of :class:`SmaexpError` with the
place it happened (file, line, key path) and what was expected.
"""

from __future__ import annotations


class SmaexpError(Exception):
    """Base of every user-facing error.

    ``file``, ``line`` and ``key`` locate the problem; ``message`` says what was expected.
    ``str(err)`` is the one line the CLI prints; ``exit_code`` the command's exit code.
    """

    exit_code = 2

    def __init__(self, message: str, *, file: str | None = None, line: int | None = None,
                 key: str | None = None):
        super().__init__(message)
        self.message = message
        self.file = file
        self.line = line
        self.key = key

    def location(self) -> str:
        parts = []
        if self.file:
            parts.append(f"{self.file}:{self.line}" if self.line else str(self.file))
        if self.key:
            parts.append(self.key)
        return ": ".join(parts)

    def __str__(self) -> str:
        loc = self.location()
        return f"{loc}: {self.message}" if loc else self.message


class SpecError(SmaexpError, ValueError):
    """A spec that cannot be loaded or does not validate; may carry several problems."""

    def __init__(self, message: str = "", *, problems: list[SmaexpError] | None = None, **kw):
        super().__init__(message, **kw)
        self.problems = problems or []

    def lines(self) -> list[str]:
        return [str(p) for p in self.problems] if self.problems else [str(self)]

    def __str__(self) -> str:
        if self.problems:
            return "\n".join(str(p) for p in self.problems)
        return super().__str__()


class DataFileError(SmaexpError, OSError):
    """A dataset, reference table or recorded run that is missing, unreadable or malformed."""


class RunFilesError(SmaexpError, OSError):
    """A run's files could not be written (a full disk) where the run itself could not say so
    in its meta.json: the CLI exits 1, as for any run that failed."""

    exit_code = 1


class ModelFileError(SmaexpError, ValueError):
    """A model file that is missing, corrupt or of the wrong kind."""


class RunNotFound(SmaexpError, LookupError):
    """No run with that id (or prefix) in the data folder."""


class UsageError(SmaexpError, ValueError):
    """A command-line value that does not make sense (bad --set, bad --map, ...)."""


class StreamError(SmaexpError, RuntimeError):
    """A live viewer that cannot be reached or started before the run."""
