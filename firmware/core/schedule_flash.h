/* schedule_flash.h - the schedule compiled in from schedule.h (see schedule_flash.c). Units: fw_schedule's. */
#ifndef FW_SCHEDULE_FLASH_H
#define FW_SCHEDULE_FLASH_H
#include "fw_schedule.h"
const fw_schedule *fw_flash_schedule(void);
#endif
