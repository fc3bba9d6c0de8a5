"""Errors and warnings raised by the scenes package."""

from __future__ import annotations


class SceneInputError(ValueError):
    """Bad scene input.  The message is one line naming the file, the field and what was expected."""

    def __init__(self, source: str, field: str, expected: str) -> None:
        self.source = str(source)
        self.field = str(field)
        self.expected = str(expected)
        msg = f"{self.source}: field '{self.field}': {self.expected}"
        super().__init__(" ".join(msg.split()))


class SceneUnitsWarning(UserWarning):
    """The scene's size suggests it was written in other units than declared."""


class SceneFileWarning(UserWarning):
    """Something of a scene file was not used as written (e.g. a sidecar for other mesh bytes)."""
