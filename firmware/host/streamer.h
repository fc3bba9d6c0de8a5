/* streamer.h - the host (PC) end of the protocol in the simulation: sends ROW frames up to
 * lead_rows ahead of the row the controller reports, goes back on a NAK or after 100 ms without
 * an ACK, and reads STATE and LOG frames. Units: ms, counts. */
#ifndef SIM_STREAMER_H
#define SIM_STREAMER_H
#include "link_sim.h"
#include "../core/fw_schedule.h"
#include "../core/protocol.h"

typedef struct sim_streamer {
    const fw_schedule *s;
    fw_decoder dec;
    uint32_t next_send, acked, reported_row, lead_rows;
    uint32_t ms_since_ack, frames_sent, corrupt_every;
    uint32_t withheld;             /* a row not to send yet (UINT32_MAX: none) */
    uint32_t log_frames, naks;
    uint8_t pending[64];
    uint32_t pending_len, pending_off;
} sim_streamer;

void sim_streamer_init(sim_streamer *h, const fw_schedule *s, uint32_t lead_rows, uint32_t corrupt_every);
void sim_streamer_tick(sim_streamer *h, sim_line *l);
#endif
