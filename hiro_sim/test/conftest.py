"""hiro_sim tests render off-screen: choose MuJoCo's GL back-end before anything imports it."""

import os

os.environ.setdefault("MUJOCO_GL", "egl")
