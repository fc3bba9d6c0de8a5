"""The whole robot's kinematics as CasADi Functions: one source of truth.

:class:`TendrilModel` builds, once per robot description, CasADi ``Function`` objects that
the optimiser calls symbolically and the rest of the code evaluates numerically (vectorised
over many knots through :meth:`TendrilModel.evaluate`, which uses ``Function.map``).

Conventions (docs/model.md §2-6, interfaces.md):

* ``q`` is the 9-vector ``(s, b_x, b_y)`` of base, middle and tip, SI (m, rad), each in its
  own section base frame. It is the *effective* (calibrated) shape: forward kinematics uses
  it directly. Calibration enters on the tendon side: the geometric shape that the tendons
  see is ``s_g = z + (s - z)/g_e`` and ``b_g = b/g_b(s)`` with ``g_b(s) = g_b0 + k (s - z)``
  (z: zero-reference length; see :func:`geometric_from_calibrated`).
* Tendon path lengths ``L`` (m) run from the actuator package at the robot base to each
  tendon's termination at the distal end of its section; they are in section-major tendon
  order (base 1..3, middle 1..3, tip 1..3). ``L = M q_g`` with the block lower-triangular
  coupling matrix ``M`` (docs/model.md §6, eq. C1/M).
* Strain rates are path strain rates ``eps_dot = L_dot / L`` (1/s), with coupling.
* Positions are in the robot base frame (origin at the base of the base section, +z along
  the backbone tangent there, +x towards base tendon 1).
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from pathlib import Path

import casadi as ca
import numpy as np

from tendril_model.arc import arc_sagitta, arc_transform
from tendril_model.compiled import cache_dir, publish, source_digest
from tendril_model.description import N_SECTIONS, RobotDescription

NQ = 9
#: Knots per evaluation block of :meth:`TendrilModel.evaluate` (one cached ``fn.map`` of
#: this size per function serves every longer evaluation).
MAP_BLOCK = 128

# every Function (or list of them) _build makes: what the model cache stores
_MODEL_FUNCTIONS = ("tendon_lengths", "q_from_lengths", "tip_pose", "section_frame", "backbone", "capsules",
                    "prickles", "strain_jacobian", "qdot_from_strain", "step", "base_inextensibility",
                    "section_rates_exact", "section_rates_first_order", "to_kappa_phi", "from_kappa_phi",
                    "section_strain_jacobian")

CALIBRATION_FIELDS = ("extension_gain", "bending_gain", "bending_gain_slope_per_m", "zero_length_m")
"""Order of the per-section calibration vector (dimensionless, dimensionless, 1/m, m)."""
COUPLING_OFFSET = len(CALIBRATION_FIELDS) * N_SECTIONS
N_CALIBRATION = COUPLING_OFFSET + N_SECTIONS
"""The calibration vector: :data:`CALIBRATION_FIELDS` per section (12), then per section its
``distal_coupling`` (3, dimensionless: m of its length per m of the next distal section's
geometric extension; the tip's is unused)."""


def _section_calibration(cal: ca.SX | ca.DM, j: int) -> tuple:
    g_e, g_b, slope, z = (cal[4 * j + i] for i in range(4))
    return g_e, g_b, slope, z


def _coupling(cal: ca.SX | ca.DM, j: int) -> ca.SX | ca.DM | None:
    """Section j's coupling to its distal neighbour's geometric extension; ``None`` for the tip,
    which has no distal section. (A numeric coupling of 0 leaves the expressions as they were:
    CasADi drops ``0 * x`` and ``x - 0``.)"""
    return None if j + 1 >= N_SECTIONS else cal[COUPLING_OFFSET + j]


def geometric_from_calibrated(q: ca.SX, cal: ca.SX | ca.DM) -> ca.SX:
    """The shape the tendons see (geometric) from the shape the robot shows (calibrated).

    ``cal`` is the calibration vector (:data:`N_CALIBRATION` values). Per section, ``s_g = z + (s - z - c dS)/g_e`` with
    ``dS = s_g' - z'`` the next distal section's geometric extension (so the sections are
    solved from the tip down) and ``b_g = b / (g_b + k (s - z))``. The one formula both the
    model (constant ``cal``) and the calibration fit (symbolic ``cal``) use.
    """
    out: list = [None] * N_SECTIONS
    distal_extension = None
    for j in reversed(range(N_SECTIONS)):
        g_e, g_b, slope, z = _section_calibration(cal, j)
        s = q[3 * j]
        gain = g_b + slope * (s - z)
        c = _coupling(cal, j)
        shown_extension = s - z if c is None else s - z - c * distal_extension
        s_g = z + shown_extension / g_e
        out[j] = [s_g, q[3 * j + 1] / gain, q[3 * j + 2] / gain]
        distal_extension = s_g - z
    return ca.vertcat(*[v for block in out for v in block])


def calibrated_from_geometric(q_g: ca.SX, cal: ca.SX | ca.DM) -> ca.SX:
    """Inverse of :func:`geometric_from_calibrated`: ``s = z + g_e (s_g - z) + c (s_g' - z')``,
    ``b = g_b(s) b_g``."""
    out = []
    for j in range(N_SECTIONS):
        g_e, g_b, slope, z = _section_calibration(cal, j)
        s = z + g_e * (q_g[3 * j] - z)
        c = _coupling(cal, j)
        if c is not None:
            s = s + c * (q_g[3 * (j + 1)] - _section_calibration(cal, j + 1)[3])
        gain = g_b + slope * (s - z)
        out += [s, gain * q_g[3 * j + 1], gain * q_g[3 * j + 2]]
    return ca.vertcat(*out)


def section_tendon_matrix(radius: float, angles: tuple[float, ...] | np.ndarray) -> np.ndarray:
    """A with rows [1, -R cos th_i, -R sin th_i]: l = A q for one section's tendons (m)."""
    th = np.asarray(angles, dtype=float)
    return np.column_stack([np.ones_like(th), -radius * np.cos(th), -radius * np.sin(th)])


@dataclass(frozen=True)
class PrickleMount:
    """One hook set: section index, arc fraction along it (0 base, 1 distal end), the side
    it grasps from along the backbone (-1 proximal, +1 distal) and its label; ``junction``:
    it sits on the spacer joining the section to the next (placed by that section's frame)."""

    section: int
    fraction: float
    side: float
    label: str
    junction: bool = False


@dataclass(frozen=True)
class CapsuleLayout:
    """Where the collision capsules sit: per capsule, its section and arc fractions."""

    section: np.ndarray        # (C,) int
    frac_start: np.ndarray     # (C,) float in [0, 1]
    frac_end: np.ndarray       # (C,)
    pieces: np.ndarray         # (C,) capsules in that section


class TendrilModel:
    """CasADi Functions for one robot description (see module docstring for conventions).

    Functions (inputs/outputs SI; ``q`` is 9x1):

    * ``tendon_lengths(q) -> L`` (9x1, m), exact and affine in q.
    * ``q_from_lengths(L) -> q`` by forward substitution through the blocks of M.
    * ``tip_pose(q) -> (p 3x1, R 3x3)`` in the robot base frame.
    * ``section_frame[j](q, frac) -> (p, R)``: frame at fraction ``frac`` of section j.
    * ``backbone(q) -> P`` (3 x n), points at ``backbone_fractions`` of each section.
    * ``capsules(q) -> (A 3xC, B 3xC, r 1xC, chord_error 1xC)``; radius = outer radius +
      chord error (the sagitta), so the straight capsules cover the arc.
    * ``prickles(q) -> (P 3xH, D 3xH)``: hook tip points and the unit direction they face.
    * ``strain_jacobian(q) -> J`` (9x9): eps_dot = J q_dot, exact, with coupling.
    * ``qdot_from_strain(q, eps_dot) -> q_dot``: the dynamics, q_dot = J^-1 eps_dot.
    * ``step(q, eps_dot, dt) -> q_next``: exact for piecewise-constant strain rates
      (L' = L * exp(eps_dot dt), q' = M^-1 L').
    * ``base_inextensibility(q, eps_dot, dt) -> c``: sum_i L_base,i (exp(eps_i dt) - 1),
      which must be 0: the base's three tendons carry two degrees of freedom.
    """

    def __init__(self, robot: RobotDescription, backbone_points_per_section: int = 5) -> None:
        self.robot = robot
        secs = robot.sections
        self.section_A = [section_tendon_matrix(s.tendon_radius_m, s.tendon_angles_rad) for s in secs]
        # Coupling: tendon i of section j crosses every proximal section k <= j at its own
        # radius R_j and angle theta_{j,i} (torsion-free frames; docs/model.md §6).
        M = np.zeros((NQ, NQ))
        for j in range(N_SECTIONS):
            for k in range(j + 1):
                M[3 * j:3 * j + 3, 3 * k:3 * k + 3] = self.section_A[j]
        self.M = M
        self.calibration = np.array([*(v for s in secs for v in s.calibration.vector()),
                                     *(s.calibration.distal_coupling for s in secs)])
        self.zero_length = np.array([s.calibration.zero_length_m for s in secs])
        self.q_zero = np.array([v for s in secs for v in (s.calibration.zero_length_m, 0.0, 0.0)])
        self.q_lower = np.array([v for s in secs for v in (s.length_min_m, -s.bend_max_rad, -s.bend_max_rad)])
        self.q_upper = np.array([v for s in secs for v in (s.length_max_m, s.bend_max_rad, s.bend_max_rad)])
        self.bend_max = np.array([s.bend_max_rad for s in secs])
        self.backbone_fractions = np.arange(1, backbone_points_per_section + 1) / backbone_points_per_section
        self._build_or_load(backbone_points_per_section)
        self._mapped: dict[tuple[str, int], ca.Function] = {}
        self._keep: list[ca.Function] = []

    # ------------------------------------------------------------------------------------
    # the built functions, kept on disk

    def _build_or_load(self, points_per_section: int) -> None:
        """Build the model's functions (``_build``), or read the same functions back from the
        cache: building them from Python takes about 0.17 s, deserialising them about 0.015 s.
        The key hashes CasADi's version, the robot description and the source of this package,
        so a changed robot or formula builds anew. The file is our own CasADi serialisation
        (never a file a user hands in); an unreadable one is rebuilt, an unwritable cache
        ignored."""
        h = hashlib.sha256(f"{ca.__version__}\0{self.robot.sha256()}\0{points_per_section}\0".encode())
        h.update(source_digest(Path(__file__).parent))
        path = cache_dir() / f"model_{h.hexdigest()[:24]}.json"
        try:
            stored = json.loads(path.read_text())
            self._restore(stored)
            return
        except (OSError, ValueError, KeyError, RuntimeError):
            pass
        self._build()
        try:
            publish(path, lambda staged: staged.write_text(json.dumps(self._stored())))
        except OSError:
            pass

    def _stored(self) -> dict:
        """The built functions (serialised) and the names ``_build`` made alongside them."""
        fns = {}
        for name in _MODEL_FUNCTIONS:
            value = getattr(self, name)
            fns[name] = [f.serialize() for f in value] if isinstance(value, list) else value.serialize()
        return {"functions": fns, "prickle_names": list(self.prickle_names)}

    def _restore(self, stored: dict) -> None:
        for name in _MODEL_FUNCTIONS:
            value = stored["functions"][name]
            setattr(self, name, [ca.Function.deserialize(v) for v in value] if isinstance(value, list)
                    else ca.Function.deserialize(value))
        self.prickle_names = list(stored["prickle_names"])
        self.layout = self.capsule_layout()

    # ------------------------------------------------------------------------------------
    # symbolic building blocks (SX)

    def geometric_q(self, q: ca.SX) -> ca.SX:
        """The shape the tendons see, from the effective shape (inverse calibration gains)."""
        return geometric_from_calibrated(q, ca.DM(self.calibration))

    def effective_q(self, q_geom: ca.SX) -> ca.SX:
        """Inverse of :meth:`geometric_q`: the calibrated shape from the geometric one."""
        return calibrated_from_geometric(q_geom, ca.DM(self.calibration))

    def geometric_from_lengths(self, L: ca.SX) -> ca.SX:
        """Geometric shape from tendon lengths, q_g = M^-1 L, by forward substitution."""
        blocks = []
        for j in range(N_SECTIONS):
            rhs = L[3 * j:3 * j + 3]
            for k in range(j):
                rhs = rhs - ca.DM(self.M[3 * j:3 * j + 3, 3 * k:3 * k + 3]) @ blocks[k]
            blocks.append(ca.DM(np.linalg.inv(self.section_A[j])) @ rhs)
        return ca.vertcat(*blocks)

    def calibrated_tip_function(self) -> ca.Function:
        """``calibrated_tip(payout, cal) -> (p, q)`` with the calibration as an input.

        ``payout`` (9, tendon order, m) is relative to the zero reference of ``cal`` (every
        section at its zero-reference length z, straight), so the tendon lengths are
        ``M q_g0(z) + payout`` and ``q_g = q_g0(z) + M^-1 payout``. ``cal`` is the calibration
        vector (:data:`N_CALIBRATION`: :data:`CALIBRATION_FIELDS` per section, then the
        couplings). ``p`` (3) is the tip in the robot base frame and ``q`` (9) the calibrated
        shape. The same expressions as the model's own functions, for fitting calibration
        parameters.
        """
        payout = ca.SX.sym("payout", NQ)
        cal = ca.SX.sym("cal", N_CALIBRATION)
        q_g0 = ca.vertcat(*[v for j in range(N_SECTIONS) for v in (cal[4 * j + 3], 0.0, 0.0)])
        q = calibrated_from_geometric(q_g0 + self.geometric_from_lengths(payout), cal)
        p_tip = self._chain(q)[-1][1]
        return ca.Function("calibrated_tip", [payout, cal], [p_tip, q], ["payout", "cal"], ["p", "q"])

    def _chain(self, q: ca.SX) -> list[tuple[ca.SX, ca.SX]]:
        """Base frames of each section (R, p) plus the tip frame, in the robot frame."""
        frames = [(ca.SX.eye(3), ca.SX.zeros(3))]
        for j in range(N_SECTIONS):
            Rj, pj = arc_transform(q[3 * j], q[3 * j + 1], q[3 * j + 2])
            R0, p0 = frames[-1]
            frames.append((R0 @ Rj, p0 + R0 @ pj))
        return frames

    def _point(self, q: ca.SX, frames: list, j: int, frac: float | ca.SX) -> tuple[ca.SX, ca.SX]:
        """Frame at arc fraction ``frac`` of section j: the arc formula with (frac s, frac b)."""
        R0, p0 = frames[j]
        Rf, pf = arc_transform(frac * q[3 * j], frac * q[3 * j + 1], frac * q[3 * j + 2])
        return p0 + R0 @ pf, R0 @ Rf

    def capsule_layout(self) -> CapsuleLayout:
        sec, fa, fb, pieces = [], [], [], []
        for j, s in enumerate(self.robot.sections):
            n = s.capsules
            for i in range(n):
                sec.append(j)
                fa.append(i / n)
                fb.append((i + 1) / n)
                pieces.append(n)
        return CapsuleLayout(np.array(sec), np.array(fa), np.array(fb), np.array(pieces))

    def _build(self) -> None:
        q = ca.SX.sym("q", NQ)
        L_sym = ca.SX.sym("L", NQ)
        eps = ca.SX.sym("eps_dot", NQ)
        dt = ca.SX.sym("dt")
        frac = ca.SX.sym("frac")
        M = ca.DM(self.M)
        qg = self.geometric_q(q)
        L = M @ qg
        self.tendon_lengths = ca.Function("tendon_lengths", [q], [L], ["q"], ["L"])

        q_from_L = self.effective_q(self.geometric_from_lengths(L_sym))
        self.q_from_lengths = ca.Function("q_from_lengths", [L_sym], [q_from_L], ["L"], ["q"])

        frames = self._chain(q)
        R_tip, p_tip = frames[-1]
        self.tip_pose = ca.Function("tip_pose", [q], [p_tip, R_tip], ["q"], ["p", "R"])
        self.section_frame = []
        for j in range(N_SECTIONS):
            p_f, R_f = self._point(q, frames, j, frac)
            self.section_frame.append(ca.Function(f"frame_{self.robot.sections[j].name}", [q, frac],
                                                  [p_f, R_f], ["q", "frac"], ["p", "R"]))

        pts = [self._point(q, frames, j, f)[0] for j in range(N_SECTIONS) for f in self.backbone_fractions]
        self.backbone = ca.Function("backbone", [q], [ca.horzcat(*pts)], ["q"], ["P"])

        lay = self.capsule_layout()
        self.layout = lay
        A_pts, B_pts, radii, chord = [], [], [], []
        cache: dict[tuple[int, float], ca.SX] = {}

        def pt(j: int, f: float) -> ca.SX:
            key = (j, round(float(f), 12))
            if key not in cache:
                # section ends are the next section's base frame; reuse it
                cache[key] = frames[j + 1][1] if f == 1.0 else (frames[j][1] if f == 0.0
                                                                 else self._point(q, frames, j, f)[0])
            return cache[key]

        sag = [arc_sagitta(q[3 * j], q[3 * j + 1], q[3 * j + 2], s.capsules)
               for j, s in enumerate(self.robot.sections)]
        for c in range(len(lay.section)):
            j = int(lay.section[c])
            A_pts.append(pt(j, lay.frac_start[c]))
            B_pts.append(pt(j, lay.frac_end[c]))
            chord.append(sag[j])
            radii.append(self.robot.sections[j].outer_radius_m + sag[j])
        self.capsules = ca.Function("capsules", [q], [ca.horzcat(*A_pts), ca.horzcat(*B_pts),
                                                      ca.horzcat(*radii), ca.horzcat(*chord)],
                                    ["q"], ["A", "B", "r", "chord_error"])

        P_h, D_h, self.prickle_names = self._prickle_expressions(q, frames)
        self.prickles = ca.Function("prickles", [q], [P_h, D_h], ["q"], ["P", "D"])

        dqg_dq = ca.jacobian(qg, q)  # constant and diagonal unless a bending gain varies with length
        if dqg_dq.is_constant():
            dqg_dq = ca.evalf(dqg_dq)  # keeps the linear solves below numeric
        J = ca.densify(ca.diag(1 / L) @ M @ dqg_dq)
        self.strain_jacobian = ca.Function("strain_jacobian", [q], [J], ["q"], ["J"])
        qdot = ca.solve(M @ dqg_dq, L * eps)
        self.qdot_from_strain = ca.Function("qdot_from_strain", [q, eps], [qdot], ["q", "eps_dot"], ["q_dot"])
        L_next = L * ca.exp(eps * dt)
        q_next = ca.substitute(q_from_L, L_sym, L_next)
        self.step = ca.Function("step", [q, eps, dt], [q_next], ["q", "eps_dot", "dt"], ["q_next"])
        c_base = ca.sum1(L[0:3] * (ca.exp(eps[0:3] * dt) - 1))
        self.base_inextensibility = ca.Function("base_inextensibility", [q, eps, dt], [c_base],
                                                ["q", "eps_dot", "dt"], ["c"])

        # Exact section-local rates (s_dot/s, u_dot) from the section's own tendon strain
        # rates, and the paper's first-order form (corrected, docs/model.md §3), which is
        # a constant map and only an approximation: its errors are O(R kappa) and O(strain).
        self.section_rates_exact = []
        self.section_rates_first_order = []
        eps3 = ca.SX.sym("eps_local", 3)
        for j in range(N_SECTIONS):
            A = ca.DM(self.section_A[j])
            qj = qg[3 * j:3 * j + 3]
            qdot_j = ca.solve(A, (A @ qj) * eps3)
            s_j, b_j = qj[0], qj[1:3]
            u_dot = (qdot_j[1:3] * s_j - b_j * qdot_j[0]) / s_j**2
            self.section_rates_exact.append(ca.Function(
                f"section_rates_exact_{j}", [q, eps3], [ca.vertcat(qdot_j[0] / s_j, u_dot)],
                ["q", "eps_local"], ["rates"]))
            th = np.asarray(self.robot.sections[j].tendon_angles_rad)
            R_t = self.robot.sections[j].tendon_radius_m
            n = np.column_stack([np.cos(th), np.sin(th)])
            F = np.vstack([np.full((1, 3), 1 / 3), -(2 / (3 * R_t)) * n.T])
            self.section_rates_first_order.append(ca.Function(
                f"section_rates_first_order_{j}", [eps3], [ca.DM(F) @ eps3], ["eps_local"], ["rates"]))

        # Display conversions, per section: (s, b) <-> (s, kappa, phi). phi is undefined at
        # b = 0 (reported as 0 there); kappa >= 0 in 1/m.
        q3 = ca.SX.sym("q_section", 3)
        skp = ca.SX.sym("s_kappa_phi", 3)
        bend = ca.sqrt(q3[1] ** 2 + q3[2] ** 2)
        self.to_kappa_phi = ca.Function("to_kappa_phi", [q3], [ca.vertcat(q3[0], bend / q3[0],
                                                                           ca.atan2(q3[2], q3[1]))],
                                        ["q_section"], ["s_kappa_phi"])
        gamma = skp[1] * skp[0]
        self.from_kappa_phi = ca.Function("from_kappa_phi", [skp], [ca.vertcat(skp[0], gamma * ca.cos(skp[2]),
                                                                             gamma * ca.sin(skp[2]))],
                                          ["s_kappa_phi"], ["q_section"])

        # Section-local strain Jacobian (one section's own tendons inside it), for analysis.
        self.section_strain_jacobian = []
        for j in range(N_SECTIONS):
            A = ca.DM(self.section_A[j])
            G = dqg_dq[3 * j:3 * j + 3, 3 * j:3 * j + 3]
            lj = A @ qg[3 * j:3 * j + 3]
            Jj = ca.densify(ca.diag(1 / lj) @ A @ G)
            self.section_strain_jacobian.append(ca.Function(
                f"section_strain_jacobian_{j}", [q], [Jj], ["q"], ["J"]))

    def _prickle_expressions(self, q: ca.SX, frames: list) -> tuple[ca.SX, ca.SX, list[str]]:
        """Hook tips and the unit direction each tip points along (robot frame).

        A hook is a nail leaving its collar radially at the collar radius and bent by
        ``hook_bend`` (90-120 deg) towards the side it grasps from: its tip is
        collar_radius * radial + hook_length * D, with D = cos(bend) radial + sin(bend) a,
        where a is the grasp side along the backbone. Ring design (A): a = proximal, so
        shortening the section pulls the hooks onto a bar just proximal of them. Opposed
        design (B): the set on the tip's first spacer has a = proximal, the set on the
        middle's last spacer (the junction) a = distal, so the two face each other.
        """
        pk = self.robot.prickles
        names: list[str] = []
        P, D = [], []
        cb, sb = np.cos(pk.hook_bend_rad), np.sin(pk.hook_bend_rad)

        def hook_set(p_s, R_s, side: float, label: str) -> None:
            axial = R_s @ ca.DM([0.0, 0.0, side])
            for h in range(pk.hooks):
                a = pk.hook_angle_offset_rad + 2 * np.pi * h / pk.hooks
                radial = R_s @ ca.DM([np.cos(a), np.sin(a), 0.0])
                direction = cb * radial + sb * axial
                P.append(p_s + pk.collar_radius_m * radial + pk.hook_length_m * direction)
                D.append(direction)
                names.append(f"{label}_hook{h}")

        for mount in self.prickle_mounts():
            if mount.junction:      # the section's distal end: the next section's base frame
                p_s, R_s = frames[mount.section + 1][1], frames[mount.section + 1][0]
            else:
                p_s, R_s = self._point(q, frames, mount.section, mount.fraction)
            hook_set(p_s, R_s, mount.side, mount.label)
        return ca.horzcat(*P), ca.horzcat(*D), names

    def prickle_mounts(self) -> list[PrickleMount]:
        """Where each hook set sits (section index, arc fraction of that section in [0, 1],
        the side it grasps from along the backbone: -1 proximal, +1 distal): the one
        description of the prickle geometry, read by the hook expressions and by
        :meth:`prickle_capsules`. Ring design (A): ``prickles.spacer`` of ``prickles.section``;
        opposed design (B): the tip's ``opposed_tip_spacer`` (proximal) and the middle's last
        spacer, the junction (distal)."""
        pk = self.robot.prickles
        if pk.design == "ring":
            j = [s.name for s in self.robot.sections].index(pk.section)
            n_sp = self.robot.sections[j].spacer_count
            idx = pk.spacer % n_sp
            return [PrickleMount(j, idx / (n_sp - 1), -1.0, f"ring_{pk.section}_{idx}")]
        n_tip = self.robot.sections[2].spacer_count
        return [PrickleMount(2, pk.opposed_tip_spacer / (n_tip - 1), -1.0, "tip_set"),
                PrickleMount(1, 1.0, 1.0, "middle_set", junction=True)]

    def prickle_capsules(self) -> list[int]:
        """Indices of the collision capsules that carry prickle hardware: per hook set, the
        capsules of its section whose span holds its arc fraction, and at a section end also
        the capsule next across the boundary (the spacer sits between them)."""
        lay = self.layout
        n_sec = len(self.robot.sections)
        caps: list[int] = []
        for m in self.prickle_mounts():
            on = ((lay.section == m.section) & (lay.frac_start - 1e-12 <= m.fraction)
                  & (m.fraction <= lay.frac_end + 1e-12))
            caps += [int(c) for c in np.nonzero(on)[0]]
            if m.fraction >= 1.0 and m.section + 1 < n_sec:
                caps.append(int(np.nonzero(lay.section == m.section + 1)[0][0]))
            if m.fraction <= 0.0 and m.section > 0:
                caps.append(int(np.nonzero(lay.section == m.section - 1)[0][-1]))
        return sorted(set(caps))

    # ------------------------------------------------------------------------------------
    # numeric evaluation, vectorised over knots

    def mapped(self, fn: ca.Function, n: int) -> ca.Function:
        """``fn.map(n)`` cached by (name, n)."""
        key = (f"{fn.name()}@{id(fn)}", n)
        if key not in self._mapped:
            self._keep.append(fn)  # keeps id(fn) unique while the map is cached
            self._mapped[key] = fn.map(n)
        return self._mapped[key]

    def evaluate(self, fn: ca.Function, *columns: np.ndarray) -> list[np.ndarray]:
        """Evaluate ``fn`` on K knots at once through ``fn.map(K)``.

        Each argument is (K, n_in) or broadcastable (a 1-D vector is one knot). Returns per
        output an array (K, rows, cols), squeezed to (K, rows) for column outputs. Data move
        through CasADi's buffer interface (no per-element conversion): a C-ordered (K, n)
        array is exactly the column-major memory of the mapped n x K input.
        """
        arrays = [np.atleast_2d(np.asarray(c, dtype=float)) for c in columns]
        K = max(a.shape[0] for a in arrays)
        args = [np.ascontiguousarray(np.broadcast_to(a, (K, a.shape[1]))) for a in arrays]
        for i, a in enumerate(args):
            if a.shape[1] != fn.numel_in(i):
                raise ValueError(f"{fn.name()}: input {i} needs {fn.numel_in(i)} values per knot, got {a.shape[1]}")
        outs = []
        for i in range(fn.n_out()):
            if not fn.sparsity_out(i).is_dense():
                raise ValueError(f"{fn.name()}: output {i} must be dense for evaluate()")
            rows, cols = fn.size_out(i)
            outs.append((np.empty((K, cols, rows)), cols))
        # K knots as blocks of MAP_BLOCK (one cached map) and the rest: building fn.map(n)
        # costs about 20 us per knot (120 ms for the 5,865 of a heuristic plan's acceptance
        # check), evaluating it far less; each knot's result is the same either way
        for a0 in range(0, K, MAP_BLOCK):
            a1 = min(K, a0 + MAP_BLOCK)
            buf, run = self.mapped(fn, a1 - a0).buffer()
            for i, a in enumerate(args):
                buf.set_arg(i, memoryview(a[a0:a1]))
            for i, (o, _cols) in enumerate(outs):
                buf.set_res(i, memoryview(o[a0:a1]))
            run()
        return [o[:, 0, :] if cols == 1 else o.transpose(0, 2, 1) for o, cols in outs]

    def numeric(self, fn: ca.Function) -> ca.Function:
        """A compiled twin of ``fn`` for fast numeric evaluation (same formula, see compiled.py)."""
        from tendril_model.compiled import compiled

        return compiled(fn)

    def evaluate_fast(self, fn: ca.Function, *columns: np.ndarray) -> list[np.ndarray]:
        """As :meth:`evaluate`, through the compiled twin of ``fn``."""
        return self.evaluate(self.numeric(fn), *columns)

    def bundle(self) -> ca.Function:
        """One Function with tip pose, capsule chain and strain Jacobian (shared subexpressions)."""
        if not hasattr(self, "_bundle"):
            q = ca.SX.sym("q", NQ)
            outs = [*self.tip_pose(q), *self.capsules(q), self.strain_jacobian(q)]
            self._bundle = ca.Function("bundle", [q], outs, ["q"], ["p_tip", "R_tip", "A", "B", "r",
                                                                    "chord_error", "J"])
        return self._bundle

    def decoupled_tendon_change(self, q: np.ndarray, section: int, dq: np.ndarray) -> np.ndarray:
        """Tendon length changes (9, m) that move only ``section`` by ``dq`` = (ds, dbx, dby).

        Every tendon of every section distal to (and including) the moving one changes by
        Delta s - R_j Delta b . n (docs/model.md §6): this is the coupling compensation.
        """
        q = np.asarray(q, dtype=float)
        q2 = q.copy()
        q2[3 * section:3 * section + 3] += dq
        L = self.evaluate(self.tendon_lengths, np.vstack([q, q2]))[0]
        return L[1] - L[0]

    def q_reference(self) -> np.ndarray:
        """The zero reference (extensible sections at their zero-reference length, straight)."""
        return self.q_zero.copy()
