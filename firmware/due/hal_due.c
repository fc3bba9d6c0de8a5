/* hal_due.c - HAL adapter for the Arduino Due: quadrature decoding in pin-change interrupts
 * (a transition that changes both channels at once is an illegal one: the encoder error the
 * core e-stops on), PWM magnitude by analogWrite and sign on a direction pin, load cells by
 * analogRead, the clock by micros(), serial through the sketch. Units: counts, duty steps of
 * 4095, N, us. */
#include "hal_due.h"
#include "arduino_api.h"
#include "due_config.h"

static volatile int32_t enc_count[FW_MOTORS];
static volatile uint8_t enc_state[FW_MOTORS];
static volatile uint8_t enc_error[FW_MOTORS];

/* quadrature table: [old AB][new AB] -> step (-1, 0, +1), 2 = illegal (both changed) */
static const int8_t QDEC[4][4] = {{0, 1, -1, 2}, {-1, 0, 2, 1}, {1, 2, 0, -1}, {2, -1, 1, 0}};

static void enc_update(unsigned m)
{
    uint8_t now = (uint8_t)((digitalRead(DUE_ENC_A_PIN[m]) ? 2u : 0u) | (digitalRead(DUE_ENC_B_PIN[m]) ? 1u : 0u));
    int8_t step = QDEC[enc_state[m]][now];
    if (step == 2) {
        enc_error[m] = 1;
    } else {
        enc_count[m] += step;
    }
    enc_state[m] = now;
}

static void isr0(void) { enc_update(0); }
static void isr1(void) { enc_update(1); }
static void isr2(void) { enc_update(2); }
static void isr3(void) { enc_update(3); }
static void isr4(void) { enc_update(4); }
static void isr5(void) { enc_update(5); }
static void isr6(void) { enc_update(6); }
static void isr7(void) { enc_update(7); }
static void isr8(void) { enc_update(8); }
static void (*const ISR[FW_MOTORS])(void) = {isr0, isr1, isr2, isr3, isr4, isr5, isr6, isr7, isr8};

static int32_t encoder_read(void *ctx, unsigned m, bool *error)
{
    (void)ctx;
    *error = enc_error[m] != 0u;
    enc_error[m] = 0;
    return enc_count[m];       /* an aligned 32-bit load is atomic on the Cortex-M3 */
}

static void pwm_write(void *ctx, unsigned m, int32_t duty)
{
    (void)ctx;
    digitalWrite(DUE_DIR_PIN[m], duty >= 0 ? HIGH : LOW);
    uint32_t mag = (uint32_t)(duty >= 0 ? duty : -duty);
    analogWrite(DUE_PWM_PIN[m], mag > (uint32_t)FW_PWM_MAX ? (uint32_t)FW_PWM_MAX : mag);
}

static float load_cell(void *ctx, unsigned m)
{
    (void)ctx;
    return ((float)analogRead(DUE_LOAD_PIN[m]) - DUE_LOAD_OFFSET_COUNTS) * DUE_LOAD_N_PER_COUNT;
}

static uint32_t clock_us(void *ctx) { (void)ctx; return micros(); }
static size_t ser_read(void *ctx, uint8_t *b, size_t n) { (void)ctx; return tendril_serial_read(b, n); }
static size_t ser_write(void *ctx, const uint8_t *b, size_t n) { (void)ctx; return tendril_serial_write(b, n); }

void fw_due_hal_init(fw_hal *hal)
{
    analogWriteResolution(12);
    analogReadResolution(12);
    for (unsigned m = 0; m < FW_MOTORS; m++) {
        pinMode(DUE_DIR_PIN[m], OUTPUT);
        pinMode(DUE_PWM_PIN[m], OUTPUT);
        analogWrite(DUE_PWM_PIN[m], 0);
        pinMode(DUE_ENC_A_PIN[m], INPUT_PULLUP);
        pinMode(DUE_ENC_B_PIN[m], INPUT_PULLUP);
        enc_count[m] = 0; enc_error[m] = 0;
        enc_state[m] = (uint8_t)((digitalRead(DUE_ENC_A_PIN[m]) ? 2u : 0u) | (digitalRead(DUE_ENC_B_PIN[m]) ? 1u : 0u));
        attachInterrupt(DUE_ENC_A_PIN[m], ISR[m], CHANGE);
        attachInterrupt(DUE_ENC_B_PIN[m], ISR[m], CHANGE);
    }
    hal->ctx = 0; hal->encoder_read = encoder_read; hal->pwm_write = pwm_write; hal->load_cell_read_n = load_cell;
    hal->clock_us = clock_us; hal->serial_read = ser_read; hal->serial_write = ser_write;
}
