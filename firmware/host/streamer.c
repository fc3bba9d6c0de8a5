/* streamer.c - host side of the serial protocol (go-back-N on the row index). Units: ms, counts. */
#include "streamer.h"

void sim_streamer_init(sim_streamer *h, const fw_schedule *s, uint32_t lead_rows, uint32_t corrupt_every)
{
    h->s = s;
    fw_decoder_init(&h->dec);
    h->next_send = 0; h->acked = 0; h->reported_row = 0; h->lead_rows = lead_rows;
    h->ms_since_ack = 0; h->frames_sent = 0; h->corrupt_every = corrupt_every;
    h->withheld = UINT32_MAX; h->log_frames = 0; h->naks = 0;
    h->pending_len = 0; h->pending_off = 0;
}

static void read_replies(sim_streamer *h, sim_line *l)
{
    uint8_t buf[128];
    size_t n;
    while ((n = sim_queue_read(&l->to_host, buf, sizeof buf)) > 0u) {
        for (size_t i = 0; i < n; i++) {
            if (fw_decoder_push(&h->dec, buf[i]) != FW_DECODE_FRAME) {
                continue;
            }
            const fw_frame *f = &h->dec.frame;
            if (f->type == FW_FRAME_ACK && f->len == 5u) {
                uint32_t next = fw_get_u32(f->payload + 1);
                if (next > h->acked) { h->acked = next; h->ms_since_ack = 0; }
            } else if (f->type == FW_FRAME_NAK && f->len == 5u) {
                h->naks++;
                h->next_send = fw_get_u32(f->payload + 1);
                h->pending_len = 0;
            } else if (f->type == FW_FRAME_STATE && f->len == 45u) {
                h->reported_row = fw_get_u32(f->payload + 1);
            } else if (f->type == FW_FRAME_LOG) {
                h->log_frames++;
            }
        }
    }
}

static void make_row_frame(sim_streamer *h, uint32_t k)
{
    fw_frame f;
    f.len = 44; f.seq = (uint8_t)k; f.type = FW_FRAME_ROW;
    fw_put_u32(f.payload, k);
    fw_put_u32(f.payload + 4, h->s->t_ms[k]);
    for (unsigned m = 0; m < FW_MOTORS; m++) {
        fw_put_u32(f.payload + 8 + 4 * m, (uint32_t)h->s->counts[k][m]);
    }
    h->pending_len = (uint32_t)fw_frame_encode(&f, h->pending, sizeof h->pending);
    h->pending_off = 0;
    h->frames_sent++;
    if (h->corrupt_every > 0u && h->frames_sent % h->corrupt_every == 0u) {
        h->pending[10] ^= 0x5Au;                       /* damage a count byte */
    }
}

void sim_streamer_tick(sim_streamer *h, sim_line *l)
{
    read_replies(h, l);
    if (h->acked >= h->next_send) {
        h->ms_since_ack = 0;                          /* nothing outstanding */
    }
    if (++h->ms_since_ack > 100u && h->acked < h->next_send) {
        h->next_send = h->acked;                      /* nothing acknowledged: go back */
        h->ms_since_ack = 0;
        h->pending_len = 0;
    }
    while (1) {
        if (h->pending_off >= h->pending_len) {
            uint32_t k = h->next_send;
            if (k >= h->s->steps || k > h->reported_row + h->lead_rows || k == h->withheld) {
                return;
            }
            make_row_frame(h, k);
            h->next_send++;
        }
        size_t n = sim_queue_write(l, &l->to_fw, h->pending + h->pending_off, h->pending_len - h->pending_off);
        h->pending_off += (uint32_t)n;
        if (h->pending_off < h->pending_len) {
            return;                                    /* the line is full this ms */
        }
    }
}
