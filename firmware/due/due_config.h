/* due_config.h - the Due's wiring (firmware/README.md, "Wiring") and the load-cell scale.
 * Units: Arduino pin numbers; load-cell scale in N per ADC count and offset in ADC counts. */
#ifndef FW_DUE_CONFIG_H
#define FW_DUE_CONFIG_H
#include <stdint.h>
#include "fw_config.h"

/* PWM (analogWrite, 12 bit) on pins 2-10, direction on 22-30, one H-bridge input pair per motor */
static const uint8_t DUE_PWM_PIN[FW_MOTORS] = {2, 3, 4, 5, 6, 7, 8, 9, 10};
static const uint8_t DUE_DIR_PIN[FW_MOTORS] = {22, 23, 24, 25, 26, 27, 28, 29, 30};
/* quadrature A/B on 31-48 (every Due pin can interrupt) */
static const uint8_t DUE_ENC_A_PIN[FW_MOTORS] = {31, 33, 35, 37, 39, 41, 43, 45, 47};
static const uint8_t DUE_ENC_B_PIN[FW_MOTORS] = {32, 34, 36, 38, 40, 42, 44, 46, 48};
/* load cells through instrumentation amplifiers into A0-A8 (Arduino pins 54-62), 12-bit ADC */
static const uint8_t DUE_LOAD_PIN[FW_MOTORS] = {54, 55, 56, 57, 58, 59, 60, 61, 62};
#define DUE_LOAD_N_PER_COUNT 0.0125f   /* ASSUMED: 50 N over 4000 ADC counts; calibrate each cell */
#define DUE_LOAD_OFFSET_COUNTS 48.0f   /* ASSUMED: amplifier zero; calibrate each cell */
#endif
