# Parameter defaults of the `sim` node (hiro_sim.sim_config.SimConfig validates them).
sim:
  ros__parameters:
    task: cup                     # one of hiro_sim.tasks.TASKS (select_task changes it)
    seed: 1                       # object pose randomisation and sensor noise
    time_mode: realtime           # realtime | fast | stepped (sim/step: N control periods) |
                                  # lockstep (as stepped; each camera frame waits for its answer)
    real_time_factor: 1.0         # realtime mode: simulated seconds per wall second
    control_rate_hz: 500.0        # controller + potentiometer sampling, simulated time
    publish_rate_hz: 200.0        # joint_states (simulated time; the driver's rate)
    aux_rate_hz: 50.0             # rail/state and task/object_pose (simulated time)
    camera_rate_hz: 15.0          # camera/image_raw + camera_info; paper 15-30 Hz; 0 = off
    camera_thread: true           # render on a worker thread, overlapped with the physics (the
                                  # image still shows the state at its stamp); false = inline
    clock_rate_hz: 100.0          # /clock
    fast_batch_max_s: 0.004       # fast mode: the messages of at most this much simulated time
                                  # (2 control ticks) are held back by one compiled batch, then
                                  # published; bigger = faster and burstier (clients closing a
                                  # loop on joint_states see the state later); commands still
                                  # apply at the next tick
    diagnostics_rate_hz: 1.0      # wall time
    rail_max_speed_mps: 0.05      # stepper-driven carriage speed
    sensor_noise_counts: 1.0      # potentiometer noise, ADC counts RMS (as the emulator)
    calibration_file: ""          # pot mounting; empty = hiro_driver's installed calibration
    # The controller's parameters (pid_preset, kp, ki, kd, integral_limit, max_duty, command_timeout_s,
    # position_watchdog_action, pwm_watchdog_action) are the driver's, with the defaults of
    # hiro_driver's installed config/driver.yaml: override them here or with -p as usual.
    frame_id: ""
    lockstep_timeout_s: 10.0      # lockstep: wall seconds a frame waits for its answer (then missed)
