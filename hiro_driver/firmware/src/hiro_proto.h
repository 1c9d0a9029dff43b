/* The HIRO board serial protocol (hiro_driver/doc/protocol.md): constants, CRC-16/CCITT-FALSE,
 * frame encoder and the streaming frame parser.  Pure C99, no dynamic memory; compiled for the
 * AVR (the firmware) and for the host (the unit tests check it against hiro_driver.protocol). */
#ifndef HIRO_PROTO_H
#define HIRO_PROTO_H

#include <stdint.h>

#define HIRO_PROTOCOL_MAJOR 1
#define HIRO_PROTOCOL_MINOR 0
#define HIRO_NUM_JOINTS 15
#define HIRO_MAX_PAYLOAD 64
#define HIRO_HEADER_LEN 5 /* start(2) len type seq */
#define HIRO_OVERHEAD 7   /* header + crc */
#define HIRO_MAX_FRAME (HIRO_OVERHEAD + HIRO_MAX_PAYLOAD)
#define HIRO_DUTY_SCALE 10000
#define HIRO_DEFAULT_WATCHDOG_MS 100
#define HIRO_START0 0xA5
#define HIRO_START1 0x5A

enum hiro_msg_type {
    HIRO_HELLO = 0x01,
    HIRO_SET_MODE = 0x02,
    HIRO_PWM = 0x03,
    HIRO_HEARTBEAT = 0x04,
    HIRO_CLEAR_FAULTS = 0x05,
    HIRO_HELLO_ACK = 0x81,
    HIRO_STATE = 0x82,
    HIRO_FAULT = 0x83
};

enum hiro_mode { HIRO_DISARMED = 0, HIRO_TEACH = 1, HIRO_DRIVE = 2 };

enum hiro_fault {
    HIRO_F_WATCHDOG = 0x0001,
    HIRO_F_RX_ERROR = 0x0002,
    HIRO_F_MOTOR_STALL = 0x0004,
    HIRO_F_RESET = 0x0008,
    HIRO_F_ADC = 0x0010,
    HIRO_F_BAD_COMMAND = 0x0020
};

#define HIRO_STATUS_MODE_MASK 0x03
#define HIRO_STATUS_MOTORS_ON 0x04
#define HIRO_STATUS_HELLO_DONE 0x08
#define HIRO_STATE_PAYLOAD_LEN (4 + 1 + 2 + 1 + 2 * HIRO_NUM_JOINTS)
#define HIRO_FAULT_TEXT_MAX 48

uint16_t hiro_crc16_update(uint16_t crc, uint8_t byte);
/* CRC-16/CCITT-FALSE of n bytes (initial value 0xFFFF). */
uint16_t hiro_crc16(const uint8_t *data, uint16_t n);

/* Whether `len` is a payload length message `type` has (unknown types: never). */
uint8_t hiro_length_ok(uint8_t type, uint8_t len);

/* Writes the frame into out (7 + len bytes, len <= HIRO_MAX_PAYLOAD); returns its length. */
uint8_t hiro_encode(uint8_t *out, uint8_t type, uint8_t seq, const uint8_t *payload,
                    uint8_t len);

struct hiro_parser_stats {
    uint32_t frames;
    uint32_t crc_errors;
    uint32_t length_errors;
    uint32_t bytes_skipped;
};

/* Streaming parser: hunts 0xA5 0x5A, waits for the whole frame, accepts it when the CRC, the
 * type and the length agree, else drops one byte and hunts again (as protocol.py). */
struct hiro_parser {
    uint8_t buf[2 * HIRO_MAX_FRAME]; /* the bytes not yet decided: buf[start .. start + n) */
    uint8_t start;
    uint8_t n;
    struct hiro_parser_stats stats;
    uint8_t wait;     /* nothing to decide before n reaches this (0: decide at once) */
    uint8_t rejected; /* set when a candidate frame is dropped (bad CRC, type or length) */
};

struct hiro_frame {
    uint8_t type;
    uint8_t seq;
    uint8_t len;
    const uint8_t *payload; /* valid during the callback only */
};

typedef void (*hiro_frame_cb)(void *ctx, const struct hiro_frame *frame);

void hiro_parser_init(struct hiro_parser *p);
/* Feeds one byte; calls on_frame for every valid frame it completes (after a dropped byte the
 * buffer may hold more than one).  Returns the number of frames. */
uint8_t hiro_parser_feed(struct hiro_parser *p, uint8_t byte, hiro_frame_cb on_frame,
                         void *ctx);

/* The bytes the parser can take now without deciding anything (the rest of a header or a
 * frame but its last byte): where they go (*room of them), to be committed with
 * hiro_parser_commit.  The byte that completes what it waits for goes through hiro_parser_feed. */
uint8_t *hiro_parser_span(struct hiro_parser *p, uint8_t *room);
static inline void hiro_parser_commit(struct hiro_parser *p, uint8_t k) { p->n = (uint8_t)(p->n + k); }

static inline uint16_t hiro_get_u16(const uint8_t *p) { return (uint16_t)(p[0] | (p[1] << 8)); }
static inline void hiro_put_u16(uint8_t *p, uint16_t v) { p[0] = (uint8_t)v; p[1] = (uint8_t)(v >> 8); }

#endif
