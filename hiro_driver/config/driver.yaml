# Parameter defaults of the `driver` node (hiro_driver.driver_config.DriverConfig validates them).
driver:
  ros__parameters:
    # Serial link.  The emulator: `ros2 run hiro_driver mcu_emulator --link /tmp/hiro_mcu`.
    port: /dev/ttyACM0
    baud: 1000000
    link_timeout_s: 0.25          # no valid state frame for this long -> link lost
    reconnect_initial_s: 0.1      # reconnect backoff: first wait, doubling ...
    reconnect_max_s: 2.0          # ... up to this
    firmware_watchdog_ms: 100     # asked of the board in HELLO: motors stop without commands
    # Rates.
    control_rate_hz: 400.0        # PID / PWM command loop
    publish_rate_hz: 200.0        # joint_states
    diagnostics_rate_hz: 1.0
    velocity_cutoff_hz: 15.0      # low-pass of the finite-difference velocity estimate
    # Calibration: empty = the installed share/hiro_driver/config/calibration.yaml.
    calibration_file: ""
    # PID: a named preset, config/pid_<name>.yaml (tuned | paper_si | paper_counts), or a path
    # to a preset file; each says its units (hiro_driver.pid_presets).  tuned: radians in, duty
    # out, gains for the modelled motors; paper_si: the paper's kp 0.5, ki 0.1 in those units;
    # paper_counts: the paper's gains read literally (pot counts in, PWM counts out, sum(e)).
    pid_preset: tuned
    # Overrides of the preset's values, in its units; empty = the preset's.  1 value = all
    # joints, or 15 (integral_limit: one value, max |ki * sum| in output units).
    kp: []
    ki: []
    kd: []
    integral_limit: []
    max_duty: 1.0                 # every duty on the wire is within +-max_duty
    # Joint limits (rad); empty = hiro_kinematics' hand description.
    joint_lower: []
    joint_upper: []
    # Host watchdog: no joint_command / joint_step / pwm_command for this long ...
    command_timeout_s: 0.05
    position_watchdog_action: hold  # ... in POSITION: hold the last target, or zero
    pwm_watchdog_action: zero       # ... in PWM: zero the duties, or hold
    frame_id: ""
    # SCHED_FIFO priority (1..99) of the serial reader and control threads; 0 = normal
    # scheduling.  Needs CAP_SYS_NICE or an rtprio limit (e.g. /etc/security/limits.conf).
    thread_priority: 0
