# PID preset "tuned" (the driver's default): the paper's law and today's units, gains chosen
# for the modelled motors (hiro_kinematics config/hand.yaml, actuation).  Read by
# hiro_driver.pid_presets; select with the driver's parameter `pid_preset` (docs/design.md,
# "PID presets", says why and how it was measured).
pid_preset:
  description: "radians in, duty out, sum(e*dt); gains for the modelled motors"
  units: si
  # kp: 1 deg of error gives 8.7 % duty, past the motors' 3 % deadband, so a +1 deg step
  # moves the joint; crossover kp * v_max = 21 (PIP) - 42 (MCP) rad/s, below the motors'
  # 1/tau_m = 50 rad/s.
  kp: [5.0]          # duty / rad
  # ki / kp = 2.4 rad/s, a decade below crossover: the integral takes a held load's torque
  # over (1500 g at the fingertip needs ~ 1/3 duty on MCP pitch) within ~ 1 s.
  ki: [12.0]         # duty / (rad s)
  kd: [0.0]          # duty s / rad
  integral_limit: 0.8   # max |ki * integral|, duty: holds up to 80 % of the stall torque
