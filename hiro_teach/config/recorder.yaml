# Parameter defaults of `ros2 run hiro_teach recorder` (see hiro_teach/recorder.py RecorderConfig).
recorder:
  ros__parameters:
    output_dir: "~/hiro_demos"     # parent of session folders
    session_name: ""               # "" = local time YYYYmmdd_HHMMSS; an existing one is continued
    topics:                        # "name" or "name=pkg/msg/Type" (type looked up when omitted)
      - joint_states
      - camera/image_raw
      - camera/camera_info
      - joint_command
      - joint_step
      - rail/state
      - /diagnostics
    storage: "mcap"                # or "sqlite3"
    queue_size: 2000               # messages buffered for the writer thread (drops are counted)
    flush_period_s: 0.5            # a SIGKILL loses at most this much (plus queue latency)
    fsync: true                    # also survive power loss
    calibration_file: ""           # the driver's calibration YAML, copied into every bag
    default_task: ""
    default_operator: ""
    diagnostics_rate_hz: 1.0       # the recorder's own /diagnostics (state, queue, drops, CPU)
