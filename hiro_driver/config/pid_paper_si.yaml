# PID preset "paper_si": the paper's gains (Eq. 6-7, kp = 0.5, ki = 0.1) read as radians in,
# duty out (1 = 100 % PWM), the sum as the integral sum(e*dt).  1 deg of error gives 0.87 %
# duty, below the motors' 3 % deadband: small steps do not move a joint.
pid_preset:
  description: "paper's kp 0.5, ki 0.1 as radians in, duty out, sum(e*dt)"
  units: si
  kp: [0.5]          # duty / rad
  ki: [0.1]          # duty / (rad s)
  kd: [0.0]          # duty s / rad
  integral_limit: 0.5   # max |ki * integral|, duty
