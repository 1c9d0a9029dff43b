"""The paper's tasks and the behaviour-cloning success rates it reports (pure data).

Task names are shared by the simulator (scenes and success detectors), the virtual wearer,
the recorder's episode metadata, training and the evaluation table.  ``BC_TASKS`` is the one
list of the paper's behaviour-cloning tasks; the simulator's task registry
(``hiro_sim.tasks``, one module per task, the paper's other set-ups too) holds one module for
each of them.
"""

from __future__ import annotations

from typing import Final

BC_TASKS: Final[tuple[str, ...]] = ("foam_grasp", "cup", "wire_ball", "foam_rotate", "faucet")
"""The five behaviour-cloning experiments of the paper (Fig. 10c), in the paper's order."""

PAPER_BC_SUCCESS: Final[dict[str, float]] = {
    "foam_grasp": 0.60,  # grasp the "egg crate" foam
    "cup": 0.67,
    "wire_ball": 0.75,
    "foam_rotate": 1.00,  # rotate the foam, starting close to it
    "faucet": 0.75,  # grasp and unscrew a faucet (chained)
}
"""Per-task success rates reported by the paper."""

PAPER_BC_MEAN_REPORTED: Final[float] = 0.722
"""The mean the paper states.  Its five per-task rates average 0.754; we print both."""

APPROACH_HEIGHT_M: Final[float] = 0.100
"""The hand starts 100 mm above the object and descends on the rail (paper, Sec. V-B)."""

CAMERA_HEIGHT_PX: Final[int] = 160
CAMERA_WIDTH_PX: Final[int] = 320
"""The hand camera's image (paper: 160 x 320 input), rows x columns."""

CAMERA_RATE_HZ: Final[float] = 15.0
"""The paper's camera and policy rate ("fifteen images per second")."""
