"""The live view: the graph's topics served over the Foxglove WebSocket protocol (``foxglove-sdk``), and its layout.

:class:`LiveView` is the core of the ``live_view`` node: it starts Foxglove's WebSocket server on a loopback
address (127.0.0.1 by default; any other address is refused: nothing of the graph leaves the machine), advertises
one channel per ROS topic with the ``cdr`` message encoding and the ``ros2msg`` schema of its type (the full
definition with its dependencies, as foxglove_bridge sends it: the Foxglove app decodes it natively), and relays
each message's serialised bytes untouched. Latched topics (``/tf_static``, ``/robot_description``) keep their last
message and resend it when a client subscribes, so a client connecting late still sees the URDF and the static
transforms.

:func:`layout` builds the Foxglove layout shipped as ``params/foxglove/exact_live.json``: the 3D arm from
``/robot_description`` and TF with the LiDAR cloud, the camera, the elevation maps, valve commands and joints as
plots, the bridge state and ``/diagnostics``.
"""

from __future__ import annotations

import ipaddress
import json
import threading
from pathlib import Path

from exact.data import schema
from exact.data.msgdefs import typestore

LOOPBACK = '127.0.0.1'
#: Foxglove layout shipped with ExACT (relative to params/)
LAYOUT_FILE = 'foxglove/exact_live.json'
ROBOT_DESCRIPTION = '/robot_description'
DIAGNOSTICS = '/diagnostics'
BRIDGE_STATUS = '/can_bridge/status'
PREPROCESSED = '/camera/front/preprocessed'
#: Topics the live view relays by default (those of the demo graph and the frames)
DEFAULT_TOPICS: tuple[str, ...] = (
    *schema.TOPICS, schema.TF, schema.TF_STATIC, ROBOT_DESCRIPTION, schema.CAMERA_INFO, PREPROCESSED,
    DIAGNOSTICS, BRIDGE_STATUS, '/exact/action_chunk')
LATCHED_TOPICS = frozenset({schema.TF_STATIC, ROBOT_DESCRIPTION})


def check_loopback(host: str) -> str:
    """``host`` if it is a loopback address (127.0.0.0/8, ::1, 'localhost'); ValueError otherwise."""
    if host == 'localhost':
        return host
    try:
        ok = ipaddress.ip_address(host).is_loopback
    except ValueError:
        ok = False
    if not ok:
        raise ValueError(f'host {host!r}: the live view binds only a loopback address (127.0.0.1, ::1, localhost); '
                         'reach it from elsewhere through an SSH tunnel')
    return host


def ros2msg_schema(msgtype: str) -> bytes:
    """The ``ros2msg`` schema of ``msgtype`` ('pkg/msg/Type'): its definition and its dependencies' (ValueError if
    the type is unknown)."""
    from rosbags.typesys import TypesysError

    try:
        text, _ = typestore().generate_msgdef(msgtype, ros_version=2)
    except (KeyError, TypesysError) as exc:
        raise ValueError(f'message type {msgtype!r} is not known to the typestore') from exc
    return text.encode()


class LiveView:
    """A Foxglove WebSocket server relaying serialised ROS messages; ``add_topic`` then ``log`` per message."""

    def __init__(self, host: str = LOOPBACK, port: int = 8765, name: str = 'ExACT live view') -> None:
        import foxglove
        from foxglove.websocket import ServerListener

        class Listener(ServerListener):  # the protocol's defaults for every other callback
            def on_subscribe(listener, client, channel) -> None:  # noqa: N805
                """A new subscriber of a latched topic gets its last message."""
                if channel.topic in LATCHED_TOPICS:
                    self.resend_latched(channel.topic)

        self._fx = foxglove
        self.context = foxglove.Context()
        self._channels: dict[str, object] = {}
        self._latched: dict[str, tuple[bytes, int]] = {}
        self._lock = threading.Lock()
        self.messages = 0
        self.server = foxglove.start_server(name=name, host=check_loopback(host), port=int(port),
                                            context=self.context, server_listener=Listener())
        self.host = host

    @property
    def port(self) -> int:
        return self.server.port

    @property
    def topics(self) -> dict[str, str]:
        return {t: c.schema_name() for t, c in self._channels.items()}

    def add_topic(self, topic: str, msgtype: str) -> None:
        """Advertise ``topic`` with type ``msgtype`` ('pkg/msg/Type'); ValueError if the type is unknown."""
        if topic in self._channels:
            return
        schema_ = self._fx.Schema(name=msgtype, encoding='ros2msg', data=ros2msg_schema(msgtype))
        self._channels[topic] = self._fx.Channel(topic, schema=schema_, message_encoding='cdr', context=self.context)

    def log(self, topic: str, data: bytes, log_time_ns: int) -> None:
        """Relay one serialised (CDR) message of an added topic."""
        if topic in LATCHED_TOPICS:
            with self._lock:
                self._latched[topic] = (bytes(data), int(log_time_ns))
        self._channels[topic].log(bytes(data), log_time=int(log_time_ns))
        self.messages += 1

    def resend_latched(self, topic: str) -> None:
        with self._lock:
            last = self._latched.get(topic)
        if last is not None:
            self._channels[topic].log(last[0], log_time=last[1])

    def close(self) -> None:
        self.server.stop()


# ------------------------------------------------------------------------------------------------------- layout
def layout() -> dict:
    """The Foxglove layout of the live view (a dict of the app's layout JSON)."""
    import foxglove.layouts as fl

    def plot(title: str, topic: str, fields: list[tuple[str, str]]):
        return fl.PlotPanel(title=title, config=fl.PlotConfig(
            paths=[fl.PlotSeries(value=f'{topic}.{f}', label=label) for f, label in fields]))

    joints = [(f'position[{i}]', name) for i, name in enumerate(('swing', 'boom', 'stick', 'bucket'))]
    valves = [(f, f) for f in ('swing', 'boom', 'stick', 'bucket')]
    three_d = fl.ThreeDeePanel(title='arm, LiDAR', config=fl.ThreeDeeConfig(
        follow_tf=schema.FRAME_BASE,
        topics={schema.LIDAR_POINTS: fl.BaseRendererPointCloudTopicSettings(visible=True)},
        layers={'urdf': fl.BaseRendererUrdfLayerSettings(layer_id='foxglove.Urdf', source_type='topic',
                                                         topic=ROBOT_DESCRIPTION, visible=True),
                'grid': fl.BaseRendererGridLayerSettings(layer_id='foxglove.Grid', visible=True)}))
    images = fl.SplitContainer(direction='column', items=[
        fl.SplitItem(content=fl.ImagePanel(title='camera', config=fl.ImageConfig(
            image_mode=fl.ImageModeConfig(image_topic=schema.CAMERA_FRONT, calibration_topic=schema.CAMERA_INFO)))),
        fl.SplitItem(content=fl.ImagePanel(title='dig zone', config=fl.ImageConfig(
            image_mode=fl.ImageModeConfig(image_topic=schema.ELEVATION_DIG)))),
        fl.SplitItem(content=fl.ImagePanel(title='dump zone', config=fl.ImageConfig(
            image_mode=fl.ImageModeConfig(image_topic=schema.ELEVATION_DUMP))))])
    plots = fl.SplitContainer(direction='column', items=[
        fl.SplitItem(content=plot('valve commands [counts]', schema.VALVE_CMD, valves)),
        fl.SplitItem(content=plot('joints [rad]', schema.JOINT_STATES, joints)),
        fl.SplitItem(content=fl.StateTransitionsPanel(title='bridge state', config=fl.StateTransitionsConfig(
            paths=[fl.StateTransitionsSeries(value=f'{BRIDGE_STATUS}.state', label='state')]))),
        fl.SplitItem(content=fl.DiagnosticsSummaryPanel(title='diagnostics', config=fl.DiagnosticsSummaryConfig(
            topic_to_render=DIAGNOSTICS)))])
    root = fl.Layout(content=fl.SplitContainer(direction='row', items=[
        fl.SplitItem(content=three_d, proportion=2.0), fl.SplitItem(content=images), fl.SplitItem(content=plots)]))
    return json.loads(root.to_json())


def write_layout(path: str | Path) -> Path:
    """Write :func:`layout` as JSON to ``path``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(layout(), indent=2, sort_keys=True) + '\n')
    return path
