/* The firmware's portable sources (hiro_proto.c, hiro_board.c) as a host shared library for
 * the unit tests (hiro_driver/test/test_firmware_host.py, through ctypes): hiro_tx collects
 * the board's output in a buffer, and a few entry points take whole byte strings. */
#include <stddef.h>
#include <string.h>

#include "../src/hiro_board.h"

static uint8_t tx_buf[1 << 16];
static size_t tx_n;

void hiro_tx(const uint8_t *data, uint8_t n)
{
    if (tx_n + n <= sizeof tx_buf) {
        memcpy(tx_buf + tx_n, data, n);
        tx_n += n;
    }
}

/* Copies out and clears what the board sent; returns its length. */
size_t host_take_tx(uint8_t *out, size_t cap)
{
    size_t n = tx_n < cap ? tx_n : cap;
    memcpy(out, tx_buf, n);
    memmove(tx_buf, tx_buf + n, tx_n - n);
    tx_n -= n;
    return n;
}

struct collect {
    uint8_t *out;
    size_t cap, used, frames;
};

static void collect_frame(void *ctx, const struct hiro_frame *f)
{
    struct collect *c = (struct collect *)ctx;
    if (c->used + 3u + f->len <= c->cap) {
        c->out[c->used++] = f->type;
        c->out[c->used++] = f->seq;
        c->out[c->used++] = f->len;
        memcpy(c->out + c->used, f->payload, f->len);
        c->used += f->len;
    }
    c->frames++;
}

/* Feeds n bytes to parser p; writes each frame as (type, seq, len, payload) into out.
 * Returns the number of frames (also those that did not fit). */
size_t host_parse(struct hiro_parser *p, const uint8_t *data, size_t n, uint8_t *out,
                  size_t cap)
{
    struct collect c = {out, cap, 0, 0};
    size_t i;
    for (i = 0; i < n; i++)
        hiro_parser_feed(p, data[i], collect_frame, &c);
    return c.frames;
}

size_t host_parser_size(void) { return sizeof(struct hiro_parser); }
size_t host_board_size(void) { return sizeof(struct hiro_board); }

/* Through a 256-byte ring as the firmware's main loop does (hiro_board_rx_ring), in batches
 * of up to 32 bytes. */
void host_board_rx(struct hiro_board *b, const uint8_t *data, size_t n, uint32_t now_us)
{
    static uint8_t ring[256];
    uint8_t head = 0, tail = 0;
    size_t i = 0;
    while (i < n || tail != head) {
        while (i < n && (uint8_t)(head - tail) < 255)
            ring[head++] = data[i++];
        tail = hiro_board_rx_ring(b, ring, tail, head, 32, now_us);
    }
}

void host_board_set_adc(struct hiro_board *b, const uint16_t adc[HIRO_NUM_JOINTS])
{
    memcpy(b->adc, adc, sizeof b->adc);
    b->adc_valid = 1;
}
