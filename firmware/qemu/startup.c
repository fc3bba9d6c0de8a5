/* startup.c - vector table of the unit-test image for QEMU's mps2-an385 (Cortex-M3): the
 * reset vector enters newlib's semihosting crt0 (_start, from --specs=rdimon.specs), which
 * zeroes .bss, calls main and reports the exit code to QEMU. No units. */
#include <stdint.h>

extern void _start(void);
extern uint32_t __stack_top;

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
    {.sp = &__stack_top}, {.fn = _start}, {.fn = fault}, {.fn = fault}, {.fn = fault}, {.fn = fault},
    {.fn = fault}, {.fn = 0}, {.fn = 0}, {.fn = 0}, {.fn = 0}, {.fn = fault}, {.fn = fault}, {.fn = 0},
    {.fn = fault}, {.fn = fault},
};
