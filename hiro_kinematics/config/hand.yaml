# The HIRO Hand description: the single source of truth for its geometry.
#
# Read by hiro_kinematics.hand_model.load_hand_model() (kinematics, URDF export) and by
# hiro_sim (the MuJoCo model).  Lengths in metres, masses in kilograms, angles in DEGREES
# (every angle key ends in _deg; the loader converts to radians).
#
# Palm frame "hiro_palm" (right hand): origin at the centre of the palm box,
#   +x toward the fingers (distal), +y toward the thumb side (radial), +z out of the BACK of
#   the hand (dorsal); the palmar surface faces -z and fingers flex toward -z.
# Finger base frame (D-H frame 0) = the MCP roll joint: z0 = roll axis, x0 along the
#   extended finger.  D-H rows are standard (distal) Denavit-Hartenberg:
#   T_i = Rz(theta_i) Tz(d) Tx(a) Rx(alpha), theta_i = q_i + theta_offset.
#   Rows, in order: mcp_roll, mcp_pitch, pip, dip (the thumb has no dip row).
# Zero pose: all joints 0 = fully extended, open hand; positive pitch / pip / dip = flexion.
# Index..little are mounted on the palm's distal edge at its palmar face (z = -0.010), where
# the MCP joints of a human hand sit; fully curled (pitch = pip = 90 deg) their tips come back
# ~7 mm inside that edge and touch the palmar face, as a human fist does.
# mount.rpy_deg is URDF-style fixed-axis roll-pitch-yaw: R = Rz(yaw) Ry(pitch) Rx(roll).
schema_version: 1

palm:
  size: [0.090, 0.080, 0.020]   # x, y, z extent of the palm box centred at the origin
  mass: 0.250

# Coupling geometry of paper Fig. 4(a) (Eq. 1); gamma is derived so that lambda(0) = 0.
#   r: |G1 C| (PIP pulley radius), l1: |B E| (wire from B to the DIP turning point at rest),
#   l3: |E G2|, s: |B G2|.
defaults:
  coupling: &coupling {r: 0.0035, l1: 0.010, l3: 0.004, s: 0.008}
  roll_limit_deg: &roll [-20.0, 20.0]    # 40 deg of differential MCP roll (paper Fig. 4b)
  flex_limit_deg: &flex [0.0, 90.0]      # MCP pitch, PIP, DIP: 0-90 deg

fingers:
  thumb:
    # The opposable thumb (docs/design.md "The opposable thumb"; test_opposition.py).  The
    # paper: the hand "adopts the structure of human hands", the thumb has the fingers' design
    # without the intermediate phalanx (3 DoF: mcp_roll, mcp_pitch, pip).  A human thumb opposes
    # because its metacarpal is held palmar-abducted and pronated at the trapezium (CMC joint).
    # Here that metacarpal is printed into the palm: the mount below is its head, and its
    # orientation is the CMC's, so the thumb's 2-DoF base joint works like the CMC:
    #   x0 (the extended thumb) points distally 42 deg toward the radial side and 21 deg
    #      palmar: the open-hand thumb of a relaxed human hand, away from the index finger;
    #   z0 (the roll axis, the pad's side) points ulnar (~-y): mcp_pitch flexes the thumb
    #      ACROSS the palm toward the finger pads (opposition), mcp_roll (+-20 deg about z0)
    #      swings it palmar/dorsal like CMC palmar abduction, pip is the interphalangeal joint.
    # Position: on the palmar face, 35 mm proximal of the finger MCP line and 19 mm radial of
    # the midline, 7 mm proud of the palm (the knuckle capsule still overlaps the palm: a
    # thenar boss), as the Allegro and LEAP hands seat their thumb bases on the palmar face,
    # radial of the midline, mid-palm.  With the fingers' length (62-67 mm) a mount at the
    # human CMC (proximal palm edge) cannot reach the ring finger's pad; this one reaches
    # index, middle and ring pad-to-pad (not the little finger: 14 mm short).
    # Lengths: the knuckle is the fingers' MCP mechanism (13 mm, as Table 2); the proximal
    # (30 mm) and distal (24 mm) phalanges make the thumb 67 mm, the middle finger's 66.5 mm,
    # as the Allegro and LEAP thumbs are about as long as their fingers (a human thumb from
    # the CMC is ~1.1 x the middle finger); distal / proximal = 0.8 (human ~0.75).
    mount: {xyz: [0.010, 0.019, -0.017], rpy_deg: [89.0, 21.0, 42.0]}
    dh:   # [a, alpha_deg, d, theta_offset_deg]
      - [0.013, 90.0, 0.0, 0.0]      # mcp_roll (knuckle: the MCP mechanism of the fingers)
      - [0.030, 0.0, 0.0, 0.0]       # mcp_pitch (proximal phalanx)
      - [0.024, 0.0, 0.0, 0.0]       # pip = interphalangeal joint (distal phalanx)
    limits_deg: [*roll, *flex, *flex]
    links:   # [radius, mass] per D-H row: knuckle, proximal, distal (printed mass ~ length)
      - [0.0085, 0.008]
      - [0.0085, 0.013]
      - [0.0080, 0.009]
  index:
    mount: {xyz: [0.045, 0.027, -0.010], rpy_deg: [180.0, 0.0, 4.0]}
    dh:
      - [0.013, 90.0, 0.0, 0.0]
      - [0.017, 0.0, 0.0, 0.0]
      - [0.016, 0.0, 0.0, 0.0]
      - [0.016, 0.0, 0.0, 0.0]
    limits_deg: [*roll, *flex, *flex, *flex]
    coupling: *coupling
    links:   # knuckle, proximal, intermediate, distal
      - [0.0080, 0.006]
      - [0.0075, 0.007]
      - [0.0070, 0.006]
      - [0.0065, 0.005]
  middle:   # paper Table 2: a = 13, 18, 17.5, 18 mm; alpha1 = pi/2, the rest 0
    mount: {xyz: [0.045, 0.009, -0.010], rpy_deg: [180.0, 0.0, 0.0]}
    dh:
      - [0.013, 90.0, 0.0, 0.0]
      - [0.018, 0.0, 0.0, 0.0]
      - [0.0175, 0.0, 0.0, 0.0]
      - [0.018, 0.0, 0.0, 0.0]
    limits_deg: [*roll, *flex, *flex, *flex]
    coupling: *coupling
    links:
      - [0.0080, 0.006]
      - [0.0075, 0.008]
      - [0.0070, 0.006]
      - [0.0065, 0.005]
  ring:
    mount: {xyz: [0.045, -0.009, -0.010], rpy_deg: [180.0, 0.0, -4.0]}
    dh:
      - [0.013, 90.0, 0.0, 0.0]
      - [0.017, 0.0, 0.0, 0.0]
      - [0.0165, 0.0, 0.0, 0.0]
      - [0.017, 0.0, 0.0, 0.0]
    limits_deg: [*roll, *flex, *flex, *flex]
    coupling: *coupling
    links:
      - [0.0080, 0.006]
      - [0.0075, 0.007]
      - [0.0070, 0.006]
      - [0.0065, 0.005]
  little:
    mount: {xyz: [0.045, -0.027, -0.010], rpy_deg: [180.0, 0.0, -8.0]}
    dh:
      - [0.013, 90.0, 0.0, 0.0]
      - [0.014, 0.0, 0.0, 0.0]
      - [0.013, 0.0, 0.0, 0.0]
      - [0.014, 0.0, 0.0, 0.0]
    limits_deg: [*roll, *flex, *flex, *flex]
    coupling: *coupling
    links:
      - [0.0070, 0.005]
      - [0.0065, 0.006]
      - [0.0060, 0.005]
      - [0.0055, 0.004]

# The actuators: 15 planetary gear motors, each winding one tendon on a 3D-printed axle sleeve
# (paper Sec. III-A, Fig. 4).  Read by hiro_kinematics.actuator_params.load_actuator_params():
# the MCU emulator's plant (hiro_driver.plant), the MuJoCo motors (hiro_sim.hand_mjcf) and the
# URDF's joint effort all take their numbers from here.  SI units except where the key says.
actuation:
  motor:
    # Paper: "The motor weighs 55 g and is rated for a torque of 0.784 N*m" (8 kgf*cm).
    rated_torque: 0.784
    # Not in the paper.  Catalogues of small brushed gear motors give the rated point near
    # the maximum-efficiency point, at 70-80 % of the no-load speed, i.e. 20-30 % of the
    # stall torque on the linear torque-speed line (Pololu micro metal gearmotors, e.g. 6 V
    # 100:1: 1.7 kg*mm at maximum efficiency, 7.4 kg*mm stall extrapolated); the momentary
    # torque a small planetary gearhead allows is typically about 3 x its rated torque.
    # The gearhead is the tighter bound: stall = 3 x rated.
    stall_torque: 2.352
    # Not in the paper.  A 55 g gear motor (20-22 mm planetary head on a 180/370-size
    # brushed motor, 1-2 W out) rated 0.784 N*m turns ~30-60 rpm no-load at 12 V: with
    # 40 rpm the rated point (2/3 of no-load speed on the line) puts out 0.784 * 2.79 = 2.2 W.
    no_load_speed_rpm: 40.0
    # Mechanical time constant (rotor inertia / back-EMF damping): 10-30 ms for iron-core
    # motors of this size; the reflected inertia follows from it and the line.
    time_constant: 0.020
    # PWM below this duty does not turn the geared motor (static friction of the gearhead).
    deadband: 0.03
  transmission:
    # Radius at which the tendon (0.4 mm bundled wire, paper) winds on the axle sleeve.
    spool_radius: 0.005
    # Paper Fig. 4(a): the PIP wire is "directly connected to the motor with a reduction
    # ratio of 1:1": the PIP pulley has the spool's radius.
    pip_pulley_radius: 0.005
    # MCP pitch: both MCP wires pull it (Fig. 4b).  The paper's 15 N fingertip force and
    # its > 1500 g lift both equal one motor's rated torque over the 53.5 mm finger
    # (0.784 / 0.0535 = 14.7 N = 1.5 kg * g): the two wires together act as one motor at 1:1,
    # so each wire's pitch pulley is half the spool (ratio 0.5 per wire).
    mcp_pitch_pulley_radius: 0.0025
    # MCP roll: the wires pass the roll axis at this lever arm; pulling them differentially
    # rolls the MCP (Fig. 4b).  Same lever as pitch (the two wires straddle the knuckle).
    mcp_roll_lever: 0.0025
  # The extension springs (PIP, DIP) and the MCP torsion spring that return the joints to
  # the open hand, as a stiffness at each actuated joint, N*m/rad (1 % of a joint's stall
  # torque per radian: the open hand is restored, a 90 deg flexion costs 1.6 % duty).
  return_spring_stiffness: 0.02352
