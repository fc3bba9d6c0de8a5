"""Fitting the calibration layer (model.md section 9) to measured tip positions.

Measurement model (docs/calibration.md), for data row i at time t_i::

    m_i = o + Rz(yaw) Rx(tilt_x) Ry(tilt_y) H p(payout(t_i - tau), cal)

* ``p`` (robot base frame) is :meth:`TendrilModel.calibrated_tip_function` of the tendon
  pay-out (tendon order, relative to the zero reference) and the 12 calibration values;
* ``H = diag(1, +-1, 1)`` is the handedness of the measurement frame (left-handed: y mirrored);
* ``o`` is the robot base origin in the measurement frame, ``tau`` the time offset;
* ``payout(t)`` interpolates the commanded pay-out linearly in the file's own samples,
  clamped at the ends (only with a time offset; at ``tau = 0`` it is the row itself).

Units: parameters are handled in their display units (mm, deg, s, dimensionless gains,
1/mm for the gain slope), named after them (``middle.zero_length_mm``, ``frame.yaw_deg``);
the CasADi model takes SI (m, rad). Residuals and RMS values are in mm.

The fit is bounded nonlinear least squares (``scipy.optimize.least_squares``, trust-region
reflective) with the exact CasADi Jacobian, from several seeded starts (and both
handednesses unless one is given). Imports nothing from ``planner`` or ``scenes``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import casadi as ca
import numpy as np
from scipy.optimize import least_squares

from tendril_model.actuation import Actuation
from tendril_model.calibration.data import CalibrationDataError, Holdout, Measurements
from tendril_model.description import RobotDescription
from tendril_model.kinematics import NQ, TendrilModel

DEG = math.pi / 180.0
N_CAL = 12
N_THETA = N_CAL + 6          # cal (12), yaw, tilt_x, tilt_y (rad), x, y, z (m)
YAW, TILT_X, TILT_Y, OFF_X, OFF_Y, OFF_Z = range(N_CAL, N_THETA)
HANDEDNESS = {"right": 1.0, "left": -1.0}
CORRELATION_WARN = 0.95      # |correlation| above which a pair is reported
SINGULAR_WARN = 0.02         # normalised singular value below which a combination is reported
BEST_RTOL = 1e-6             # starts within this relative cost of the best "reached" it


class CalibrationResultError(RuntimeError):
    """The fit ran but its result cannot be used (e.g. the fitted robot is invalid): exit 1."""


# ----------------------------------------------------------------------------------------
# parameters


@dataclass(frozen=True)
class Parameter:
    """One calibration parameter, in display units (``unit``); ``si`` converts to SI.

    ``theta_index`` is its place in the SI vector of :func:`measurement_function` (``None``
    for the time offset, which acts on the interpolation instead). ``value`` is the start
    value when free and the value used when fixed.
    """

    name: str
    unit: str
    si: float
    lower: float
    upper: float
    value: float
    free: bool
    theta_index: int | None
    description: str
    status: str = ""         # "free", "fixed (default)", "fixed (section did not move)", "fixed (--fix)"
    user_value: bool = False  # value given on the command line (written to the robot file)


def _section_parameters(robot: RobotDescription, moving: dict[str, bool]) -> list[Parameter]:
    out = []
    for j, sec in enumerate(robot.sections):
        cal = sec.calibration
        move = moving[sec.name]
        free_status = "free" if move else "fixed (section did not move)"
        fixed_status = "fixed (default)" if move else "fixed (section did not move)"
        g_lo = 0.1
        out.append(Parameter(f"{sec.name}.bending_gain", "", 1.0, g_lo, 3.0, cal.bending_gain, move, 4 * j + 1,
                             f"{sec.name}: bend shown / geometric bend at the zero-reference length",
                             free_status))
        if not sec.extensible:
            continue
        span_mm = round((sec.length_max_m - sec.length_min_m) * 1e3, 9)
        out.append(Parameter(f"{sec.name}.bending_gain_per_mm", "1/mm", 1e3, -1.0 / span_mm, 1.0 / span_mm,
                             cal.bending_gain_slope_per_m * 1e-3, False, 4 * j + 2,
                             f"{sec.name}: change of the bending gain per mm of section length", fixed_status))
        out.append(Parameter(f"{sec.name}.extension_gain", "", 1.0, 0.05, 3.0, cal.extension_gain, move, 4 * j,
                             f"{sec.name}: extension shown / geometric extension from the zero reference",
                             free_status))
        out.append(Parameter(f"{sec.name}.zero_length_mm", "mm", 1e-3, round(sec.length_min_m * 1e3, 9),
                             round(sec.length_max_m * 1e3, 9), round(cal.zero_length_m * 1e3, 9), move, 4 * j + 3,
                             f"{sec.name}: section length at the zero reference", free_status))
    return out


def _frame_parameters(duration_s: float) -> list[Parameter]:
    t_max = 0.1 * duration_s
    return [
        Parameter("frame.yaw_deg", "deg", DEG, -360.0, 360.0, 0.0, True, YAW,
                  "rotation of the robot frame about the measurement z axis (reported in (-180, 180])", "free"),
        Parameter("frame.tilt_x_deg", "deg", DEG, -10.0, 10.0, 0.0, False, TILT_X,
                  "tilt of the robot base axis about the measurement x axis", "fixed (default)"),
        Parameter("frame.tilt_y_deg", "deg", DEG, -10.0, 10.0, 0.0, False, TILT_Y,
                  "tilt of the robot base axis about the y axis", "fixed (default)"),
        Parameter("frame.x_mm", "mm", 1e-3, -1e4, 1e4, 0.0, True, OFF_X,
                  "robot base origin in the measurement frame, x", "free"),
        Parameter("frame.y_mm", "mm", 1e-3, -1e4, 1e4, 0.0, True, OFF_Y,
                  "robot base origin in the measurement frame, y", "free"),
        Parameter("frame.z_mm", "mm", 1e-3, -1e4, 1e4, 0.0, True, OFF_Z,
                  "robot base origin in the measurement frame, z", "free"),
        Parameter("time_offset_s", "s", 1.0, -t_max, t_max, 0.0, False, None,
                  "measurement clock minus command clock: tip at t matches the command at t - offset",
                  "fixed (default)"),
    ]


def moving_sections(robot: RobotDescription, data: Measurements) -> dict[str, bool]:
    """Per section: does any of its own motors' columns vary? (Coupling is not counted.)"""
    moving = data.moving_motors()
    return {s.name: bool(any(moving[m] for m in s.motors)) for s in robot.sections}


def default_parameters(robot: RobotDescription, data: Measurements) -> tuple[list[Parameter], list[str]]:
    """The parameter set with its default free/fixed status, and notes on what was fixed."""
    moving = moving_sections(robot, data)
    notes = [f"{name}: none of its motors moved; its calibration parameters are fixed at the base robot's "
             f"values (free them with --free if the data excites it through coupling)"
             for name, move in moving.items() if not move]
    duration = float(data.t_s[-1] - data.t_s[0])
    return _section_parameters(robot, moving) + _frame_parameters(duration), notes


def _split_names(items: list[str] | None) -> list[str]:
    return [x.strip() for item in items or [] for x in item.split(",") if x.strip()]


def apply_options(params: list[Parameter], free: list[str] | None = None, fix: list[str] | None = None,
                  start: list[str] | None = None) -> list[Parameter]:
    """Apply ``--free NAME[,NAME]``, ``--fix NAME[=VALUE][,...]`` and ``--start NAME=VALUE[,...]``.

    Values are in display units. ``--start`` changes the value start 0 begins from (and the
    centre the yaw of the other starts is spread around) without fixing the parameter.
    """
    by_name = {p.name: i for i, p in enumerate(params)}
    out = list(params)
    known = ", ".join(p.name for p in params)

    def index(opt: str, name: str) -> int:
        if name not in by_name:
            raise CalibrationDataError(f"{opt} {name!r}: unknown parameter; expected one of {known}")
        return by_name[name]

    for item in _split_names(start):
        name, eq, text = item.partition("=")
        i = index("--start", name.strip())
        p = out[i]
        if not eq:
            raise CalibrationDataError(f"--start {item!r}: expected NAME=VALUE")
        out[i] = replace(p, value=_option_value("--start", item, p, text))
    freed = _split_names(free)
    for name in freed:
        i = index("--free", name)
        out[i] = replace(out[i], free=True, status="free")
    for item in _split_names(fix):
        name, eq, text = item.partition("=")
        name = name.strip()
        i = index("--fix", name)
        if name in freed:
            raise CalibrationDataError(f"--fix {name!r}: also given to --free; expected each parameter once")
        p = out[i]
        value = _option_value("--fix", item, p, text) if eq else p.value
        out[i] = replace(p, free=False, value=value, status="fixed (--fix)", user_value=bool(eq))
    return out


def _option_value(opt: str, item: str, p: Parameter, text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise CalibrationDataError(f"{opt} {item!r}: expected NAME=VALUE with a number in "
                                   f"{p.unit or 'dimensionless units'}, got {text!r}") from None
    if not (math.isfinite(value) and p.lower <= value <= p.upper):
        raise CalibrationDataError(f"{opt} {item!r}: expected a value within [{p.lower:g}, {p.upper:g}] "
                                   f"{p.unit}".rstrip())
    return value


# ----------------------------------------------------------------------------------------
# the measurement model


def _rot_x(a: ca.SX) -> ca.SX:
    c, s = ca.cos(a), ca.sin(a)
    return ca.vertcat(ca.horzcat(1, 0, 0), ca.horzcat(0, c, -s), ca.horzcat(0, s, c))


def _rot_y(a: ca.SX) -> ca.SX:
    c, s = ca.cos(a), ca.sin(a)
    return ca.vertcat(ca.horzcat(c, 0, s), ca.horzcat(0, 1, 0), ca.horzcat(-s, 0, c))


def _rot_z(a: ca.SX) -> ca.SX:
    c, s = ca.cos(a), ca.sin(a)
    return ca.vertcat(ca.horzcat(c, -s, 0), ca.horzcat(s, c, 0), ca.horzcat(0, 0, 1))


def measurement_function(model: TendrilModel) -> ca.Function:
    """``measured_tip(payout (9, tendon order, m), theta (18, SI), mirror (+-1)) -> (m, dm/dtheta, dm/dpayout)``.

    ``m`` (3) is the predicted tip in the measurement frame in mm; ``theta`` is the 12
    calibration values (:data:`~tendril_model.kinematics.CALIBRATION_FIELDS` per section)
    followed by yaw, tilt_x, tilt_y (rad) and the offset x, y, z (m). The Jacobians are exact
    (CasADi), in mm per SI unit.
    """
    payout = ca.SX.sym("payout", NQ)
    theta = ca.SX.sym("theta", N_THETA)
    mirror = ca.SX.sym("mirror")
    p, _q = model.calibrated_tip_function()(payout, theta[:N_CAL])
    R = _rot_z(theta[YAW]) @ _rot_x(theta[TILT_X]) @ _rot_y(theta[TILT_Y])
    handed = ca.vertcat(p[0], mirror * p[1], p[2])
    m = 1e3 * (theta[OFF_X:OFF_Z + 1] + R @ handed)
    return ca.Function("measured_tip", [payout, theta, mirror],
                       [m, ca.densify(ca.jacobian(m, theta)), ca.densify(ca.jacobian(m, payout))],
                       ["payout", "theta", "mirror"], ["m", "dm_dtheta", "dm_dpayout"])


def interpolate_payout(t: np.ndarray, payout: np.ndarray, times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pay-out (n, 9) at ``times`` by linear interpolation in (t, payout), clamped at the ends,
    and its time derivative (n, 9; m/s): the segment slope, 0 outside the data, the mean of
    the two neighbouring slopes exactly at an interior sample."""
    t = np.asarray(t, dtype=float)
    seg = np.diff(payout, axis=0) / np.diff(t)[:, None]
    idx = np.clip(np.searchsorted(t, times, side="right") - 1, 0, len(t) - 2)
    w = np.clip((times - t[idx]) / (t[idx + 1] - t[idx]), 0.0, 1.0)
    at = payout[idx] + w[:, None] * (payout[idx + 1] - payout[idx])
    slope = seg[idx].copy()
    slope[(times < t[0]) | (times > t[-1])] = 0.0
    knot = (times == t[idx]) & (idx > 0)
    slope[knot] = 0.5 * (seg[idx[knot]] + seg[idx[knot] - 1])
    return at, slope


@dataclass
class CalibrationProblem:
    """Everything one fit needs: robot, data (with pay-out in tendon order, m) and parameters."""

    robot: RobotDescription
    data: Measurements
    parameters: list[Parameter]
    handedness: str = "auto"
    notes: list[str] = field(default_factory=list)

    def __post_init__(self) -> None:
        if self.handedness not in ("auto", *HANDEDNESS):
            raise CalibrationDataError(f"--handedness {self.handedness!r}: expected right, left or auto")
        self.model = TendrilModel(self.robot)
        self.function = measurement_function(self.model)
        act = Actuation(self.model)
        self.payout_tendon = self.data.payout_m(act.counts_per_m)[:, act.motor_of_tendon]
        self.theta_base = np.concatenate([self.model.calibration, np.zeros(6)])

    @property
    def names(self) -> list[str]:
        return [p.name for p in self.parameters]

    @property
    def free(self) -> np.ndarray:
        return np.array([p.free for p in self.parameters])

    def start_values(self) -> np.ndarray:
        return np.array([p.value for p in self.parameters])

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        return (np.array([p.lower for p in self.parameters]), np.array([p.upper for p in self.parameters]))

    def handednesses(self) -> tuple[str, ...]:
        return tuple(HANDEDNESS) if self.handedness == "auto" else (self.handedness,)

    def theta(self, values: np.ndarray) -> np.ndarray:
        """SI vector for :func:`measurement_function` from display values (all parameters)."""
        th = self.theta_base.copy()
        for p, v in zip(self.parameters, values, strict=True):
            if p.theta_index is not None:
                th[p.theta_index] = v * p.si
        return th

    def time_offset(self, values: np.ndarray) -> float:
        return float(values[self.names.index("time_offset_s")])

    def evaluate(self, values: np.ndarray, handedness: str) -> tuple[np.ndarray, np.ndarray]:
        """Predicted tips (n, 3, mm) and their Jacobian (n, 3, n_params) in mm per display unit."""
        tau = self.time_offset(values)
        if tau == 0.0 and not self.parameters[self.names.index("time_offset_s")].free:
            payout, slope = self.payout_tendon, np.zeros_like(self.payout_tendon)
        else:
            payout, slope = interpolate_payout(self.data.t_s, self.payout_tendon, self.data.t_s - tau)
        m, j_theta, j_payout = self.model.evaluate_fast(self.function, payout, self.theta(values),
                                                   [HANDEDNESS[handedness]])
        J = np.zeros((len(m), 3, len(self.parameters)))
        for k, p in enumerate(self.parameters):
            if p.theta_index is not None:
                J[:, :, k] = j_theta[:, :, p.theta_index] * p.si
            else:
                J[:, :, k] = -np.einsum("nij,nj->ni", j_payout, slope)
        return m, J

    def predict(self, values: np.ndarray, handedness: str) -> np.ndarray:
        """Predicted tips (n, 3), mm, measurement frame."""
        return self.evaluate(values, handedness)[0]


# ----------------------------------------------------------------------------------------
# one fit, many starts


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
            self._r = (m - self.problem.data.tip_mm)[self.mask].ravel()
            self._J = J[self.mask][:, :, self.free].reshape(-1, len(self.free))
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
# uncertainty and identifiability


@dataclass(frozen=True)
class Uncertainty:
    """Covariance of the free parameters (display units), their standard errors and correlations."""

    free_names: list[str]
    covariance: np.ndarray
    standard_errors: np.ndarray
    correlation: np.ndarray
    sigma_mm: float           # residual standard deviation per coordinate
    dof: int
    normalised_singular_values: np.ndarray
    right_singular_vectors: np.ndarray   # columns: combinations of the normalised free parameters
    column_norms: np.ndarray  # |dm/dparam| over the fit rows, mm per display unit


def uncertainty(J: np.ndarray, r: np.ndarray, free_names: list[str]) -> Uncertainty:
    """``cov = s^2 (J^T J)^+`` with ``s^2 = |r|^2 / (m - p)`` (the residual variance).

    ``J`` (m, p) is in mm per display unit; the inverse goes through the SVD of the
    column-normalised ``J``; parameters in a direction with no information get an infinite
    standard error.
    """
    m, p = J.shape
    dof = max(m - p, 1)
    s2 = float(r @ r) / dof
    norms = np.linalg.norm(J, axis=0)
    scale = np.where(norms > 0, norms, 1.0)
    _u, sv, vt = np.linalg.svd(J / scale, full_matrices=False)
    rel = sv / sv[0] if sv.size and sv[0] > 0 else np.zeros_like(sv)
    ok = rel > 1e-10
    cov = s2 * ((vt[ok].T / sv[ok] ** 2) @ vt[ok]) / np.outer(scale, scale)
    se = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    lost = (np.abs(vt[~ok]).max(axis=0) > 1e-6) if (~ok).any() else np.zeros(p, dtype=bool)
    se[lost | (norms == 0)] = np.inf
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov / np.outer(se, se)
    corr[~np.isfinite(corr)] = np.nan
    return Uncertainty(free_names, cov, se, corr, math.sqrt(s2), dof, rel, vt.T, norms)


def _combination(names: list[str], vec: np.ndarray) -> str:
    order = np.argsort(-np.abs(vec))
    parts = [f"{vec[i]:+.2f} {names[i]}" for i in order if abs(vec[i]) >= 0.2]
    return " ".join(parts)


def identifiability_warnings(unc: Uncertainty, ranges: np.ndarray) -> list[str]:
    """Warnings for parameters the data cannot tell apart (see docs/calibration.md).

    * a parameter whose whole bound range moves the predicted tips by less than 1 um;
    * each direction of the column-normalised Jacobian with a singular value below
      :data:`SINGULAR_WARN` of the largest, naming the parameters in it;
    * the pairs with |correlation| above :data:`CORRELATION_WARN` not already named together.
    """
    names = unc.free_names
    out = []
    dead = unc.column_norms * ranges < 1e-3
    for i in np.flatnonzero(dead):
        out.append(f"{names[i]} is not identified: the data do not depend on it (fix it with --fix)")
    corr = np.nan_to_num(unc.correlation, nan=0.0)
    strong = (np.abs(corr) > CORRELATION_WARN) & ~np.eye(len(names), dtype=bool)
    strong[dead] = strong[:, dead] = False
    groups: list[set[int]] = []
    for k, s in enumerate(unc.normalised_singular_values):
        vec = unc.right_singular_vectors[:, k]
        members = [int(i) for i in np.argsort(-np.abs(vec)) if abs(vec[i]) >= 0.2 and not dead[i]]
        if s >= SINGULAR_WARN or not members:
            continue
        joined = [int(j) for j in np.flatnonzero(strong[members].any(axis=0)) if j not in members]
        groups.append(set(members + joined))
        partner = {j: max(members, key=lambda i, j=j: abs(corr[i, j])) for j in joined}
        linked = ", ".join(f"{names[j]} ~ {names[i]} {corr[i, j]:+.3f}" for j, i in partner.items())
        out.append(f"{', '.join(names[i] for i in members + joined)} cannot be told apart by this data "
                   f"(normalised singular value {s:.2g} for the combination {_combination(names, vec)}"
                   + (f"; correlated with it: {linked}" if linked else "")
                   + "): fix or measure one of them, or collect data that separates them (model.md section 9)")
    pairs = []
    for i in range(len(names)):
        for j in range(i + 1, len(names)):
            c = unc.correlation[i, j]
            covered = any(i in g and j in g for g in groups)
            if strong[i, j] and not covered:
                pairs.append(f"{names[i]} ~ {names[j]} ({c:+.3f})")
    if pairs:
        out.append(f"parameters that trade off against each other (|correlation| > {CORRELATION_WARN}): "
                   + ", ".join(pairs))
    return out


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
    n = data.n
    fit_mask = holdout.fit_mask(n)
    _check_rows(problem, int(fit_mask.sum()), "")
    if holdout.kind == "kfold":
        _check_rows(problem, int(min((~f).sum() for f in holdout.folds)), f" in a fold of {holdout.spec}")
    starts = multi_start(problem, fit_mask, n_starts, seed)
    best, reached = best_start(starts)
    values = _wrap_yaw(problem, best.values)
    m, J = problem.evaluate(values, best.handedness)
    free = problem.free
    J_fit = J[fit_mask][:, :, free].reshape(-1, int(free.sum()))
    r_fit = (m - data.tip_mm)[fit_mask].ravel()
    unc = uncertainty(J_fit, r_fit, [p.name for p in problem.parameters if p.free])
    se = np.full(len(problem.parameters), np.nan)
    se[free] = unc.standard_errors
    warnings = identifiability_warnings(unc, (problem.bounds()[1] - problem.bounds()[0])[free])
    warnings += _bound_warnings(problem, values)
    other = _handedness_check(starts, best, warnings)
    if best.status <= 0:
        warnings.append(f"the best start stopped before converging ({best.message})")

    holdout_mask = np.zeros(n, dtype=bool)
    hold_pred = None
    folds: list[FoldResult] = []
    rms_hold = None
    if holdout.kind != "none":
        holdout_mask = np.any(np.vstack(holdout.folds), axis=0)
        hold_pred = np.full((n, 3), np.nan)
        if holdout.kind == "rows":
            hold_pred[holdout_mask] = m[holdout_mask]
            rows = np.flatnonzero(holdout_mask) + 1
            folds = [FoldResult((int(rows[0]), int(rows[-1])), values, best.handedness,
                                rms(m[holdout_mask] - data.tip_mm[holdout_mask]))]
        else:
            folds = _fold_fits(problem, holdout, n_starts, seed, hold_pred)
        rms_hold = rms(hold_pred[holdout_mask] - data.tip_mm[holdout_mask])
    return CalibrationResult(problem=problem, holdout=holdout, values=values, handedness=best.handedness,
                             starts=starts, n_at_best=reached, uncertainty=unc, standard_errors=se,
                             predicted_mm=m, holdout_predicted_mm=hold_pred, fit_mask=fit_mask,
                             holdout_mask=holdout_mask, rms_fit_mm=rms((m - data.tip_mm)[fit_mask]),
                             rms_holdout_mm=rms_hold, folds=folds, warnings=warnings, notes=list(problem.notes),
                             other_handedness_cost=other)


def _bound_warnings(problem: CalibrationProblem, values: np.ndarray) -> list[str]:
    out = []
    for p, v in zip(problem.parameters, values, strict=True):
        if not p.free or p.name == "frame.yaw_deg":
            continue
        tol = 1e-6 * (p.upper - p.lower)
        if v <= p.lower + tol or v >= p.upper - tol:
            unit = f" {p.unit}" if p.unit else ""
            out.append(f"{p.name} ended at its bound ({v:.6g}{unit}; bounds [{p.lower:g}, {p.upper:g}]): the data "
                       f"pull it further; a trade-off named above, or a missing model term, can cause this")
    return out


def _handedness_check(starts: list[StartResult], best: StartResult, warnings: list[str]) -> float | None:
    others = [r for r in starts if r.handedness != best.handedness]
    if not others:
        return None
    other = min(r.cost for r in others)
    if other <= 1.1 * best.cost:
        warnings.append(f"the handedness of the measurement frame is not identified: {best.handedness}-handed "
                        f"fits only {other / max(best.cost, 1e-300):.3f}x better than the mirror; give "
                        f"--handedness if you know it")
    return other
