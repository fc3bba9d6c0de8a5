"""Planner-side errors. Bad input exits 2; a rejected result (unsafe schedule) exits 1."""


class PlanInputError(ValueError):
    """Bad user input detected by the planner (task, method, options, output folder)."""


class ScheduleRejected(RuntimeError):
    """A trajectory cannot be discretised into a safe schedule (rate or position limit)."""
