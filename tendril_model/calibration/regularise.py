"""Parameters the data cannot tell apart: physical priors or fixing, chosen by blocked CV.

After a fit, every pair of free parameters whose correlation exceeds
:data:`~tendril_model.calibration.identifiability.CORRELATION_WARN` is a trade-off. A member
with a physical prior (:func:`physical_prior`) gets one of two treatments:

* ``prior``: a Gaussian penalty row ``(v - mean) / sd`` (weighed against 1 mm of tip noise,
  :data:`~tendril_model.calibration.fit.PRIOR_NOISE_MM`);
* ``fixed``: the parameter fixed at the prior's mean (one parameter fewer).

Each variant is fitted and cross-validated like the plain fit; the one with the smallest
blocked-CV error (root sum of squares of the per-axis RMS) is kept, the plain fit when it is
not beaten. The choice needs blocked CV (``--holdout kfold:K``, or ``--model auto``); with any
other hold-out the plain fit is kept and a note says so (a choice made on the held-out rows
would make their error a fit error).

Units: parameter values and prior means / standard deviations in display units (mm, deg,
dimensionless gains); RMS values in mm, measurement frame.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from tendril_model.calibration.identifiability import CORRELATION_WARN
from tendril_model.calibration.problem import CalibrationProblem, Parameter

EXTENSION_GAIN_SD = 0.25   # ASSUMED: a section extends as its geometry says (gain 1) to +- 25 %
ZERO_LENGTH_SD_MM = 2.0    # ASSUMED: a section's length at the zero reference, measured by hand, +- 2 mm


def physical_prior(problem: CalibrationProblem, p: Parameter) -> tuple[float, float, str] | None:
    """(mean, sd, source) of a parameter's physical prior in display units, or ``None``.

    * ``<section>.extension_gain``: the design value 1 (extension as the geometry says), sd
      :data:`EXTENSION_GAIN_SD` (ASSUMED);
    * ``<section>.zero_length_mm``: the robot file's value, sd :data:`ZERO_LENGTH_SD_MM` (ASSUMED,
      the accuracy of measuring a section's length by hand).

    Frame offsets, the yaw, bending gains and the compression coefficient have none: the data
    are their only source.
    """
    section, _, field = p.name.partition(".")
    names = [s.name for s in problem.robot.sections]
    if section not in names:
        return None
    sec = problem.robot.sections[names.index(section)]
    if field == "extension_gain":
        return 1.0, EXTENSION_GAIN_SD, "design value (extension as the geometry says), sd ASSUMED"
    if field == "zero_length_mm":
        return (round(sec.calibration.zero_length_m * 1e3, 9), ZERO_LENGTH_SD_MM,
                f"{problem.robot.source}: {p.name}, sd ASSUMED (measured by hand)")
    return None


def traded_pairs(free_names: list[str], correlation: np.ndarray) -> list[tuple[str, str, float]]:
    """Pairs (name, name, correlation) of free parameters with |correlation| above
    :data:`CORRELATION_WARN`, in parameter order."""
    out = []
    for i in range(len(free_names)):
        for j in range(i + 1, len(free_names)):
            c = correlation[i, j]
            if np.isfinite(c) and abs(c) > CORRELATION_WARN:
                out.append((free_names[i], free_names[j], float(c)))
    return out


@dataclass(frozen=True)
class Treatment:
    """One parameter given a prior or fixed, and the trade-off that asked for it."""

    parameter: str
    mean: float
    sd: float
    source: str
    partners: tuple[tuple[str, float], ...]     # (other parameter, correlation)

    def as_dict(self, how: str) -> dict[str, object]:
        return {"parameter": self.parameter, "how": how, "mean": self.mean,
                "sd": None if how == "fixed" else self.sd, "source": self.source,
                "trades_off_with": [{"parameter": n, "correlation": round(c, 4)} for n, c in self.partners]}


def treatments(problem: CalibrationProblem, pairs: list[tuple[str, str, float]]) -> tuple[list[Treatment], list[str]]:
    """The members of the traded pairs with a physical prior (and none already), and a line
    for each pair with no such member (left as it is)."""
    by_name = {p.name: p for p in problem.parameters}
    chosen: dict[str, list[tuple[str, float]]] = {}
    untreated = []
    for a, b, c in pairs:
        members = [n for n in (a, b) if by_name[n].prior is None and physical_prior(problem, by_name[n])]
        for n in members:
            chosen.setdefault(n, []).append((b if n == a else a, c))
        if not members:
            untreated.append(f"{a} ~ {b} ({c:+.3f}): neither has a physical prior; left to the data")
    out = []
    for name in [p.name for p in problem.parameters if p.name in chosen]:
        mean, sd, src = physical_prior(problem, by_name[name])
        out.append(Treatment(name, mean, sd, src, tuple(chosen[name])))
    return out, untreated


def variant(problem: CalibrationProblem, items: list[Treatment], how: str) -> CalibrationProblem:
    """The problem with ``items`` given their prior (``how="prior"``) or fixed at its mean."""
    by = {t.parameter: t for t in items}
    params = []
    for p in problem.parameters:
        t = by.get(p.name)
        if t is None:
            params.append(p)
        elif how == "prior":
            params.append(replace(p, prior=(t.mean, t.sd), prior_source=t.source,
                                  value=float(np.clip(p.value, p.lower, p.upper)), status="free (prior)"))
        else:
            params.append(replace(p, free=False, value=float(np.clip(t.mean, p.lower, p.upper)),
                                  status="fixed (trade-off)"))
    return replace(problem, parameters=params, notes=list(problem.notes))


def cv_total(rms_xyz: np.ndarray | None) -> float:
    """Root sum of squares of the per-axis CV RMS (mm); inf without one."""
    return math.inf if rms_xyz is None else math.sqrt(float(np.sum(np.square(rms_xyz))))
