"""Errors a user can cause, each rendered as one line with a non-zero exit code.

Every error names the file, the place in it and the fix, so that the command
line can print ``skinwrinkles: error: FILE: PLACE: PROBLEM (fix: FIX)`` and exit
with the class's code instead of a traceback.

Exit codes
----------
0   success
1   internal error (a bug: please report it, with the traceback)
2   bad command line or bad scene file (unknown key, wrong type, value out of range)
3   bad input data (missing, empty or malformed mesh, NaN coordinates, bad indices,
    degenerate triangles, a mapping that folds)
4   refused: the request would need more memory than this machine has (or the disk
    filled up while writing; nothing was moved into the output folder)
130 interrupted (Ctrl-C or SIGTERM); the output folder is left as it was

The errors about a bad value (:class:`UsageError`, :class:`SceneError`,
:class:`MeshError`, :class:`ArgumentError`) are also :class:`ValueError`, so a
library caller can catch the built-in exception.
"""

from __future__ import annotations


class SkinwrinklesError(Exception):
    """Base class of every error caused by the user's input.

    Parameters
    ----------
    problem : str
        What is wrong, in a few words.
    file : str, optional
        The file the problem is in.
    place : str, optional
        Where in the file: a line, a key (``fine.size``), a face or vertex index.
    fix : str, optional
        What to do about it.
    """

    exit_code = 1

    def __init__(self, problem: str, *, file: str | None = None,
                 place: str | None = None, fix: str | None = None) -> None:
        self.problem = problem
        self.file = None if file is None else str(file)
        self.place = place
        self.fix = fix
        super().__init__(self.line())

    def line(self) -> str:
        """The one-line message: ``FILE: PLACE: PROBLEM (fix: FIX)``."""
        parts = [p for p in (self.file, self.place) if p]
        head = ": ".join(parts + [self.problem])
        return f"{head} (fix: {self.fix})" if self.fix else head


class UsageError(SkinwrinklesError, ValueError):
    """A bad command-line argument."""

    exit_code = 2


class SceneError(SkinwrinklesError, ValueError):
    """A scene file with an unknown key, a wrong type or a value out of range."""

    exit_code = 2


class MeshError(SkinwrinklesError, ValueError):
    """A mesh or other input data that cannot be used as it is."""

    exit_code = 3


class ArgumentError(MeshError):
    """A bad argument to a library function: wrong shape, NaN, out of range.

    Raised by the checks of :mod:`skinwrinkles.core.checks` at every public
    entry; ``place`` is the argument's name. Bad input data, as a
    :class:`MeshError` is (exit code 3), and a :class:`ValueError`.
    """


class MappingError(MeshError):
    """A texture-space map that is not one-to-one, or that cannot be computed."""


class ResourceError(SkinwrinklesError):
    """A request refused up front because it would not fit in memory."""

    exit_code = 4


EXIT_INTERRUPTED = 130
