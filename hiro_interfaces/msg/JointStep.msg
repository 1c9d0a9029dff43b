# The behaviour-cloning policy's command (paper, Sec. "Visual Imitation Learning"): for each
# actuated joint, true means "raise this joint's position target by STEP_RAD now", false means
# "no response needed". Names and steps are parallel arrays; publishers send all 15 joints in
# canonical order (hiro_msgs_py.joints.JOINT_NAMES).
float64 STEP_RAD = 0.017453292519943295

std_msgs/Header header
string[] name
bool[] step
