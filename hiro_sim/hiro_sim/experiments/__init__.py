"""The paper's measurements reproduced in simulation (pure: MuJoCo, numpy, matplotlib; no ROS).

Executables (each writes ``<name>.csv``, ``<name>.md`` and ``<name>.png`` into ``--out``):

* ``repeatability``   -- single finger, 600/900/1200/1500 g at the fingertip, lift cycles of
  30 mm through the driver's PID; deviation of the fingertip at the top (paper Table 3).
* ``fingertip_force`` -- static fingertip force at full duty (paper: 15 N) and the three-finger
  3 kg bottle lift (paper Fig. 6b).
* ``grasp_taxonomy``  -- a harness that attempts 28 grasp types (Cini et al. 2019) and counts
  those the model holds against gravity (paper: 21).

``rig`` builds the bench models (the generated hand with a payload, a force plate or a grasp
object) and runs the driver's controller against them; ``report`` writes the tables.
"""
