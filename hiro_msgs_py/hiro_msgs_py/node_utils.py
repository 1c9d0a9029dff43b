"""Small rclpy helpers shared by every HIRO node (imports rclpy).

* ``run_node``: the canonical ``main()`` of every executable (ros2/demos idiom): init, spin,
  and always destroy the node and shut down, also on Ctrl-C, SIGTERM or an external shutdown.
  A node that does a job and ends (an evaluation, a replay, the wearer) hands ``run_node`` the
  job: the executor spins in a background thread while the job runs in the main thread.
* ``declare_config``: declare a node's parameters once, from the frozen dataclass that
  validates them and the YAML installed under ``share/<package>/config`` that holds the
  defaults, and return the validated config.  The YAML may also set ``use_sim_time``.
* ``create_publisher`` / ``create_subscription``: every node's entities, with
  ``QoSOverridingOptions.with_default_policies()`` (``qos_overrides``), so that a user tunes
  history, depth and reliability by parameter
  (``-p qos_overrides./joint_states.publisher.depth:=50``), as ros2/demos'
  ``quality_of_service_demo`` does.
* ``ServiceCall``: one service request, re-sent while unanswered, with a deadline;
  ``spin_call`` and ``spin_until`` wait on one while spinning in the calling thread, and fail
  loudly on timeout (benches, tools).
"""

from __future__ import annotations

import _thread
import dataclasses
import threading
import time
import traceback
import typing
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, TypeVar

import yaml

from hiro_msgs_py.errors import HiroError

T = TypeVar("T")
N = TypeVar("N")

USE_SIM_TIME = "use_sim_time"
"""rclpy's own parameter; a node's YAML may set its default (the evaluation runners do)."""

RETRY_S = 1.0
"""Wall seconds after which an unanswered idempotent service request is sent again: a reply
can be lost while DDS is still matching the client's reply reader right after discovery."""

INTERRUPTED = 130
"""Exit code of a job (``run_node(..., job=...)``) stopped by Ctrl-C or SIGTERM."""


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
    node: Any, cls: Callable[..., T], package: str, file_name: str, *, extra_defaults: dict[str, Any] | None = None
) -> T:
    """Declare one ROS parameter per field of dataclass ``cls`` and build the validated config.

    Defaults come from ``share/<package>/config/<file_name>`` (section ``node.get_name()``),
    then from ``extra_defaults`` (defaults another package owns, e.g. the simulator takes the
    driver's controller defaults from the driver's YAML); a field missing in both falls back
    to the dataclass default.  Overrides given with
    ``--ros-args -p name:=value`` or a ``--params-file`` win as usual.  Validation errors of
    ``cls.__post_init__`` propagate as ValueError with the offending value.
    """
    from rcl_interfaces.msg import ParameterDescriptor
    from rclpy.parameter import Parameter

    defaults = load_defaults(package, file_name, node.get_name())
    if USE_SIM_TIME in defaults:
        _default_use_sim_time(node, bool(defaults.pop(USE_SIM_TIME)))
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
        # An empty list has no element type (rclpy would make it a byte array and refuse a
        # `-p name:=[1.0]` override): declare it dynamically typed.
        empty = isinstance(default, list) and not default
        param = node.declare_parameter(field.name, default, ParameterDescriptor(dynamic_typing=empty))
        value = param.value
        if param.type_ == Parameter.Type.NOT_SET:
            value = default
        if isinstance(default, list) and not isinstance(value, list):
            value = list(value)
        values[field.name] = value
    return cls(**values)


def _default_use_sim_time(node: Any, value: bool) -> None:
    """Make ``value`` the default of ``use_sim_time`` while a command-line or params-file
    override still wins: rclpy declared the parameter (default false) in the Node constructor;
    re-declaring it applies the node's overrides again and runs the TimeSource's callback."""
    node.undeclare_parameter(USE_SIM_TIME)
    node.declare_parameter(USE_SIM_TIME, value)


def qos_overrides() -> Any:
    """``QoSOverridingOptions.with_default_policies()``: a publisher or subscription created
    with it reads ``qos_overrides.<topic>.<publisher|subscription>.<policy>`` parameters
    (depth, history, reliability, durability) at creation; the profile given is the default."""
    from rclpy.qos_overriding_options import QoSOverridingOptions

    return QoSOverridingOptions.with_default_policies()


def create_publisher(node: Any, msg_type: Any, topic: str, qos: Any, **kwargs: Any) -> Any:
    """``node.create_publisher`` with QoS ``qos`` (a ``hiro_msgs_py.qos.QosSpec`` or an rclpy
    profile) tunable by parameter (``qos_overrides``).  A QosSpec gives each entity a profile
    of its own: rclpy writes an override into the profile object it is given, so a profile
    shared by two entities would carry one's override to the other."""
    return node.create_publisher(msg_type, topic, _profile(qos), qos_overriding_options=qos_overrides(), **kwargs)


def create_subscription(
    node: Any, msg_type: Any, topic: str, callback: Callable[[Any], object], qos: Any, **kwargs: Any
) -> Any:
    """``node.create_subscription`` with QoS tunable by parameter (see ``create_publisher``)."""
    return node.create_subscription(
        msg_type, topic, callback, _profile(qos), qos_overriding_options=qos_overrides(), **kwargs
    )


def _profile(qos: Any) -> Any:
    from hiro_msgs_py.qos import QosSpec, to_rclpy

    return to_rclpy(qos) if isinstance(qos, QosSpec) else qos


class ServiceCallError(RuntimeError):
    """A service call that failed or got no response before its deadline."""


class ServiceCall:
    """One request to ``client``: sent now, re-sent every ``retry_s`` while unanswered when
    ``idempotent``, given up ``timeout_s`` (wall) after it was first sent.

    ``poll()`` never blocks (a timer callback's state machine uses it); ``wait()`` blocks the
    calling thread, which must not be the thread spinning the node's executor."""

    def __init__(
        self,
        client: Any,
        request: Any,
        *,
        timeout_s: float,
        what: str = "",
        idempotent: bool = True,
        retry_s: float = RETRY_S,
    ) -> None:
        self.what = what or str(client.srv_name)
        self._client, self._request = client, request
        self._timeout_s, self._retry_s, self._idempotent = timeout_s, retry_s, idempotent
        self._deadline = time.monotonic() + timeout_s
        self._send()

    def _send(self) -> None:
        self._future = self._client.call_async(self._request)
        self._sent = time.monotonic()

    def poll(self) -> Any | None:
        """The response once it came (None while pending); ServiceCallError on a failed call
        or when the deadline passed."""
        future = self._future
        if future.done():
            result = future.result()
            if result is None:
                raise ServiceCallError(f"{self.what}: call failed ({future.exception()})")
            return result
        now = time.monotonic()
        if now > self._deadline:
            self._client.remove_pending_request(future)
            raise ServiceCallError(f"{self.what}: no response within {self._timeout_s:g} s")
        if self._idempotent and now - self._sent > self._retry_s:
            self._client.remove_pending_request(future)
            self._send()
        return None

    def wait(self, poll_s: float = 0.005) -> Any:
        """Block until the response (see ``poll``)."""
        while (result := self.poll()) is None:
            time.sleep(poll_s)
        return result


def spin_until(executor: Any, predicate: Callable[[], bool], timeout_s: float, what: str, poll_s: float = 0.02) -> None:
    """Spin ``executor`` in this thread until ``predicate()`` holds; TimeoutError naming
    ``what`` when ``timeout_s`` passes first (a bench's or a tool's "wait until ready")."""
    deadline = time.monotonic() + timeout_s
    while not predicate():
        if time.monotonic() > deadline:
            raise TimeoutError(f"{what}: not within {timeout_s:g} s")
        executor.spin_once(timeout_sec=poll_s)


def spin_call(
    executor: Any, client: Any, request: Any, timeout_s: float, what: str = "", *, idempotent: bool = True
) -> Any:
    """A ``ServiceCall`` answered while spinning ``executor`` in this thread (no background
    executor), sent once the service is discovered; TimeoutError when it is not, and
    ServiceCallError when no answer came, within ``timeout_s``.  ``idempotent=False`` for a
    request that must not run twice (start an episode)."""
    spin_until(executor, client.service_is_ready, timeout_s, what or f"service {client.srv_name}")
    call = ServiceCall(client, request, timeout_s=timeout_s, what=what, idempotent=idempotent)
    answer: list[Any] = []

    def answered() -> bool:
        result = call.poll()
        if result is not None:
            answer.append(result)
        return bool(answer)

    spin_until(executor, answered, timeout_s + 1.0, call.what, poll_s=0.005)
    return answer[0]


def run_node(
    node_factory: Callable[[], N],
    args: Sequence[str] | None = None,
    *,
    job: Callable[[N], int] | None = None,
    executor: Callable[[], Any] | None = None,
) -> int:
    """Init rclpy, build the node, spin it, and always clean up; returns the exit code.

    Without ``job`` the node spins until Ctrl-C, SIGTERM or an external shutdown (exit code
    0).  With ``job``, the executor spins in a background thread while ``job(node)`` runs in
    the main thread, and the job's return value is the exit code (``INTERRUPTED`` when Ctrl-C
    or SIGTERM stopped it); the job waits on futures and flags, never spins.  ``executor``:
    the executor class or factory (default ``SingleThreadedExecutor``).  Returns 1 and logs
    when the node cannot be constructed (e.g. invalid parameters), so a bad value gives a
    one-line error, not a traceback.
    """
    import rclpy
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor

    rclpy.init(args=list(args) if args is not None else None)
    node: Any = None
    spin: Any = None
    spinner: threading.Thread | None = None
    failed: list[BaseException] = []
    job_done = threading.Event()
    code = 0
    try:
        try:
            node = node_factory()
        except (HiroError, ValueError, OSError, RuntimeError) as err:
            rclpy.logging.get_logger("hiro").fatal(f"cannot start: {err}")
            return 1
        spin = (executor or SingleThreadedExecutor)()
        spin.add_node(node)
        if job is None:
            spin.spin()
        else:
            spinner = threading.Thread(
                target=_spin_in_background, args=(spin, failed, job_done), name="executor", daemon=True
            )
            spinner.start()
            code = INTERRUPTED
            code = job(node)
            job_done.set()
    except (KeyboardInterrupt, ExternalShutdownException):
        if failed:  # a callback raised: the job was interrupted so that it does not wait forever
            rclpy.logging.get_logger("hiro").fatal(f"a callback failed: {type(failed[0]).__name__}: {failed[0]}")
            code = 1
    except Exception:
        # SIGTERM's handler shuts the context down; an executor caught building its wait set
        # at that moment raises RCLError ("context is not valid") instead of
        # ExternalShutdownException: the same external shutdown
        if rclpy.ok():
            raise
    finally:
        job_done.set()  # from here on, the background executor ends quietly
        if spin is not None:
            spin.shutdown(timeout_sec=1.0)
        if spinner is not None:
            spinner.join(timeout=5.0)  # before the node goes: it may still be in a callback
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return code


def _spin_in_background(executor: Any, failed: list[BaseException], job_done: threading.Event) -> None:
    """A job's executor: ends quietly when the context shuts down or the job is over; when a
    callback raises while the job runs, the error goes to ``failed`` (printed with its
    traceback) and the main thread is interrupted, so the job does not wait forever.  (After
    the job, an interrupt would reach the interpreter's exit and end the process by SIGINT.)"""
    import rclpy
    from rclpy.executors import ExternalShutdownException

    try:
        executor.spin()
    except ExternalShutdownException:
        pass
    except Exception as err:  # noqa: BLE001 - handed to the main thread
        if job_done.is_set() or not rclpy.ok():  # over, or the context shut down under it
            return
        traceback.print_exc()
        failed.append(err)
        _thread.interrupt_main()
