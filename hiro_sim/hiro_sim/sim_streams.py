"""The ``sim`` node's topic extras, stream layout and thread timing constants (pure)."""

from __future__ import annotations

SIM_STEP: str = "sim/step"
"""std_msgs/UInt32: advance N control periods (time_mode ``stepped`` or ``lockstep``)."""

STOP_POLL_S = 0.1
"""How often an idle stepping thread (``stepped`` or ``lockstep``, nothing to do) checks for shutdown."""

FAST_PUBLISH_POLL_S = 0.002
"""In ``fast`` mode the publish thread looks for queued messages every 2 ms (wall) instead of
being woken by the stepping thread: a wake-up from the busy stepping thread makes Linux run
the woken thread on the stepping thread's core (wake-affine placement), which preempts or
migrates the physics; measured here, the node stepped 12-15 % slower that way
(``bench/bench_sim.py``'s ``node_rate``; ``docs/design.md``, "The simulator's threads").
``realtime`` and ``stepped`` wake it at once (low latency; the core is idle most of the time
anyway)."""

STREAMS = ("joint_states", "aux", "clock")
"""The fixed-rate streams, in the order of the runner's ``schedule`` columns: joint_states
(``publish_rate_hz``), rail/state + task/object_pose (``aux_rate_hz``), /clock
(``clock_rate_hz``).  The compiled batches log a snapshot at each due tick
(``HandSimRunner.snapshots``) instead of stopping there; the camera still stops a batch (it
renders from the live state)."""
STREAM_BIT_STATE, STREAM_BIT_AUX, STREAM_BIT_CLOCK = (1 << STREAMS.index(name) for name in STREAMS)
"""Each stream's bit in a snapshot's due mask (``hiro_sim.kernels.log_snapshot``)."""
