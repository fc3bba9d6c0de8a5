"""The calibration problem: its parameters and the measurement model (docs/model.md §9).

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
the CasADi model takes SI (m, rad). Predicted tips are in mm, measurement frame.
The fit is :mod:`tendril_model.calibration.fit`; the uncertainty and the warnings are
:mod:`tendril_model.calibration.identifiability`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import casadi as ca
import numpy as np

from tendril_model.actuation import Actuation
from tendril_model.calibration.data import CalibrationDataError, Measurements
from tendril_model.description import RobotDescription
from tendril_model.kinematics import COUPLING_OFFSET, N_CALIBRATION, NQ, TendrilModel, calibrated_from_geometric
from tendril_model.statics import N_P, STATICS_FIELDS, StaticsModel, statics_vector

DEG = math.pi / 180.0
N_THETA = N_CALIBRATION + 6          # cal (12 + 3 couplings), yaw, tilt_x, tilt_y (rad), x, y, z (m)
YAW, TILT_X, TILT_Y, OFF_X, OFF_Y, OFF_Z = range(N_CALIBRATION, N_THETA)
HANDEDNESS = {"right": 1.0, "left": -1.0}
MODELS = ("kinematic", "statics", "compression")
COMPRESSION = "middle.compression_mm_per_mm"
N_THETA_STATICS = N_THETA + N_P   # ... then the statics vector P (tendril_model.statics.STATICS_FIELDS)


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
    prior: tuple[float, float] | None = None   # Gaussian prior (mean, sd), display units; a penalty row
    prior_source: str = ""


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


EI_SPAN = 100.0   # ASSUMED: a section's EI at most this times the robot file's (the bare tube's, E = 100 GPa):
#                   spacers, springs and tendons stiffen it; beyond it the equilibrium is too stiff to solve
#                   reliably from the kinematic start, and the data cannot tell it from rigid


def _statics_parameters(robot: RobotDescription, moving: dict[str, bool]) -> list[Parameter]:
    """The statics layer's parameters (docs/statics.md). Free by default: the tendon EA and, for
    every loaded section (one whose own tendons, or tendons passing through it to a distal
    section, moved: every section is loaded through the tip tendons even when its own motors
    rest), its bending stiffness and, if it has springs, their preload. Fixed: the spring
    rates, the scale the rest is measured against (positions alone cannot tell all stiffnesses
    scaled together; the rates are the paper's Table 2)."""
    st = robot.statics
    idx = {name: N_THETA + i for i, name in enumerate(STATICS_FIELDS)}
    out = [Parameter("statics.tendon_stiffness_n", "N", 1.0, 10.0, 1e6, st.tendon_stiffness_n, True,
                     idx["tendon_stiffness_n"], "tendon EA: tension = EA * stretch / commanded length", "free")]
    for j, sec in enumerate(robot.sections):
        # loaded: its own tendons or those running through it to a distal section moved
        loaded = any(moving[s.name] for s in robot.sections[j:])
        name = sec.name
        status = "free" if loaded else "fixed (no tendon through it moved)"
        ei = round(st.bending_stiffness_nm2[j] * 1e6, 9)
        out.append(Parameter(f"statics.{name}.bending_stiffness_n_mm2", "N mm^2", 1e-6, 1.0, EI_SPAN * ei, ei, loaded,
                             idx[f"{name}_bending_stiffness_nm2"], f"{name}: backbone bending stiffness EI (at most "
                             f"{EI_SPAN:g} x the robot file's {ei:g} N mm^2)", status))
        if not sec.extensible:
            continue
        out += _spring_parameters(robot, j, idx, loaded, status)
    return out


SPRING_RATE_SD = 0.10      # ASSUMED: relative uncertainty of a Table 2 spring rate (no tolerance is given)
FREE_LENGTH_SD_MM = 0.5    # ASSUMED: uncertainty of a Table 2 free length, per spring


def _spring_parameters(robot: RobotDescription, j: int, idx: dict[str, int], move: bool,
                       status: str) -> list[Parameter]:
    """A section's spring stack: its preload (free when loaded) and its rate (fixed: positions
    alone cannot tell every stiffness scaled together), each with its Table 2 prior: the rate
    one spring's rate / springs in series +- 10 % (ASSUMED), the preload rate * (count * free
    length - minimum length) with the free length +- 0.5 mm per spring (ASSUMED) and the rate's
    +- 10 %, added in quadrature. The count of springs in series is the robot file's (ASSUMED)."""
    sec, st = robot.sections[j], robot.statics
    name, doc = sec.name, robot.document["sections"][j].get("spring", {})
    rate = st.spring_rate_n_per_m[j] * 1e-3                                      # N/mm
    count = float(doc.get("count", 1))
    stack = count * float(doc.get("free_length_mm", 0.0)) - sec.length_min_m * 1e3   # mm of compression
    push = rate * stack
    push_sd = math.hypot(rate * count * FREE_LENGTH_SD_MM, SPRING_RATE_SD * push) if stack > 0 else None
    src = f"Table 2 springs ({doc.get('free_length_mm')} mm, {doc.get('rate_n_per_mm')} N/mm), {count:g} in series"
    # the springs extend the section (docs/model.md §1) up to its rated maximum length, so the
    # stack still pushes there: F0 >= c (length_max - length_min). Below it the fitted robot
    # could not reach its own length range (shapes past the push's zero are unreachable).
    reach = round(rate * (sec.length_max_m - sec.length_min_m) * 1e3, 9)
    return [
        Parameter(f"statics.{name}.spring_preload_n", "N", 1.0, reach, 50.0, max(st.spring_preload_n[j], reach), move,
                  idx[f"{name}_spring_preload_n"], f"{name}: spring stack push at the minimum length (at least "
                  f"the push that still extends it to its maximum length, {reach:.3g} N)", status,
                  prior=None if push_sd is None else (round(push, 6), round(push_sd, 6)), prior_source=src),
        Parameter(f"statics.{name}.spring_rate_n_per_mm", "N/mm", 1e3, 1e-4, 10.0, round(rate, 12), False,
                  idx[f"{name}_spring_rate_n_per_m"],
                  f"{name}: spring stack rate (one spring's rate / springs in series)", "fixed (default)",
                  prior=(round(rate, 12), round(SPRING_RATE_SD * rate, 12)), prior_source=src),
    ]


def moving_sections(robot: RobotDescription, data: Measurements) -> dict[str, bool]:
    """Per section: does any of its own motors' columns vary? (Coupling is not counted.)"""
    moving = data.moving_motors()
    return {s.name: bool(any(moving[m] for m in s.motors)) for s in robot.sections}


def default_parameters(robot: RobotDescription, data: Measurements,
                       model: str = "kinematic") -> tuple[list[Parameter], list[str]]:
    """The parameter set with its default free/fixed status, and notes on what was fixed.

    ``model="statics"`` adds the statics parameters (free) and fixes the kinematic
    calibration gains and zero lengths at the base robot's values ("fixed (default)": free
    them with --free to fit both layers together).
    """
    if model not in MODELS:
        raise CalibrationDataError(f"--model {model!r}: expected kinematic, statics or compression")
    moving = moving_sections(robot, data)
    notes = [f"{name}: none of its motors moved; its calibration parameters are fixed at the base robot's "
             f"values (free them with --free if the data excites it through coupling)"
             for name, move in moving.items() if not move]
    duration = float(data.t_s[-1] - data.t_s[0])
    sections = _section_parameters(robot, moving)
    if model == "kinematic":
        return sections + _frame_parameters(duration), notes
    if model == "compression":
        loaded = any(moving[s.name] for s in robot.sections[2:])
        middle = robot.sections[1]
        return sections + _frame_parameters(duration) + [Parameter(
            COMPRESSION, "", 1.0, -1.0, 1.0, middle.calibration.distal_coupling, loaded, COUPLING_OFFSET + 1,
            "middle: length change per mm of the tip's geometric extension, i.e. of the tip tendons' mean "
            "pay-out beyond the middle's own (the middle's springs unloaded as the tip tendons slacken)",
            "free" if loaded else "fixed (no tip tendon moved)")], notes
    sections = [replace(p, free=False, status="fixed (default)") if p.free else p for p in sections]
    return sections + _frame_parameters(duration) + _statics_parameters(robot, moving), notes


def split_option_items(items: list[str] | None) -> list[str]:
    """The comma-separated items of repeated ``--free``/``--fix``/``--start`` options, stripped."""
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

    for item in split_option_items(start):
        name, eq, text = item.partition("=")
        i = index("--start", name.strip())
        p = out[i]
        if not eq:
            raise CalibrationDataError(f"--start {item!r}: expected NAME=VALUE")
        out[i] = replace(p, value=_option_value("--start", item, p, text))
    freed = split_option_items(free)
    for name in freed:
        i = index("--free", name)
        out[i] = replace(out[i], free=True, status="free")
    for item in split_option_items(fix):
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
    p, _q = model.calibrated_tip_function()(payout, theta[:N_CALIBRATION])
    R = _rot_z(theta[YAW]) @ _rot_x(theta[TILT_X]) @ _rot_y(theta[TILT_Y])
    handed = ca.vertcat(p[0], mirror * p[1], p[2])
    m = 1e3 * (theta[OFF_X:OFF_Z + 1] + R @ handed)
    return ca.Function("measured_tip", [payout, theta, mirror],
                       [m, ca.densify(ca.jacobian(m, theta)), ca.densify(ca.jacobian(m, payout))],
                       ["payout", "theta", "mirror"], ["m", "dm_dtheta", "dm_dpayout"])


def _frame(p: ca.SX, theta: ca.SX, mirror: ca.SX) -> ca.SX:
    """Tip p (robot frame, m) in the measurement frame, mm."""
    R = _rot_z(theta[YAW]) @ _rot_x(theta[TILT_X]) @ _rot_y(theta[TILT_Y])
    return 1e3 * (theta[OFF_X:OFF_Z + 1] + R @ ca.vertcat(p[0], mirror * p[1], p[2]))


def statics_lengths(model: TendrilModel, payout: ca.SX, theta: ca.SX) -> ca.SX:
    """Commanded tendon path lengths (9, m): those of the zero reference of ``theta``'s
    calibration (each section at its zero length, straight) plus the pay-out."""
    q_g0 = ca.vertcat(*[v for j in range(3) for v in (theta[4 * j + 3], 0.0, 0.0)])
    return ca.DM(model.M) @ q_g0 + payout


def statics_measurement_function(statics: StaticsModel) -> ca.Function:
    """``measured_tip_statics(x, payout, theta, mirror) -> (m, m_theta, m_x, H, G_theta, G_payout)``.

    The tip (3, mm, measurement frame) of the statics equilibrium ``x`` (8; solved by
    :meth:`StaticsModel.solve_numeric` at these lengths and P) and the pieces of its exact
    derivative by the implicit function theorem: with ``G = dV/dx`` and ``H = dG/dx``,
    ``dm/dtheta = m_theta - m_x H^-1 G_theta`` and ``dm/dpayout = -m_x H^-1 G_payout``
    (assembled in NumPy by :func:`statics_jacobians`). ``theta`` (30) appends the statics
    vector P to the 18 values of :func:`measurement_function`.
    """
    model = statics.model
    x = ca.SX.sym("x", NQ - 1)
    payout = ca.SX.sym("payout", NQ)
    theta = ca.SX.sym("theta", N_THETA_STATICS)
    mirror = ca.SX.sym("mirror")
    l_cmd, P = statics_lengths(model, payout, theta), theta[N_THETA:]
    p = model._chain(calibrated_from_geometric(statics.geometric(x), theta[:N_CALIBRATION]))[-1][1]
    m = _frame(p, theta, mirror)
    G = statics.gradient(x, l_cmd, P)
    outs = [m, ca.jacobian(m, theta), ca.jacobian(m, x), ca.jacobian(G, x), ca.jacobian(G, theta),
            ca.jacobian(G, payout)]
    return ca.Function("measured_tip_statics", [x, payout, theta, mirror], [ca.densify(o) for o in outs],
                       ["x", "payout", "theta", "mirror"], ["m", "m_theta", "m_x", "H", "G_theta", "G_payout"])


def statics_jacobians(m_theta: np.ndarray, m_x: np.ndarray, H: np.ndarray, G_theta: np.ndarray,
                      G_payout: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(dm/dtheta (n, 3, 30), dm/dpayout (n, 3, 9)) by the implicit function theorem."""
    sens = np.linalg.solve(H, np.concatenate([G_theta, G_payout], axis=2))   # (n, 8, 39)
    total = -np.einsum("nij,njk->nik", m_x, sens)
    return m_theta + total[:, :, :N_THETA_STATICS], total[:, :, N_THETA_STATICS:]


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
    model_kind: str = "kinematic"   # "kinematic" or "statics" (tendril calibrate --model)

    def __post_init__(self) -> None:
        if self.handedness not in ("auto", *HANDEDNESS):
            raise CalibrationDataError(f"--handedness {self.handedness!r}: expected right, left or auto")
        if self.model_kind not in MODELS:
            raise CalibrationDataError(f"--model {self.model_kind!r}: expected kinematic, statics or compression")
        self.model = TendrilModel(self.robot)
        act = Actuation(self.model)
        self.payout_tendon = self.data.payout_m(act.counts_per_m)[:, act.motor_of_tendon]
        self.theta_base = np.concatenate([self.model.calibration, np.zeros(6)])
        if self.model_kind == "statics":
            self.statics = StaticsModel(self.model)
            self.function = statics_measurement_function(self.statics)
            self.theta_base = np.concatenate([self.theta_base, statics_vector(self.robot.statics)])
            self._warm: np.ndarray | None = None
        else:
            self.function = measurement_function(self.model)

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
        theta = self.theta(values)
        if self.model_kind == "statics":
            m, *parts = self.model.evaluate(self.function, self._equilibrium(payout, theta), payout, theta,
                                            [HANDEDNESS[handedness]])
            j_theta, j_payout = statics_jacobians(*parts)
        else:
            m, j_theta, j_payout = self.model.evaluate_fast(self.function, payout, theta, [HANDEDNESS[handedness]])
        J = np.zeros((len(m), 3, len(self.parameters)))
        for k, p in enumerate(self.parameters):
            if p.theta_index is not None:
                J[:, :, k] = j_theta[:, :, p.theta_index] * p.si
            else:
                J[:, :, k] = -np.einsum("nij,nj->ni", j_payout, slope)
        return m, J

    def _equilibrium(self, payout: np.ndarray, theta: np.ndarray) -> np.ndarray:
        """The statics equilibrium x (n, 8) for every row, warm-started from the last solve."""
        q_g0 = np.array([v for j in range(3) for v in (theta[4 * j + 3], 0.0, 0.0)])
        L = q_g0 @ self.model.M.T + payout          # statics_lengths, in NumPy
        warm = self._warm if self._warm is not None and self._warm.shape == (len(L), NQ - 1) else None
        q_g, res = self.statics.solve_numeric(L, theta[N_THETA:], x0=warm)
        if not np.all(res < 1e-8):
            q_g, res = self.statics.solve_numeric(L, theta[N_THETA:])   # cold start from the kinematics
        self._warm = q_g[:, 1:].copy()
        return q_g[:, 1:]

    def predict(self, values: np.ndarray, handedness: str) -> np.ndarray:
        """Predicted tips (n, 3), mm, measurement frame."""
        return self.evaluate(values, handedness)[0]
