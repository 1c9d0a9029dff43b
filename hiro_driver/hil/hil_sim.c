/* hiro_hil_sim: the HIRO firmware's .elf on a simulated ATmega2560 (libsimavr) at 16 MHz.
 *
 * It is the MCU half of the simulated board; hiro_driver.hil_board (Python) is the rest (the
 * pty, the plant, the control socket).  The two talk over this process's stdin/stdout with
 * tagged binary records (all integers little-endian):
 *
 *   in  'u' n:u8 bytes[n]      bytes for UART0's RX line (fed at the wire rate, none lost)
 *   in  'a' 15 x u16           millivolts on A0..A14 (AVCC = 5000 mV)
 *   in  'r'                    power-cycle the MCU
 *   in  'p' n:u16              deliver at most n RX bytes per simulated ms (0: the wire rate)
 *   in  'l' n:u16              lockstep: run at most n simulated ms past the last 'a' record
 *                              (the plant's last step), 0: free-running
 *   in  'm' addr:u16 n:u8      read n bytes of data memory -> out 'm' n bytes
 *   in  'z'                    zero the profile (with --profile)
 *   in  'q'                    quit
 *   out 'u' n:u8 bytes[n]      bytes the MCU sent on UART0's TX line
 *   out 'o' cycle:u64 15 x i16 stby:u8   motor duties read back (+-10000: the compare
 *                              value written over TOP, the sign from the IN1/IN2 pins, 0 while
 *                              the STBY pin is low), on change
 *   out 't' cycle:u64 sleep:u64          every simulated millisecond: cycles so far, of them asleep
 *   out 'r' cycle:u64          every byte received so far is in UART0's input FIFO (wire-paced)
 *
 * The MCU starts when the first 'a' record arrives (its inputs are connected).
 * --profile FILE: the awake cycles per instruction address, written at exit (hil_profile.h).
 * Pacing: with --speed S > 0 simulated time runs at S x the wall clock (1 = real time; when
 * the host cannot keep up it runs as fast as it can); --speed 0 runs unpaced. */
#include <errno.h>
#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

#include <avr_adc.h>
#include <avr_ioport.h>
#include <avr_timer.h>
#include <avr_uart.h>
#include <sim_avr.h>
#include <sim_elf.h>

#include "../firmware/src/hiro_pins.h"
#include "hil_profile.h"

#define NUM_MOTORS 15
#define SLICE_CYCLES 1600 /* 100 us of simulated time between looks at stdin */

static avr_t *avr;
static uint8_t pin_level[NUM_MOTORS][2];
static uint16_t ocr[NUM_MOTORS];
static uint8_t stby;
static int16_t duty_sent[NUM_MOTORS];
static uint8_t stby_sent;
static uint8_t outputs_dirty = 1;
static uint8_t rx_queue[1 << 16];
static uint32_t rx_head, rx_tail;
static uint8_t uart_xon = 1;
static avr_irq_t *uart_in;
static uint8_t tx_pending[255];
static uint8_t tx_n;
static avr_cycle_count_t sleep_cycles;
static uint8_t out_buf[1 << 16];
static size_t out_n;
static int profiling; /* --profile */

static const uint16_t motor_top[NUM_MOTORS] = {
#define TOP_OF(m, t, ch, pp, pb, pn, p1, b1, n1, p2, b2, n2) HIRO_TIMER_TOP(t),
    HIRO_MOTORS(TOP_OF)};

static int record_fd = STDOUT_FILENO;

static void out_bytes(const void *p, size_t n)
{
    if (out_n + n > sizeof out_buf) {
        fprintf(stderr, "hiro_hil_sim: output buffer overflow\n");
        exit(3);
    }
    memcpy(out_buf + out_n, p, n);
    out_n += n;
}

static void flush_out(void)
{
    size_t off = 0;
    while (off < out_n) {
        ssize_t w = write(record_fd, out_buf + off, out_n - off);
        if (w < 0) {
            if (errno == EINTR || errno == EAGAIN)
                continue;
            exit(0); /* the parent went away */
        }
        off += (size_t)w;
    }
    out_n = 0;
}

static void flush_tx(void)
{
    if (!tx_n)
        return;
    out_bytes("u", 1);
    out_bytes(&tx_n, 1);
    out_bytes(tx_pending, tx_n);
    tx_n = 0;
}

static void on_uart_out(avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq, (void)param;
    tx_pending[tx_n++] = (uint8_t)value;
    if (tx_n == sizeof tx_pending)
        flush_tx();
}

static uint16_t rx_per_ms;      /* 0: as fast as the UART takes them */
static double rx_budget;         /* bytes that may still be delivered under rx_per_ms */

static void feed_uart(void)
{
    uint32_t tail = rx_tail;
    while (uart_xon && rx_tail != rx_head && (!rx_per_ms || rx_budget >= 1.0)) {
        rx_budget -= 1.0;
        uint8_t b = rx_queue[rx_tail & (sizeof rx_queue - 1)];
        rx_tail++;
        avr_raise_irq(uart_in, b);
    }
    if (rx_tail != tail && rx_tail == rx_head) { /* all the host's bytes are in the UART */
        out_bytes("r", 1);
        out_bytes(&avr->cycle, 8);
    }
}

/* param: 1 for the UART's XON, 0 for its XOFF */
static void on_xon_xoff(avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq;
    (void)value;
    uart_xon = (uint8_t)(uintptr_t)param;
    if (uart_xon)
        feed_uart();
}

/* param: motor * 2 + (0 for IN1, 1 for IN2); 255 for STBY */
static void on_pin(avr_irq_t *irq, uint32_t value, void *param)
{
    uintptr_t k = (uintptr_t)param;
    (void)irq;
    if (k == 255)
        stby = value != 0;
    else
        pin_level[k / 2][k % 2] = value != 0;
    outputs_dirty = 1;
}

/* The PWM duty is the compare value the firmware writes (simavr 1.6 reports PWM outputs for
 * channels A and B only): each OCRnx write goes through on_ocr_write, then to simavr's timer.
 * OCR_<timer>: OCRnA's data address and the step to B and C (2 for the 16-bit timers). */
#define OCR_0 0x47, 1
#define OCR_1 0x88, 2
#define OCR_2 0xB3, 1
#define OCR_3 0x98, 2
#define OCR_4 0xA8, 2
#define OCR_5 0x128, 2
enum { OCR_CH_A, OCR_CH_B, OCR_CH_C };
#define OCR_AT(base, step, ch) ((base) + (step) * (ch))
#define OCR_AT_(args, ch) OCR_AT(args, ch)
#define OCR_ADDR(t, ch) OCR_AT_(OCR_##t, OCR_CH_##ch)
static const uint16_t ocr_addr[NUM_MOTORS] = {
#define ADDR_OF(m, t, ch, pp, pb, pn, p1, b1, n1, p2, b2, n2) OCR_ADDR(t, ch),
    HIRO_MOTORS(ADDR_OF)};
static struct {
    avr_io_write_t c;
    void *param;
} ocr_timer[NUM_MOTORS];

static void on_ocr_write(avr_t *a, avr_io_addr_t addr, uint8_t v, void *param)
{
    uintptr_t m = (uintptr_t)param;
    if (ocr_timer[m].c)
        ocr_timer[m].c(a, addr, v, ocr_timer[m].param);
    else
        a->data[addr] = v;
    /* a 16-bit register's high byte is written first (it sits in data[addr + 1]) */
    ocr[m] = (uint16_t)(v | (motor_top[m] > 255 ? a->data[addr + 1] << 8 : 0));
    outputs_dirty = 1;
}

static void hook_ocr(void)
{
    uint8_t m;
    for (m = 0; m < NUM_MOTORS; m++) {
        avr_io_addr_t io = AVR_DATA_TO_IO(ocr_addr[m]);
        ocr_timer[m].c = avr->io[io].w.c;
        ocr_timer[m].param = avr->io[io].w.param;
        avr->io[io].w.c = on_ocr_write;
        avr->io[io].w.param = (void *)(uintptr_t)m;
    }
}

static void report_outputs(void)
{
    int16_t duty[NUM_MOTORS];
    uint8_t m;
    if (!outputs_dirty)
        return;
    outputs_dirty = 0;
    for (m = 0; m < NUM_MOTORS; m++) {
        int32_t mag = ((int32_t)ocr[m] * 10000 + motor_top[m] / 2) / motor_top[m];
        int sign = pin_level[m][0] == pin_level[m][1] ? 0 : pin_level[m][0] ? 1 : -1;
        duty[m] = (int16_t)(stby ? sign * (mag > 10000 ? 10000 : mag) : 0);
    }
    if (stby == stby_sent && !memcmp(duty, duty_sent, sizeof duty))
        return;
    memcpy(duty_sent, duty, sizeof duty);
    stby_sent = stby;
    flush_tx();
    out_bytes("o", 1);
    out_bytes(&avr->cycle, 8);
    out_bytes(duty, sizeof duty);
    out_bytes(&stby, 1);
}

static void no_sleep(avr_t *a, avr_cycle_count_t how_long)
{
    (void)a;
    /* simavr advances the clock by 1 + how_long for a sleep; pacing is ours, not its usleep */
    sleep_cycles += how_long + 1;
}

static void connect(void)
{
    uint32_t flags = 0;
    avr_ioctl(avr, AVR_IOCTL_UART_GET_FLAGS('0'), &flags);
    flags &= ~(uint32_t)(AVR_UART_FLAG_STDIO | AVR_UART_FLAG_POLL_SLEEP);
    avr_ioctl(avr, AVR_IOCTL_UART_SET_FLAGS('0'), &flags);
    uart_in = avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_INPUT);
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUTPUT),
                            on_uart_out, NULL);
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUT_XON),
                            on_xon_xoff, (void *)1);
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUT_XOFF),
                            on_xon_xoff, (void *)0);
#define CONNECT_MOTOR(m, t, ch, pp, pb, pn, p1, b1, n1, p2, b2, n2)                        \
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ(#p1[0]), b1), on_pin, \
                            (void *)(uintptr_t)(2 * m));                                   \
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ(#p2[0]), b2), on_pin, \
                            (void *)(uintptr_t)(2 * m + 1));
    HIRO_MOTORS(CONNECT_MOTOR)
#define STR_(x) #x
#define STR(x) STR_(x)
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ(STR(HIRO_STBY_PORT)[0]),
                                          HIRO_STBY_BIT),
                            on_pin, (void *)(uintptr_t)255);
}

/* simavr 1.6 (Debian 12) keeps inputs for ADC0..ADC7 only (adc_values[8]); A8..A14 would
 * read past that array.  So the conversion result of a single-ended channel is computed here,
 * at the ADCL read as simavr does, from the 15 inputs below: 10 bits of mV / AVCC. */
#define ADCL_ADDR 0x78
#define ADCSRB_ADDR 0x7B
#define ADMUX_ADDR 0x7C
static uint16_t adc_mv[HIRO_ADC_CHANNELS];
static avr_io_read_t simavr_read_adcl;
static void *simavr_adc;

static uint8_t read_adcl(avr_t *a, avr_io_addr_t addr, void *param)
{
    uint8_t mux = (uint8_t)((a->data[ADMUX_ADDR] & 0x1F) | ((a->data[ADCSRB_ADDR] & 0x08) << 2));
    uint8_t ch = mux < 8 ? mux : (mux >= 32 && mux < 40) ? (uint8_t)(mux - 24) : 255;
    avr_adc_t *p = (avr_adc_t *)param;
    uint32_t reg;
    if (ch >= HIRO_ADC_CHANNELS || (a->data[ADMUX_ADDR] & 0xC0) != 0x40 || p->read_status)
        return simavr_read_adcl(a, addr, param); /* not a case the firmware uses */
    reg = (uint32_t)adc_mv[ch] * 0x3FF / 5000;
    if (reg > 0x3FF)
        reg = 0x3FF;
    if (a->data[ADMUX_ADDR] & 0x20) /* ADLAR */
        reg <<= 6;
    a->data[ADCL_ADDR] = (uint8_t)reg;
    a->data[ADCL_ADDR + 1] = (uint8_t)(reg >> 8);
    p->read_status = 1;
    return a->data[ADCL_ADDR];
}

static void hook_adc(void)
{
    avr_io_addr_t io = AVR_DATA_TO_IO(ADCL_ADDR);
    simavr_read_adcl = avr->io[io].r.c;
    simavr_adc = avr->io[io].r.param;
    if (!simavr_read_adcl || !simavr_adc) {
        fprintf(stderr, "hiro_hil_sim: no ADC read handler to extend\n");
        exit(2);
    }
    avr->io[io].r.c = read_adcl;
}

static uint8_t powered; /* the MCU runs from the first 'a' record: inputs connected */
static avr_cycle_count_t lead_cycles;  /* lockstep lead; 0: off */
static avr_cycle_count_t adc_cycle;    /* the MCU cycle of the last 'a' record */

static void set_adc(const uint8_t *p)
{
    uint8_t i;
    powered = 1;
    adc_cycle = avr->cycle;
    for (i = 0; i < HIRO_ADC_CHANNELS; i++)
        adc_mv[i] = (uint16_t)(p[2 * i] | (p[2 * i + 1] << 8));
}

static uint8_t in_buf[1 << 16];
static size_t in_n;

/* Handles the complete records in in_buf; returns 0 on 'q'. */
static int handle_input(void)
{
    size_t pos = 0;
    int running = 1;
    while (pos < in_n && running) {
        size_t need;
        uint8_t tag = in_buf[pos];
        need = tag == 'u' ? (pos + 1 < in_n ? 2u + in_buf[pos + 1] : 2u)
               : tag == 'a' ? 1u + 2 * HIRO_ADC_CHANNELS
               : tag == 'm' ? 4u
               : tag == 'p' || tag == 'l' ? 3u
                            : 1u;
        if (in_n - pos < need)
            break;
        if (tag == 'u' && rx_head - rx_tail + in_buf[pos + 1] > sizeof rx_queue)
            break; /* the line is busy: keep the rest (and stop reading stdin) until it drains */
        if (tag == 'u') {
            uint8_t n = in_buf[pos + 1], k;
            for (k = 0; k < n; k++)
                rx_queue[(rx_head++) & (sizeof rx_queue - 1)] = in_buf[pos + 2 + k];
            feed_uart();
        } else if (tag == 'a') {
            set_adc(in_buf + pos + 1);
        } else if (tag == 'r') {
            avr_reset(avr);
            rx_tail = rx_head; /* the bridge loses what was in flight */
            outputs_dirty = 1;
        } else if (tag == 'm') {
            uint16_t addr = (uint16_t)(in_buf[pos + 1] | (in_buf[pos + 2] << 8));
            uint8_t n = in_buf[pos + 3];
            flush_tx();
            out_bytes("m", 1);
            out_bytes(&n, 1);
            out_bytes(avr->data + addr, n);
        } else if (tag == 'l') {
            lead_cycles = (avr_cycle_count_t)(in_buf[pos + 1] | (in_buf[pos + 2] << 8)) *
                          (HIRO_F_CPU / 1000);
        } else if (tag == 'p') {
            rx_per_ms = (uint16_t)(in_buf[pos + 1] | (in_buf[pos + 2] << 8));
            rx_budget = 0.0;
        } else if (tag == 'z') {
            hil_profile_zero();
        } else if (tag == 'q') {
            running = 0;
        } else {
            fprintf(stderr, "hiro_hil_sim: bad record tag 0x%02x\n", tag);
            exit(2);
        }
        pos += need;
    }
    memmove(in_buf, in_buf + pos, in_n - pos);
    in_n -= pos;
    return running;
}

static int read_input(int timeout_ms)
{
    struct pollfd pfd = {STDIN_FILENO, POLLIN, 0};
    if (in_n == sizeof in_buf) /* full: the pipe holds the writer back */
        return handle_input();
    if (poll(&pfd, 1, timeout_ms) <= 0)
        return in_n ? handle_input() : 1;
    ssize_t r = read(STDIN_FILENO, in_buf + in_n, sizeof in_buf - in_n);
    if (r <= 0)
        return r < 0 && (errno == EINTR || errno == EAGAIN);
    in_n += (size_t)r;
    return handle_input();
}

/* One instruction (or one sleep up to the next timer event), its cycles counted with --profile. */
static int run_one(void)
{
    avr_cycle_count_t before = avr->cycle, slept = sleep_cycles;
    uint32_t pc = avr->pc;
    int state = avr_run(avr);
    /* a SLEEP instruction sleeps within the same call: those cycles are not the instruction's */
    if (profiling)
        hil_profile_add(pc, (avr->cycle - before) - (sleep_cycles - slept));
    return state;
}

static double wall_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + ts.tv_nsec * 1e-9;
}

int main(int argc, char **argv)
{
    elf_firmware_t fw;
    double speed = 1.0, t0;
    avr_cycle_count_t next_report;
    const uint64_t report_every = HIRO_F_CPU / 1000;
    int i;
    const char *elf = NULL;
    for (i = 1; i < argc; i++) {
        if (!strcmp(argv[i], "--speed") && i + 1 < argc)
            speed = atof(argv[++i]);
        else if (!strcmp(argv[i], "--profile") && i + 1 < argc) {
            if (hil_profile_open(argv[++i]) != 0) {
                fprintf(stderr, "hiro_hil_sim: no memory for the profile\n");
                return 2;
            }
            profiling = 1;
        }
        else
            elf = argv[i];
    }
    if (!elf) {
        fprintf(stderr, "usage: hiro_hil_sim [--speed S] [--profile FILE] FIRMWARE.elf\n");
        return 2;
    }
    signal(SIGPIPE, SIG_IGN);
    /* the records own stdout; simavr's own messages (it prints some there) go to stderr */
    record_fd = dup(STDOUT_FILENO);
    dup2(STDERR_FILENO, STDOUT_FILENO);
    memset(&fw, 0, sizeof fw);
    if (elf_read_firmware(elf, &fw) != 0) {
        fprintf(stderr, "hiro_hil_sim: cannot read %s\n", elf);
        return 2;
    }
    avr = avr_make_mcu_by_name("atmega2560");
    if (!avr || avr_init(avr) != 0) {
        fprintf(stderr, "hiro_hil_sim: no atmega2560 in this simavr\n");
        return 2;
    }
    avr_load_firmware(avr, &fw);
    avr->frequency = HIRO_F_CPU;
    avr->vcc = avr->avcc = avr->aref = 5000;
    avr->log = LOG_ERROR;
    avr->sleep = no_sleep;
    connect();
    hook_adc();
    hook_ocr();
    next_report = report_every;
    while (!powered)
        if (!read_input(100))
            return 0;
    t0 = wall_s();
    for (;;) {
        avr_cycle_count_t slice_end = avr->cycle + SLICE_CYCLES;
        while (avr->cycle < slice_end) {
            int state = run_one();
            if (state == cpu_Done || state == cpu_Crashed) {
                fprintf(stderr, "hiro_hil_sim: MCU stopped (state %d) at cycle %llu\n", state,
                        (unsigned long long)avr->cycle);
                flush_tx();
                flush_out();
                return 1;
            }
        }
        report_outputs();
        if (rx_per_ms) {
            rx_budget += (double)rx_per_ms * SLICE_CYCLES / (HIRO_F_CPU / 1000);
            if (rx_budget > 64.0)
                rx_budget = 64.0;
            feed_uart();
        }
        if (avr->cycle >= next_report) {
            flush_tx();
            out_bytes("t", 1);
            out_bytes(&avr->cycle, 8);
            out_bytes(&sleep_cycles, 8);
            next_report += report_every;
        }
        flush_tx();
        flush_out();
        if (lead_cycles && avr->cycle > adc_cycle + lead_cycles) {
            /* the plant is behind: wait for its next step (the clocks stay together) */
            double before = wall_s();
            if (!read_input(10))
                break;
            t0 += wall_s() - before; /* time spent waiting is not owed to the wall clock */
        } else if (speed > 0) {
            double ahead = (double)avr->cycle / HIRO_F_CPU / speed - (wall_s() - t0);
            if (!read_input(ahead > 0.0005 ? (int)(ahead * 1000) : 0))
                break;
        } else if (!read_input(0)) {
            break;
        }
    }
    hil_profile_write();
    return 0;
}
