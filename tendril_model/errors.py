"""Errors raised for bad robot input. Messages are one line: file, field, what was expected."""


class RobotInputError(ValueError):
    """A robot description (or robot-side input) is invalid; the message names file and field."""
