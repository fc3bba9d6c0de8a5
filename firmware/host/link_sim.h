/* link_sim.h - the simulated serial line: two byte queues with a bandwidth per ms, and a cut.
 * Units: bytes, ms. */
#ifndef SIM_LINK_H
#define SIM_LINK_H
#include <stddef.h>
#include <stdint.h>

#define SIM_QUEUE 8192u

typedef struct sim_queue {
    uint8_t b[SIM_QUEUE];
    uint32_t head, len;
    uint32_t budget;     /* bytes the line may still carry this ms */
} sim_queue;

typedef struct sim_line {
    sim_queue to_fw, to_host;
    uint32_t bytes_per_ms;
    int cut;             /* every byte lost */
} sim_line;

void sim_line_init(sim_line *l, uint32_t bytes_per_ms);
void sim_line_new_ms(sim_line *l);
size_t sim_queue_write(sim_line *l, sim_queue *q, const uint8_t *buf, size_t len);
size_t sim_queue_read(sim_queue *q, uint8_t *buf, size_t cap);
#endif
