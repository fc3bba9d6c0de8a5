"""Task references for the optimal planner (robot base frame, SI).

The reference is the generalised baseline of docs/model.md section 7.3 written in q: per
section s(t) (growth), and for the bending sections a bend vector of magnitude gamma(t)
whose direction phi(t) turns once per period, so that the tip sweeps a loop of the set
radius. The tip reference is the forward kinematics of that configuration reference.

The loop widens as it grows, as the paper's circumnutation does: its radius is
A(t) = e(t) (A_0 + g_A t / P) (A_0 ``amplitude_m``, g_A ``amplitude_growth_per_cycle_m``, P
the period, e the envelope), bounded by the bend limits of the bending sections.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from planner.core.cycles import SAMPLES_PER_CYCLE
from planner.optimal.params import TaskSettings
from tendril_model import SECTION_INDEX, TendrilModel

# the bend-angle table of bend_for_amplitude: angles from 0 to the limit, filled this many at a time
BEND_TABLE_ANGLES = 121
BEND_TABLE_BLOCK = 12


def smoothstep(x: np.ndarray) -> np.ndarray:
    """C2 ramp from 0 to 1 on [0, 1] (quintic), flat at both ends."""
    x = np.clip(x, 0.0, 1.0)
    return x**3 * (10 - 15 * x + 6 * x**2)


def growth_split(model: TendrilModel, sections: tuple[str, ...], total: float) -> dict[int, float]:
    """Share a total growth (m) between sections in proportion to their extension ranges."""
    idx = [SECTION_INDEX[s] for s in sections]
    ranges = np.array([model.robot.sections[j].length_max_m - model.robot.sections[j].length_min_m for j in idx])
    if not len(idx) or ranges.sum() <= 0:
        return {}
    share = total * ranges / ranges.sum()
    return {j: float(min(g, r)) for j, g, r in zip(idx, share, ranges, strict=True)}


def bend_for_amplitude(model: TendrilModel, Q: np.ndarray, bend_sections: list[int], amplitude: np.ndarray
                       ) -> np.ndarray:
    """Per knot, the common bend angle (rad) of ``bend_sections`` that moves the tip sideways
    by ``amplitude`` (m), from the forward kinematics on a table of 121 angles up to the bend
    limit: the linear interpolation of the running maximum of the sideways displacement.

    The table is filled in blocks of angles and only as far as each knot needs: the
    interpolation reads the table up to the first angle whose running maximum exceeds the
    amplitude, so the answer is the whole table's (a knot that never gets there gets the limit).
    """
    gmax = min(model.robot.sections[j].bend_max_rad for j in bend_sections)
    grid = np.linspace(0.0, gmax, BEND_TABLE_ANGLES)
    K = len(Q)
    amplitude = np.asarray(amplitude, float)
    gamma = np.full(K, gmax)
    open_ = np.arange(K)                       # knots whose crossing is not found yet
    running = np.zeros(K)                      # running maximum of the displacement, m
    straight = np.array(Q, float, copy=True)
    for j in bend_sections:
        straight[:, 3 * j + 1:3 * j + 3] = 0.0
    p0 = model.evaluate(model.tip_pose, straight)[0]  # angle 0: the bend sections straight
    tables: list[np.ndarray] = [np.zeros((1, K))]
    for start in range(1, len(grid), BEND_TABLE_BLOCK):
        if not len(open_):
            break
        angles = grid[start:start + BEND_TABLE_BLOCK]
        trial = np.repeat(Q[None, open_, :], len(angles), axis=0)
        for j in bend_sections:
            trial[:, :, 3 * j + 1] = angles[:, None]
            trial[:, :, 3 * j + 2] = 0.0
        p = model.evaluate(model.tip_pose, trial.reshape(-1, 9))[0].reshape(len(angles), len(open_), 3)
        block = np.full((len(angles), K), np.nan)
        block[:, open_] = np.linalg.norm((p - p0[None, open_])[:, :, :2], axis=2)
        tables.append(block)
        acc = np.maximum.accumulate(np.vstack([running[None, open_], block[:, open_]]), axis=0)[1:]
        running[open_] = acc[-1]
        crossed = acc[-1] > amplitude[open_]
        for k in open_[crossed]:
            lat = np.maximum.accumulate(np.concatenate([t[:, k] for t in tables]))
            gamma[k] = np.interp(amplitude[k], lat, grid[:len(lat)])
        open_ = open_[~crossed]
    return gamma


def circumnutation_q(model: TendrilModel, task: TaskSettings, t: np.ndarray, q_start: np.ndarray,
                     q_end: np.ndarray | None = None, envelope: str = "ramp") -> np.ndarray:
    """Configuration reference (K, 9): growth from q_start (or a blend to q_end), plus a loop.

    ``envelope`` "ramp" raises the loop radius smoothly over the first half period and keeps
    it; "bell" raises and lowers it (sin^2), so the loop closes onto q_end at the final time.
    """
    T = float(t[-1]) if t[-1] > 0 else 1.0
    K = len(t)
    Q = np.repeat(q_start[None, :], K, axis=0)
    if q_end is None:
        growth = growth_split(model, task.grow_sections, task.growth_per_cycle_m * task.cycles)
        for j, g in growth.items():
            Q[:, 3 * j] = np.minimum(q_start[3 * j] + g * t / T, model.robot.sections[j].length_max_m)
    else:
        w = smoothstep(t / T)[:, None]
        Q = (1 - w) * q_start[None, :] + w * q_end[None, :]
    bend_sections = [SECTION_INDEX[s] for s in task.bend_sections]
    if bend_sections and task.amplitude_m > 0:
        gamma = bend_for_amplitude(model, Q, bend_sections, amplitude_schedule(task, t, envelope, T))
        sense = 1.0 if task.direction == "ccw" else -1.0
        phi = sense * 2 * np.pi * t / task.period_s
        for j in bend_sections:
            Q[:, 3 * j + 1] += gamma * np.cos(phi)
            Q[:, 3 * j + 2] += gamma * np.sin(phi)
    return Q


def amplitude_schedule(task: TaskSettings, t: np.ndarray, envelope: str = "ramp", T: float | None = None
                       ) -> np.ndarray:
    """The loop radius (m) at times ``t`` (s): e(t) (A_0 + g_A t / P). ``envelope`` "ramp"
    (circumnutation): e rises smoothly over the first half period and stays 1; "bell" (the
    attach approach): e = sin^2(pi t / T) and no widening (g_A = 0): a widened approach loop
    swept through the very bar it approached (9 of 100 racks, docs/study.md)."""
    t = np.asarray(t, float)
    if envelope == "ramp":
        env = smoothstep(t / (0.5 * task.period_s))
        widening = task.amplitude_growth_per_cycle_m * t / task.period_s
    else:
        span = T if T is not None and T > 0 else float(t[-1]) if len(t) and t[-1] > 0 else 1.0
        env = np.sin(np.pi * t / span) ** 2
        widening = 0.0
    return env * (task.amplitude_m + widening)


def nominal_cycle_radii(task: TaskSettings) -> list[float]:
    """The sweep radius (m) of each complete loop of the circumnutation reference, from its
    radius schedule alone (no kinematics, no bend limit): the RMS of A(t) over each period,
    by the midpoint rule of planner.core.cycles. From the second loop on, consecutive radii
    differ by g_A (to within a fraction of a percent: the RMS of a linear rise over a loop
    is sqrt(mean^2 + g_A^2 / 12)); the first is smaller than A_0 + g_A / 2 by the ramp."""
    n = int(np.floor(task.cycles + 1e-9))
    P = task.period_s
    u = (np.arange(SAMPLES_PER_CYCLE) + 0.5) / SAMPLES_PER_CYCLE
    return [float(np.sqrt(np.mean(amplitude_schedule(task, (c + u) * P) ** 2))) for c in range(n)]


def loop_from_sweep(task: TaskSettings, radii_m: list[float], durations_s: list[float],
                    growth_m: list[float]) -> TaskSettings:
    """The loop settings sized like a measured sweep (``--match heuristic``): the period is the
    mean cycle duration, the growth per loop the median axial growth per cycle (the first cycle
    of the paper's sequence bends the tip back more than it grows it), the widening the
    mean change of the sweep radius per cycle (at least 0), and A_0 is chosen so that the
    reference's last complete loop has the measured last cycle's sweep radius (bisection on
    A_0 >= 0). The number of loops is kept."""
    if not radii_m:
        raise ValueError("no complete cycle to match")
    widen = max((radii_m[-1] - radii_m[0]) / (len(radii_m) - 1), 0.0) if len(radii_m) > 1 else 0.0
    sized = replace(task, period_s=float(np.mean(durations_s)), growth_per_cycle_m=max(float(np.median(growth_m)), 0.0),
                    amplitude_growth_per_cycle_m=widen)
    target = radii_m[-1]

    def last(a0: float) -> float:
        return nominal_cycle_radii(replace(sized, amplitude_m=a0))[-1]

    lo, hi = 0.0, max(target, 1e-6)
    while last(hi) < target:
        hi *= 2.0
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if last(mid) < target else (lo, mid)
    return replace(sized, amplitude_m=max(0.5 * (lo + hi), 1e-6))
