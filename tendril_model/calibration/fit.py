"""Multi-start bounded least squares for the calibration problem, and the whole calibration.

The fit is ``scipy.optimize.least_squares`` (trust-region reflective) with the exact CasADi
Jacobian of :func:`~tendril_model.calibration.problem.measurement_function`, from several
seeded starts and both handednesses unless one is given. :func:`calibrate` adds the
uncertainty, the identifiability warnings and the hold-out evaluation.

Units: parameter values in display units (mm, deg, s, dimensionless gains, 1/mm); residuals,
RMS values and predicted tips in mm, measurement frame; costs in mm^2.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from tendril_model.calibration.data import CalibrationDataError, Holdout
from tendril_model.calibration.identifiability import (
    Uncertainty,
    bound_warnings,
    handedness_warning,
    identifiability_warnings,
    uncertainty,
)
from tendril_model.calibration.problem import CalibrationProblem

BEST_RTOL = 1e-6             # starts within this relative cost of the best "reached" it


# ----------------------------------------------------------------------------------------
# one fit, many starts


PRIOR_NOISE_MM = 1.0        # tip noise a prior is weighed against, mm per coordinate


def prior_rows(problem: CalibrationProblem, values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Penalty rows of the free parameters' Gaussian priors: residuals ``(v - mean) / sd`` times
    ``PRIOR_NOISE_MM`` and their Jacobian (k, n_free)."""
    free = [p for p in problem.parameters if p.free]
    rows = [(i, p) for i, p in enumerate(free) if p.prior is not None]
    r = np.array([PRIOR_NOISE_MM * (values[problem.parameters.index(p)] - p.prior[0]) / p.prior[1]
                  for _, p in rows])
    J = np.zeros((len(rows), len(free)))
    for k, (i, p) in enumerate(rows):
        J[k, i] = PRIOR_NOISE_MM / p.prior[1]
    return r.reshape(-1), J


class _Objective:
    """Residuals (mm) and Jacobian on the rows of ``mask`` for the free parameters; caches the
    last evaluation (scipy asks for the residual and the Jacobian at the same point)."""

    def __init__(self, problem: CalibrationProblem, mask: np.ndarray, handedness: str) -> None:
        self.problem, self.mask, self.handedness = problem, mask, handedness
        self.free = np.flatnonzero(problem.free)
        self.values = problem.start_values()
        self._x: np.ndarray | None = None

    def full(self, x: np.ndarray) -> np.ndarray:
        v = self.values.copy()
        v[self.free] = x
        return v

    def _eval(self, x: np.ndarray) -> None:
        if self._x is None or not np.array_equal(x, self._x):
            m, J = self.problem.evaluate(self.full(x), self.handedness)
            r_p, J_p = prior_rows(self.problem, self.full(x))
            self._r = np.concatenate([(m - self.problem.data.tip_mm)[self.mask].ravel(), r_p])
            self._J = np.vstack([J[self.mask][:, :, self.free].reshape(-1, len(self.free)), J_p])
            self._x = np.array(x, copy=True)

    def residual(self, x: np.ndarray) -> np.ndarray:
        self._eval(x)
        return self._r

    def jacobian(self, x: np.ndarray) -> np.ndarray:
        self._eval(x)
        return self._J


@dataclass(frozen=True)
class StartResult:
    """One start of the multi-start: its start point and where it ended (display units)."""

    index: int
    handedness: str
    start: np.ndarray
    values: np.ndarray
    cost: float              # 0.5 * sum of squared residuals, mm^2
    rms_mm: float            # sqrt(mean squared residual over all coordinates)
    status: int
    nfev: int
    message: str


def _centre_offsets(problem: CalibrationProblem, values: np.ndarray, mask: np.ndarray, handedness: str) -> None:
    """Set free x/y/z offsets so the mean residual on ``mask`` is zero (they enter linearly)."""
    names = problem.names
    idx = [names.index(n) for n in ("frame.x_mm", "frame.y_mm", "frame.z_mm")]
    m = problem.predict(values, handedness)
    shift = (problem.data.tip_mm[mask] - m[mask]).mean(axis=0)
    for axis, i in enumerate(idx):
        p = problem.parameters[i]
        if p.free:
            values[i] = float(np.clip(values[i] + shift[axis], p.lower, p.upper))


def start_points(problem: CalibrationProblem, n_starts: int, seed: int) -> list[np.ndarray]:
    """Start 0: the base robot's values (and any --fix values). Starts 1..: free parameters
    uniform within their bounds (seeded), the yaw spread evenly over the circle."""
    rng = np.random.default_rng(seed)
    base = problem.start_values()
    lo, hi = problem.bounds()
    free = problem.free
    yaw = problem.names.index("frame.yaw_deg")
    starts = [base.copy()]
    for k in range(1, n_starts):
        v = base.copy()
        draw = rng.uniform(lo, hi)
        v[free] = draw[free]
        if free[yaw]:
            v[yaw] = (base[yaw] + 360.0 * k / n_starts + rng.uniform(-0.5, 0.5) * 360.0 / n_starts + 180.0) % 360.0
            v[yaw] -= 180.0
        starts.append(v)
    return starts


def solve_start(problem: CalibrationProblem, start: np.ndarray, mask: np.ndarray, handedness: str,
                index: int = 0) -> StartResult:
    """Bounded least squares from one start on the rows of ``mask``."""
    values = start.copy()
    _centre_offsets(problem, values, mask, handedness)
    obj = _Objective(problem, mask, handedness)
    lo, hi = problem.bounds()
    free = obj.free
    if free.size == 0:
        r = obj.residual(np.zeros(0))
        cost = 0.5 * float(r @ r)
        return StartResult(index, handedness, start, values, cost, math.sqrt(2 * cost / r.size), 1, 1, "no free")
    # scipy.optimize loads here, not at module level: it adds 0.4 s to every ``tendril``
    # command, since the CLI imports this package to register ``calibrate``.
    from scipy.optimize import least_squares

    x0 = np.clip(values[free], lo[free], hi[free])
    sol = least_squares(obj.residual, x0, jac=obj.jacobian, bounds=(lo[free], hi[free]), method="trf",
                        x_scale="jac", ftol=1e-12, xtol=1e-12, gtol=1e-10, max_nfev=400)
    out = obj.full(sol.x)
    cost = float(sol.cost)
    return StartResult(index, handedness, start, out, cost, math.sqrt(2 * cost / sol.fun.size), int(sol.status),
                       int(sol.nfev), str(sol.message))


def multi_start(problem: CalibrationProblem, mask: np.ndarray, n_starts: int, seed: int) -> list[StartResult]:
    """Every start for every handedness allowed; sorted as run (use :func:`best_start`)."""
    results = []
    for k, start in enumerate(start_points(problem, n_starts, seed)):
        for hand in problem.handednesses():
            results.append(solve_start(problem, start, mask, hand, index=k))
    return results


def best_start(results: list[StartResult]) -> tuple[StartResult, int]:
    """The lowest-cost start and how many starts reached it (within a relative 1e-6)."""
    best = min(results, key=lambda r: (r.cost, r.index))
    reached = sum(r.cost <= best.cost * (1 + BEST_RTOL) + 1e-12 for r in results)
    return best, reached


# ----------------------------------------------------------------------------------------
# the whole calibration


@dataclass
class FoldResult:
    """One cross-validation fold (kfold) or the single hold-out block (rows)."""

    rows: tuple[int, int]            # 1-based first and last held-out row
    values: np.ndarray
    handedness: str
    rms_mm: np.ndarray               # (3,) on the held-out rows


@dataclass
class CalibrationResult:
    """The fitted parameters (display units) and everything the report and the plot need."""

    problem: CalibrationProblem
    holdout: Holdout
    values: np.ndarray
    handedness: str
    starts: list[StartResult]
    n_at_best: int
    uncertainty: Uncertainty
    standard_errors: np.ndarray      # (n_params,), nan for fixed parameters
    predicted_mm: np.ndarray         # (n, 3) final fit, every row
    holdout_predicted_mm: np.ndarray | None  # (n, 3): held-out rows (cross-validated for kfold), nan elsewhere
    fit_mask: np.ndarray
    holdout_mask: np.ndarray
    rms_fit_mm: np.ndarray
    rms_holdout_mm: np.ndarray | None
    folds: list[FoldResult]
    warnings: list[str]
    notes: list[str]
    other_handedness_cost: float | None
    comparison: dict[str, CalibrationResult] = field(default_factory=dict)   # by model, set by the CLI
    forward_mm: np.ndarray | None = None   # (n, 3) forward-chaining predictions (NaN where none), set by auto
    regularised: list[dict] = field(default_factory=list)   # parameters given a prior or fixed (regularise.py)
    trade_offs: dict[str, object] = field(default_factory=dict)  # the variants tried and their CV, mm
    label: str = ""          # the candidate's name in --model auto (e.g. "compression+timing"); "" = the model

    @property
    def name(self) -> str:
        """The candidate's name: its ``label``, else the model kind."""
        return self.label or self.problem.model_kind

    def value(self, name: str) -> float:
        return float(self.values[self.problem.names.index(name)])

    def standard_error(self, name: str) -> float:
        return float(self.standard_errors[self.problem.names.index(name)])


def rms(residual: np.ndarray) -> np.ndarray:
    """RMS per axis (3,) of (k, 3) residuals, mm."""
    return np.sqrt(np.mean(np.asarray(residual) ** 2, axis=0))


def _check_rows(problem: CalibrationProblem, n_fit: int, what: str) -> None:
    n_free = int(problem.free.sum())
    if n_fit < n_free:
        raise CalibrationDataError(f"{problem.data.source}: {n_fit} rows to fit{what} but {n_free} free parameters; "
                                   f"expected at least as many rows as free parameters (fix some with --fix or "
                                   f"measure more rows)")


def _wrap_yaw(problem: CalibrationProblem, values: np.ndarray) -> np.ndarray:
    v = values.copy()
    i = problem.names.index("frame.yaw_deg")
    v[i] = -((-v[i] + 180.0) % 360.0 - 180.0)  # into (-180, 180]
    return v


def _fold_fits(problem: CalibrationProblem, holdout: Holdout, n_starts: int, seed: int,
               pred: np.ndarray) -> list[FoldResult]:
    folds = []
    for mask in holdout.folds:
        best, _ = best_start(multi_start(problem, ~mask, n_starts, seed))
        p = problem.predict(best.values, best.handedness)
        pred[mask] = p[mask]
        rows = np.flatnonzero(mask) + 1
        folds.append(FoldResult((int(rows[0]), int(rows[-1])), best.values, best.handedness,
                                rms(p[mask] - problem.data.tip_mm[mask])))
    return folds


def calibrate(problem: CalibrationProblem, holdout: Holdout, n_starts: int = 8, seed: int = 0) -> CalibrationResult:
    """Fit, estimate uncertainty, check identifiability and evaluate the hold-out.

    ``rows:A-B``: the fit uses the other rows; the held-out RMS is its error on rows A-B.
    ``kfold:K``: the final parameters come from a fit on every row; the held-out RMS is the
    cross-validated one (each contiguous block predicted by a fit, with the same multi-start,
    on the other blocks). Commanded pay-outs of every row stay available to the
    interpolation (they are inputs, not measurements).
    """
    if n_starts < 1:
        raise CalibrationDataError(f"--starts {n_starts}: expected a positive number of starts")
    data = problem.data
    fit_mask = holdout.fit_mask(data.n)
    _check_rows(problem, int(fit_mask.sum()), "")
    if holdout.kind == "kfold":
        _check_rows(problem, int(min((~f).sum() for f in holdout.folds)), f" in a fold of {holdout.spec}")
    starts = multi_start(problem, fit_mask, n_starts, seed)
    best, reached = best_start(starts)
    values = _wrap_yaw(problem, best.values)
    m, J = problem.evaluate(values, best.handedness)
    free = problem.free
    r_p, J_p = prior_rows(problem, values)
    J_fit = np.vstack([J[fit_mask][:, :, free].reshape(-1, int(free.sum())), J_p])
    r_fit = np.concatenate([(m - data.tip_mm)[fit_mask].ravel(), r_p])
    unc = uncertainty(J_fit, r_fit, [p.name for p in problem.parameters if p.free])
    se = np.full(len(problem.parameters), np.nan)
    se[free] = unc.standard_errors
    lower, upper = problem.bounds()
    warnings = identifiability_warnings(unc, (upper - lower)[free]) + bound_warnings(problem, values)
    others = [r.cost for r in starts if r.handedness != best.handedness]
    other = min(others) if others else None
    warnings += [w for w in [handedness_warning(best.handedness, best.cost, other)] if w]
    if best.status <= 0:
        warnings.append(f"the best start stopped before converging ({best.message})")
    holdout_mask, hold_pred, folds = _holdout_evaluation(problem, holdout, values, best.handedness, m,
                                                         n_starts, seed)
    rms_hold = None if hold_pred is None else rms(hold_pred[holdout_mask] - data.tip_mm[holdout_mask])
    return CalibrationResult(problem=problem, holdout=holdout, values=values, handedness=best.handedness,
                             starts=starts, n_at_best=reached, uncertainty=unc, standard_errors=se,
                             predicted_mm=m, holdout_predicted_mm=hold_pred, fit_mask=fit_mask,
                             holdout_mask=holdout_mask, rms_fit_mm=rms((m - data.tip_mm)[fit_mask]),
                             rms_holdout_mm=rms_hold, folds=folds, warnings=warnings, notes=list(problem.notes),
                             other_handedness_cost=other)


def _holdout_evaluation(problem: CalibrationProblem, holdout: Holdout, values: np.ndarray, handedness: str,
                        predicted_mm: np.ndarray, n_starts: int, seed: int,
                        ) -> tuple[np.ndarray, np.ndarray | None, list[FoldResult]]:
    """Held-out mask (n,), held-out prediction (n, 3, mm; NaN elsewhere; ``None`` without a
    hold-out) and the folds: the final fit's own prediction for ``rows``, fold fits for ``kfold``."""
    n = problem.data.n
    if holdout.kind == "none":
        return np.zeros(n, dtype=bool), None, []
    mask = np.any(np.vstack(holdout.folds), axis=0)
    hold_pred = np.full((n, 3), np.nan)
    if holdout.kind != "rows":
        return mask, hold_pred, _fold_fits(problem, holdout, n_starts, seed, hold_pred)
    hold_pred[mask] = predicted_mm[mask]
    rows = np.flatnonzero(mask) + 1
    fold = FoldResult((int(rows[0]), int(rows[-1])), values, handedness,
                      rms(predicted_mm[mask] - problem.data.tip_mm[mask]))
    return mask, hold_pred, [fold]


def forward_chain(problem: CalibrationProblem, k: int, n_starts: int, seed: int) -> np.ndarray:
    """Forward-chaining predictions (n, 3, mm; NaN where none): the rows split into ``k``
    contiguous blocks in time; block b+1 predicted by a fit on blocks 1..b, from the first b
    whose rows number at least the free parameters (earlier blocks are not predicted)."""
    n = problem.data.n
    blocks = [b for b in np.array_split(np.arange(n), k) if b.size]
    pred = np.full((n, 3), np.nan)
    n_free = int(problem.free.sum())
    for b in range(1, len(blocks)):
        train = np.zeros(n, dtype=bool)
        train[np.concatenate(blocks[:b])] = True
        if train.sum() < n_free:
            continue
        best, _ = best_start(multi_start(problem, train, n_starts, seed))
        pred[blocks[b]] = problem.predict(best.values, best.handedness)[blocks[b]]
    return pred


TIE_MM = 0.01   # blocked-CV totals within this (mm) are a tie; the smaller parameterisation wins it
SIMPLER = {"fixed": 0, "prior": 1, "plain": 2}


def calibrate_judged(problem: CalibrationProblem, holdout: Holdout, n_starts: int = 8,
                     seed: int = 0) -> CalibrationResult:
    """:func:`calibrate`, then each parameter that trades off (|correlation| above
    CORRELATION_WARN) and has a physical prior tried, one after the other in parameter order,
    as fitted, with its prior, and fixed at the prior's mean; for each the variant with the
    smallest blocked-CV error (root sum of squares of the per-axis RMS) is kept, a tie within
    :data:`TIE_MM` going to the smaller parameterisation (fixed, then prior)
    (:mod:`tendril_model.calibration.regularise`). Without blocked CV (``holdout.kind !=
    "kfold"``) the plain fit is kept, with a note."""
    from tendril_model.calibration.regularise import cv_total, traded_pairs, treatments, variant

    plain = calibrate(problem, holdout, n_starts=n_starts, seed=seed)
    pairs = traded_pairs(plain.uncertainty.free_names, plain.uncertainty.correlation)
    items, untreated = treatments(problem, pairs)
    record: dict[str, object] = {"pairs": [{"a": a, "b": b, "correlation": round(c, 4)} for a, b, c in pairs],
                                 "untreated": untreated, "steps": []}
    plain.trade_offs = record
    if not items:
        return plain
    if holdout.kind != "kfold":
        verb = "trades" if len(items) == 1 else "trade"
        plain.notes.append(f"{', '.join(t.parameter for t in items)} {verb} off against other parameters; the "
                           f"priors that would handle it are judged by blocked CV only (give --holdout kfold:K or "
                           f"use --model auto): plain fit kept")
        return plain
    best, kept, done, lines = plain, {}, [], []
    for item in items:
        tried = {"plain": best}
        for how in ("prior", "fixed"):
            trial = problem
            for t, h in [*kept.items(), (item, how)]:
                trial = variant(trial, [t], h)
            tried[how] = calibrate(trial, holdout, n_starts=n_starts, seed=seed)
        totals = {k: cv_total(r.rms_holdout_mm) for k, r in tried.items()}
        low = min(totals.values())
        how = min((k for k in tried if totals[k] <= low + TIE_MM), key=SIMPLER.__getitem__)
        done.append({"parameter": item.parameter, "chosen": how,
                     "cv_rms_mm": {k: [round(float(x), 4) for x in r.rms_holdout_mm] for k, r in tried.items()}})
        best = tried[how]
        if how != "plain":
            kept[item] = how
        lines.append(f"trade-off: {item.parameter} " + {"plain": "kept as fitted", "prior": "given its prior",
                          "fixed": "fixed at its prior's mean"}[how] + " (blocked CV, root sum of squares per axis: "
                          + ", ".join(f"{k} {v:.3f} mm" for k, v in totals.items()) + ")")
    record["steps"] = done
    best.trade_offs = record
    best.regularised = [t.as_dict(h) for t, h in kept.items()]
    best.notes += lines
    return best
