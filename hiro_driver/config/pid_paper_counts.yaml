# PID preset "paper_counts": the paper's Eq. 6-7 read literally.  q are "the fifteen
# potentiometer values" (12-bit ADC counts) and q_r "the PWM output command" (counts of the
# board's PWM timer); the sum is the plain sum of e, once per loop of the board.
# hiro_driver.pid_presets converts it exactly to the kernel's SI form:
#   kp_si = 0.5 * 782.3 / 799 = 0.49 duty/rad,  ki_si = 0.1 * 782.3 * 500 / 799 = 49 duty/(rad s).
pid_preset:
  description: "paper's kp 0.5, ki 0.1 as pot counts in, PWM counts out, plain sum(e) at the board's 500 Hz"
  units: counts
  kp: [0.5]          # PWM counts / pot count
  ki: [0.1]          # PWM counts / (pot count * loop)
  kd: [0.0]          # PWM counts s / pot count
  integral_limit: 399.5   # max |ki * sum|, PWM counts (50 % duty; the paper gives none)
  loop_rate_hz: 500.0     # the board's loop: STATE every 2 ms (firmware HIRO_STATE_PERIOD_US)
  pwm_full_scale: 799     # TOP of the board's 16-bit PWM timers (firmware hiro_pins.h: 20 kHz)
