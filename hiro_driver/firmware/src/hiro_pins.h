/* The pin map of the reference board: Arduino Mega 2560 (ATmega2560, 16 MHz), 15 motor
 * channels on TB6612FNG-class dual H-bridges (PWM + IN1 + IN2 each, one shared STBY),
 * 15 joint potentiometers on A0-A14.  The one source of this table: the firmware (main.c),
 * the simulated board (hiro_driver/hil) and the README's table all read it.
 *
 * HIRO_MOTORS(X) calls X(motor, timer, channel, pwm_port, pwm_bit, pwm_pin,
 *                        in1_port, in1_bit, in1_pin, in2_port, in2_bit, in2_pin)
 * per motor, in motor order (per finger thumb..little: mcp_left, mcp_right, pip).  `*_pin` is
 * the Arduino pin number printed on the board.  A positive duty drives IN1 high, IN2 low. */
#ifndef HIRO_PINS_H
#define HIRO_PINS_H

#define HIRO_MOTORS(X)                            \
    X(0, 3, B, E, 4, 2, A, 0, 22, A, 1, 23)       \
    X(1, 3, C, E, 5, 3, A, 2, 24, A, 3, 25)       \
    X(2, 3, A, E, 3, 5, A, 4, 26, A, 5, 27)       \
    X(3, 4, A, H, 3, 6, A, 6, 28, A, 7, 29)       \
    X(4, 4, B, H, 4, 7, C, 0, 37, C, 1, 36)       \
    X(5, 4, C, H, 5, 8, C, 2, 35, C, 3, 34)       \
    X(6, 1, A, B, 5, 11, C, 4, 33, C, 5, 32)      \
    X(7, 1, B, B, 6, 12, C, 6, 31, C, 7, 30)      \
    X(8, 1, C, B, 7, 13, D, 7, 38, G, 2, 39)      \
    X(9, 5, A, L, 3, 46, G, 1, 40, G, 0, 41)      \
    X(10, 5, B, L, 4, 45, L, 7, 42, L, 6, 43)     \
    X(11, 5, C, L, 5, 44, L, 2, 47, L, 1, 48)     \
    X(12, 2, A, B, 4, 10, L, 0, 49, B, 3, 50)     \
    X(13, 2, B, H, 6, 9, B, 2, 51, B, 1, 52)      \
    X(14, 0, B, G, 5, 4, B, 0, 53, J, 1, 14)

/* H-bridge standby (high = drivers enabled): Arduino pin 15. */
#define HIRO_STBY_PORT J
#define HIRO_STBY_BIT 0
#define HIRO_STBY_PIN 15

/* PWM: the 16-bit timers 1, 3, 4, 5 in fast PWM with TOP = ICRn = 799, no prescaler (20 kHz,
 * 800 steps); the 8-bit timers 0 and 2 in fast PWM, prescaler 8 (7.8 kHz, 256 steps).
 * Timer 0's overflow is also the clock (0.5 us ticks, an overflow every 128 us). */
#define HIRO_TOP_0 255
#define HIRO_TOP_1 799
#define HIRO_TOP_2 255
#define HIRO_TOP_3 799
#define HIRO_TOP_4 799
#define HIRO_TOP_5 799
#define HIRO_TIMER_TOP(t) HIRO_TOP_##t

/* Joint j's potentiometer is on analog input A<j> (ADC channel j; 8..14 need MUX5). */
#define HIRO_ADC_CHANNELS 15

#define HIRO_BAUD 1000000UL  /* UART0 (the USB-serial bridge), U2X, UBRR0 = 1: 0 % error */
#define HIRO_STATE_PERIOD_US 2000UL  /* STATE at 500 Hz (protocol.BOARD_STATE_RATE_HZ) */
#define HIRO_F_CPU 16000000UL

#endif
