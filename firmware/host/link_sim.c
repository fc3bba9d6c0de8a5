/* link_sim.c - byte queues of the simulated serial line. Units: bytes, ms. */
#include "link_sim.h"

void sim_line_init(sim_line *l, uint32_t bytes_per_ms)
{
    l->to_fw.head = l->to_fw.len = 0;
    l->to_host.head = l->to_host.len = 0;
    l->bytes_per_ms = bytes_per_ms;
    l->cut = 0;
    sim_line_new_ms(l);
}

void sim_line_new_ms(sim_line *l)
{
    l->to_fw.budget = l->bytes_per_ms;
    l->to_host.budget = l->bytes_per_ms;
}

size_t sim_queue_write(sim_line *l, sim_queue *q, const uint8_t *buf, size_t len)
{
    size_t n = 0;
    while (n < len && q->budget > 0u && q->len < SIM_QUEUE) {
        if (!l->cut) {
            q->b[(q->head + q->len) % SIM_QUEUE] = buf[n];
            q->len++;
        }
        q->budget--;
        n++;
    }
    return n;
}

size_t sim_queue_read(sim_queue *q, uint8_t *buf, size_t cap)
{
    size_t n = 0;
    while (n < cap && q->len > 0u) {
        buf[n++] = q->b[q->head];
        q->head = (q->head + 1u) % SIM_QUEUE;
        q->len--;
    }
    return n;
}
