"""Everything one simulation needs from a plan folder: the verified schedule, the robot and its
model, the planned tensions, the plant's per-motor parameters and the C configuration.
SI inside (m, N, s); counts relative to the zero reference; motor order.
"""

from __future__ import annotations

import ctypes as C
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from planner.core.plan_types import robot_model
from planner.core.schedule import STREAM_BLOCK_ROWS, Schedule
from planner.core.verify import Verdict
from planner.simulate import assumed, binding
from planner.simulate.faults import FaultSpec, default_motor_and_time
from planner.simulate.header import header_text, read_json, statics_tension
from planner.simulate.tendons import planned_tension_n, stiffness_n_per_m
from tendril_model import Actuation, RobotDescription, TendrilModel


@dataclass
class Inputs:
    folder: Path
    plan: dict
    sched: Schedule
    robot: RobotDescription
    model: TendrilModel
    act: Actuation
    statics_tension_n: np.ndarray | None
    t0_n: np.ndarray            # (K, 9) planned tension, N
    stiffness: np.ndarray       # (9,) N/m
    header: str
    #: streamed mode: the header has no rows (a block table); the host streams these
    streamed: bool = False
    lead_rows: int = assumed.LEAD_ROWS
    rows_t_ms: np.ndarray | None = None      # (K,) uint32
    rows_counts: np.ndarray | None = None    # (K, 9) int32


def load_inputs(folder: Path, verdict: Verdict, streamed: bool = False) -> Inputs:
    """The inputs of a simulation of ``folder``, whose ``verdict`` (verify's, PASS) holds the
    schedule and robot it checked: the firmware runs exactly those bytes' header (``streamed``:
    the streamed header, and the host streams those bytes' rows)."""
    plan = read_json(folder / "plan.json")
    sched, robot = verdict.schedule, verdict.robot
    model = robot_model(robot)
    act = Actuation(model)
    tension = statics_tension(folder)
    t0 = np.ascontiguousarray(planned_tension_n(robot, act, sched.counts, tension))
    inp = Inputs(folder, plan, sched, robot, model, act, tension, t0,
                 stiffness_n_per_m(robot, act, sched.counts), header_text(verdict, tension, streamed=streamed))
    if streamed:
        inp.streamed = True
        inp.lead_rows = 2 * STREAM_BLOCK_ROWS + assumed.LEAD_ROWS   # a whole block ahead, and the next staging
        inp.rows_t_ms = np.ascontiguousarray(np.round(np.asarray(sched.t_s) * 1000.0), dtype=np.uint32)
        inp.rows_counts = np.ascontiguousarray(sched.counts, dtype=np.int32)
    return inp


def spool_radius_m(counts_per_mm: float) -> float:
    """The spool radius (m) that makes one output turn (gear x encoder counts) pay out
    that many counts at ``counts_per_mm``: r = N c / (2 pi counts_per_m)."""
    mo = assumed.MOTOR
    return mo.gear_ratio * mo.encoder_cpr / (2.0 * math.pi * counts_per_mm * 1e3)


def motor_params(inp: Inputs, m: int) -> binding.MotorParams:
    mo = assumed.MOTOR
    return binding.MotorParams(
        supply_v=mo.supply_v, resistance_ohm=mo.resistance_ohm, kt_nm_per_a=mo.kt_nm_per_a,
        ke_v_s_per_rad=mo.ke_v_s_per_rad, inertia_kg_m2=mo.inertia_kg_m2, coulomb_nm=mo.coulomb_nm,
        viscous_nm_s_per_rad=mo.viscous_nm_s_per_rad, gear_ratio=mo.gear_ratio,
        spool_radius_m=spool_radius_m(inp.robot.motors.counts_per_mm[m]), encoder_cpr=mo.encoder_cpr,
        count_sign=float(inp.robot.motors.count_sign), stiffness_n_per_m=float(inp.stiffness[m]),
        load_noise_n=assumed.LOAD_CELL_NOISE_N)


def config(inp: Inputs, fault: FaultSpec | None, seed: int) -> tuple[binding.Config, int, float]:
    """The C configuration, and the fault's motor and time (s) as used (-1, nan without one)."""
    cfg = binding.Config()
    for m in range(9):
        cfg.motor[m] = motor_params(inp, m)
        cfg.gains[m] = binding.Gains(assumed.KP, assumed.KI, assumed.KD, assumed.KFF, 4095.0, assumed.KFC)
        cfg.tension_min_n[m] = assumed.SLACK_THRESHOLD_N
        cfg.tension_max_n[m] = inp.robot.statics.tension_max_n
    cfg.t0_n = inp.t0_n.ctypes.data_as(C.POINTER(C.c_double))
    motor, t = -1, float("nan")
    if fault is not None:
        d_motor, d_t = default_motor_and_time(inp.sched.counts, inp.sched.t_s)
        motor = d_motor if fault.motor is None else fault.motor
        t = d_t if fault.t_s is None else fault.t_s
        cfg.fault = binding.FAULTS.index(fault.kind)
        cfg.fault_motor = motor
        cfg.fault_t_s = t
    cfg.jam_rate_n_per_s = assumed.JAM_RATE_N_PER_S
    cfg.late_row_delay_s = assumed.LATE_ROW_DELAY_S
    cfg.corrupt_every = 0
    cfg.bytes_per_ms = assumed.SERIAL_BYTES_PER_MS
    cfg.lead_rows = inp.lead_rows
    if inp.rows_t_ms is not None and inp.rows_counts is not None:
        cfg.rows_t_ms = inp.rows_t_ms.ctypes.data_as(C.POINTER(C.c_uint32))
        cfg.rows_counts = inp.rows_counts.ctypes.data_as(C.POINTER(C.c_int32))
    cfg.seed = seed
    cfg.settle_s = assumed.SETTLE_S
    cfg.sample_every_ms = assumed.SAMPLE_EVERY_MS
    cfg.substeps = assumed.SUBSTEPS
    return cfg, motor, t
