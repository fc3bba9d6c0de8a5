"""Every number of the simulation that has no source: the plant, the controller's gains, the
tolerances and the injected faults' sizes. All ASSUMED unless a line says otherwise; override
them here (one file) when hardware data exist. SI units (V, ohm, N m/A, V s/rad, kg m^2, N m,
N, m, s) unless a name says otherwise (``_counts``, ``_mm``, ``_ms``).
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class MotorAssumed:
    """One gearmotor: a 12 V brushed DC micro gearmotor with a 12-counts-per-revolution
    quadrature encoder on the motor shaft and a 100:1 gearbox, the parts the robot file's
    counts-per-mm comment names (1200 counts per output turn). Electrical values are typical
    catalogue figures of that class of motor, not measured: ASSUMED."""

    supply_v: float = 12.0                 # ASSUMED: driver supply
    resistance_ohm: float = 7.5            # ASSUMED: 12 V / 1.6 A stall current
    kt_nm_per_a: float = 3.58e-3           # ASSUMED: = ke (SI), from 32 000 rpm no-load at 12 V
    ke_v_s_per_rad: float = 3.58e-3        # ASSUMED
    inertia_kg_m2: float = 1.0e-7          # ASSUMED: rotor plus gearbox, at the motor shaft
    coulomb_nm: float = 5.0e-4             # ASSUMED: gearbox friction at the motor (holds 10 N unpowered)
    viscous_nm_s_per_rad: float = 1.0e-8   # ASSUMED
    gear_ratio: float = 100.0              # the robot file's comment (12 CPR x 100:1)
    encoder_cpr: float = 12.0              # the robot file's comment; counts per motor turn


MOTOR = MotorAssumed()

#: Load-cell noise, standard deviation (N). ASSUMED: a 5 kg cell through a 24-bit ADC at 1 kHz.
LOAD_CELL_NOISE_N = 0.02
#: The least tension the supervisor accepts when the plan gives no per-row band (N). ASSUMED:
#: the robot file has no slack threshold; this is a tenth of its base pretension (1 N).
SLACK_THRESHOLD_N = 0.1
#: A statics plan's per-row band around the predicted tension T: [T - w, T + w] with
#: w = max(BAND_ABS_N, BAND_REL x T), clipped to [0, tension_max_n]. ASSUMED.
BAND_ABS_N = 1.0
BAND_REL = 0.5

# The controller's gains, the same for every motor (duty steps of 4095, counts, s). Tuned on
# this plant (docs: firmware/README.md); ASSUMED until tuned on the robot.
KP = 120.0      # duty steps per count
KI = 1200.0     # duty steps per count-second
KD = 8.0        # duty steps per count/s (of the error's rate filtered with 5 ms, pid.h)
KFF = 0.64      # duty steps per count/s of setpoint rate (4095 / 6400 counts/s at full duty)
KFC = 300.0     # duty steps in the direction of motion: most of the gearbox friction (358 steps)

#: Serial link: 115200 baud, 8N1, is 11.5 bytes per ms; 11 each way.
SERIAL_BYTES_PER_MS = 11
#: The host streams rows up to this many ahead of the row the controller reports.
LEAD_ROWS = 8
#: Plant integration steps per 1 ms control tick.
SUBSTEPS = 10
#: Simulated time kept after the run ends (s): shows that a stopped robot stays stopped.
SETTLE_S = 0.5
#: Samples kept for the plot (ms between samples).
SAMPLE_EVERY_MS = 10

#: Tracking tolerance: |setpoint - encoder| beyond this many mm of tendon (times counts per mm)
#: is motion verify did not accept. ASSUMED: a quarter of a millimetre.
TRACKING_TOLERANCE_MM = 0.25
#: A motor's speed over 10 ms above this factor x its rate limit is reported (``rate_overshoot``):
#: the rate limit is a planning limit on the rows (verify checks it there), and a motor that
#: starts from rest overshoots it for some 30 ms while it takes up its lag; not an exit-1 reason.
RATE_TOLERANCE = 1.25

# Injected faults
JAM_RATE_N_PER_S = 50.0        # ASSUMED: a caught tendon's tension rises this fast
LATE_ROW_DELAY_S = 0.3         # the late row arrives after the controller has waited this long
