/* test_due_adapter.c - the Due adapter (due/hal_due.c) against recorded Arduino calls: the
 * quadrature decoder counts +1 per edge forwards and -1 backwards and flags a transition that
 * changes both channels; PWM sets the direction pin and the 12-bit magnitude, clipped; the load
 * cell scale. The Arduino functions here record and replay pin levels (declared by
 * due/arduino_api.h). Units: counts, duty steps, N, Arduino pin numbers. */
#include "check.h"
#include "arduino_api.h"
#include "due_config.h"
#include "hal_due.h"

static uint32_t level[80], written[80], adc[80];
static void (*isr[80])(void);

void pinMode(uint32_t pin, uint32_t mode) { (void)pin; (void)mode; }
void digitalWrite(uint32_t pin, uint32_t value) { level[pin] = value; }
int digitalRead(uint32_t pin) { return (int)level[pin]; }
void analogWrite(uint32_t pin, uint32_t value) { written[pin] = value; }
uint32_t analogRead(uint32_t pin) { return adc[pin]; }
void analogWriteResolution(int res) { (void)res; }
void analogReadResolution(int res) { (void)res; }
uint32_t micros(void) { return 1234u; }
void attachInterrupt(uint32_t pin, void (*callback)(void), uint32_t mode) { (void)mode; isr[pin] = callback; }
size_t tendril_serial_read(uint8_t *buf, size_t cap) { (void)buf; (void)cap; return 0; }
size_t tendril_serial_write(const uint8_t *buf, size_t len) { (void)buf; return len; }

static void set_ab(unsigned m, unsigned ab)
{
    level[DUE_ENC_A_PIN[m]] = (ab >> 1) & 1u;
    level[DUE_ENC_B_PIN[m]] = ab & 1u;
    isr[DUE_ENC_A_PIN[m]]();
}

void test_due_adapter(void)
{
    fw_hal h;
    fw_due_hal_init(&h);
    const unsigned gray[4] = {0u, 1u, 3u, 2u};
    bool err = false;
    for (unsigned i = 1; i <= 8u; i++) {
        set_ab(3, gray[i % 4u]);                 /* two cycles forwards */
    }
    CHECK(h.encoder_read(h.ctx, 3, &err) == 8 && !err);
    for (unsigned i = 1; i <= 3u; i++) {
        set_ab(3, gray[(8u - i) % 4u]);          /* three edges back */
    }
    CHECK(h.encoder_read(h.ctx, 3, &err) == 5 && !err);
    CHECK(h.encoder_read(h.ctx, 4, &err) == 0 && !err);
    set_ab(3, gray[(5u + 2u) % 4u]);               /* both channels at once: illegal */
    CHECK(h.encoder_read(h.ctx, 3, &err) == 5 && err);
    CHECK(h.encoder_read(h.ctx, 3, &err) == 5 && !err);     /* the flag is reported once */
    h.pwm_write(h.ctx, 2, -1000);
    CHECK(level[DUE_DIR_PIN[2]] == LOW && written[DUE_PWM_PIN[2]] == 1000u);
    h.pwm_write(h.ctx, 2, 99999);
    CHECK(level[DUE_DIR_PIN[2]] == HIGH && written[DUE_PWM_PIN[2]] == (uint32_t)FW_PWM_MAX);
    adc[DUE_LOAD_PIN[5]] = 848u;                   /* (848 - 48) counts x 0.0125 N = 10 N */
    CHECK_NEAR(h.load_cell_read_n(h.ctx, 5), 10.0f, 1e-4f);
    CHECK(h.clock_us(h.ctx) == 1234u);
}
