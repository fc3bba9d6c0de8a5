"""ctypes mirror of firmware/host/sim.h (sim_config, sim_result) and the call of sim_run. The
C side does the whole simulation in one call, so Python pays the call overhead once, not at
every 1 kHz tick. Units as sim.h: s, ms, counts, N, us; SI plant parameters.
"""

from __future__ import annotations

import ctypes as C
from dataclasses import dataclass
from pathlib import Path

import numpy as np

M = 9
LOG_CAP = 64
SAMPLE_COLS = 2 + 4 * M
FAULTS = ("none", "stall", "encoder-loss", "snap", "jam", "serial-loss", "late-row")
STATES = ("ok", "hold", "controlled-stop", "e-stop", "done", "refused")
EVENTS = ("none", "row-late", "row-arrived", "hold-timeout", "slack", "no-motion", "row-invalid", "over-tension",
          "encoder-error", "position-limit", "end", "header-refused", "tracking", "block-invalid")


class MotorParams(C.Structure):
    _fields_ = [(n, C.c_double) for n in (
        "supply_v", "resistance_ohm", "kt_nm_per_a", "ke_v_s_per_rad", "inertia_kg_m2", "coulomb_nm",
        "viscous_nm_s_per_rad", "gear_ratio", "spool_radius_m", "encoder_cpr", "count_sign",
        "stiffness_n_per_m", "load_noise_n")]


class Gains(C.Structure):
    _fields_ = [(n, C.c_float) for n in ("kp", "ki", "kd", "kff", "out_max", "kfc")]


class Config(C.Structure):
    _fields_ = [("motor", MotorParams * M), ("gains", Gains * M), ("tension_min_n", C.c_float * M),
                ("tension_max_n", C.c_float * M), ("t0_n", C.POINTER(C.c_double)), ("fault", C.c_int),
                ("fault_motor", C.c_int), ("fault_t_s", C.c_double), ("jam_rate_n_per_s", C.c_double),
                ("late_row_delay_s", C.c_double), ("corrupt_every", C.c_uint32), ("bytes_per_ms", C.c_uint32),
                ("lead_rows", C.c_uint32), ("seed", C.c_uint32), ("settle_s", C.c_double),
                ("sample_every_ms", C.c_uint32), ("substeps", C.c_uint32),
                ("rows_t_ms", C.POINTER(C.c_uint32)), ("rows_counts", C.POINTER(C.c_int32))]


class LogEntry(C.Structure):
    _fields_ = [("t_ms", C.c_uint32), ("row", C.c_uint32), ("motor", C.c_uint8), ("from_", C.c_uint8),
                ("to", C.c_uint8), ("event", C.c_uint8)]


_D9 = C.c_double * M


class Result(C.Structure):
    _fields_ = [("row_counts", C.POINTER(C.c_double)), ("row_reached", C.POINTER(C.c_uint8)),
                ("samples", C.POINTER(C.c_double)), ("max_samples", C.c_uint32), ("n_samples", C.c_uint32),
                ("log", LogEntry * LOG_CAP), ("log_count", C.c_uint32), ("log_dropped", C.c_uint32),
                ("log_frames_received", C.c_uint32),
                ("track_err_max", _D9), ("track_err_t_s", _D9), ("tension_min", _D9), ("tension_max", _D9),
                ("band_margin_low", _D9), ("band_margin_high", _D9), ("counts_min", _D9), ("counts_max", _D9),
                ("speed_max", _D9), ("tick_us_max", C.c_double), ("tick_us_mean", C.c_double),
                ("tick_us_p999", C.c_double), ("end_t_s", C.c_double), ("fault_at_s", C.c_double),
                ("final_state", C.c_uint32), ("header_error", C.c_uint32),
                ("naks", C.c_uint32), ("crc_errors", C.c_uint32), ("rows_rejected", C.c_uint32),
                ("header_row", C.c_int32), ("header_motor", C.c_int32), ("blocks_rejected", C.c_uint32)]


@dataclass
class RunOutput:
    """What one sim_run returned, as numpy arrays (see sim.h for each field)."""

    row_counts: np.ndarray      # (K, 9) actual counts when each row was reached
    row_reached: np.ndarray     # (K,) bool
    samples: np.ndarray         # (n, SAMPLE_COLS)
    log: list[dict]
    result: Result


def run(lib_path: Path, cfg: Config, steps: int, duration_s: float) -> RunOutput:
    """Load the library and run the simulation once."""
    lib = C.CDLL(str(lib_path))
    lib.sim_run.argtypes = [C.POINTER(Config), C.POINTER(Result)]
    lib.sim_steps.restype = C.c_uint32
    if int(lib.sim_steps()) != steps:
        raise RuntimeError(f"{lib_path}: compiled with {lib.sim_steps()} rows, expected {steps}")
    row_counts = np.zeros((steps, M))
    reached = np.zeros(steps, dtype=np.uint8)
    max_samples = int((duration_s + 40.0) * 1000 / cfg.sample_every_ms) + 2
    samples = np.zeros((max_samples, SAMPLE_COLS))
    res = Result()
    res.row_counts = row_counts.ctypes.data_as(C.POINTER(C.c_double))
    res.row_reached = reached.ctypes.data_as(C.POINTER(C.c_uint8))
    res.samples = samples.ctypes.data_as(C.POINTER(C.c_double))
    res.max_samples = max_samples
    lib.sim_run(C.byref(cfg), C.byref(res))
    log = [{"t_s": e.t_ms / 1000.0, "row": int(e.row), "motor": None if e.motor == 255 else int(e.motor),
            "from": STATES[e.from_], "to": STATES[e.to], "event": EVENTS[e.event]}
           for e in list(res.log)[:min(res.log_count, LOG_CAP)]]
    return RunOutput(row_counts, reached.astype(bool), samples[:res.n_samples].copy(), log, res)
