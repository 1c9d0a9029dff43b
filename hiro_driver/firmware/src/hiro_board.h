/* The board's behaviour (protocol.md, "What the firmware must do on its own"): modes, HELLO,
 * PWM with the MCP left/right mixing, the host watchdog, the stall and ADC checks, faults.
 * Pure C99 over a caller-owned struct, no dynamic memory, no hardware access: the firmware's
 * main.c feeds it bytes, time and ADC readings and applies hiro_board_motor_duties to the pins;
 * the host unit tests drive the same code.  Bytes to send go to hiro_tx (the platform's). */
#ifndef HIRO_BOARD_H
#define HIRO_BOARD_H

#include <stdint.h>

#include "hiro_proto.h"

#define HIRO_FIRMWARE_VERSION 0x0100
#define HIRO_ADC_BITS 12         /* 4 summed 10-bit conversions per reading (main.c) */
#define HIRO_ADC_RAIL_HIGH 4092  /* 4 x 1023: every sample at the upper rail */
#define HIRO_MIN_WATCHDOG_MS 10
#define HIRO_STALL_DUTY 2000     /* |duty| above 20 % ... */
#define HIRO_STALL_COUNTS 16     /* ... with the pot moving less than this (12-bit counts) ... */
#define HIRO_STALL_US 300000UL   /* ... for 0.3 s: a stall */

/* Sends n bytes to the host (the platform's UART queue; the host tests' buffer). */
void hiro_tx(const uint8_t *data, uint8_t n);

struct hiro_board {
    struct hiro_parser parser;
    uint32_t boot_us;          /* time of the last reset (the caller's clock, us) */
    uint32_t last_command_us;  /* last valid PWM, HEARTBEAT or SET_MODE */
    uint32_t stall_since_us[HIRO_NUM_JOINTS];
    uint16_t stall_ref[HIRO_NUM_JOINTS];
    uint16_t adc[HIRO_NUM_JOINTS]; /* the latest readings, set by the caller */
    uint8_t adc_valid;             /* set by the caller once adc[] holds full readings */
    int16_t duty[HIRO_NUM_JOINTS]; /* joint-space duties applied (DRIVE only), +-10000 */
    uint16_t faults;
    uint16_t watchdog_ms;
    uint8_t mode;
    uint8_t hello_done;
    uint8_t ack_seq;
    uint8_t tx_seq;
    uint8_t stall_active[HIRO_NUM_JOINTS];
    uint32_t rx_now_us;        /* the time of the byte being parsed */
    uint8_t outputs_gen;       /* changes whenever mode or duty may have changed (wraps) */
};

void hiro_board_reset(struct hiro_board *b, uint32_t now_us);
/* One byte from the host at now_us. */
void hiro_board_rx(struct hiro_board *b, uint8_t byte, uint32_t now_us);
/* Up to `max` bytes from a 256-byte ring (ring[tail] .. ring[head - 1], uint8_t indices that
 * wrap), all at now_us; returns the new tail.  The same as hiro_board_rx per byte, but the
 * bytes inside a frame are copied in one run. */
uint8_t hiro_board_rx_ring(struct hiro_board *b, const volatile uint8_t *ring, uint8_t tail,
                           uint8_t head, uint8_t max, uint32_t now_us);
/* The host watchdog, the stall and ADC checks; call at least once a millisecond. */
void hiro_board_tick(struct hiro_board *b, uint32_t now_us);
/* Sends one STATE frame (mcu_time_us = now_us - boot_us). */
void hiro_board_send_state(struct hiro_board *b, uint32_t now_us);
uint8_t hiro_board_status(const struct hiro_board *b);
/* The 15 motor duties (left, right, pip per finger; +-10000), all 0 unless DRIVE:
 * left = pitch + roll, right = pitch - roll (each clipped to +-10000), pip = pip. */
void hiro_board_motor_duties(const struct hiro_board *b, int16_t motor[HIRO_NUM_JOINTS]);
/* The mixing alone, on any joint duties. */
void hiro_mix(const int16_t joint[HIRO_NUM_JOINTS], int16_t motor[HIRO_NUM_JOINTS]);
uint32_t hiro_board_bad_frames(const struct hiro_board *b);

#endif
