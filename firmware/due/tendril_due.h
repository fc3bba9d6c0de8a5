/* tendril_due.h - setup/loop of the Due program, called from the sketch. Units: none. */
#ifndef FW_TENDRIL_DUE_H
#define FW_TENDRIL_DUE_H
#include <stdint.h>
void tendril_setup(void);
void tendril_loop(void);
uint32_t tendril_late_ticks(void);
#endif
