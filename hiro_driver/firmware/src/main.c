/* HIRO board firmware for the Arduino Mega 2560: the hardware around hiro_board.c.
 * UART0 at 1 Mbaud with interrupt-driven rings, the ADC interrupt scanning A0-A14, the PWM
 * timers set up once, the H-bridge direction and standby pins, STATE at a fixed rate and the
 * AVR's hardware watchdog (a hung loop resets the MCU; the host sees the reset). */
#include <avr/interrupt.h>
#include <avr/io.h>
#include <avr/sleep.h>
#include <avr/wdt.h>
#include <string.h>
#include <util/atomic.h>

#include "hiro_board.h"
#include "hiro_pins.h"

#define RX_RING 256 /* a power of two; 2.5 ms of wire at 1 Mbaud */
#define RX_BATCH 64 /* bytes parsed per loop pass (0.64 ms of wire) */
#define TX_RING 256 /* a power of two: uint8_t indices wrap by themselves */
#define ADC_SAMPLES 4 /* 4 x 10 bits summed: the 12-bit scale of the protocol */

static volatile uint8_t rx_buf[RX_RING];
static volatile uint8_t rx_head, rx_tail;
volatile uint8_t hiro_rx_lost; /* bytes lost to a full RX ring (saturates at 255) */
static volatile uint8_t tx_buf[TX_RING];
static volatile uint8_t tx_head, tx_tail;
static volatile uint16_t clock_overflows; /* Timer 0 overflows (128 us), wraps every 8.4 s */
static volatile uint8_t state_clock; /* 8 us units left to the next STATE, 0..249 */
static volatile uint8_t state_due;   /* nonzero: a STATE is due */
static uint32_t clock_high;          /* the overflows as 32 bits (now_us extends the count) */
static uint16_t clock_seen;
static volatile uint16_t adc_sum[HIRO_ADC_CHANNELS];
static volatile uint16_t adc_hist[ADC_SAMPLES * HIRO_ADC_CHANNELS]; /* slot-major */
static volatile uint8_t adc_channel, adc_index;
static volatile uint8_t adc_primed; /* every slot of the history sampled once */

/* Counters a test can read from the simulated MCU's RAM (symbol hiro_stats). */
struct hiro_stats {
    uint32_t rx_bytes;
    uint32_t tx_dropped;
    uint32_t states_sent;
};
volatile struct hiro_stats hiro_stats;
struct hiro_board hiro_board;
static uint8_t applied_gen; /* hiro_board.outputs_gen when the pins were last set */
static uint8_t applied_once;

/* Keep the watchdog off while the C runtime starts (it stays on after a watchdog reset). */
uint8_t hiro_reset_cause __attribute__((section(".noinit")));
void hiro_early_init(void) __attribute__((naked, used, section(".init3")));
void hiro_early_init(void)
{
    hiro_reset_cause = MCUSR;
    MCUSR = 0;
    wdt_disable();
}

/* The hand-written interrupts' entry and exit: r24 (holding SREG on the stack), Z. */
#define ISR_SAVE_SREG_Z "push r24\n\tin r24, __SREG__\n\tpush r24\n\tpush r30\n\tpush r31\n\t"
#define ISR_RESTORE_SREG_Z_RETI "pop r31\n\tpop r30\n\tpop r24\n\tout __SREG__, r24\n\tpop r24\n\treti\n\t"

/* ------------------------------------------------------------------ clock */
#define STATE_UNITS ((uint8_t)(HIRO_STATE_PERIOD_US / 8))  /* 250 */
#define OVF_UNITS 16                                         /* 128 us */
/* Every 128 us: the overflow count and, on a 128 us grid, STATE every period on average.
 * Written out (3 bytes of stack, about 35 cycles instead of 130).  Equivalent C:
 *     if (++clock_overflows_lo == 0) clock_overflows_hi++;
 *     if (state_clock < 16) { state_clock += 250 - 16; state_due = nonzero; }
 *     else state_clock -= 16; */
ISR(TIMER0_OVF_vect, ISR_NAKED)
{
    __asm__ __volatile__(
        "push r24\n\t"
        "in r24, __SREG__\n\t"
        "push r24\n\t"
        "lds r24, %[ovf]\n\t"
        "inc r24\n\t"
        "sts %[ovf], r24\n\t"
        "brne 1f\n\t"
        "lds r24, %[ovf] + 1\n\t"
        "inc r24\n\t"
        "sts %[ovf] + 1, r24\n"
        "1:\n\t"
        "lds r24, %[clk]\n\t"
        "subi r24, %[step]\n\t"
        "brcc 2f\n\t"
        "subi r24, lo8(-(%[period]))\n\t" /* += 250: 234..249, nonzero */
        "sts %[due], r24\n"
        "2:\n\t"
        "sts %[clk], r24\n\t"
        "pop r24\n\t"
        "out __SREG__, r24\n\t"
        "pop r24\n\t"
        "reti\n\t" ::[ovf] "i"(&clock_overflows),
        [clk] "i"(&state_clock), [due] "i"(&state_due), [step] "n"(OVF_UNITS),
        [period] "n"(STATE_UNITS));
}

static uint32_t now_us(void)
{
    uint16_t ovf;
    uint8_t t;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE)
    {
        ovf = clock_overflows;
        t = TCNT0;
        if ((TIFR0 & _BV(TOV0)) && t < 255)
            ovf++; /* the overflow happened but its interrupt has not run yet */
    }
    /* called at least every STATE period: the 16-bit count never wraps twice in between */
    clock_high += (uint16_t)(ovf - clock_seen);
    clock_seen = ovf;
    return (clock_high << 7) + (t >> 1); /* 256 ticks of 0.5 us per overflow */
}

/* ------------------------------------------------------------------- UART */
/* The RX interrupt comes every 10 us at 1 Mbaud: written out so that it saves 4 registers
 * instead of the compiler's 11 (about 45 cycles instead of 80).  Equivalent C:
 *     uint8_t head = rx_head; rx_buf[head] = UDR0; head++;
 *     if (head != rx_tail) rx_head = head; else if (hiro_rx_lost != 255) hiro_rx_lost++; */
ISR(USART0_RX_vect, ISR_NAKED)
{
    __asm__ __volatile__(
        ISR_SAVE_SREG_Z
        "lds r30, %[head]\n\t"
        "ldi r31, 0\n\t"
        "subi r30, lo8(-(%[buf]))\n\t"
        "sbci r31, hi8(-(%[buf]))\n\t"
        "lds r24, %[udr]\n\t"
        "st Z, r24\n\t"
        "lds r30, %[head]\n\t"
        "inc r30\n\t"
        "lds r31, %[tail]\n\t"
        "cp r30, r31\n\t"
        "breq 1f\n\t"
        "sts %[head], r30\n\t"
        "rjmp 2f\n"
        "1:\n\t"
        "lds r24, %[lost]\n\t"
        "cpi r24, 255\n\t"
        "breq 2f\n\t"
        "inc r24\n\t"
        "sts %[lost], r24\n"
        "2:\n\t"
        ISR_RESTORE_SREG_Z_RETI ::[head] "i"(&rx_head),
        [tail] "i"(&rx_tail), [buf] "i"(rx_buf), [lost] "i"(&hiro_rx_lost),
        [udr] "n"(_SFR_MEM_ADDR(UDR0)));
}

/* Every byte sent (about 26 a ms with STATE at 500 Hz): written out like the RX interrupt.
 * Equivalent C:
 *     if (tx_tail == tx_head) UCSR0B &= ~_BV(UDRIE0);
 *     else UDR0 = tx_buf[tx_tail++]; */
ISR(USART0_UDRE_vect, ISR_NAKED)
{
    __asm__ __volatile__(
        ISR_SAVE_SREG_Z
        "lds r30, %[tail]\n\t"
        "lds r24, %[head]\n\t"
        "cp r30, r24\n\t"
        "breq 1f\n\t"
        "mov r24, r30\n\t"
        "inc r24\n\t"
        "sts %[tail], r24\n\t"
        "ldi r31, 0\n\t"
        "subi r30, lo8(-(%[buf]))\n\t"
        "sbci r31, hi8(-(%[buf]))\n\t"
        "ld r24, Z\n\t"
        "sts %[udr], r24\n\t"
        "rjmp 2f\n"
        "1:\n\t"
        "lds r24, %[ucsrb]\n\t"
        "andi r24, %[noudrie]\n\t"
        "sts %[ucsrb], r24\n"
        "2:\n\t"
        ISR_RESTORE_SREG_Z_RETI ::[head] "i"(&tx_head),
        [tail] "i"(&tx_tail), [buf] "i"(tx_buf), [udr] "n"(_SFR_MEM_ADDR(UDR0)),
        [ucsrb] "n"(_SFR_MEM_ADDR(UCSR0B)), [noudrie] "n"((uint8_t)~_BV(UDRIE0)));
}

void hiro_tx(const uint8_t *data, uint8_t n)
{
    uint8_t head = tx_head;
    uint8_t used = (uint8_t)(head - tx_tail);
    if ((uint16_t)used + n >= TX_RING) { /* never block the loop: a whole frame is dropped */
        hiro_stats.tx_dropped++;
        return;
    }
    while (n--) {
        tx_buf[head++] = *data++;
    }
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE)
    {
        tx_head = head;
        UCSR0B |= _BV(UDRIE0);
    }
}

static void uart_init(void)
{
    UCSR0A = _BV(U2X0);
    UBRR0 = (uint16_t)(HIRO_F_CPU / 8 / HIRO_BAUD - 1);
    UCSR0C = _BV(UCSZ01) | _BV(UCSZ00); /* 8N1 */
    UCSR0B = _BV(RXEN0) | _BV(TXEN0) | _BV(RXCIE0);
}

/* -------------------------------------------------------------------- ADC */
/* enabled, start, interrupt, ADC clock 16 MHz / 128 */
#define ADCSRA_START (_BV(ADEN) | _BV(ADSC) | _BV(ADIE) | _BV(ADPS2) | _BV(ADPS1) | _BV(ADPS0))

static void adc_start(uint8_t ch)
{
    ADMUX = _BV(REFS0) | (ch & 0x07); /* AVCC reference */
    ADCSRB = ch >= 8 ? _BV(MUX5) : 0;
    ADCSRA = ADCSRA_START;
}

/* Every conversion (104 us): the sum of the last four conversions of each input, then the
 * next channel.  Written out (8 bytes of stack, about 75 cycles instead of 115).  Equivalent C:
 *     uint16_t v = ADC; uint8_t ch = adc_channel, k = adc_index;
 *     adc_sum[ch] += v - adc_hist[k]; adc_hist[k] = v;
 *     if (++k == 4 * 15) { k = 0; adc_primed = 1; }   adc_index = k;
 *     if (++ch == 15) ch = 0;   adc_channel = ch;
 *     ADMUX = REFS0 | (ch & 7); ADCSRB = ch >= 8 ? MUX5 : 0; ADCSRA = (start the conversion);
 * (the sums are read by the main loop with interrupts off). */
ISR(ADC_vect, ISR_NAKED)
{
    __asm__ __volatile__(
        "push r24\n\t"
        "in r24, __SREG__\n\t"
        "push r24\n\t"
        "push r25\n\t"
        "push r26\n\t"
        "push r27\n\t"
        "push r30\n\t"
        "push r31\n\t"
        /* X = &adc_hist[k], Z = &adc_sum[ch] */
        "lds r26, %[index]\n\t"
        "ldi r27, 0\n\t"
        "lsl r26\n\t"
        "subi r26, lo8(-(%[hist]))\n\t"
        "sbci r27, hi8(-(%[hist]))\n\t"
        "lds r30, %[channel]\n\t"
        "ldi r31, 0\n\t"
        "lsl r30\n\t"
        "subi r30, lo8(-(%[sum]))\n\t"
        "sbci r31, hi8(-(%[sum]))\n\t"
        /* sum -= hist[k] */
        "ld r24, Z\n\t"
        "ldd r25, Z+1\n\t"
        "push r28\n\t"
        "push r29\n\t"
        "ld r28, X+\n\t"
        "ld r29, X\n\t"
        "sub r24, r28\n\t"
        "sbc r25, r29\n\t"
        /* v = ADC; hist[k] = v; sum += v */
        "lds r28, %[adcl]\n\t"
        "lds r29, %[adcl] + 1\n\t"
        "st X, r29\n\t"
        "st -X, r28\n\t"
        "add r24, r28\n\t"
        "adc r25, r29\n\t"
        "st Z, r24\n\t"
        "std Z+1, r25\n\t"
        "pop r29\n\t"
        "pop r28\n\t"
        /* the next slot */
        "lds r24, %[index]\n\t"
        "inc r24\n\t"
        "cpi r24, %[slots]\n\t"
        "brne 1f\n\t"
        "ldi r24, 1\n\t"
        "sts %[primed], r24\n\t"
        "ldi r24, 0\n"
        "1:\n\t"
        "sts %[index], r24\n\t"
        /* the next channel */
        "lds r24, %[channel]\n\t"
        "inc r24\n\t"
        "cpi r24, %[channels]\n\t"
        "brne 2f\n\t"
        "ldi r24, 0\n"
        "2:\n\t"
        "sts %[channel], r24\n\t"
        "ldi r25, 0\n\t"
        "cpi r24, 8\n\t"
        "brlo 3f\n\t"
        "ldi r25, %[mux5]\n"
        "3:\n\t"
        "andi r24, 7\n\t"
        "ori r24, %[refs]\n\t"
        "sts %[admux], r24\n\t"
        "sts %[adcsrb], r25\n\t"
        "ldi r24, %[start]\n\t"
        "sts %[adcsra], r24\n\t"
        "pop r31\n\t"
        "pop r30\n\t"
        "pop r27\n\t"
        "pop r26\n\t"
        "pop r25\n\t"
        "pop r24\n\t"
        "out __SREG__, r24\n\t"
        "pop r24\n\t"
        "reti\n\t" ::[index] "i"(&adc_index),
        [channel] "i"(&adc_channel), [hist] "i"(adc_hist), [sum] "i"(adc_sum),
        [primed] "i"(&adc_primed), [slots] "n"(ADC_SAMPLES * HIRO_ADC_CHANNELS),
        [channels] "n"(HIRO_ADC_CHANNELS), [adcl] "n"(_SFR_MEM_ADDR(ADCL)),
        [admux] "n"(_SFR_MEM_ADDR(ADMUX)), [adcsrb] "n"(_SFR_MEM_ADDR(ADCSRB)),
        [adcsra] "n"(_SFR_MEM_ADDR(ADCSRA)), [mux5] "n"(_BV(MUX5)), [refs] "n"(_BV(REFS0)),
        [start] "n"(ADCSRA_START));
}

/* ----------------------------------------------------------------- motors */
#define SET_OUTPUT(port, bit) DDR##port |= _BV(bit)
#define PIN_HIGH(port, bit) PORT##port |= _BV(bit)
#define PIN_LOW(port, bit) PORT##port &= (uint8_t)~_BV(bit)
#define DDR_OF(port) DDR##port
#define PWM_OCR(t, ch) OCR##t##ch
/* duty (0..10000) -> compare value (0..TOP), by multiply and shift instead of a division */
#define OCR_FROM_DUTY(t, d) \
    ((uint16_t)(((uint32_t)(d) * (uint32_t)((HIRO_TIMER_TOP(t) * 65536UL) / 10000UL) + 32768UL) >> 16))

static void pwm_init(void)
{
    /* timer 0: fast PWM, prescaler 8, OC0B; its overflow is the clock */
    TCCR0A = _BV(COM0B1) | _BV(WGM01) | _BV(WGM00);
    TCCR0B = _BV(CS01);
    TIMSK0 = _BV(TOIE0);
    /* timer 2: fast PWM, prescaler 8, OC2A and OC2B */
    TCCR2A = _BV(COM2A1) | _BV(COM2B1) | _BV(WGM21) | _BV(WGM20);
    TCCR2B = _BV(CS21);
    /* timers 1, 3, 4, 5: fast PWM mode 14 (TOP = ICRn), no prescaler, channels A, B, C */
#define TIMER16(n)                                                                   \
    ICR##n = HIRO_TIMER_TOP(n);                                                      \
    TCCR##n##A = _BV(COM##n##A1) | _BV(COM##n##B1) | _BV(COM##n##C1) | _BV(WGM##n##1); \
    TCCR##n##B = _BV(WGM##n##3) | _BV(WGM##n##2) | _BV(CS##n##0)
    TIMER16(1);
    TIMER16(3);
    TIMER16(4);
    TIMER16(5);
#define MOTOR_PINS_INIT(m, t, ch, pp, pb, pn, p1, b1, n1, p2, b2, n2) \
    SET_OUTPUT(pp, pb);                                              \
    SET_OUTPUT(p1, b1);                                              \
    SET_OUTPUT(p2, b2);
    HIRO_MOTORS(MOTOR_PINS_INIT)
    SET_OUTPUT(J, HIRO_STBY_BIT);
    /* PWM pins 2 and 3 are also INT4/INT5: edge- instead of level-sensed (their interrupts
     * stay masked either way; a simulator then need not poll a low level every cycle) */
    EICRB = _BV(ISC41) | _BV(ISC40) | _BV(ISC51) | _BV(ISC50);
}

static void apply_outputs(void)
{
    int16_t motor[HIRO_NUM_JOINTS];
    uint8_t stby = hiro_board.mode == HIRO_DRIVE;
    if (applied_once && hiro_board.outputs_gen == applied_gen)
        return; /* neither mode nor duties changed since */
    applied_once = 1;
    applied_gen = hiro_board.outputs_gen;
    hiro_board_motor_duties(&hiro_board, motor);
    if (!stby)
        PIN_LOW(J, HIRO_STBY_BIT); /* drivers off first */
#define MOTOR_APPLY(m, t, ch, pp, pb, pn, p1, b1, n1, p2, b2, n2) \
    {                                                            \
        int16_t d = motor[m];                                    \
        PWM_OCR(t, ch) = OCR_FROM_DUTY(t, d < 0 ? -d : d);       \
        if (d > 0) {                                             \
            PIN_LOW(p2, b2);                                     \
            PIN_HIGH(p1, b1);                                    \
        } else if (d < 0) {                                      \
            PIN_LOW(p1, b1);                                     \
            PIN_HIGH(p2, b2);                                    \
        } else {                                                 \
            PIN_LOW(p1, b1);                                     \
            PIN_LOW(p2, b2);                                     \
        }                                                        \
    }
    HIRO_MOTORS(MOTOR_APPLY)
    if (stby)
        PIN_HIGH(J, HIRO_STBY_BIT);
}

/* ------------------------------------------------------------------- main */
int main(void)
{
    uart_init();
    pwm_init();
    hiro_board_reset(&hiro_board, 0);
    adc_start(0);
    sei();
    hiro_board.boot_us = now_us();
    hiro_board.last_command_us = hiro_board.boot_us;
    wdt_enable(WDTO_60MS);
    set_sleep_mode(SLEEP_MODE_IDLE);
    sleep_enable(); /* once: SLEEP is executed only at the end of the loop */
    uint32_t rx_now = hiro_board.boot_us;
    for (;;) {
        uint8_t work = 0;
        wdt_reset();
        if (rx_tail != rx_head) {
            /* a batch at a time, so that STATE and the watchdog are served under any input */
            uint8_t tail = rx_tail;
            uint8_t head = rx_head; /* one byte: read atomically */
            const struct hiro_parser *p = &hiro_board.parser;
            uint8_t reach = (uint8_t)(head - tail);
            if (reach > RX_BATCH)
                reach = RX_BATCH;
            /* the time is read only when the batch can complete a frame (the only use of it) */
            if ((uint16_t)p->n + reach >= HIRO_OVERHEAD && p->n + reach >= p->wait)
                rx_now = now_us();
            uint8_t done = hiro_board_rx_ring(&hiro_board, rx_buf, tail, head, RX_BATCH, rx_now);
            rx_tail = done;
            hiro_stats.rx_bytes += (uint8_t)(done - tail);
            /* the pins follow once the ring is drained (at once for a host at its control
             * rate), and at every STATE at the latest (back-to-back frames: only the last
             * counts): apply_outputs looks at outputs_gen, cheap when nothing changed */
            work = rx_tail == rx_head;
        }
        if (state_due) {
            uint32_t now = rx_now = now_us();
            uint8_t i;
            state_due = 0;
            ATOMIC_BLOCK(ATOMIC_RESTORESTATE)
            {
                for (i = 0; i < HIRO_NUM_JOINTS; i++)
                    hiro_board.adc[i] = adc_sum[i];
            }
            hiro_board.adc_valid = adc_primed;
            hiro_board_tick(&hiro_board, now);
            hiro_board_send_state(&hiro_board, now);
            hiro_stats.states_sent++;
            work = 1;
        }
        if (work)
            apply_outputs();
        cli();
        if (rx_tail == rx_head && !state_due) {
            sei(); /* the instruction after SEI runs before any interrupt: no wake-up is lost */
            sleep_cpu(); /* the next interrupt (clock, ADC, UART) wakes the loop */
        }
        sei();
    }
}
