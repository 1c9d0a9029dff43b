"""hiro_teach: record demonstrations to rosbag2 (crash-safe), inspect, recover and replay them."""

__version__ = "0.1.0"

from hiro_teach.errors import (  # noqa: E402 (after __version__, which the submodules read)
    BagError,
    DiskFullError,
    NeedsRecoveryError,
    OutputReadOnlyError,
    RecorderError,
    TeachError,
)

__all__ = [
    "BagError",
    "DiskFullError",
    "NeedsRecoveryError",
    "OutputReadOnlyError",
    "RecorderError",
    "TeachError",
    "__version__",
]
