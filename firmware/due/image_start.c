/* image_start.c - the size-report image's entry (not the Arduino core's, which is not
 * installed here): a vector table and a reset handler that copies .data, zeroes .bss and runs
 * the Due program's setup and loop. The Arduino functions stay unresolved in this image (see
 * firmware/README.md, "Sizes"). No units. */
#include <stdint.h>
#include "tendril_due.h"

extern uint32_t __stack_top, __data_load, __data_start, __data_end, __bss_start, __bss_end;

static void reset(void)
{
    uint32_t *src = &__data_load;
    for (uint32_t *dst = &__data_start; dst < &__data_end;) {
        *dst++ = *src++;
    }
    for (uint32_t *dst = &__bss_start; dst < &__bss_end;) {
        *dst++ = 0u;
    }
    tendril_setup();
    for (;;) {
        tendril_loop();
    }
}

static void fault(void)
{
    for (;;) {
    }
}

typedef union vector {
    void (*fn)(void);
    const uint32_t *sp;
} vector;

__attribute__((section(".vectors"), used)) static const vector vectors[16] = {
    {.sp = &__stack_top}, {.fn = reset}, {.fn = fault}, {.fn = fault}, {.fn = fault}, {.fn = fault},
    {.fn = fault}, {.fn = 0}, {.fn = 0}, {.fn = 0}, {.fn = 0}, {.fn = fault}, {.fn = fault}, {.fn = 0},
    {.fn = fault}, {.fn = fault},
};
