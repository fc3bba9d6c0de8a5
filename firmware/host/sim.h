/* sim.h - the host simulation's interface (called from Python through ctypes): the plan's
 * compiled-in schedule played by the firmware core against the plant at 1 kHz, rows streamed
 * over the simulated serial link. Units: s and ms as named, counts, N, us for tick times. */
#ifndef SIM_SIM_H
#define SIM_SIM_H
#include <stdint.h>
#include "plant.h"
#include "../core/controller.h"

enum sim_fault { SIM_FAULT_NONE = 0, SIM_FAULT_STALL, SIM_FAULT_ENCODER_LOSS, SIM_FAULT_SNAP, SIM_FAULT_JAM,
                 SIM_FAULT_SERIAL_LOSS, SIM_FAULT_LATE_ROW };

typedef struct sim_config {
    sim_motor_params motor[FW_MOTORS];
    fw_pid_gains gains[FW_MOTORS];
    float tension_min_n[FW_MOTORS], tension_max_n[FW_MOTORS];  /* fallback bands */
    const double *t0_n;          /* [steps][9] planned tension per row (N) */
    int fault, fault_motor;
    double fault_t_s;            /* schedule time of the fault (s from row 0) */
    double jam_rate_n_per_s;     /* tension rise of a jammed tendon */
    double late_row_delay_s;     /* late-row: how long the controller waits for the row */
    uint32_t corrupt_every;      /* flip a byte of every Nth host frame (0: never) */
    uint32_t bytes_per_ms;       /* serial bandwidth each way */
    uint32_t lead_rows;          /* host streams rows up to the reported row + lead_rows */
    uint32_t seed;
    double settle_s;             /* simulated time kept after the run ends (DONE or a stop) */
    uint32_t sample_every_ms;
    uint32_t substeps;           /* plant steps per control tick */
    /* the rows the host streams when the compiled-in header is a streamed one (no rows in
     * flash): [steps] ms and [steps][9] counts; NULL: the header's own rows */
    const uint32_t *rows_t_ms;
    const int32_t *rows_counts;
} sim_config;

typedef struct sim_result {
    /* arrays allocated by the caller */
    double *row_counts;          /* [steps][9] actual (unquantised) counts when the player reached each row */
    uint8_t *row_reached;        /* [steps] */
    double *samples;             /* [max_samples][2 + 4*9]: t_s, state, sp[9], meas[9], tension[9], pwm[9] */
    uint32_t max_samples, n_samples;
    fw_log_entry log[FW_LOG_CAP];
    uint32_t log_count, log_dropped, log_frames_received;
    double track_err_max[FW_MOTORS];      /* |setpoint - encoder| while OK or HOLD (counts) */
    double track_err_t_s[FW_MOTORS];      /* when (simulated s) */
    double tension_min[FW_MOTORS], tension_max[FW_MOTORS];   /* true tension, N */
    double band_margin_low[FW_MOTORS], band_margin_high[FW_MOTORS];  /* min of T - lo, hi - T (N) */
    double counts_min[FW_MOTORS], counts_max[FW_MOTORS];     /* actual shaft counts reached */
    double speed_max[FW_MOTORS];          /* counts/s, over 10 ms windows */
    double tick_us_max, tick_us_mean, tick_us_p999;   /* host wall clock per fw_controller_tick */
    double end_t_s;                       /* simulated time at the end */
    double fault_at_s;                    /* simulated time the fault was injected (-1: never) */
    uint32_t final_state, header_error, naks, crc_errors, rows_rejected;
    int32_t header_row, header_motor;
    uint32_t blocks_rejected;             /* streamed blocks that did not match the block table */
} sim_result;

/* Runs the whole simulation; returns 0 (the outcome is in res), 1 when a streamed header
 * comes without cfg->rows_t_ms/rows_counts (res: refused). */
int sim_run(const sim_config *cfg, sim_result *res);
/* The compiled-in schedule's number of rows and its row times (for the caller's arrays). */
uint32_t sim_steps(void);
#endif
