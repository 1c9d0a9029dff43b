"""The paper's measurements reproduced in simulation (pure: MuJoCo, numpy, matplotlib; no ROS).

Executables (each writes ``<name>.csv``, ``<name>.md`` and ``<name>.png`` into ``--out``):

* ``repeatability``   -- single finger, 600/900/1200/1500 g at the fingertip, lift cycles of
  30 mm through the driver's PID; deviation of the fingertip at the top (paper Table 3).
* ``fingertip_force`` -- static fingertip force at full duty (paper: 15 N) and the three-finger
  3 kg bottle lift (paper Fig. 6b).
* ``bottle_lift``     -- the three-finger 3 kg lift (paper Fig. 5b).
* ``grasp_taxonomy``  -- the 28 grasp types of Cini et al. (2019) (``grasp_types``) by the glove
  protocol: formed through the glove, held by the PID (paper: 21), with a rendered gallery.
* ``teach_replay``    -- Fig. 9 a-f: the wearer demonstrates, the PID replays, the detector
  scores (glue bottle, toy ball, box, tongs, key, tennis ball rotation; 10 seeds each).
* ``typing_great``    -- Fig. 9 g: "GREAT" typed on the paper's keyboard, taught and replayed.
* ``physical_experiments`` (``physical``) -- all of them, into ``docs/results/physical.md``.

``rig`` builds the bench models (the generated hand with a payload, a force plate or a grasp
object) and runs the driver's controller against them; ``report`` writes the tables.
"""
