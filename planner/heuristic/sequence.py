"""The paper's heuristic circumnutation sequencing (docs/model.md §7), the baseline to beat.

A sequence is a list of command rows: per motor (motor order 0..8), the tendon pay-out in
**mm** relative to the zero reference (+ = pay-out). Every motor runs to its own target;
the next row is sent once all have arrived (the replay in :mod:`planner.heuristic.replay` turns rows
into a timed trajectory).

Readings (docs/model.md §7.4): Table 3's rows are increments, so the command is their
running sum (a cumulative staircase); the inner loop runs over the section's three motors;
the rotation sense follows the motor order (default ccw); the paper did not compensate the
coupling, so ``coupling_compensation`` defaults to False.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from planner.core.errors import PlanInputError
from tendril_model import SECTION_INDEX, TendrilModel


@dataclass(frozen=True)
class HeuristicOptions:
    """Options of the heuristic sequencer. Lengths in mm (hardware units), as in the paper.

    ``sections``: which sections circumnutate (any combination of middle and tip, and base
    for the non-extensible variant). ``orders``: motor order per section (default the
    description's motors, e.g. [6, 7, 8]); ``direction`` "cw" reverses the order after the
    first motor. ``variant``: "extensible" (default), "literal" or "clean" (non-extensible).
    ``cycles``: number of cycles N (3 steps each). ``preload_mm``: for the non-extensible
    variants, the common pay-out that first extends an extensible section off its stop.
    ``clean_substeps``: phi sub-steps per 60 degrees in the clean variant.
    """

    sections: tuple[str, ...] = ("tip",)
    step_mm: float = 5.1
    cycles: int = 7
    orders: dict[str, tuple[int, ...]] = field(default_factory=dict)
    direction: str = "ccw"
    coupling_compensation: bool = False
    variant: str = "extensible"
    preload_mm: float | None = None
    clean_substeps: int = 1


def _validate(model: TendrilModel, opt: HeuristicOptions) -> dict[str, list[int]]:
    robot = model.robot
    if opt.variant not in ("extensible", "literal", "clean"):
        raise PlanInputError(f"--variant: expected extensible, literal or clean, got {opt.variant!r}")
    if opt.direction not in ("ccw", "cw"):
        raise PlanInputError(f"--heuristic-direction: expected ccw or cw, got {opt.direction!r}")
    if not opt.sections:
        raise PlanInputError("--heuristic-sections: expected at least one section")
    if opt.step_mm <= 0 or opt.cycles < 1:
        raise PlanInputError("--step-mm/--heuristic-cycles: expected a positive step and at least one cycle")
    orders: dict[str, list[int]] = {}
    for name in opt.sections:
        if name not in SECTION_INDEX:
            raise PlanInputError(f"--heuristic-sections: expected base, middle or tip, got {name!r}")
        sec = robot.sections[SECTION_INDEX[name]]
        if opt.variant == "extensible" and not sec.extensible:
            raise PlanInputError(f"--heuristic-sections: section {name} is not extensible; "
                                 "use --variant clean or literal")
        order = list(opt.orders.get(name, sec.motors))
        if sorted(order) != sorted(sec.motors):
            raise PlanInputError(f"--order: section {name} expects a permutation of motors {list(sec.motors)}, "
                                 f"got {order}")
        if opt.direction == "cw":
            order = [order[0], *order[:0:-1]]
        orders[name] = order
    return orders


def extensible_staircase(model: TendrilModel, opt: HeuristicOptions) -> np.ndarray:
    """Rows (n, 9) of pay-out (mm): step k moves motor order[(k-1) mod 3] to k*delta.

    The sequence stops before the mean extension (k-1)*delta would exceed the section's
    extension range (max - min length). Row 0 is the zero reference.
    """
    orders = _validate(model, opt)
    robot = model.robot
    delta = opt.step_mm
    rows = [np.zeros(9)]
    for k in range(1, 3 * opt.cycles + 1):
        row = rows[-1].copy()
        moved = False
        for name, order in orders.items():
            sec = robot.sections[SECTION_INDEX[name]]
            e_max_mm = (sec.length_max_m - sec.length_min_m) * 1e3
            if (k - 1) * delta > e_max_mm:
                continue
            row[order[(k - 1) % 3]] = k * delta
            moved = True
        if not moved:
            break
        rows.append(row)
    return np.array(rows)


def nonextensible_literal(model: TendrilModel, opt: HeuristicOptions) -> np.ndarray:
    """Literal variant: pull a, pull b, release a, pull c, release b, ... (delta each).

    The bend alternates between delta/R and 2 delta/R at constant section length (the free
    tendons pay out what the pulled ones take in). Pulls are relative to a preload that
    takes an extensible section off its compression stop.
    """
    orders = _validate(model, opt)
    base = _preload_row(model, opt, orders)
    rows = [base.copy()]
    state: dict[str, list[int]] = {name: [] for name in orders}  # currently pulled motors per section
    for k in range(3 * opt.cycles):
        for sub in ("pull", "release"):
            row = base.copy()
            for name, order in orders.items():
                pulled = state[name]
                if sub == "pull":
                    pulled.append(order[k % 3])
                elif len(pulled) > 1:
                    pulled.pop(0)
                # A pulled tendon shortens by delta; the free ones pay out so that the
                # section keeps its length (mean change zero): one pulled gives
                # (-d, +d/2, +d/2), a bend of d/R; two pulled give (-d, -d, +2d), 2d/R.
                free = [m for m in order if m not in pulled]
                for m in pulled:
                    row[m] -= opt.step_mm
                for m in free:
                    row[m] += opt.step_mm * len(pulled) / len(free)
            if k == 0 and sub == "release":
                continue  # nothing to release after the very first pull
            rows.append(row)
    return np.array(rows)


def nonextensible_clean(model: TendrilModel, opt: HeuristicOptions) -> np.ndarray:
    """Clean variant: L_i = preload - R gamma* cos(theta_i - phi_k), gamma* = delta/R.

    phi starts at the first motor's tendon angle and advances 60 degrees per half-step
    (divided into ``clean_substeps``), in the sense of the motor order.
    """
    orders = _validate(model, opt)
    robot = model.robot
    base = _preload_row(model, opt, orders)
    n_steps = 6 * opt.cycles * opt.clean_substeps
    rows = [base.copy()]
    tendon_of_motor = {m: (j, i) for j, s in enumerate(robot.sections) for i, m in enumerate(s.motors)}
    for k in range(1, n_steps + 1):
        row = base.copy()
        for name, order in orders.items():
            j = SECTION_INDEX[name]
            sec = robot.sections[j]
            R_mm = sec.tendon_radius_m * 1e3
            th = np.asarray(sec.tendon_angles_rad)
            i0 = tendon_of_motor[order[0]][1]
            i1 = tendon_of_motor[order[1]][1]
            sense = np.sign(np.sin(th[i1] - th[i0])) or 1.0
            phi = th[i0] + sense * np.deg2rad(60.0) * (k - 1) / opt.clean_substeps
            gamma = opt.step_mm / R_mm
            # the section's own tendon changes for a pure bend, through the model's l = A q
            dl_m = model.section_A[j] @ np.array([0.0, gamma * np.cos(phi), gamma * np.sin(phi)])
            row[list(sec.motors)] += dl_m * 1e3
        rows.append(row)
    return np.array(rows)


def _preload_row(model: TendrilModel, opt: HeuristicOptions, orders: dict[str, list[int]]) -> np.ndarray:
    """Pay-out (9, mm) that extends each chosen extensible section off its compression stop.

    The tendons of every distal section run through the extended one, so they pay out the
    same amount: a straight extension then leaves the distal sections' shapes unchanged
    (without it, preloading the middle would compress the tip through the coupling).
    """
    row = np.zeros(9)
    for name in orders:
        j = SECTION_INDEX[name]
        sec = model.robot.sections[j]
        if not sec.extensible:
            continue
        pre = opt.preload_mm
        if pre is None:
            pre = 0.5 * (sec.length_max_m - sec.length_min_m) * 1e3
        for distal in model.robot.sections[j:]:
            row[list(distal.motors)] += pre
    return row


def compensate(model: TendrilModel, rows_mm: np.ndarray, sections: tuple[str, ...]) -> np.ndarray:
    """Add the coupling compensation (docs/model.md §6, eq. C1) to raw section rows.

    Each circumnutating section's own pay-out defines its intended shape (as if it moved
    alone); every other section keeps its zero-reference shape; the returned pay-outs are
    the tendon path lengths of that intended shape, so distal sections are not disturbed.
    """
    from tendril_model import Actuation

    act = Actuation(model)
    L_ref = act.zero_lengths()
    out = np.empty_like(rows_mm)
    for r, row in enumerate(rows_mm):
        q = model.q_reference()
        for name in sections:
            j = SECTION_INDEX[name]
            own = np.zeros(9)
            motors = list(model.robot.sections[j].motors)
            own[motors] = row[motors]
            L_only = act.lengths_from_payout(own[None, :] * 1e-3)[0]
            q_only = model.evaluate(model.q_from_lengths, L_only)[0][0]
            q[3 * j:3 * j + 3] = q_only[3 * j:3 * j + 3]
        L = model.evaluate(model.tendon_lengths, q)[0][0]
        out[r] = act.payout_from_lengths(L)[0] * 1e3
    del L_ref
    return out


def heuristic_rows(model: TendrilModel, opt: HeuristicOptions) -> np.ndarray:
    """Command rows (n, 9), pay-out in mm per motor, for the chosen variant and options."""
    if opt.variant == "extensible":
        rows = extensible_staircase(model, opt)
    elif opt.variant == "literal":
        rows = nonextensible_literal(model, opt)
    else:
        rows = nonextensible_clean(model, opt)
    if opt.coupling_compensation:
        rows = compensate(model, rows, opt.sections)
    return rows


def table3_increments(rows_mm: np.ndarray, motors: tuple[int, ...] = (6, 7, 8)) -> np.ndarray:
    """Row-to-row changes of the given motors: the paper's Table 3 reading (increments)."""
    sub = rows_mm[:, list(motors)]
    return np.vstack([sub[:1], np.diff(sub, axis=0)])
