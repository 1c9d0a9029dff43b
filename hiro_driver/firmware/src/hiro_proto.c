#include "hiro_proto.h"

#include <string.h>
#ifdef __AVR__
#include <util/crc16.h>
#endif

uint16_t hiro_crc16_update(uint16_t crc, uint8_t byte)
{
#ifdef __AVR__
    /* avr-libc's hand-written update for poly 0x1021, not reflected (XMODEM's): the same
     * arithmetic as below in a third of the cycles; the HIL tests check every frame of it */
    return _crc_xmodem_update(crc, byte);
#endif
    /* byte-wise CRC-16 poly 0x1021 without a table, in byte swaps and nibble shifts that an
     * 8-bit MCU does in a few instructions */
    crc = (uint16_t)((crc >> 8) | (crc << 8));
    crc ^= byte;
    crc ^= (uint8_t)(crc & 0xFF) >> 4;
    crc ^= (uint16_t)(crc << 12);
    crc ^= (uint16_t)((crc & 0xFF) << 5);
    return crc;
}

uint16_t hiro_crc16(const uint8_t *data, uint16_t n)
{
    uint16_t crc = 0xFFFF;
    while (n--)
        crc = hiro_crc16_update(crc, *data++);
    return crc;
}

uint8_t hiro_length_ok(uint8_t type, uint8_t len)
{
    switch (type) {
    case HIRO_HELLO: return len == 4;
    case HIRO_SET_MODE: return len == 1;
    case HIRO_PWM: return len == 2 * HIRO_NUM_JOINTS;
    case HIRO_HEARTBEAT: return len == 0;
    case HIRO_CLEAR_FAULTS: return len == 0;
    case HIRO_HELLO_ACK: return len == 8;
    case HIRO_STATE: return len == HIRO_STATE_PAYLOAD_LEN;
    case HIRO_FAULT: return len >= 2 && len <= 2 + HIRO_FAULT_TEXT_MAX;
    default: return 0;
    }
}

uint8_t hiro_encode(uint8_t *out, uint8_t type, uint8_t seq, const uint8_t *payload,
                    uint8_t len)
{
    out[0] = HIRO_START0;
    out[1] = HIRO_START1;
    out[2] = len;
    out[3] = type;
    out[4] = seq;
    if (len)
        memcpy(out + HIRO_HEADER_LEN, payload, len);
    hiro_put_u16(out + HIRO_HEADER_LEN + len, hiro_crc16(out + 2, (uint16_t)(len + 3)));
    return (uint8_t)(HIRO_OVERHEAD + len);
}

void hiro_parser_init(struct hiro_parser *p) { memset(p, 0, sizeof *p); }

uint8_t hiro_parser_feed(struct hiro_parser *p, uint8_t byte, hiro_frame_cb on_frame,
                         void *ctx)
{
    uint8_t frames = 0;
    if (p->start + p->n == sizeof p->buf) { /* at the end: move the undecided bytes down */
        memmove(p->buf, p->buf + p->start, p->n);
        p->start = 0;
    }
    p->buf[p->start + p->n++] = byte; /* n < HIRO_MAX_FRAME: a full frame is decided below */
    while (p->n) {
        const uint8_t *b = p->buf + p->start;
        if (b[0] != HIRO_START0 || (p->n >= 2 && b[1] != HIRO_START1)) {
            p->stats.bytes_skipped++;
            p->start++;
            p->n--;
            continue;
        }
        if (p->n < HIRO_HEADER_LEN)
            break;
        uint8_t len = b[2];
        if (len > HIRO_MAX_PAYLOAD) {
            p->stats.length_errors++;
            p->stats.bytes_skipped++;
            p->start++;
            p->n--;
            continue;
        }
        uint8_t total = (uint8_t)(HIRO_OVERHEAD + len);
        if (p->n < total)
            break;
        uint8_t bad_crc = hiro_crc16(b + 2, (uint16_t)(len + 3)) !=
                          hiro_get_u16(b + HIRO_HEADER_LEN + len);
        if (bad_crc || !hiro_length_ok(b[3], len)) {
            /* unknown type or a length that type never has: a corruption the CRC missed */
            if (bad_crc)
                p->stats.crc_errors++;
            else
                p->stats.length_errors++;
            p->stats.bytes_skipped++;
            p->start++;
            p->n--;
            continue;
        }
        struct hiro_frame f = {b[3], b[4], len, b + HIRO_HEADER_LEN};
        p->stats.frames++;
        frames++;
        on_frame(ctx, &f);
        p->start = (uint8_t)(p->start + total);
        p->n = (uint8_t)(p->n - total);
    }
    if (!p->n)
        p->start = 0;
    return frames;
}
