/* link.c - serial protocol handling on the controller side. Units: ms, counts, bytes. */
#include "link.h"

void fw_link_init(fw_link *l)
{
    fw_decoder_init(&l->dec);
    l->tx_len = 0; l->log_sent = 0; l->rows_rejected = 0; l->blocks_rejected = 0; l->naks_sent = 0; l->tx_seq = 0;
}

static void queue(fw_link *l, uint8_t type, const uint8_t *payload, uint8_t len)
{
    fw_frame f;
    f.len = len; f.seq = l->tx_seq; f.type = type;
    for (unsigned i = 0; i < len; i++) {
        f.payload[i] = payload[i];
    }
    size_t n = fw_frame_encode(&f, l->tx + l->tx_len, FW_TX_BUF - l->tx_len);
    if (n > 0u) {
        l->tx_len += (uint32_t)n;
        l->tx_seq++;
    }
}

static void reply(fw_link *l, uint8_t type, uint32_t next)
{
    uint8_t p[5];
    p[0] = (uint8_t)next;
    fw_put_u32(p + 1, next);
    queue(l, type, p, 5);
    if (type == FW_FRAME_NAK) {
        l->naks_sent++;
    }
}

static uint8_t take_row(fw_link *l, const fw_frame *f, fw_rows *rows, const fw_schedule *s,
                        uint32_t *row, uint8_t *motor)
{
    uint32_t expected = fw_rows_expected(rows);
    if (f->type != FW_FRAME_ROW || f->len != 44u) {
        reply(l, FW_FRAME_NAK, expected);
        return FW_EV_NONE;
    }
    uint32_t k = fw_get_u32(f->payload);
    if (k < expected) {                         /* a repeat: our ACK was lost */
        reply(l, FW_FRAME_ACK, expected);
        return FW_EV_NONE;
    }
    fw_row r;
    r.t_ms = fw_get_u32(f->payload + 4);
    for (unsigned m = 0; m < FW_MOTORS; m++) {
        r.c[m] = (int32_t)fw_get_u32(f->payload + 8 + 4 * m);
    }
    fw_row prev;                                /* the row before, verified or still staged */
    int have_prev = k > 0u && fw_rows_last(rows, &prev);
    int32_t bad_motor = -1;
    if (k == expected && fw_row_check(s, have_prev ? prev.t_ms : 0u, have_prev ? prev.c : 0, r.t_ms, r.c,
                                      &bad_motor) != 0) {
        l->rows_rejected++;
        *row = k;
        *motor = (uint8_t)(bad_motor < 0 ? 255 : bad_motor);
        return FW_EV_ROW_INVALID;
    }
    uint32_t block_first = rows->next;
    int pushed = fw_rows_push(rows, k, &r, f->payload);
    if (pushed == FW_PUSH_BLOCK_BAD) {
        l->blocks_rejected++;
        reply(l, FW_FRAME_NAK, fw_rows_expected(rows));
        *row = block_first;
        *motor = 255;
        return FW_EV_BLOCK_INVALID;
    }
    reply(l, pushed == FW_PUSH_REFUSED ? FW_FRAME_NAK : FW_FRAME_ACK, fw_rows_expected(rows));
    return FW_EV_NONE;
}

uint8_t fw_link_receive(fw_link *l, const fw_hal *hal, fw_rows *rows, const fw_schedule *s,
                        uint32_t *row, uint8_t *motor)
{
    uint8_t buf[64];
    size_t n = hal->serial_read(hal->ctx, buf, sizeof buf);
    uint8_t ev = FW_EV_NONE;
    for (size_t i = 0; i < n; i++) {
        int r = fw_decoder_push(&l->dec, buf[i]);
        if (r == FW_DECODE_BAD) {
            reply(l, FW_FRAME_NAK, fw_rows_expected(rows));
        } else if (r == FW_DECODE_FRAME && rows->flash == 0) {
            uint8_t e = take_row(l, &l->dec.frame, rows, s, row, motor);
            if (ev == FW_EV_NONE) {
                ev = e;
            }
        }
    }
    return ev;
}

static void queue_state(fw_link *l, const fw_fsm *f, uint32_t row, uint32_t t_ms, const int32_t *c)
{
    uint8_t p[45];
    p[0] = f->state;
    fw_put_u32(p + 1, row);
    fw_put_u32(p + 5, t_ms);
    for (unsigned m = 0; m < FW_MOTORS; m++) {
        fw_put_u32(p + 9 + 4 * m, (uint32_t)c[m]);
    }
    queue(l, FW_FRAME_STATE, p, 45);
}

void fw_link_send(fw_link *l, const fw_hal *hal, const fw_fsm *f, int send_state, uint32_t row,
                  uint32_t t_ms, const int32_t *counts)
{
    fw_log_entry e;
    while (l->tx_len + 18u <= FW_TX_BUF && fw_fsm_entry(f, l->log_sent, &e)) {
        uint8_t p[12];
        fw_put_u32(p, e.t_ms); fw_put_u32(p + 4, e.row);
        p[8] = e.motor; p[9] = e.from; p[10] = e.to; p[11] = e.event;
        queue(l, FW_FRAME_LOG, p, 12);
        l->log_sent++;
    }
    if (send_state && l->tx_len + 51u <= FW_TX_BUF) {
        queue_state(l, f, row, t_ms, counts);
    }
    if (l->tx_len > 0u) {
        size_t n = hal->serial_write(hal->ctx, l->tx, l->tx_len);
        for (uint32_t i = (uint32_t)n; i < l->tx_len; i++) {
            l->tx[i - n] = l->tx[i];
        }
        l->tx_len -= (uint32_t)n;
    }
}
