"""Typed acceptance failures: a message that is also a kind, so that decisions in the
acceptance path are taken on the kind, never by matching words in the message.

A :class:`Failure` is a ``str`` (the one-line message plan.json, ``verify`` and the report
print, unchanged) that carries ``kind``, one of :data:`KINDS`. No units (messages quote
their own).
"""

from __future__ import annotations

#: Every kind of failure, and what it means.
KINDS = {
    "position": "a count outside a motor's position limits",
    "rate": "a row step moving a motor faster than its rate limit",
    "time": "row times that do not increase (or are not numbers)",
    "start": "the schedule does not start at the robot's start state (home: all zeros at t = 0)",
    "shape": "the shape map could not solve the counts (statics)",
    "limit": "a section length or bend beyond its limit",
    "tension": "a tendon tension above its limit or negative",
    "collision": "a checked configuration penetrates (or has no numeric clearance to) the scene",
    "clearance": "a checked configuration closer to an object than the clearance rule allows",
    "unverifiable": "the motion between rows is too large to check densely",
}

#: Kinds after which the schedule's motion is not checked densely between rows (a jump
#: would need millions of configurations): the clearance is then reported at the rows only.
JUMP_KINDS = frozenset({"rate", "time", "start"})


class Failure(str):
    """A failure message with its kind (``Failure("rate", "motor_3 step 4: ...")``)."""

    kind: str

    def __new__(cls, kind: str, text: str) -> Failure:
        if kind not in KINDS:
            raise ValueError(f"unknown failure kind {kind!r}")
        obj = super().__new__(cls, text)
        obj.kind = kind
        return obj

    def __reduce__(self):
        return (Failure, (self.kind, str(self)))


def kind_of(problem: str) -> str | None:
    """The kind of a problem (None for a plain message, e.g. a method's own words)."""
    return getattr(problem, "kind", None)


def has_kind(problems, kinds) -> bool:
    """Whether any of ``problems`` is a Failure of one of ``kinds``."""
    kinds = {kinds} if isinstance(kinds, str) else set(kinds)
    return any(kind_of(p) in kinds for p in problems)
