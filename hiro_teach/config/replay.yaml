# Parameter defaults of `ros2 run hiro_teach replay` (see hiro_teach/replay_node.py ReplayConfig).
replay:
  ros__parameters:
    bag: ""              # episode bag directory (required)
    topic: joint_states  # the recorded sensor_msgs/JointState topic to replay
    rate: 1.0            # speed factor (2.0 = twice as fast)
    lead_in_s: 1.0       # hold the first pose this long before streaming
    settle_s: 0.5        # keep listening this long after the last target
    set_mode: true       # switch the hand to POSITION through set_mode first
    wait_s: 20.0         # wait this long for the driver/simulator
    output: ""           # YAML file for the per-joint tracking error ("" = none)
    diagnostics_rate_hz: 1.0  # /diagnostics: samples sent, replayed joint_states used / rejected by reason
