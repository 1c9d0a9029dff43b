fk_server:
  ros__parameters:
    hand_description: ""        # path of a hand.yaml; "" = the installed share/hiro_kinematics/config/hand.yaml
    check_limits: true          # reject joint angles outside the limits (FK service and joint_states)
    ik_tolerance: 0.00001       # m: a fingertip within this distance of its target is "reached"
    ik_max_iterations: 200
    ik_damping: 0.001           # m: damped-least-squares damping
    marker_radius: 0.006        # m: fingertip sphere radius in fingertip_markers
    measured_limit_margin_deg: 1.0  # joint_states up to this far beyond a limit are taken as at the limit
    diagnostics_rate_hz: 1.0    # /diagnostics: joint states used/dropped, FK/IK answered/refused by reason
