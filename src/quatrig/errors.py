"""The one exception family of quatrig.

Every error the library raises on purpose is a :class:`QuatrigError`; callers
can catch that one class.  File problems are :class:`FormatError` and carry the
file, the place in it (line/column or a JSON pointer) and what was expected.
"""

from __future__ import annotations

__all__ = ["QuatrigError", "SkeletonError", "FormatError", "QuatError", "RenderError"]


class QuatrigError(Exception):
    """Base class of every error quatrig raises on purpose."""


class QuatError(QuatrigError, ValueError):
    """Bad quaternion input: wrong shape, zero norm, NaN or infinity."""


class SkeletonError(QuatrigError, ValueError):
    """A skeleton that cannot be: cycles, bad parent indices, duplicate names."""


class RenderError(QuatrigError, RuntimeError):
    """No OpenGL context, a video writer missing, or similar."""


class FormatError(QuatrigError, ValueError):
    """A malformed or hostile file.

    Parameters
    ----------
    message : str
        What was expected and what was found.
    path : str, optional
        The file (or ``"<string>"`` for text input).
    line, column : int, optional
        1-based place in a text file.
    pointer : str, optional
        JSON pointer (``/accessors/3``) into a JSON-based file.
    """

    def __init__(
        self,
        message: str,
        path: str | None = None,
        line: int | None = None,
        column: int | None = None,
        pointer: str | None = None,
    ) -> None:
        self.message = message
        self.path = path
        self.line = line
        self.column = column
        self.pointer = pointer
        super().__init__(self._compose())

    def _compose(self) -> str:
        where = self.path or "<input>"
        if self.line is not None:
            where += f":{self.line}"
            if self.column is not None:
                where += f":{self.column}"
        if self.pointer:
            where += f" at {self.pointer}"
        return f"{where}: {self.message}"
