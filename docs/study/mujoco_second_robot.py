"""A second three-section, nine-tendon robot, simulated by the other lab's MuJoCo model, as a
robustness check of ``tendril calibrate`` on recordings (docs/calibration.md, "Motion-capture
recordings"): different section lengths, a different servo order, a different tracker frame.

What it does: builds, with opencr-mujoco's own generator (``create_tdcr_from_config``: a
rigid-link discretisation of the backbone, two bending joints per link, spatial tendons through
sites), a robot of the FTDCR class that is not the v4 (``ROBOT`` below: sections 80, 55, 70 mm,
tendons 5.0 mm from the backbone, radius 6 mm, their v4 material model, position-controlled
tendons that can only pull, our own per-segment pretensions and tendon-angle deltas, no
gravity as in their v4 config; each section turned -40 deg from the one below, where the v4's
are turned +29 deg and ``tendril robot init`` assumes +40 deg: a 9-hole spacer numbered the
other way round). It replays the v4 recordings' tendon commands
(``tests/data/shared/external/opencr_mujoco_sysid/ftdcr_v4/{train,val}.csv``: the same rows,
timestamps and pattern labels; tendon k of the v4 drives tendon k of this robot, unscaled)
quasi-statically through their ``TrajectorySimulator`` (1.0 s of settling per row: 0.5 s, their
pipeline's value, left up to 0.03 mm against 3 s on tendon_pull's rows, 1.0 s under 0.0001 mm), tracks a marker
offset from the backbone's end in the tip frame, maps it into a tracker frame (known rotation
and translation) and adds seeded Gaussian tracker noise. The servo columns are written in a
hardware order of our choice (``SERVO_IDS``, columns sorted by servo id, so no section is
listed together and the middle and tip sections are listed clockwise).

Writes ``tests/data/mujoco_second_robot/{train,val,tendon_pull}.csv`` in the recordings format
(``timestamp, pattern_label, servo_<id>_mm`` x9, ``tip_x, tip_y, tip_z``) and ``truth.json``
(geometry, the mapping column -> section/tendon, the frame, the marker, the generation config,
noise, seed, versions). ``tendon_pull.csv`` is the first 134 rows of ``train.csv``, as in the
v4 data. The ``_id<N>_`` part of the single-pull labels (``rep1_tendon<K>_id<N>_pull``) names
this robot's servo of tendon K (the v4 file names the v4's); every other label is copied.
Deterministic: the same inputs give byte-identical files.

Units: the files are in mm (servo displacements, + = pull; tips in the tracker frame) and s
(timestamps, Unix); MuJoCo works in m, N, s; truth.json is in mm and deg except its
``generation_config``, which is theirs (m, kg, N, Pa, rad).

Run (not part of CI; needs MuJoCo and opencr-mujoco, kept out of tendril's dependencies)::

    mkdir -p /tmp/opencr && git --git-dir=<opencr-mujoco mirror> archive HEAD -- . ':(exclude)docs/assets' \\
        | tar -x -C /tmp/opencr
    python -m venv /tmp/mjenv && /tmp/mjenv/bin/pip install mujoco==4.2.0 scipy pandas matplotlib tqdm
    /tmp/mjenv/bin/pip install --no-deps -e /tmp/opencr
    /tmp/mjenv/bin/python docs/study/mujoco_second_robot.py            # ~1 min on 2 cores

Options: ``--out DIR`` (default tests/data/mujoco_second_robot), ``--seg-offsets-deg A,B,C``
(other section turns, for experiments). ``tests/data/mujoco_second_robot_turn0`` is
``--out tests/data/mujoco_second_robot_turn0 --seg-offsets-deg 30,30,30`` (every section turned
alike; truth.json's ``what`` names the folder and the option).
"""

from __future__ import annotations

import argparse
import copy
import csv
import hashlib
import json
import math
import re
import sys
import tempfile
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
V4 = ROOT / "tests/data/shared/external/opencr_mujoco_sysid/ftdcr_v4"
OUT = ROOT / "tests/data/mujoco_second_robot"
OPENCR_COMMIT = "17fff8b125dbb702c8688e1d8ffd723050c284c1"   # ContinuumRoboticsLab/opencr-mujoco HEAD used

# v4: tendon k (their seg k // 3, tendon k % 3; labels rep1_tendon<k>_id<N>_pull) is servo V4_IDS[k]
V4_IDS = (4, 3, 9, 5, 2, 8, 6, 1, 7)
# this robot: tendon k is servo SERVO_IDS[k] (base 7, 2, 5; middle 9, 4, 1; tip 3, 8, 6)
SERVO_IDS = (7, 2, 5, 9, 4, 1, 3, 8, 6)
SETTLING_S = 1.0
NOISE_MM = 0.3
SEED = 20261226
FRAME_ROTVEC_DEG = (-3.0, 5.0, 72.0)       # tracker = R(rotvec) robot + t
FRAME_T_MM = (42.0, -17.5, -8.0)
MARKER_MM = (1.5, -1.0, 5.0)               # tracked point in the tip (EE_pos) frame
PULL_ROWS = 134

# Generation config changes against their configs/generation/ftdcr_v4_sysid.json (SI units)
ROBOT = {
    "description": "tendril study: a second FTDCR-class robot (not the v4)",
    "segment_lengths": {"1": 0.080, "2": 0.055, "3": 0.070},
    # 5 mm links: link counts proportional to the lengths, so the generator's arc-length remap
    # of the tendon sites is the identity and each section bends over its own links
    "links_per_segment": {"1": 16, "2": 11, "3": 14},
    "radius": 0.006,
    "distance_to_backbone": 0.005,
    "tendon_pretension_per_segment_N": (0.6, 1.5, 2.4),
    "seg_offsets_deg": (30.0, -10.0, -50.0),   # each section turned -40 deg from the one below
    "tendon_angle_deltas": ((-0.05, 0.09, -0.04), (0.11, -0.03, -0.08), (-0.10, 0.06, 0.04)),
}


def rotvec_matrix(w_deg: tuple[float, float, float]) -> np.ndarray:
    w = np.radians(np.asarray(w_deg, dtype=float))
    th = float(np.linalg.norm(w))
    k = w / th
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + math.sin(th) * K + (1 - math.cos(th)) * K @ K


def generation_config(seg_offsets: tuple[float, ...]) -> dict:
    """Their v4 generation config with this robot's geometry, pretensions and angles."""
    from opencr_mujoco import __file__ as pkg
    base = json.loads((Path(pkg).parents[1] / "configs/generation/ftdcr_v4_sysid.json").read_text())
    cfg = copy.deepcopy(base)
    cfg.pop("mounting", None)     # Franka mounting: generate.py's scene merge only, unused here
    cfg["description"] = ROBOT["description"]
    cfg["segment_lengths"] = dict(ROBOT["segment_lengths"])
    cfg["links_per_segment"] = dict(ROBOT["links_per_segment"])
    cfg["radius"] = ROBOT["radius"]
    for s in cfg["actuation_details"]["segments"]:
        s["distance_to_backbone"] = ROBOT["distance_to_backbone"]
    cfg["actuator_properties"]["tendon_pretension"] = [p for p in ROBOT["tendon_pretension_per_segment_N"]
                                                       for _ in range(3)]
    cfg["seg_offsets"] = list(seg_offsets)
    cfg["tendon_angle_deltas"] = [list(d) for d in ROBOT["tendon_angle_deltas"]]
    assert cfg["gravity"] == "0 0 0" and cfg["joint_config_mode"] == "material"
    return cfg


def build_model(cfg: dict, tmp: Path) -> Path:
    """The MJCF of ``cfg`` with a site "tip" (the tracked marker, which their simulator's tip
    lookup takes first) at ``MARKER_MM`` in the EE_pos body."""
    from opencr_mujoco.generators.unified_tdcr_generator import create_tdcr_from_config
    path = Path(create_tdcr_from_config(cfg, str(tmp / "robot.xml")))
    tree = ET.parse(path)
    ee = tree.getroot().find(".//body[@name='EE_pos']")
    ET.SubElement(ee, "site", attrib={"name": "tip", "pos": " ".join(f"{v / 1000:.6f}" for v in MARKER_MM),
                                      "size": "0.002"})
    tree.write(path)
    return path


def read_v4(name: str) -> tuple[list[str], list[list[str]]]:
    with open(V4 / f"{name}.csv", newline="") as f:
        rows = list(csv.reader(f))
    return rows[0], rows[1:]


def replay(model_path: Path, header: list[str], rows: list[list[str]]) -> tuple[np.ndarray, float]:
    """Marker positions (n, 3, mm, robot base frame) and the largest tip-axis tilt (deg)."""
    import mujoco
    from opencr_mujoco.sysid.trajectory_simulator import TrajectorySimulator
    cols = [header.index(f"servo_{i}_mm") for i in V4_IDS]
    cmd = np.array([[float(r[c]) for c in cols] for r in rows]) / 1000.0      # m, their tendon order
    sim = TrajectorySimulator({"marker_transform": {}})
    sim.load_model(str(model_path))
    assert mujoco.mj_id2name(sim.model, mujoco.mjtObj.mjOBJ_SITE, sim.tip_site_id) == "tip"
    tilt: list[float] = []
    per_row = int(SETTLING_S / sim.model.opt.timestep)     # as simulate_trajectory counts them
    orig, calls = mujoco.mj_step, [0]

    def stepped(m, d):                # the tip axis at each row's last settling step
        orig(m, d)
        calls[0] += 1
        if calls[0] % per_row == 0:
            tilt.append(math.degrees(math.acos(max(-1.0, min(1.0, d.site_xmat[sim.tip_site_id][8])))))
    mujoco.mj_step = stepped
    try:
        tip, _ = sim.simulate_trajectory(cmd, None, SETTLING_S)
    finally:
        mujoco.mj_step = orig
    if not np.isfinite(tip).all():
        raise SystemExit("simulation unstable")
    return tip * 1000.0, max(tilt)


def sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", default=str(OUT))
    ap.add_argument("--seg-offsets-deg", default=None)
    args = ap.parse_args(argv)
    import mujoco
    deg = ROBOT["seg_offsets_deg"] if args.seg_offsets_deg is None else args.seg_offsets_deg.split(",")
    seg_offsets = tuple(round(math.radians(float(x)), 6) for x in deg)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    cfg = generation_config(seg_offsets)
    R, t = rotvec_matrix(FRAME_ROTVEC_DEG), np.array(FRAME_T_MM)
    rng = np.random.default_rng(SEED)
    order = sorted(range(9), key=lambda k: SERVO_IDS[k])           # file columns: sorted by servo id
    label_id = re.compile(r"(rep\d+_tendon(\d+)_id)(\d+)(_pull.*)")
    written, stats = {}, {}
    with tempfile.TemporaryDirectory() as tmp:
        model = build_model(cfg, Path(tmp))
        for name in ("train", "val"):
            header, rows = read_v4(name)
            tips, tilt = replay(model, header, rows)
            tracked = tips @ R.T + t + rng.normal(0.0, NOISE_MM, tips.shape)
            v4cols = [header.index(f"servo_{V4_IDS[k]}_mm") for k in order]
            lines = [["timestamp", "pattern_label", *(f"servo_{SERVO_IDS[k]}_mm" for k in order),
                      "tip_x", "tip_y", "tip_z"]]
            for r, p in zip(rows, tracked, strict=True):
                m = label_id.fullmatch(r[1])
                lab = r[1] if m is None else f"{m[1]}{SERVO_IDS[int(m[2])]}{m[4]}"
                lines.append([r[0], lab, *(r[c] for c in v4cols), *(f"{x:.6f}" for x in p)])
            written[name] = lines
            stats[name] = {"rows": len(rows), "tip_drop_max_mm": round(float(tips[0, 2] - tips[:, 2].min()), 2),
                           "tip_axis_tilt_max_deg": round(tilt, 1)}
            print(f"{name}: {len(rows)} rows, tip drop up to {stats[name]['tip_drop_max_mm']} mm, tip axis "
                  f"tilted up to {stats[name]['tip_axis_tilt_max_deg']} deg", file=sys.stderr)
    written["tendon_pull"] = written["train"][:PULL_ROWS + 1]
    for name, lines in written.items():
        with open(out / f"{name}.csv", "w", newline="") as f:
            csv.writer(f, lineterminator="\n").writerows(lines)
    angles = [[math.degrees(seg_offsets[s] + i * 2 * math.pi / 3 + ROBOT["tendon_angle_deltas"][s][i])
               for i in range(3)] for s in range(3)]
    sections = ("base", "middle", "tip")
    where = str(out.resolve().relative_to(ROOT)) if out.resolve().is_relative_to(ROOT) else str(out)
    given = "" if args.seg_offsets_deg is None else f" --seg-offsets-deg {args.seg_offsets_deg}"
    from opencr_mujoco.generators import unified_tdcr_generator
    from opencr_mujoco.sysid import trajectory_simulator
    truth = {
        "what": f"{where}: written by docs/study/mujoco_second_robot.py{given}",
        "section_lengths_mm": [1000 * cfg["segment_lengths"][k] for k in "123"],
        "tendon_radius_mm": 1000 * ROBOT["distance_to_backbone"],
        "outer_diameter_mm": 2000 * ROBOT["radius"],
        "mapping": [{"column": f"servo_{SERVO_IDS[k]}_mm", "file_column": order.index(k),
                     "section": sections[k // 3], "mujoco_tendon": f"seg_{k // 3}_ten_{k % 3}", "sign": 1,
                     "angle_deg_robot_frame": round(angles[k // 3][k % 3], 4),
                     "v4_command_column": f"servo_{V4_IDS[k]}_mm"} for k in range(9)],
        "mapping_note": "within a section, mujoco tendon 0, 1, 2 are counter-clockwise about the robot's z "
                        "(angle_deg_robot_frame); which one tendril numbers 0 is its own convention",
        "frame": {"convention": "tracker = R robot + t (robot: base at 0, z along the straight backbone)",
                  "rotation_vector_deg": list(FRAME_ROTVEC_DEG), "R": R.round(9).tolist(),
                  "translation_mm": list(FRAME_T_MM)},
        "marker_mm_tip_frame": list(MARKER_MM),
        "noise": {"kind": "Gaussian, independent per coordinate", "sd_mm": NOISE_MM, "seed": SEED,
                  "generator": "numpy.random.default_rng, drawn train then val"},
        "commands": "the v4 recordings' servo columns, unscaled: this robot's tendon k gets the v4's tendon k "
                    "(v4 servo_<V4_IDS[k]>); timestamps and labels copied (single-pull labels renamed to "
                    "this robot's servo id)",
        "replay": {"simulator": "opencr_mujoco.sysid.trajectory_simulator.TrajectorySimulator",
                   "settling_s": SETTLING_S, "timestep_s": 0.002, "start": "pretension keyframe, per file"},
        "stats": stats,
        "tendon_pull": f"the first {PULL_ROWS} rows of train.csv",
        "generation_config": cfg,
        "versions": {"mujoco": mujoco.__version__, "numpy": np.__version__, "opencr_mujoco_commit": OPENCR_COMMIT,
                     "unified_tdcr_generator.py_sha256": sha256(Path(unified_tdcr_generator.__file__)),
                     "trajectory_simulator.py_sha256": sha256(Path(trajectory_simulator.__file__))},
        "files_sha256": {f"{n}.csv": sha256(out / f"{n}.csv") for n in written},
    }
    (out / "truth.json").write_text(json.dumps(truth, indent=1) + "\n")
    print(f"wrote {out}/{{train,val,tendon_pull}}.csv, truth.json", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
