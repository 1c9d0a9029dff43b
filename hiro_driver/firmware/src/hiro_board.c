#include "hiro_board.h"

#include <string.h>

static void send(struct hiro_board *b, uint8_t type, const uint8_t *payload, uint8_t len)
{
    uint8_t frame[HIRO_MAX_FRAME];
    b->tx_seq++;
    hiro_tx(frame, hiro_encode(frame, type, b->tx_seq, payload, len));
}

static uint8_t put_text(uint8_t *out, uint8_t pos, const char *text)
{
    while (*text && pos < 2 + HIRO_FAULT_TEXT_MAX)
        out[pos++] = (uint8_t)*text++;
    return pos;
}

static uint8_t put_uint(uint8_t *out, uint8_t pos, uint16_t v)
{
    char digits[6];
    uint8_t n = 0;
    do {
        digits[n++] = (char)('0' + v % 10);
        v /= 10;
    } while (v);
    while (n && pos < 2 + HIRO_FAULT_TEXT_MAX)
        out[pos++] = (uint8_t)digits[--n];
    return pos;
}

/* Raises a fault flag; a FAULT frame (all flags + text: before, number, after) when it is new. */
static void raise_fault(struct hiro_board *b, uint16_t flag, const char *before, int32_t number,
                        const char *after)
{
    uint8_t payload[2 + HIRO_FAULT_TEXT_MAX];
    uint8_t n;
    if (b->faults & flag)
        return;
    b->faults |= flag;
    hiro_put_u16(payload, b->faults);
    n = put_text(payload, 2, before);
    if (number >= 0)
        n = put_uint(payload, n, (uint16_t)number);
    n = put_text(payload, n, after);
    send(b, HIRO_FAULT, payload, n);
}

static void zero_duties(struct hiro_board *b)
{
    memset(b->duty, 0, sizeof b->duty);
    b->outputs_gen++;
}

void hiro_board_reset(struct hiro_board *b, uint32_t now_us)
{
    memset(b, 0, sizeof *b);
    hiro_parser_init(&b->parser);
    b->boot_us = now_us;
    b->last_command_us = now_us;
    b->mode = HIRO_DISARMED;
    b->faults = HIRO_F_RESET;
    b->watchdog_ms = HIRO_DEFAULT_WATCHDOG_MS;
}

static void on_hello(struct hiro_board *b, const uint8_t *p)
{
    uint8_t ack[8];
    if (p[0] == HIRO_PROTOCOL_MAJOR) {
        uint16_t wd = hiro_get_u16(p + 2);
        b->hello_done = 1;
        b->watchdog_ms = wd < HIRO_MIN_WATCHDOG_MS ? HIRO_MIN_WATCHDOG_MS : wd;
        b->faults &= (uint16_t)~HIRO_F_RESET;
    }
    ack[0] = HIRO_PROTOCOL_MAJOR;
    ack[1] = HIRO_PROTOCOL_MINOR;
    ack[2] = HIRO_NUM_JOINTS;
    ack[3] = HIRO_ADC_BITS;
    hiro_put_u16(ack + 4, HIRO_FIRMWARE_VERSION);
    hiro_put_u16(ack + 6, b->watchdog_ms);
    send(b, HIRO_HELLO_ACK, ack, sizeof ack);
}

static void on_pwm(struct hiro_board *b, const uint8_t *p, uint32_t now_us)
{
    uint8_t i, changed = 0;
    for (i = 0; i < HIRO_NUM_JOINTS; i++) {
        int16_t d = (int16_t)hiro_get_u16(p + 2 * i);
        if (d > HIRO_DUTY_SCALE || d < -HIRO_DUTY_SCALE) {
            raise_fault(b, HIRO_F_BAD_COMMAND, "duty beyond 100 % refused", -1, "");
            return; /* the whole frame is refused, never clipped */
        }
    }
    b->last_command_us = now_us;
    if (b->mode != HIRO_DRIVE)
        return;
    for (i = 0; i < HIRO_NUM_JOINTS; i++) {
        int16_t d = (int16_t)hiro_get_u16(p + 2 * i);
        changed |= d != b->duty[i];
        b->duty[i] = d;
    }
    b->outputs_gen = (uint8_t)(b->outputs_gen + changed);
}

static void on_frame(void *ctx, const struct hiro_frame *f)
{
    struct hiro_board *b = (struct hiro_board *)ctx;
    b->ack_seq = f->seq;
    switch (f->type) {
    case HIRO_HELLO:
        on_hello(b, f->payload);
        break;
    case HIRO_SET_MODE: {
        uint8_t mode = f->payload[0];
        if (mode > HIRO_DRIVE || (mode != HIRO_DISARMED && !b->hello_done)) {
            raise_fault(b, HIRO_F_BAD_COMMAND, "mode ", mode, " refused");
            break;
        }
        b->mode = mode;
        zero_duties(b);
        b->last_command_us = b->rx_now_us;
        break;
    }
    case HIRO_PWM:
        on_pwm(b, f->payload, b->rx_now_us);
        break;
    case HIRO_HEARTBEAT:
        b->last_command_us = b->rx_now_us;
        break;
    case HIRO_CLEAR_FAULTS:
        b->faults &= b->hello_done ? 0 : HIRO_F_RESET;
        break;
    default: /* board -> host types: valid frames, nothing to do */
        break;
    }
}

uint32_t hiro_board_bad_frames(const struct hiro_board *b)
{
    return b->parser.stats.crc_errors + b->parser.stats.length_errors;
}

void hiro_board_rx(struct hiro_board *b, uint8_t byte, uint32_t now_us)
{
    if (!b->parser.n && byte != HIRO_START0) { /* the parser's first step, cheaply */
        b->parser.stats.bytes_skipped++;
        return;
    }
    b->rx_now_us = now_us;
    hiro_parser_feed(&b->parser, byte, on_frame, b);
    if (b->parser.rejected) {
        b->parser.rejected = 0;
        raise_fault(b, HIRO_F_RX_ERROR, "frame with bad CRC or length dropped", -1, "");
    }
}

uint8_t hiro_board_rx_ring(struct hiro_board *b, const volatile uint8_t *ring, uint8_t tail,
                           uint8_t head, uint8_t max, uint32_t now_us)
{
    while (tail != head && max) {
        uint8_t room;
        uint8_t *dst = hiro_parser_span(&b->parser, &room);
        uint8_t avail = (uint8_t)(head - tail);
        if (room > avail)
            room = avail;
        if (room > max)
            room = max;
        if (room) {
            uint8_t k = room;
            max = (uint8_t)(max - room);
            hiro_parser_commit(&b->parser, room);
            while (k--)
                *dst++ = ring[tail++];
            continue;
        }
        hiro_board_rx(b, ring[tail++], now_us);
        max--;
    }
    return tail;
}

static uint8_t any_duty(const struct hiro_board *b)
{
    uint8_t i;
    for (i = 0; i < HIRO_NUM_JOINTS; i++)
        if (b->duty[i])
            return 1;
    return 0;
}

static void check_stall(struct hiro_board *b, uint32_t now_us)
{
    uint8_t i;
    for (i = 0; i < HIRO_NUM_JOINTS; i++) {
        int16_t d = b->duty[i];
        int16_t moved;
        if (b->mode != HIRO_DRIVE || (d <= HIRO_STALL_DUTY && d >= -HIRO_STALL_DUTY)) {
            b->stall_active[i] = 0;
            continue;
        }
        moved = (int16_t)(b->adc[i] - b->stall_ref[i]);
        if (!b->stall_active[i] || moved > HIRO_STALL_COUNTS || moved < -HIRO_STALL_COUNTS) {
            b->stall_active[i] = 1;
            b->stall_ref[i] = b->adc[i];
            b->stall_since_us[i] = now_us;
        } else if (now_us - b->stall_since_us[i] > HIRO_STALL_US) {
            b->mode = HIRO_DISARMED;
            zero_duties(b);
            memset(b->stall_active, 0, sizeof b->stall_active);
            raise_fault(b, HIRO_F_MOTOR_STALL, "motor stalled: motors off, disarmed", -1, "");
            return;
        }
    }
}

void hiro_board_tick(struct hiro_board *b, uint32_t now_us)
{
    uint8_t i;
    if (b->mode == HIRO_DRIVE && any_duty(b) &&
        now_us - b->last_command_us > (uint32_t)b->watchdog_ms * 1000UL) {
        zero_duties(b);
        raise_fault(b, HIRO_F_WATCHDOG, "no command for ", b->watchdog_ms, " ms: motors off");
    }
    check_stall(b, now_us);
    for (i = 0; i < HIRO_NUM_JOINTS && b->adc_valid; i++)
        if (b->adc[i] == 0 || b->adc[i] >= HIRO_ADC_RAIL_HIGH)
            raise_fault(b, HIRO_F_ADC, "potentiometer at a rail: A", i, "");
}

uint8_t hiro_board_status(const struct hiro_board *b)
{
    uint8_t s = b->mode;
    if (b->mode == HIRO_DRIVE && any_duty(b))
        s |= HIRO_STATUS_MOTORS_ON;
    if (b->hello_done)
        s |= HIRO_STATUS_HELLO_DONE;
    return s;
}

void hiro_board_send_state(struct hiro_board *b, uint32_t now_us)
{
    uint8_t p[HIRO_STATE_PAYLOAD_LEN];
    uint32_t t = now_us - b->boot_us;
    uint8_t i;
    p[0] = (uint8_t)t;
    p[1] = (uint8_t)(t >> 8);
    p[2] = (uint8_t)(t >> 16);
    p[3] = (uint8_t)(t >> 24);
    p[4] = hiro_board_status(b);
    hiro_put_u16(p + 5, b->faults);
    p[7] = b->ack_seq;
    for (i = 0; i < HIRO_NUM_JOINTS; i++)
        hiro_put_u16(p + 8 + 2 * i, b->adc[i]);
    send(b, HIRO_STATE, p, sizeof p);
}

static int16_t clip_duty(int32_t v)
{
    return (int16_t)(v > HIRO_DUTY_SCALE ? HIRO_DUTY_SCALE
                                         : v < -HIRO_DUTY_SCALE ? -HIRO_DUTY_SCALE : v);
}

void hiro_mix(const int16_t joint[HIRO_NUM_JOINTS], int16_t motor[HIRO_NUM_JOINTS])
{
    uint8_t f;
    for (f = 0; f < HIRO_NUM_JOINTS / 3; f++) {
        int32_t roll = joint[3 * f], pitch = joint[3 * f + 1];
        motor[3 * f] = clip_duty(pitch + roll);
        motor[3 * f + 1] = clip_duty(pitch - roll);
        motor[3 * f + 2] = joint[3 * f + 2];
    }
}

void hiro_board_motor_duties(const struct hiro_board *b, int16_t motor[HIRO_NUM_JOINTS])
{
    if (b->mode != HIRO_DRIVE) {
        memset(motor, 0, HIRO_NUM_JOINTS * sizeof motor[0]);
        return;
    }
    hiro_mix(b->duty, motor);
}
