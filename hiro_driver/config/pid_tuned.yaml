# PID preset "tuned" (the driver's default): the paper's law and today's units, gains chosen
# for the modelled motors (hiro_kinematics config/hand.yaml, actuation).  Read by
# hiro_driver.pid_presets; select with the driver's parameter `pid_preset` (docs/design.md,
# "PID presets", says why and how it was measured).
pid_preset:
  description: "radians in, duty out, sum(e*dt); gains for the modelled motors"
  units: si
  # Per joint, canonical order (roll, pitch, pip per finger): the MCP joints (two wires at
  # 0.5: no-load 8.4 rad/s) get half the PIP's kp (no-load 4.2 rad/s), so kp * v_max is about
  # 21 rad/s for every joint, below the motors' 1/tau_m = 50 rad/s with the host's few ms of
  # link delay.  1 deg of error gives 4.4 % (MCP) / 8.7 % (PIP) duty, past the 3 % deadband,
  # so a +1 deg step moves the joint.
  kp: [2.5, 2.5, 5.0, 2.5, 2.5, 5.0, 2.5, 2.5, 5.0, 2.5, 2.5, 5.0, 2.5, 2.5, 5.0]   # duty / rad
  # The integral takes the rest of a small step past the deadband and a held load's torque
  # over (1500 g at the fingertip needs ~ 1/3 duty on MCP pitch) within ~ 1 s; MCP roll, which
  # carries no load, gets less (its 0.2 rad step through the simulated firmware overshot
  # 22-25 % with 10, 12 % with 6).
  ki: [6.0, 10.0, 12.0, 6.0, 10.0, 12.0, 6.0, 10.0, 12.0, 6.0, 10.0, 12.0, 6.0, 10.0, 12.0]   # duty / (rad s)
  # kd damps the MCP joints' fast approach: a 0.2 rad roll step with 15 ms of delay overshoots
  # 19 % instead of 45 % (kp 5, kd 0; plant model); 1 count of noise differentiated at 400 Hz
  # is 2.5 % duty, inside the deadband.  The PIP needs none.
  kd: [0.05, 0.05, 0.0, 0.05, 0.05, 0.0, 0.05, 0.05, 0.0, 0.05, 0.05, 0.0, 0.05, 0.05, 0.0]   # duty s / rad
  integral_limit: 0.8   # max |ki * integral|, duty: holds up to 80 % of the stall torque
