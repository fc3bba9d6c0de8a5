/* player.h - schedule player: the setpoint of every motor at schedule time t (ms), linear
 * between rows so that all nine motors leave row k and reach row k+1 together. Counts (float). */
#ifndef FW_PLAYER_H
#define FW_PLAYER_H

#include <stdint.h>
#include "rows.h"

enum fw_play { FW_PLAY_OK = 0, FW_PLAY_WAIT = 1, FW_PLAY_DONE = 2 };

typedef struct fw_player {
    uint32_t row;       /* segment row -> row + 1 */
    uint32_t t_ms;      /* schedule time (the header's clock) */
    fw_row a, b;        /* the segment's ends */
    int have_b;
} fw_player;

/* Starts at row 0 (false when it is not available). */
bool fw_player_start(fw_player *p, const fw_rows *rows);
/* Setpoints at the current schedule time into sp (counts) and their rate (counts/s).
 * FW_PLAY_WAIT: the next row is missing (sp holds the last reached row); FW_PLAY_DONE: the last
 * row is reached. */
int fw_player_sample(fw_player *p, const fw_rows *rows, float *sp, float *rate);
/* Advance the schedule clock by one tick (only when the sample said FW_PLAY_OK). */
void fw_player_advance(fw_player *p);
#endif
