"""Which servo column pulls which section's tendon, and with which sign, from single-tendon pulls.

For each column, the rows where it alone stands out from the others (by more than
``MARGIN_MM``, the others within ``MARGIN_MM / 2`` of each other) are its pull rows. On them
the sign of the slope of tip z on the column's value gives the pull sign (the tip drops as
the backbone bends, whichever way it bends); the slope of tip x, y over the more pulled half
of the rows (past any slack) gives the bending direction and the tip motion per mm.
The nine directions are split into three triples as close to 120 deg apart as possible (each
section's tendons are spread around it). When two sections are turned about 0 or 60 deg from
each other, each tendon of one points within a few degrees of one of the other's and several
splits are about as close to 120 deg: every split within ``SPLIT_MARGIN_DEG`` of the best is a
candidate (:func:`candidate_splits`), ranked by how alike the tip motion per mm is within its
triples, at most ``SPLITS_MAX`` kept, and the section-order fits choose among them
(:func:`tendril_model.calibration.tendon_run.order_sections`). The triples are ordered base to
tip by their tip motion per mm, largest first: a tendon that ends further out bends every
section it passes through, so the same pull spreads over more backbone and moves the tip less
(a base tendon bends only the base, with the whole robot as its lever). Within a section the tendons are
numbered counter-clockwise (seen from the tip, about the tracker z axis).

The robot file's tendon angles are the fits' start, prior centre and the centre of their
+-30 deg bounds (:func:`tendril_model.calibration.tendons.model_spec`). ``tendril robot init``
ASSUMES each section turned 40 deg from the one below (the FTDCR v4's are turned about 29 deg);
a robot built the other way round (-40 deg a section) has its middle and tip tendons about
40 deg from those angles, beyond what the bounds leave for the fit, and the section order fits
then prefer a wrong order (docs/calibration.md, the second robot). So a section whose pulls point, on average, more than
``TURN_DEG`` from its file angles (relative to the base's tendon 0) is turned by that mean miss
(``Mapping.section_turn_deg``); the fits centre on the turned angles. 25 deg: the v4's largest
mean miss is 19.9 deg (its tip, which its fit puts 23.7 deg from the file angles), so the v4 is
fitted as before; single-pull directions miss the fitted angles by up to 11 deg there, so a miss
above 25 deg could put the answer outside the +-30 deg bounds.

The pull signs and directions (and the fits' start, :mod:`tendril_model.calibration.tendon_run`)
take the tracker's z axis as the straight backbone's. A tracker set up otherwise (y up, say)
is caught by :func:`tracker_axis`: the backbone's direction estimated from the training tips
(their direction of least spread: a bending robot's tip sweeps a dome, wider than it is
deep, and the straight pose is its top). When it lies more than ``AXIS_TURN_DEG`` from the
tracker z the tips are turned to put it along z for the mapping (``Mapping.tracker_axis``).
10 deg: the estimate is off by 3-6 deg (the v4's frame is 3 deg from z, estimated 6.3; the
simulated second robot's 6, estimated 11.1), and the v4's recordings with the tracker turned
further give the right mapping untouched up to 14 deg (estimated 19.7) but not at 18 or 22 deg
(mean validation error 23 mm), and turned by the estimate at every angle tried (10 to 180 deg:
5.66-5.67 mm, the untouched 5.66).

Units: displacements in mm, directions in deg in the tracker frame (in the turned frame when
``tracker_axis.applied``).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, replace

import numpy as np

from tendril_model.calibration.data import CalibrationDataError
from tendril_model.calibration.recordings import Recording

MARGIN_MM = 1.0
TURN_DEG = 25.0
AXIS_TURN_DEG = 10.0
HOME_FRACTION = 0.02       # the rows nearest the zero reference (smallest largest |servo - median|) that
                           # mark the straight pose: the top of the tips' dome
MIN_ROWS = 3
SPLITS_MAX = 3             # candidate splits of the directions tried by the order fits
SPLIT_MARGIN_DEG = 8.0     # splits within this of the best spacing error are candidates
SECTIONS = ("base", "middle", "tip")


@dataclass(frozen=True)
class TrackerAxis:
    """The straight backbone's direction (unit, base to tip, tracker frame) as estimated by
    :func:`tracker_axis`, its angle from the tracker z axis (deg) and whether the mapping turns
    the tips to put it along z (more than :data:`AXIS_TURN_DEG` away)."""

    axis: tuple[float, float, float]
    angle_deg: float
    applied: bool

    def rotation(self) -> np.ndarray:
        """(3, 3): the frame the mapping works in from the tracker frame (``p_work = R p``);
        the identity unless applied; else the smallest rotation taking ``axis`` to z."""
        if not self.applied:
            return np.eye(3)
        from scipy.spatial.transform import Rotation  # lazy: keeps ``tendril`` start-up quick

        return Rotation.align_vectors([[0.0, 0.0, 1.0]], [self.axis])[0].as_matrix()

    def as_dict(self) -> dict[str, object]:
        return {"axis": [round(x, 4) for x in self.axis], "angle_from_tracker_z_deg": round(self.angle_deg, 2),
                "turned": self.applied, "method": "direction of least spread of the training tips, signed "
                                                  "towards the straight pose (tendril_model.calibration.mapping)"}


def tracker_axis(rec: Recording) -> TrackerAxis:
    """The straight backbone's direction in the tracker frame from the tips of ``rec``: the
    eigenvector of their covariance with the smallest eigenvalue, signed so that the rows nearest
    the zero reference (:data:`HOME_FRACTION` of them) lie above the mean."""
    P = rec.tip_mm - rec.tip_mm.mean(axis=0)
    _, V = np.linalg.eigh(np.cov(P.T))
    a = V[:, 0]
    S = rec.servo_mm
    near = np.abs(S - np.median(S, axis=0)).max(axis=1)
    home = np.argsort(near, kind="stable")[:max(3, int(HOME_FRACTION * rec.n))]
    if float(P[home].mean(axis=0) @ a) < 0:
        a = -a
    angle = math.degrees(math.acos(max(-1.0, min(1.0, float(a[2])))))
    return TrackerAxis((float(a[0]), float(a[1]), float(a[2])), angle, angle > AXIS_TURN_DEG)


@dataclass(frozen=True)
class Mapping:
    """columns[i]: file column of tendon i (section-major: base 0-2, middle 3-5, tip 6-8);
    signs[i] = +1 when a larger column value pulls. Evidence per tendon for the report."""

    columns: tuple[int, ...]
    signs: tuple[int, ...]
    servo_ids: tuple[str, ...]
    directions_deg: tuple[float, ...]
    tip_mm_per_mm: tuple[float, ...]
    pull_rows: tuple[int, ...]
    single_pull_rows: tuple[int, ...]        # 0-based rows of the pull recording used
    spacing_error_deg: float
    runner_up_spacing_error_deg: float
    source: str
    section_order: dict[str, float] | None = None   # fit RMS (mm) of each order tried, by order
    section_order_full: dict[str, float] | None = None   # the best orders' RMS fitted on every training row
    section_turn_deg: tuple[float, float, float] = (0.0, 0.0, 0.0)  # added to each section's file angles
    tracker_axis: TrackerAxis | None = None     # the backbone's direction found in the tracker frame
    splits: tuple[Split, ...] = ()              # the candidate splits (candidate_splits), this one's is split
    split: int = 0                              # index of this mapping's split in splits
    outside_margin_spacing_error_deg: float = math.inf   # the best spacing error of the splits not candidates
    split_fits: tuple[dict[str, object], ...] | None = None   # per split: its orders' fit RMS (order_sections)

    def nominal_deg(self, file_deg: np.ndarray) -> np.ndarray:
        """(9,) the robot file's tendon angles (deg) with each section turned by ``section_turn_deg``."""
        return np.asarray(file_deg, dtype=float) + np.repeat(self.section_turn_deg, 3)

    def pulls(self, servo_mm: np.ndarray) -> np.ndarray:
        """(n, 9) tendon pulls in section-major order, mm, + = pull."""
        return servo_mm[:, list(self.columns)] * np.asarray(self.signs, dtype=float)

    def _split_evidence(self) -> dict[str, object]:
        fits = self.split_fits or ()
        return {"method": f"the splits within {SPLIT_MARGIN_DEG:g} deg of the best spacing error, ranked by "
                          f"the spread of tip motion per mm within their triples, at most {SPLITS_MAX} (the best "
                          "by spacing always kept); each split's six orders fitted as for section_order_fit_rms_mm",
                "chosen": self.split,
                "outside_margin_spacing_error_deg": (None if not math.isfinite(self.outside_margin_spacing_error_deg)
                                                     else round(self.outside_margin_spacing_error_deg, 3)),
                "splits": [{"triples": [[f"servo_{self.servo_ids[c]}_mm" for c in t] for t in sp.triples],
                            "spacing_error_deg": round(sp.spacing_error_deg, 3),
                            "tip_mm_per_mm_spread": round(sp.slope_spread, 4),
                            **(fits[i] if i < len(fits) else {})}
                           for i, sp in enumerate(self.splits)]}

    def as_dict(self) -> dict[str, object]:
        return {"source": self.source, "method": "single-tendon pulls (tendril_model.calibration.mapping)",
                "section_order_fit_rms_mm": self.section_order,
                "section_order_full_fit_rms_mm": self.section_order_full,
                "section_turn_deg": [round(t, 3) for t in self.section_turn_deg],
                "tracker_axis": None if self.tracker_axis is None else self.tracker_axis.as_dict(),
                "spacing_error_deg": round(self.spacing_error_deg, 3),
                "runner_up_spacing_error_deg": round(self.runner_up_spacing_error_deg, 3),
                "split_candidates": self._split_evidence(),
                "tendons": [{"section": SECTIONS[i // 3], "tendon": i % 3, "column": f"servo_{self.servo_ids[c]}_mm",
                             "sign": self.signs[i], "direction_deg": round(self.directions_deg[i], 2),
                             "tip_mm_per_mm": round(self.tip_mm_per_mm[i], 3), "pull_rows": self.pull_rows[i]}
                            for i, c in enumerate(self.columns)]}


def _pull_evidence(rec: Recording) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Per column: sign, direction (rad), tip motion per mm, rows used; and the rows (indices)."""
    S = rec.servo_mm
    m = S.shape[1]
    med = np.median(S, axis=1, keepdims=True)
    dev = np.abs(S - med)
    top = np.argmax(dev, axis=1)
    others = np.where(np.arange(m)[None, :] == top[:, None], np.nan, S)
    spread = np.nanmax(others, axis=1) - np.nanmin(others, axis=1)
    alone = (dev.max(axis=1) > MARGIN_MM) & (spread < MARGIN_MM / 2)
    used = np.flatnonzero(alone)
    sign, direc, slope, count = np.zeros(m), np.zeros(m), np.zeros(m), np.zeros(m, dtype=int)
    for c in range(m):
        rows = np.flatnonzero(alone & (top == c))
        count[c] = rows.size
        if count[c] < MIN_ROWS or np.ptp(S[rows, c]) < MARGIN_MM:
            raise CalibrationDataError(f"{rec.source}: column servo_{rec.servo_ids[c]}_mm: {count[c]} single-pull "
                                       f"row(s); expected at least {MIN_ROWS} rows where it alone moves by over "
                                       f"{MARGIN_MM} mm (give --pull with single-tendon pulls)")
        v, tip = S[rows, c], rec.tip_mm[rows]
        dz = np.polyfit(v, tip[:, 2], 1)[0]
        sign[c] = -1.0 if dz > 0 else 1.0
        w = sign[c] * v
        upper = w >= 0.5 * w.max()           # the taut part of the pull, past any slack
        if upper.sum() < 2 or np.ptp(w[upper]) <= 0:
            upper = np.ones_like(upper)
        g = sign[c] * np.polyfit(v[upper], tip[upper, :2], 1)[0]
        direc[c], slope[c] = math.atan2(g[1], g[0]), float(np.hypot(*g))
    return sign, direc, slope, count, used


def _triple_error(angles: np.ndarray) -> float:
    a = np.sort(np.mod(angles, 2 * math.pi))
    gaps = np.diff(np.concatenate([a, a[:1] + 2 * math.pi]))
    return float(np.sqrt(np.mean((np.degrees(gaps) - 120.0) ** 2)))


@dataclass(frozen=True)
class Split:
    """The nine pull columns split into three triples (file columns; sorted by their mean tip
    motion per mm, largest first), the split's 120 deg spacing error (deg, the mean over its
    triples of :func:`_triple_error`) and the spread of tip motion per mm within its triples
    (the log's deviations from each triple's mean, root of their sum of squares over the six
    degrees of freedom; dimensionless, 0.05 is about 5 %)."""

    triples: tuple[tuple[int, int, int], ...]
    spacing_error_deg: float
    slope_spread: float


def candidate_splits(direc: np.ndarray, slope: np.ndarray) -> tuple[list[Split], list[Split], float]:
    """The splits of the nine pull directions ``direc`` (rad) that the directions cannot tell
    apart, at most :data:`SPLITS_MAX`; the two best splits by spacing error; the smallest spacing
    error outside the margin (inf if none).

    Every split into three triples is scored by its 120 deg spacing error; those within
    :data:`SPLIT_MARGIN_DEG` of the best are candidates. A wrong split can score better than the
    right one only by trading directions that nearly coincide (two sections turned about 0 or
    60 deg from each other), and by at most the right split's own error, which is the scatter of
    the pulls' directions about 120 deg. The candidates are ranked by ``slope`` (tip motion per
    mm) alike within their triples (:class:`Split`, smallest spread first): a section's three
    tendons pull through the same lever on the same backbone, and sections differ. The best split
    by spacing is always kept (it alone when no other is within the margin: then nothing differs
    from a split by spacing alone).

    Measured (docs/calibration.md, the second robot with its sections turned 0 to +-62 deg and
    mixed): the right split's error is 5.8-7.9 deg (v4: 6.5 from tendon_pull.csv, 8.7 from
    train.csv), the best split's beat it by up to 3.1 deg (0 deg turn, where it was the 34th
    best), and the right split had the smallest spread in every case; 8 deg leaves the v4's next
    split (10.0 deg above its best, tendon_pull.csv) out. Each candidate costs six short fits."""
    ls = np.log(np.maximum(slope, 1e-9))
    scored = sorted((sum(_triple_error(direc[list(t)]) for t in part) / 3.0, part)
                    for part in _partitions(list(range(len(direc)))))
    best = scored[0][0]
    limit = best + SPLIT_MARGIN_DEG
    inside = [(e, p) for e, p in scored if e <= limit]
    outside = scored[len(inside)][0] if len(inside) < len(scored) else math.inf

    def spread(part: list[tuple[int, ...]]) -> float:
        return float(np.sqrt(sum(float(np.sum((ls[list(t)] - ls[list(t)].mean()) ** 2)) for t in part) / 6.0))

    def split(e: float, part: list[tuple[int, ...]]) -> Split:
        trip = sorted((tuple(t) for t in part), key=lambda t: -float(np.mean(slope[list(t)])))
        return Split(tuple(trip), e, spread(part))     # type: ignore[arg-type]

    first = split(*inside[0])
    kept = sorted((split(e, p) for e, p in inside), key=lambda sp: sp.slope_spread)[:SPLITS_MAX]
    if first not in kept:
        kept = [*kept[:SPLITS_MAX - 1], first]
    return kept, [split(*ep) for ep in scored[:2]], outside


def _partitions(items: list[int]):
    if not items:
        yield []
        return
    first, rest = items[0], items[1:]
    for pair in itertools.combinations(rest, 2):
        left = [x for x in rest if x not in pair]
        for tail in _partitions(left):
            yield [(first, *pair), *tail]


def identify_mapping(rec: Recording, nominal_deg: np.ndarray | None = None,
                     order: tuple[int, int, int] = (0, 1, 2), axis: TrackerAxis | None = None,
                     split: int = 0) -> Mapping:
    """The mapping of a recording with single-tendon pulls (see the module docstring).

    ``nominal_deg`` (9, the robot file's tendon angles) picks which tendon of a section is its
    tendon 0: the one whose direction, relative to the base's tendon 0, is nearest nominal.
    ``order`` permutes the triples (sorted base to tip by tip motion per mm) into sections:
    :func:`tendril_model.calibration.tendon_run.order_sections` tries every order by a fit.
    ``axis`` (:func:`tracker_axis`, usually of the training data): the tips are turned by its
    rotation first. ``split`` picks one of :func:`candidate_splits` (0: the most alike tip
    motion per mm within triples; the only one when the directions leave no doubt);
    :func:`~tendril_model.calibration.tendon_run.order_sections` tries each.
    """
    if rec.servo_mm.shape[1] != 9:
        raise CalibrationDataError(f"{rec.source}: header: {rec.servo_mm.shape[1]} servo_<id>_mm columns; expected 9 "
                                   f"(three sections of three tendons)")
    if axis is not None and axis.applied:
        rec = replace(rec, tip_mm=rec.tip_mm @ axis.rotation().T)
    sign, direc, slope, count, used = _pull_evidence(rec)
    splits, two_best, outside = candidate_splits(direc, slope)
    if not 0 <= split < len(splits):
        raise ValueError(f"split {split}: expected 0 to {len(splits) - 1}")
    err = splits[split].spacing_error_deg
    runner_up = next(sp for sp in two_best if set(sp.triples) != set(splits[split].triples)).spacing_error_deg
    part = [splits[split].triples[i] for i in order]
    nominal = np.zeros(9) if nominal_deg is None else np.radians(nominal_deg)
    cols: list[int] = []
    for j, triple in enumerate(part):
        ccw = sorted(triple, key=lambda c: math.atan2(math.sin(direc[c] - direc[triple[0]]),
                                                      math.cos(direc[c] - direc[triple[0]])) % (2 * math.pi))
        if j == 0:
            cols += ccw
            continue
        ref = direc[cols[0]] - nominal[0]

        def miss(k: int, ccw: list[int] = ccw, j: int = j, ref: float = ref) -> float:
            return sum(abs(math.remainder(direc[ccw[(k + i) % 3]] - ref - nominal[3 * j + i], 2 * math.pi))
                       for i in range(3))

        k0 = min(range(3), key=miss)
        cols += [ccw[(k0 + i) % 3] for i in range(3)]
    turn = [0.0]
    for j in (1, 2):
        d = [direc[cols[3 * j + i]] - direc[cols[0]] - (nominal[3 * j + i] - nominal[0]) for i in range(3)]
        mean = math.degrees(math.atan2(sum(math.sin(x) for x in d), sum(math.cos(x) for x in d)))
        turn.append(mean if abs(mean) > TURN_DEG else 0.0)
    return Mapping(columns=tuple(cols), signs=tuple(int(sign[c]) for c in cols), servo_ids=rec.servo_ids,
                   directions_deg=tuple(math.degrees(direc[c]) for c in cols),
                   tip_mm_per_mm=tuple(float(slope[c]) for c in cols), pull_rows=tuple(int(count[c]) for c in cols),
                   single_pull_rows=tuple(int(i) for i in used),
                   spacing_error_deg=err, runner_up_spacing_error_deg=runner_up, source=rec.source,
                   section_turn_deg=(turn[0], turn[1], turn[2]), tracker_axis=axis, splits=tuple(splits),
                   split=split, outside_margin_spacing_error_deg=outside)
