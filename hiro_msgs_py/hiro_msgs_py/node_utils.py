"""Small rclpy helpers shared by every HIRO node (imports rclpy).

* ``run_node``: the canonical ``main()`` of a node (ros2/demos idiom): init, spin, and always
  destroy the node and shut down, also on Ctrl-C, SIGTERM or an external shutdown.
* ``declare_config``: declare a node's parameters once, from the frozen dataclass that
  validates them and the YAML installed under ``share/<package>/config`` that holds the
  defaults, and return the validated config.
"""

from __future__ import annotations

import dataclasses
import typing
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, TypeVar

import yaml

T = TypeVar("T")


def config_path(package: str, file_name: str) -> Path:
    """Path of ``share/<package>/config/<file_name>`` of an installed package."""
    from ament_index_python.packages import get_package_share_directory

    return Path(get_package_share_directory(package)) / "config" / file_name


def load_defaults(package: str, file_name: str, node_name: str) -> dict[str, Any]:
    """The ``<node_name>: ros__parameters:`` mapping of an installed parameter YAML."""
    path = config_path(package, file_name)
    data = yaml.safe_load(path.read_text()) or {}
    try:
        params = data[node_name]["ros__parameters"]
    except (KeyError, TypeError):
        raise ValueError(f"{path}: no '{node_name}: ros__parameters:' section") from None
    if not isinstance(params, dict):
        raise ValueError(f"{path}: '{node_name}.ros__parameters' is not a mapping")
    return params


def _coerce_default(hint: Any, value: Any) -> Any:
    origin = typing.get_origin(hint)
    args = typing.get_args(hint)
    if hint is float and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    if origin in (list, tuple, Sequence) and args and args[0] is float and isinstance(value, list):
        return [float(v) for v in value]
    return value


def declare_config(
    node: Any,
    cls: Callable[..., T],
    package: str,
    file_name: str,
    *,
    extra_defaults: dict[str, Any] | None = None,
) -> T:
    """Declare one ROS parameter per field of dataclass ``cls`` and build the validated config.

    Defaults come from ``share/<package>/config/<file_name>`` (section ``node.get_name()``),
    then from ``extra_defaults`` (defaults another package owns, e.g. the simulator takes the
    driver's controller defaults from the driver's YAML); a field missing in both falls back
    to the dataclass default.  Overrides given with
    ``--ros-args -p name:=value`` or a ``--params-file`` win as usual.  Validation errors of
    ``cls.__post_init__`` propagate as ValueError with the offending value.
    """
    from rclpy.parameter import Parameter

    defaults = load_defaults(package, file_name, node.get_name())
    hints = typing.get_type_hints(cls)
    values: dict[str, Any] = {}
    unknown = set(defaults) - {f.name for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    if unknown:
        raise ValueError(f"{file_name}: unknown parameters {sorted(unknown)} for {cls.__name__}")
    defaults = {**(extra_defaults or {}), **defaults}
    for field in dataclasses.fields(cls):  # type: ignore[arg-type]
        if field.name in defaults:
            default = _coerce_default(hints[field.name], defaults[field.name])
        elif field.default is not dataclasses.MISSING:
            default = field.default
        elif field.default_factory is not dataclasses.MISSING:
            default = field.default_factory()
        else:
            raise ValueError(f"{file_name}: no default for required parameter {field.name!r}")
        if isinstance(default, tuple):
            default = list(default)
        param = node.declare_parameter(field.name, default)
        value = param.value
        if param.type_ == Parameter.Type.NOT_SET:
            value = default
        if isinstance(default, list) and not isinstance(value, list):
            value = list(value)
        values[field.name] = value
    return cls(**values)


def run_node(node_factory: Callable[[], Any], args: Sequence[str] | None = None) -> int:
    """Init rclpy, build the node, spin it, and always clean up.

    Ctrl-C, SIGTERM and external shutdown end the spin normally (exit code 0).  Returns 1 and
    logs when the node cannot be constructed (e.g. invalid parameters), so a bad value gives a
    one-line error, not a traceback.
    """
    import rclpy
    from rclpy.executors import ExternalShutdownException

    rclpy.init(args=list(args) if args is not None else None)
    node = None
    try:
        try:
            node = node_factory()
        except (ValueError, OSError, RuntimeError) as err:
            rclpy.logging.get_logger("hiro").fatal(f"cannot start: {err}")
            return 1
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0
