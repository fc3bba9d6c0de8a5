"""Built OCPs kept for reuse (build once, re-solve many times: rockit's repeated_solve). The
caller owns the cache: the CLI one per process, a batch worker one per worker process.
It holds no quantities of its own (the problems are SI throughout).
"""

from __future__ import annotations

from collections import OrderedDict

import numpy as np

from planner.optimal.params import ProblemSettings
from planner.optimal.problem import OCProblem


class ProblemCache:
    """Built OCPs, reused by later plans with the same robot, problem settings and moving set.

    Everything that changes between plans of one such problem (initial state, reference,
    collision slots, penalty, trust region, terminal target, knot step) is a parameter or a
    bound, so a
    built problem is simply re-solved (rockit's repeated_solve pattern). Least recently used
    problems are dropped beyond ``size``.
    """

    def __init__(self, size: int = 2) -> None:
        self.size = size
        self._items: OrderedDict[tuple, OCProblem] = OrderedDict()
        self.hits = 0
        self.builds = 0

    @staticmethod
    def key(model, settings: ProblemSettings, moving: np.ndarray) -> tuple:
        """The robot description's SHA-256, the problem settings themselves and the moving set."""
        return model.robot.sha256(), settings, np.asarray(moving, bool).tobytes()

    def get(self, model, settings: ProblemSettings, moving: np.ndarray) -> tuple[OCProblem, bool]:
        """(problem, built now?)."""
        key = self.key(model, settings, moving)
        if key in self._items:
            self._items.move_to_end(key)
            self.hits += 1
            return self._items[key], False
        problem = OCProblem(model, settings, moving)
        self.builds += 1
        self._items[key] = problem
        while len(self._items) > self.size:
            self._items.popitem(last=False)
        return problem, True
