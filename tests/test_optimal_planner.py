"""End-to-end tests of the optimal planner through the ``tendril plan`` command line.

Every plan is run once, as a real CLI process (``python -m planner.cli.main plan ...``), two at a
time (module fixture ``runs``), and then checked *independently of the planner*: the
schedule.csv is read here with the csv module, counts -> tendon lengths -> shape through
``tendril_model`` directly, capsules through ``RobotInWorld``, distances through
``CollisionWorld``, and the bar geometry comes from the scene files in ``tests/data``.

Scenes (tests/data):
* ``optimal_one_bar.toml``: base at the origin, +z; a 13 mm attachable capsule bar along x
  at depth z = 1.12 m, 40 mm off the axis (+y); a side wall at x = +0.25 m.
* ``optimal_open.toml``: only a box 1 m away (circumnutation tracking).
* ``optimal_loop_intrusion.toml``: a box intruding 5 mm into the 30 mm reference loop at +x.
* ``optimal_bar_too_far.toml``: the only bar at depth 1.42 m (full extension 1.326 m).
* ``optimal_bar_in_wall.toml``: the bar of the first scene buried in a wall.
"""

from __future__ import annotations

import csv
import json
import os
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from planner.core.robot_world import RobotInWorld
from scenes.collision import CollisionWorld
from scenes.loaders import load_scene
from tendril_model import Actuation, TendrilModel, parse_robot

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "tests" / "data"
HEADER = ["step", "t_s"] + [f"motor_{m}" for m in range(9)]

# The bar of optimal_one_bar.toml (world frame, m): centre line along x, +-0.15 m.
BAR_P0 = np.array([-0.15, 0.04, 1.12])
BAR_P1 = np.array([0.15, 0.04, 1.12])
BAR_RADIUS = 0.0065

# Circumnutation settings under test (the CLI takes mm).
PERIOD_S, AMPLITUDE_M, GROWTH_PER_CYCLE_M, CYCLES = 20.0, 0.030, 0.030, 2.0
AMPLITUDE_GROWTH_M = 0.010  # the loop widens by 10 mm per loop (the default)
CIRC_OPTS = ["--period-s", "20", "--amplitude-mm", "30", "--growth-per-cycle-mm", "30", "--opt-cycles", "2",
             "--amplitude-growth-mm", "10"]


def loop_radius(t: np.ndarray) -> np.ndarray:
    """The reference loop's radius after its ramp, m: A_0 + g_A t / P."""
    return AMPLITUDE_M + AMPLITUDE_GROWTH_M * np.asarray(t) / PERIOD_S
# The intruding box of optimal_loop_intrusion.toml: inner face at x = 25 mm.
INTRUDER_FACE_X = 0.025

FINE = 8  # independent collision check: 8 sub-steps per schedule row


# --------------------------------------------------------------------------------------
# running the CLI


@dataclass
class Run:
    args: list[str]
    out: Path
    code: int
    stdout: str
    stderr: str

    def plan(self) -> dict:
        return json.loads((self.out / "plan.json").read_text())


def _plan_args(task: str, scene: str, out: Path, knots: int, *extra: str) -> list[str]:
    return ["plan", "--method", "optimal", "--task", task, "--scene", str(DATA / scene), "--out", str(out),
            "--quiet", "--no-report", "--knots", str(knots), *extra]


def _run(args: list[str], out: Path, hash_seed: str = "0") -> Run:
    env = dict(os.environ, PYTHONHASHSEED=hash_seed)
    proc = subprocess.run([sys.executable, "-m", "planner.cli.main", *args], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=300)
    return Run(args, out, proc.returncode, proc.stdout, proc.stderr)


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> dict[str, Run]:
    """Every plan of this module, run once as a CLI process, two at a time (2 cores)."""
    base = tmp_path_factory.mktemp("optimal")
    calibrated = base / "calibrated_robot.toml"
    calibrated.write_text(calibrated_robot_text())
    jobs = {
        # a robot that bends much less than its geometry says (as calibrated robots do)
        "attach_cal": (["plan", "--method", "optimal", "--task", "attach", "--scene", "builtin:iss-rack",
                        "--out", str(base / "attach_cal"), "--quiet", "--no-report", "--knots", "60", "--robot",
                        str(calibrated)], "0"),
        "attach_a": (_plan_args("attach", "optimal_one_bar.toml", base / "attach_a", 60), "0"),
        # the same input in a second folder, another process with another hash seed
        "attach_b": (_plan_args("attach", "optimal_one_bar.toml", base / "attach_b", 60), "12345"),
        "circ": (_plan_args("circumnutate", "optimal_open.toml", base / "circ", 60, *CIRC_OPTS), "0"),
        "circ_cw": (_plan_args("circumnutate", "optimal_open.toml", base / "circ_cw", 40, "--period-s", "20",
                               "--amplitude-mm", "30", "--growth-per-cycle-mm", "30", "--opt-cycles", "1",
                               "--opt-direction", "cw"), "0"),
        # a loop of constant radius (the last --amplitude-growth-mm wins): the box intrudes 5 mm into it
        "intrusion": (_plan_args("circumnutate", "optimal_loop_intrusion.toml", base / "intrusion", 60,
                                 *CIRC_OPTS, "--amplitude-growth-mm", "0"), "0"),
        "wall": (_plan_args("attach", "optimal_bar_in_wall.toml", base / "wall", 60), "0"),
        "too_far": (_plan_args("attach", "optimal_bar_too_far.toml", base / "too_far", 60), "0"),
        "too_far_named": (_plan_args("attach", "optimal_bar_too_far.toml", base / "too_far_named", 60,
                                     "--feature", "far_bar"), "0"),
    }
    with ThreadPoolExecutor(max_workers=2) as pool:
        futures = {name: pool.submit(_run, args, Path(args[args.index("--out") + 1]), seed)
                   for name, (args, seed) in jobs.items()}
        return {name: f.result() for name, f in futures.items()}


def calibrated_robot_text() -> str:
    """The default robot with the calibration a fit to hardware might give (gains well below 1)."""
    from tendril_model.description import default_robot_text

    text = default_robot_text()
    for old, new in (("zero_length_mm = 290.0", "zero_length_mm = 294.0"), ("zero_length_mm = 98.0",
                                                                            "zero_length_mm = 104.0")):
        assert old in text
        text = text.replace(old, new)
    parts = text.split("[sections.calibration]")
    assert len(parts) == 4
    gains = {2: (0.60, 0.86), 3: (0.70, 1.12)}  # middle, tip: (bending, extension)
    for i, (g_b, g_e) in gains.items():
        parts[i] = parts[i].replace("bending_gain = 1.0", f"bending_gain = {g_b}", 1)
        parts[i] = parts[i].replace("extension_gain = 1.0", f"extension_gain = {g_e}", 1)
    return "[sections.calibration]".join(parts)


def _ok(run: Run) -> dict:
    assert run.code == 0, f"exit {run.code}\nstdout: {run.stdout}\nstderr: {run.stderr[-3000:]}"
    plan = run.plan()
    assert plan["status"] == "ok", plan["message"]
    return plan


# --------------------------------------------------------------------------------------
# independent evaluation of a plan folder


@dataclass
class Folder:
    plan: dict
    model: TendrilModel
    act: Actuation
    rw: RobotInWorld
    world: CollisionWorld
    t: np.ndarray        # (K,) s
    counts: np.ndarray   # (K, 9) int, motor order
    lengths: np.ndarray  # (K, 9) m, tendon order (from the counts)
    Q: np.ndarray        # (K, 9) shape from the counts


def read_schedule(path: Path) -> tuple[np.ndarray, np.ndarray]:
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    assert rows[0] == HEADER
    body = rows[1:]
    assert [int(r[0]) for r in body] == list(range(len(body)))
    for r in body:
        for c in r[2:]:
            assert c.lstrip("-").isdigit(), f"motor count {c!r} is not an integer"
    t = np.array([float(r[1]) for r in body])
    counts = np.array([[int(c) for c in r[2:]] for r in body], dtype=np.int64)
    return t, counts


def load_folder(folder: Path) -> Folder:
    plan = json.loads((folder / "plan.json").read_text())
    robot = parse_robot(plan["robot"], source="plan.json:robot")
    model = TendrilModel(robot)
    act = Actuation(model)
    t, counts = read_schedule(folder / "schedule.csv")
    lengths = act.lengths_from_counts(counts)
    Q = model.evaluate(model.q_from_lengths, lengths)[0]
    scene = load_scene(plan["scene"]["source"])
    bp = plan["base_pose"]
    rw = RobotInWorld.from_pose(model, bp["position_m"], bp["quaternion_xyzw"])
    return Folder(plan, model, act, rw, CollisionWorld(scene), t, counts, lengths, Q)


def to_world(f: Folder, P: np.ndarray) -> np.ndarray:
    bp = f.plan["base_pose"]
    R = Rotation.from_quat(bp["quaternion_xyzw"]).as_matrix()
    return P @ R.T + np.asarray(bp["position_m"])


def tips(f: Folder, Q: np.ndarray) -> np.ndarray:
    return to_world(f, f.model.evaluate(f.model.tip_pose, Q)[0])


def fine_rows(f: Folder, factor: int = FINE) -> tuple[np.ndarray, np.ndarray]:
    """Times and shapes at ``factor`` x the schedule's resolution, counts linear between rows."""
    frac = np.arange(factor) / factor
    tf = np.append((f.t[:-1, None] + np.diff(f.t)[:, None] * frac).ravel(), f.t[-1])
    Lf = np.column_stack([np.interp(tf, f.t, f.lengths[:, i]) for i in range(9)])
    return tf, f.model.evaluate(f.model.q_from_lengths, Lf)[0]


def assert_collision_free(f: Folder) -> float:
    """Every fine configuration clears every object, except the allowed prickle pairs from
    the allowed-contacts start knot on; returns the minimum clearance (m)."""
    tf, Qf = fine_rows(f)
    A, B, r = f.rw.capsules(Qf)
    ac = f.plan["allowed_contacts"]
    pairs = {(int(c), str(o)) for c, o in ac["pairs"]}
    t_allow = f.t[ac["start_knot"]] if pairs else np.inf
    batch = f.world.query(A, B, r, margin=0.0)
    bad = [(tf[k], int(c), batch.object_ids[o], d) for k, c, o, d in
           zip(batch.knot, batch.capsule, batch.object_index, batch.distance, strict=True)
           if d <= 0.0 and not (tf[k] >= t_allow - 1e-9 and (int(c), batch.object_ids[o]) in pairs)]
    assert not bad, f"{len(bad)} penetrations, first (t_s, capsule, object, d_m): {bad[0]}"
    before = tf < t_allow - 1e-9
    d = f.world.min_distance(A[before], B[before], r[before])
    assert np.all(d > 0.0), f"min clearance {d.min() * 1e3:.3f} mm before the engage knot"
    return float(d.min())


# --------------------------------------------------------------------------------------
# 1. attach to one bar in front of the robot


@pytest.fixture(scope="module")
def attach(runs) -> Folder:
    _ok(runs["attach_a"])
    return load_folder(runs["attach_a"].out)


def test_attach_status_ok_and_files(runs):
    plan = _ok(runs["attach_a"])
    assert plan["method"] == "optimal" and plan["task"] == "attach"
    for name in ("plan.json", "schedule.csv", "schedule.json"):
        assert (runs["attach_a"].out / name).is_file()
    assert plan["metrics"]["attached"] is True
    assert plan["metrics"]["collision_free"] is True


def test_attach_section_lengths_and_bends_within_limits(attach):
    robot = attach.model.robot
    # the plan's own shapes: exact limits
    q_plan = np.asarray(attach.plan["section_q"])  # (K, 3, 3): s mm, b rad
    # the shapes the motors produce (from the integer counts): limits within half a count
    q_sched = attach.Q.reshape(-1, 3, 3)
    half_count = 0.5 / min(robot.motors.counts_per_m)
    for j, sec in enumerate(robot.sections):
        s_plan = q_plan[:, j, 0] * 1e-3
        assert s_plan.min() >= sec.length_min_m - 1e-9 and s_plan.max() <= sec.length_max_m + 1e-9, sec.name
        assert np.hypot(q_plan[:, j, 1], q_plan[:, j, 2]).max() <= sec.bend_max_rad + 1e-9, sec.name
        s = q_sched[:, j, 0]
        assert s.min() >= sec.length_min_m - 3 * half_count, sec.name
        assert s.max() <= sec.length_max_m + 3 * half_count, sec.name
        bend = np.hypot(q_sched[:, j, 1], q_sched[:, j, 2])
        assert bend.max() <= sec.bend_max_rad + 1e-4, sec.name
    # the base is inextensible and, by default, stays straight
    np.testing.assert_allclose(q_plan[:, 0, 0], 616.0, atol=1e-6)
    np.testing.assert_allclose(q_plan[:, 0, 1:], 0.0, atol=1e-9)


def test_attach_strain_rates_within_limit(attach):
    limit = attach.model.robot.strain_rate_max_per_s
    t = np.asarray(attach.plan["t_s"])
    L = np.asarray(attach.plan["tendon_length_mm"]) * 1e-3
    u = np.diff(np.log(L), axis=0) / np.diff(t)[:, None]
    assert np.abs(u).max() <= limit * (1 + 1e-6), f"max |strain rate| {np.abs(u).max():.4g} 1/s > {limit}"
    # the same from the schedule's counts (rounding adds at most one count per row)
    u_s = np.diff(np.log(attach.lengths), axis=0) / np.diff(attach.t)[:, None]
    slack = 1.0 / min(attach.model.robot.motors.counts_per_m) / L.min() / np.diff(attach.t).min()
    assert np.abs(u_s).max() <= limit + slack


def test_attach_schedule_rows_within_motor_rate_limit(attach):
    rate = np.asarray(attach.model.robot.motors.rate_limit_counts_per_s)
    dt = np.diff(attach.t)
    assert np.all(dt > 0)
    jump = np.abs(np.diff(attach.counts, axis=0))
    allowed = rate[None, :] * dt[:, None]
    k, m = np.unravel_index(np.argmax(jump - allowed), jump.shape)
    assert np.all(jump <= allowed + 1e-9), (f"row {k + 1} motor_{m}: {jump[k, m]} counts in {dt[k]:.4f} s, "
                                            f"limit {allowed[k, m]:.2f}")
    assert np.all(attach.counts[0] == 0), "row 0 is the start pose (the zero reference)"
    np.testing.assert_allclose(attach.t, attach.plan["t_s"], atol=1e-6)


def test_attach_collision_free_at_fine_resolution(attach):
    ac = attach.plan["allowed_contacts"]
    eng = attach.plan["attachment"]["engage_knot"]
    # only prickle capsules may touch, only the bar, and not before the engage knot
    assert ac["start_knot"] >= eng
    assert all(o == "bar" for _, o in ac["pairs"])
    assert assert_collision_free(attach) > 0.0


def test_attach_reaches_capture_tolerance(attach):
    assert attach.plan["attachment"]["feature"] == "bar"
    bar = {f.id: f for f in load_scene(attach.plan["scene"]["source"]).attachable_features()}["bar"]
    ends = sorted([tuple(bar.p0), tuple(bar.p1)])
    np.testing.assert_allclose(ends, [BAR_P0, BAR_P1], atol=1e-12)  # as the scene file says
    assert 0.5 * bar.diameter_m == pytest.approx(BAR_RADIUS)
    assert_engaged(attach)


def test_calibrated_robot_attaches_facing_the_bar(runs):
    """With bending gains of 0.6-0.7 the hook point the IK chose on the default rack can also be
    reached facing away from the bar (which an OCP matching the point alone did); the plan must
    end with the hook facing it (checked from its schedule)."""
    plan = _ok(runs["attach_cal"])
    folder = load_folder(runs["attach_cal"].out)
    assert plan["robot"]["sections"][1]["calibration"]["bending_gain"] == 0.6
    assert_engaged(folder)


def assert_engaged(attach: Folder) -> None:
    att = attach.plan["attachment"]
    assert att is not None
    bar = {f.id: f for f in load_scene(attach.plan["scene"]["source"]).attachable_features()}[att["feature"]]
    bar_p0, bar_p1, bar_radius = bar.p0, bar.p1, 0.5 * bar.diameter_m
    k = att["engage_knot"]
    assert 0 < k < len(attach.t)
    names = attach.model.prickle_names
    assert att["prickle"] in names
    h = names.index(att["prickle"])
    P, D = attach.model.evaluate(attach.model.prickles, attach.Q[k])
    hook = to_world(attach, P[0][:, h])
    facing = D[0][:, h] @ Rotation.from_quat(attach.plan["base_pose"]["quaternion_xyzw"]).as_matrix().T
    d = bar_p1 - bar_p0
    c = bar_p0 + np.clip((hook - bar_p0) @ d / (d @ d), 0, 1) * d
    surface = np.linalg.norm(hook - c) - bar_radius
    capture = attach.model.robot.prickles.capture_distance_m
    assert surface <= capture, f"hook {surface * 1e3:.2f} mm from the bar surface at the engage knot"
    # the hook faces the bar (proximally, onto it), within 60 deg
    assert facing @ (c - hook) / np.linalg.norm(c - hook) >= np.cos(np.deg2rad(60.0))
    # the reported point lies on the bar's centre line, near the hook
    point = np.asarray(att["point_m"])
    assert np.linalg.norm(np.cross(point - bar_p0, d / np.linalg.norm(d))) < 1e-6
    assert np.linalg.norm(point - c) < 0.01
    # after engaging, the prickle section is shorter and the bar is still gripped
    assert attach.Q[-1, 6] < attach.Q[k, 6]


def test_attach_schedule_passes_verify(runs, capsys):
    from planner.cli.main import main

    _ok(runs["attach_a"])
    code = main(["verify", str(runs["attach_a"].out)])
    out = capsys.readouterr().out
    assert code == 0, out
    assert "PASS" in out


def test_attach_quiet_run_prints_no_solver_warnings(runs):
    """``--quiet`` on a successful plan: nothing on stderr. Today CasADi warns on every
    warm solve: ``nlp_grad failed: NaN detected for output grad_gamma_p`` (the tracking
    residual uses sqrt(p_wref), whose derivative is infinite where the attach task fades
    the weight to 0) and then ``Failed to calculate multipliers``."""
    _ok(runs["attach_a"])
    assert "NaN detected" not in runs["attach_a"].stderr, runs["attach_a"].stderr[:600]


# --------------------------------------------------------------------------------------
# 2. circumnutation without obstacles


@pytest.fixture(scope="module")
def circ(runs) -> Folder:
    _ok(runs["circ"])
    return load_folder(runs["circ"].out)


def _loop_after_ramp(f: Folder) -> np.ndarray:
    return f.t >= 0.5 * PERIOD_S + 1e-9


def test_circumnutate_tracks_reference(circ):
    ref = np.asarray(circ.plan["reference_tip_m"])
    tip = tips(circ, circ.Q)  # from the schedule's counts
    assert ref.shape == tip.shape
    err = np.linalg.norm(tip - ref, axis=1)
    rms = float(np.sqrt(np.mean(err**2)))
    assert rms < 0.002, f"RMS tip error {rms * 1e3:.2f} mm"
    assert err.max() < 0.004, f"max tip error {err.max() * 1e3:.2f} mm"
    # the plan's own tip agrees with what its schedule produces
    # (one count of tendon length bends the tip by ~8 mrad: ~0.5 mm at the tip per count)
    assert np.abs(tip - np.asarray(circ.plan["tip_m"])).max() < 1.5e-3
    assert circ.plan["t_s"][-1] == pytest.approx(CYCLES * PERIOD_S, abs=1e-6)
    assert assert_collision_free(circ) > 0.5


def test_circumnutate_loop_radius_is_amplitude(circ):
    tip = tips(circ, circ.Q)
    late = _loop_after_ramp(circ)
    radius = np.hypot(tip[late, 0], tip[late, 1])  # about the entry axis (world z through the origin)
    np.testing.assert_allclose(radius, loop_radius(circ.t[late]), atol=0.0015)
    ref = np.asarray(circ.plan["reference_tip_m"])
    np.testing.assert_allclose(np.hypot(ref[late, 0], ref[late, 1]), loop_radius(circ.t[late]), atol=0.001)
    # the loop starts on the axis and opens smoothly
    assert np.hypot(tip[0, 0], tip[0, 1]) < 1e-6


def test_circumnutate_phase_advances_once_per_period_ccw(circ):
    tip = tips(circ, circ.Q)
    late = _loop_after_ramp(circ)
    phase = np.unwrap(np.arctan2(tip[late, 1], tip[late, 0]))
    slope = np.polyfit(circ.t[late], phase, 1)[0]
    assert slope == pytest.approx(2 * np.pi / PERIOD_S, rel=0.02)  # ccw about +z: increasing
    assert np.all(np.diff(phase) > 0)
    total = phase[-1] - phase[0]
    assert total == pytest.approx(2 * np.pi * (circ.t[late][-1] - circ.t[late][0]) / PERIOD_S, rel=0.03)


def test_circumnutate_grows_by_set_growth(circ):
    s = circ.Q[:, 0::3]
    growth = (s[-1] - s[0]).sum()
    assert growth == pytest.approx(GROWTH_PER_CYCLE_M * CYCLES, abs=0.002)
    assert s[0, 0] == pytest.approx(s[-1, 0], abs=1e-6)  # the base does not grow
    tip = tips(circ, circ.Q)
    depth = tip[-1, 2] - tip[0, 2]
    # deeper by the growth minus the foreshortening of the final 50 mm bend (30 mm widened
    # by 10 mm per loop over two loops): about 16 mm for the ~0.12 m tip section
    assert 0.040 < depth < GROWTH_PER_CYCLE_M * CYCLES + 1e-3
    # monotone growth of the backbone length
    assert np.all(np.diff(s[:, 1] + s[:, 2]) > -1e-4)


def test_circumnutate_clockwise_turns_the_other_way(runs):
    _ok(runs["circ_cw"])
    f = load_folder(runs["circ_cw"].out)
    tip = tips(f, f.Q)
    late = _loop_after_ramp(f)
    phase = np.unwrap(np.arctan2(tip[late, 1], tip[late, 0]))
    assert np.polyfit(f.t[late], phase, 1)[0] == pytest.approx(-2 * np.pi / PERIOD_S, rel=0.03)
    np.testing.assert_allclose(np.hypot(tip[late, 0], tip[late, 1]), loop_radius(f.t[late]), atol=0.0015)


# --------------------------------------------------------------------------------------
# 3. unreachable targets


def _assert_rejected(run: Run, *words: str) -> None:
    assert run.code == 1, f"exit {run.code}\nstdout: {run.stdout}\nstderr: {run.stderr[-2000:]}"
    assert "Traceback" not in run.stderr
    assert not (run.out / "schedule.csv").exists()
    assert not (run.out / "schedule.json").exists()
    text = run.stderr.lower()
    for w in words:
        assert w in text, f"{w!r} not in stderr: {run.stderr[-1000:]}"


def test_bar_inside_wall_is_infeasible(runs):
    run = runs["wall"]
    _assert_rejected(run, "infeasible")
    plan = run.plan()
    assert plan["status"] == "infeasible"
    assert plan["message"] and "wall" in plan["message"]
    assert plan["metrics"]["attached"] is False
    assert plan["attachment"] is None or plan["status"] != "ok"


def test_bar_beyond_full_extension_is_rejected(runs):
    run = runs["too_far"]
    _assert_rejected(run, "far_bar", "reach")


def test_named_bar_beyond_full_extension_is_infeasible(runs):
    run = runs["too_far_named"]
    _assert_rejected(run, "infeasible", "far_bar", "reach")
    plan = run.plan()
    assert plan["status"] == "infeasible"
    assert "far_bar" in plan["message"] and "reach" in plan["message"]


# --------------------------------------------------------------------------------------
# 4. determinism


def test_same_input_same_schedule_bytes(runs):
    a, b = runs["attach_a"], runs["attach_b"]
    _ok(a)
    _ok(b)
    assert (a.out / "schedule.csv").read_bytes() == (b.out / "schedule.csv").read_bytes()


def test_same_input_same_schedule_json_bytes(runs):
    """schedule.json carries plan_sha256, the hash of plan.json without its one
    non-reproducible value (plan_folder.plan_identity); it must be the same for the same input."""
    a, b = runs["attach_a"], runs["attach_b"]
    _ok(a)
    _ok(b)
    ja, jb = (json.loads((r.out / "schedule.json").read_text()) for r in (a, b))
    diff = {k for k in ja if ja[k] != jb.get(k)}
    assert not diff, f"schedule.json differs in {sorted(diff)}"
    assert (a.out / "schedule.json").read_bytes() == (b.out / "schedule.json").read_bytes()


# --------------------------------------------------------------------------------------
# 5. an obstacle in the loop


def test_loop_deforms_around_intruding_box(runs):
    _ok(runs["intrusion"])
    f = load_folder(runs["intrusion"].out)
    ref = np.asarray(f.plan["reference_tip_m"])
    tip = tips(f, f.Q)
    # the reference loop itself would run into the box ...
    assert ref[:, 0].max() > INTRUDER_FACE_X + 0.003
    # ... the plan does not (independent fine check), keeping the safety distance at the knots
    assert assert_collision_free(f) > 0.0
    tip_r = f.model.robot.sections[2].outer_radius_m
    assert tip[:, 0].max() < INTRUDER_FACE_X - tip_r
    # where the reference passes the box, the tip deviates from it ...
    near = ref[:, 0] > INTRUDER_FACE_X - 0.002
    err = np.linalg.norm(tip - ref, axis=1)
    assert err[near].max() > 0.01
    # ... and elsewhere (the far side of the loop) it keeps tracking
    far = ref[:, 0] < 0.0
    assert err[far].max() < 0.002
