"""Planner-side errors. Bad input exits 2; a rejected result (unsafe schedule) exits 1."""


class PlanInputError(ValueError):
    """Bad user input detected by the planner (task, method, options, output folder)."""

