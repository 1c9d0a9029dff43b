# The behaviour-cloning policy's command (paper, Sec. "Visual Imitation Learning"): for each
# actuated joint, true means "move this joint's position target by STEP_RAD now", false means
# "no response needed". Names and steps are parallel arrays; publishers send all 15 joints in
# canonical order (hiro_msgs_py.joints.JOINT_NAMES).
#
# direction: empty (the paper's binary mode; publishers and bags from before it stay valid)
# means every true step raises its target (+STEP_RAD). Otherwise it is parallel to name, one
# of DIRECTION_UP (+1) / DIRECTION_DOWN (-1) per joint: a true step moves the target by
# direction * STEP_RAD (the ternary mode: -1, 0 or +1 degree per joint and frame). Where step
# is false the direction is ignored.
float64 STEP_RAD = 0.017453292519943295
int8 DIRECTION_UP = 1
int8 DIRECTION_DOWN = -1

std_msgs/Header header
string[] name
bool[] step
int8[] direction
