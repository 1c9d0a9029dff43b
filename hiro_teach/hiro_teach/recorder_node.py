"""``ros2 run hiro_teach recorder``: record the configured topics, one bag per episode.

Thin ROS glue around :class:`hiro_teach.recorder.Recorder`.  Subscriptions take raw CDR bytes
(no deserialisation) and hand them with their receive time (this node's clock) to the
recorder's bounded queue.  Services (own callback group, on the same single-threaded
executor; they only hand work to the writer thread):

* ``recorder/start_episode`` (hiro_interfaces/srv/StartEpisode)
* ``recorder/stop_episode``  (hiro_interfaces/srv/StopEpisode)
* ``recorder/discard_episode`` (std_srvs/srv/Trigger)

Publishes ``/diagnostics`` (``diagnostics_rate_hz``): state, episode, queue, messages
received/written/dropped/lost per topic, bytes, write rate, last flush age, the process's CPU
use; WARN on any drop or loss or a stale flush, ERROR on a write error or a full disk.

Every subscription also listens to DDS's ``message_lost`` event, so a message that never
reached the recorder (a best-effort sample dropped in transport, a reliable one overwritten in
the publisher's history) is counted per topic too, not only the recorder's own queue drops.

SIGINT/SIGTERM finalise the open episode (success "unknown") before the process exits.
"""

from __future__ import annotations

import importlib
import time
from collections import Counter
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_srvs.srv import Trigger

from hiro_interfaces.srv import StartEpisode, StopEpisode
from hiro_msgs_py import qos as Q
from hiro_msgs_py import topics as T
from hiro_msgs_py.conversions import diagnostic_array
from hiro_msgs_py.node_utils import create_publisher, declare_config, run_node
from hiro_teach.episode_writer import TopicSpec
from hiro_teach.errors import TeachError
from hiro_teach.recorder import Recorder, RecorderConfig, diagnostic_values, parse_topic_entry

SUBSCRIPTION_DEPTH = 1000
"""KEEP_LAST history of each subscription: 5 s of a 200 Hz joint stream (a reliable reader that
falls further behind than its history loses samples), enough to ride out a busy second core."""

_INFINITE_NS = 9223372036854775807


def message_class(msgtype: str) -> Any:
    """``sensor_msgs/msg/JointState`` -> the rclpy message class."""
    pkg, sub, name = msgtype.split("/")
    return getattr(importlib.import_module(f"{pkg}.{sub}"), name)


def to_bag_qos(profile: QoSProfile) -> Any:
    """An rclpy QoSProfile (a publisher's offered QoS) -> ``rosbags.interfaces.Qos``."""
    from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime

    def qtime(duration: Any) -> QosTime:
        ns = int(duration.nanoseconds)
        if ns <= 0 or ns >= _INFINITE_NS:  # rosbag2 writes "infinite" like this
            return QosTime(2147483647, 4294967295) if ns else QosTime(0, 0)
        return QosTime(ns // 1_000_000_000, ns % 1_000_000_000)

    def enum(cls: Any, value: Any) -> Any:
        try:
            return cls(int(value))
        except ValueError:
            return cls.UNKNOWN

    return Qos(
        history=enum(QosHistory, profile.history),
        depth=int(profile.depth),
        reliability=enum(QosReliability, profile.reliability),
        durability=enum(QosDurability, profile.durability),
        deadline=qtime(profile.deadline),
        lifespan=qtime(profile.lifespan),
        liveliness=enum(QosLiveliness, profile.liveliness),
        liveliness_lease_duration=qtime(profile.liveliness_lease_duration),
        avoid_ros_namespace_conventions=bool(profile.avoid_ros_namespace_conventions),
    )


def default_best_effort(name: str) -> bool:
    """Camera topics use sensor-data (best-effort) QoS in HIRO, everything else is reliable."""
    return name.strip("/") in (T.CAMERA_IMAGE, T.CAMERA_INFO) and Q.IMAGE_QOS.reliability == "best_effort"


class RecorderNode(Node):
    def __init__(self) -> None:
        super().__init__("recorder")
        self.config = declare_config(self, RecorderConfig, "hiro_teach", "recorder.yaml")
        self.recorder = Recorder(self.config, logger=self.get_logger())
        self._sub_group = MutuallyExclusiveCallbackGroup()
        self._srv_group = MutuallyExclusiveCallbackGroup()
        self._wanted: dict[str, str | None] = dict(parse_topic_entry(e) for e in self.config.topics)
        self._subs: dict[str, Any] = {}  # resolved name -> subscription
        self._names: dict[str, str] = {}  # configured name -> resolved name
        self._types: dict[str, str] = {}
        self._best_effort: dict[str, bool] = {}
        self._refresh_subscriptions()
        self.create_timer(1.0, self._refresh_subscriptions, callback_group=self._srv_group)
        self.refused: Counter[str] = Counter()  # service name -> requests refused
        self._diag_pub = create_publisher(self, DiagnosticArray, T.DIAGNOSTICS, Q.DIAGNOSTICS_QOS)
        self._cpu_mark = (time.monotonic(), time.process_time())
        self.create_timer(
            1.0 / self.config.diagnostics_rate_hz, self._publish_diagnostics, callback_group=self._srv_group
        )
        self.create_service(StartEpisode, T.START_EPISODE, self._on_start, callback_group=self._srv_group)
        self.create_service(StopEpisode, T.STOP_EPISODE, self._on_stop, callback_group=self._srv_group)
        self.create_service(Trigger, T.DISCARD_EPISODE, self._on_discard, callback_group=self._srv_group)
        self.get_logger().info(
            f"recorder ready: session {self.recorder.session_dir}, storage {self.config.storage}, "
            f"topics {sorted(self._names.values()) or '(none yet)'}"
        )

    # -- subscriptions -----------------------------------------------------------------------
    def _resolve(self, name: str) -> str:
        return self.resolve_topic_name(name)

    def _refresh_subscriptions(self) -> None:
        """Subscribe to configured topics; discover types; follow publishers' reliability."""
        graph: dict[str, list[str]] | None = None
        for name, msgtype in self._wanted.items():
            resolved = self._resolve(name)
            if msgtype is None:
                if graph is None:
                    graph = dict(self.get_topic_names_and_types())
                found = graph.get(resolved)
                if not found:
                    continue
                msgtype = found[0]
                self._wanted[name] = msgtype
            publishers = self.get_publishers_info_by_topic(resolved)
            best_effort = any(p.qos_profile.reliability == ReliabilityPolicy.BEST_EFFORT for p in publishers)
            if not publishers:  # until one appears, expect the HIRO default of that topic
                best_effort = default_best_effort(name)
            if resolved in self._subs:
                # A reliable subscription hears nothing from a best-effort publisher: adapt.
                if best_effort == self._best_effort[resolved] or (not best_effort and not publishers):
                    continue
                if not best_effort and self.recorder.recording:
                    continue  # upgrading to reliable mid-episode could lose messages; wait
                self.get_logger().info(
                    f"topic {resolved}: publishers offer "
                    f"{'best effort' if best_effort else 'reliable'}; subscription follows"
                )
                self.destroy_subscription(self._subs.pop(resolved))
            self._subscribe(name, resolved, msgtype, best_effort)

    def _subscribe(self, name: str, resolved: str, msgtype: str, best_effort: bool) -> None:
        try:
            cls = message_class(msgtype)
        except (ImportError, AttributeError, ValueError):
            self.get_logger().error(f"topic {resolved}: cannot import message type {msgtype!r}")
            self._wanted[name] = None
            return
        qos = QoSProfile(
            history=HistoryPolicy.KEEP_LAST,
            depth=SUBSCRIPTION_DEPTH,
            reliability=ReliabilityPolicy.BEST_EFFORT if best_effort else ReliabilityPolicy.RELIABLE,
            durability=DurabilityPolicy.VOLATILE,
        )
        offer = self.recorder.offer
        clock = self.get_clock()

        def callback(data: bytes, _topic: str = resolved) -> None:
            offer(_topic, clock.now().nanoseconds, data)

        note_lost = self.recorder.note_lost

        def on_lost(info: Any, _topic: str = resolved) -> None:
            note_lost(_topic, int(info.total_count_change))

        # No QoS overrides here: the recorder matches each publisher's offered reliability and
        # re-creates the subscription when it changes; a read-only override would pin it.
        self._subs[resolved] = self.create_subscription(
            cls,
            resolved,
            callback,
            qos,
            raw=True,
            callback_group=self._sub_group,
            event_callbacks=SubscriptionEventCallbacks(message_lost=on_lost),
        )
        self._names[name] = resolved
        self._types[resolved] = msgtype
        self._best_effort[resolved] = best_effort

    def topic_specs(self) -> list[TopicSpec]:
        """Every subscribed topic with its publishers' offered QoS, for a new episode."""
        specs = []
        for resolved, msgtype in sorted(self._types.items()):
            qos = tuple(to_bag_qos(p.qos_profile) for p in self.get_publishers_info_by_topic(resolved))
            specs.append(TopicSpec(resolved, msgtype, qos))
        return specs

    # -- diagnostics -------------------------------------------------------------------------
    def _cpu_fraction(self) -> float | None:
        """CPU time of this process (all threads) per wall second since the last call."""
        now, cpu = time.monotonic(), time.process_time()
        t0, c0 = self._cpu_mark
        self._cpu_mark = (now, cpu)
        return (cpu - c0) / (now - t0) if now > t0 else None

    def _publish_diagnostics(self) -> None:
        level, message, values = diagnostic_values(self.recorder.stats(), self._cpu_fraction())
        values["requests_refused"] = str(sum(self.refused.values()))
        for what, n in sorted(self.refused.items()):
            values[f"refused {what}"] = str(n)
        values["session"] = str(self.recorder.session_dir)
        values["storage"] = self.config.storage
        self._diag_pub.publish(
            diagnostic_array(
                f"{self.get_name()}: recording",
                level,
                message,
                values,
                self.get_clock().now().to_msg(),
                hardware_id=str(self.recorder.session_dir),
            )
        )

    # -- services ----------------------------------------------------------------------------
    def _on_start(self, request: StartEpisode.Request, response: StartEpisode.Response) -> StartEpisode.Response:
        try:
            index, path = self.recorder.start_episode(
                self.topic_specs(), task=request.task, operator=request.operator_name, notes=request.notes
            )
        except TeachError as err:
            response.success, response.message = False, str(err)
            self._refuse("start_episode", err)
            return response
        response.success, response.episode_index, response.bag_path = True, index, str(path)
        response.message = f"recording episode {index} to {path}"
        self.get_logger().info(response.message)
        return response

    def _on_stop(self, request: StopEpisode.Request, response: StopEpisode.Response) -> StopEpisode.Response:
        try:
            result = self.recorder.stop_episode(success=bool(request.success_label), notes=request.notes)
        except TeachError as err:
            response.success, response.message = False, str(err)
            self._refuse("stop_episode", err)
            return response
        response.episode_index, response.bag_path = result.index, str(result.path)
        response.message_count, response.dropped_count = result.message_count, result.dropped_count
        response.success = not result.error
        counts = ", ".join(f"{t}={n}" for t, n in sorted(result.counts.items()))
        lost = sum(result.lost.values())
        response.message = result.error or (
            f"episode {result.index}: {result.message_count} messages ({counts}), "
            f"{result.dropped_count} dropped" + (f", {lost} lost in DDS {result.lost}" if lost else "")
        )
        if result.error:
            self.get_logger().error(f"stop_episode: {result.error}")
        elif result.dropped_count or result.lost:
            self.get_logger().warn(f"{response.message}: dropped per topic {result.dropped}")
        else:
            self.get_logger().info(response.message)
        return response

    def _on_discard(self, _request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        try:
            result = self.recorder.discard_episode()
        except TeachError as err:
            response.success, response.message = False, str(err)
            self._refuse("discard_episode", err)
            return response
        response.success = True
        response.message = f"episode {result.index} discarded"
        self.get_logger().info(response.message)
        return response

    def _refuse(self, what: str, err: TeachError) -> None:
        """Count a refused request (``/diagnostics``) and log it, throttled per service."""
        self.refused[what] += 1
        text = f"{what} refused ({self.refused[what]} so far): {err}"
        if what == "start_episode":  # one call site per service: rclpy throttles per site
            self.get_logger().error(text, throttle_duration_sec=5.0)
        elif what == "stop_episode":
            self.get_logger().warning(text, throttle_duration_sec=5.0)
        else:
            self.get_logger().warning(text, throttle_duration_sec=5.0)

    def finalise(self) -> None:
        """Close the open episode (success "unknown"), if any."""
        result = self.recorder.close()
        if result is not None:
            print(
                f"[recorder] finalised episode {result.index} on shutdown: "
                f"{result.message_count} messages, {result.dropped_count} dropped",
                flush=True,
            )

    def destroy_node(self) -> None:
        self.finalise()  # SIGINT/SIGTERM/shutdown: the open episode is closed readable first
        super().destroy_node()


def main(args: list[str] | None = None) -> int:
    # One thread: rclpy's MultiThreadedExecutor costs about twice the CPU and lost joint
    # states under load in bench_teach; rclpy.experimental.EventsExecutor never answered
    # the episode services (rclpy 7.1.6).  Episode control blocks the executor only for
    # the writer thread's hand-over (ms), while recording is off.
    return run_node(RecorderNode, args, executor=SingleThreadedExecutor)


if __name__ == "__main__":
    raise SystemExit(main())
