/* hal_due.h - the HAL on an Arduino Due (Arduino API only, no registers). Units: hal.h's. */
#ifndef FW_HAL_DUE_H
#define FW_HAL_DUE_H
#include "hal.h"
/* Sets the pins up and attaches the encoder interrupts; fills hal. */
void fw_due_hal_init(fw_hal *hal);
#endif
