"""act_policy: the ACT policy on the machine's inputs at 10 Hz (a thin wrapper of exact.policy and exact.control).

Inputs: joint states (``joints_topic``), the preprocessed camera image and, for the dig tasks, the dig/dump
elevation images (sensor_msgs/Image rgb8/bgr8 or CompressedImage of the checkpoint's size; another size is
resized only with ``resize_images``). Each message is validated on arrival (``exact.control.inputs``): a NaN/inf,
short or unnamed joint state, an empty, undecodable, non-RGB or wrongly sized image is refused, counted by reason
(``refused_<reason>`` in ``~/status``) and marks its input bad until a good one arrives. Every control period the
node checks that each input the checkpoint needs is fresh (header stamp within ``max_age_*`` of the node clock)
and not bad, runs inference and temporal ensembling (``exact.policy.inference.PolicyRunner``; several
comma-separated checkpoints run as one ``PolicyAverage``; ``execution`` as ``exact eval --execution``) and
publishes a ValveCommand (valve tasks) or a JointState of joint targets (joint task), plus the ActionChunk.
Stale or bad inputs, and inference that raises (``step_errors``), give the hold action (neutral valves / the last
good measured joints) at once instead and reset the ensembler; the node never exits on an input. Counted in
``~/status`` (diagnostic_msgs, WARN while an input is bad) with steps that overran the control period.
"""

from __future__ import annotations

import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import CompressedImage, Image, JointState

from exact.control.guard import GuardConfig, InputGuard, safe_action
from exact.control.inputs import InputRefused, RefusalLog, check_joints, decode_checked
from exact.machine.params import load_excavator
from exact.policy.execution import parse_execution
from exact.policy.export import load_policy
from exact_msgs.msg import ActionChunk, ValveCommand
from exact_ros.convert import from_time, joint_state_msg, to_time, valve_msg
from exact_ros.node_main import run_node

#: (name, default, description with units, read_only)
PARAMETERS: tuple[tuple[str, object, str, bool], ...] = (
    ('checkpoint', '', 'policy checkpoint (.pt) or run directory written by exact train; several (comma-separated) '
     'or a run of --members: their chunks averaged as one policy (PolicyAverage)', True),
    ('rate_hz', 10.0, 'control rate (0, 100] [Hz]; the checkpoint was trained at 10 Hz', True),
    ('execution', '', "how chunks are executed, an exact eval --execution spec: 'ensemble:m=-0.2', 'off', "
     "'horizon:h=5'; '' = the (first) checkpoint's temporal_ensemble_mode and _m", True),
    ('max_age_joints', 0.15, 'joint states older than this -> hold action [s]', True),
    ('max_age_images', 0.15, 'images older than this -> hold action [s]', True),
    ('guard_rate_hz', 50.0, 'input-age checks between control steps: a dropout -> hold action at once [Hz]', True),
    ('threads', 1, 'CPU threads for inference (torch and onnxruntime; 1 avoids oversubscribing the cores) [count]',
     True),
    ('backend', 'torch', "inference runtime: 'torch' (eager, the reference) or 'onnxruntime' (an exact export "
     'directory as it is; a checkpoint is exported in memory at start)', True),
    ('autocast', 'auto', "numeric mode of the torch backend: 'auto' (bf16 only where the CPU/GPU has it natively and "
     "it times faster; the choice is logged), 'none' (fp32) or 'bfloat16'", True),
    ('machine_model', '', "fitted valve model (YAML, exact model fit) of the machine: valve commands decoded for "
     "it, the same joint speeds as on the training plant, a drift at neutral (leak) held by the valve "
     "(exact.policy.decoding); '' = the training plant's dead zones", True),
    ('device', 'cpu', "torch device ('cpu', 'cuda', 'cuda:1'); onnxruntime runs on the CPU", True),
    ('trigger', 'timer', "'timer': a step every 1/rate_hz; 'joints': one step per joint state, once every image "
     'stamped at or after it has arrived (lockstep with a simulator, lower latency)', True),
    ('joints_topic', '/excavator/joint_states', 'measured joints (JointState)', True),
    ('camera_topic', '/camera/front/preprocessed', 'front camera image (Image or CompressedImage)', True),
    ('camera_compressed', False, 'camera_topic carries CompressedImage', True),
    ('resize_images', False, "images of another size than the checkpoint's: resized (area) if true, else refused "
     "('image_size': hold action)", True),
    ('dig_topic', '/elevation/dig', 'dig-zone elevation image (Image)', True),
    ('dump_topic', '/elevation/dump', 'dump-zone elevation image (Image)', True),
    ('valve_topic', '/excavator/valve_cmd', 'ValveCommand output (valve tasks)', True),
    ('target_topic', '/excavator/joint_target', 'joint-target output (joint task)', True),
    ('chunk_topic', '/exact/action_chunk', 'ActionChunk output', True),
)


class ActPolicy(Node):
    def __init__(self, **kwargs) -> None:
        super().__init__('act_policy', **kwargs)
        for name, default, text, read_only in PARAMETERS:
            self.declare_parameter(name, default, ParameterDescriptor(description=text, read_only=read_only))
        p = {name: self.get_parameter(name).value for name, *_ in PARAMETERS}
        if not p['checkpoint']:
            raise ValueError('parameter checkpoint: give the policy checkpoint file')
        if p['trigger'] not in ('timer', 'joints'):
            raise ValueError(f"parameter trigger: {p['trigger']!r} is not 'timer' or 'joints'")
        self.trigger = p['trigger']
        for name in ('rate_hz', 'guard_rate_hz'):
            if not 0 < p[name] <= 1000:
                raise ValueError(f'parameter {name}: {p[name]} must lie in (0, 1000] [Hz]')
        import torch

        torch.set_num_threads(max(1, int(p['threads'])))
        self.resize = bool(p['resize_images'])
        self.runner = load_policy(str(p['checkpoint']), str(p['backend']), device=str(p['device']),
                                  resize=self.resize, autocast=str(p['autocast']), threads=int(p['threads']),
                                  machine_model=str(p['machine_model']) or None)
        self.backend = f"{p['backend']}, {self.runner.numerics[0]}"
        cfg = self.runner.config
        try:
            execution = parse_execution(p['execution'] or 'config')
            self.runner.ensembler = execution.build(cfg.chunk_size, cfg.temporal_ensemble_m,
                                                    cfg.temporal_ensemble_mode)
        except ValueError as exc:
            raise ValueError(f"parameter execution: {exc}") from exc
        self.mode = cfg.action_mode
        self.streams = tuple(cfg.image_streams)
        machine = load_excavator()
        self._qmin, self._qmax = np.asarray(machine.joint_min), np.asarray(machine.joint_max)
        ages = {'joints': p['max_age_joints'], **{s: p['max_age_images'] for s in self.streams}}
        self.guard = InputGuard(GuardConfig(max_age=ages))
        self.period = 1.0 / p['rate_hz']
        self.joints: np.ndarray | None = None
        self.images: dict[str, np.ndarray] = {}
        self.refusals = RefusalLog()  # inputs whose last message was refused (bad), counts by reason
        self.counters = {'steps': 0, 'stale_steps': 0, 'held_steps': 0, 'non_finite': 0, 'clamped': 0,
                         'deadline_overruns': 0, 'step_errors': 0}
        self.step_times: list[float] = []
        self.create_subscription(JointState, p['joints_topic'], self._on_joints, qos_profile_sensor_data)
        topics = {'camera': p['camera_topic'], 'dig': p['dig_topic'], 'dump': p['dump_topic']}
        for s in self.streams:
            kind = CompressedImage if s == 'camera' and p['camera_compressed'] else Image
            self.create_subscription(kind, topics[s], self._image_cb(s), qos_profile_sensor_data)
        if self.mode == 'valve':
            self._out = self.create_publisher(ValveCommand, p['valve_topic'], 10)
        else:
            self._out = self.create_publisher(JointState, p['target_topic'], 10)
        self._chunk_pub = self.create_publisher(ActionChunk, p['chunk_topic'], 10)
        self._status_pub = self.create_publisher(DiagnosticStatus, '~/status', 10)
        self._diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self._was_fresh = False
        self._pending: float | None = None  # trigger 'joints': stamp of the joint state waiting for its images
        self._image_stamps: dict[str, float] = {}
        if self.trigger == 'timer':
            self.create_timer(self.period, self._on_control)
        # in both modes: the moment an input goes stale or bad, the hold action (a silent policy is caught too)
        self.create_timer(1.0 / p['guard_rate_hz'], self._on_guard)
        self.create_timer(1.0, self._on_status)
        how = execution.describe(cfg.chunk_size, cfg.temporal_ensemble_m, cfg.temporal_ensemble_mode)
        self.get_logger().info(f"{p['checkpoint']}: {self.mode} actions from {list(self.streams)} + joints, "
                               f"chunk {cfg.chunk_size}, execution {how}, {p['rate_hz']} Hz; backend {p['backend']}, "
                               f'numerics {self.runner.numerics[0]} ({self.runner.numerics[1]}); valve decoding for '
                               f"{p['machine_model'] or 'the training plant'}")

    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _refuse(self, name: str, exc: InputRefused) -> None:
        """A bad message: counted, its input bad; when it just turned bad, the hold action and a status at once."""
        self.get_logger().warning(f'{name} refused: {exc}: hold action', throttle_duration_sec=1.0)
        if self.refusals.refuse(name, exc.reason):
            self._on_guard()
            self._on_status()

    def _accept(self, name: str) -> None:
        if self.refusals.accept(name):
            self._on_status()

    def _on_joints(self, msg: JointState) -> None:
        try:
            self.joints = check_joints(msg.name, msg.position)
        except InputRefused as exc:
            return self._refuse('joints', exc)
        self._accept('joints')
        self.guard.update('joints', from_time(msg.header.stamp))
        if self.trigger == 'joints':
            self._pending = from_time(msg.header.stamp)
            self._try_step()

    def _image_cb(self, stream: str):
        cfg = self.runner.config

        def callback(msg) -> None:
            try:
                self.images[stream] = decode_checked(msg, cfg.image_height, cfg.image_width, self.resize)
            except InputRefused as exc:
                return self._refuse(stream, exc)
            self._accept(stream)
            self.guard.update(stream, from_time(msg.header.stamp))
            self._image_stamps[stream] = from_time(msg.header.stamp)
            self._try_step()
        return callback

    def _try_step(self) -> None:
        """trigger 'joints': step once the images of the pending joint state (same or later stamp) are all in."""
        if self._pending is None:
            return
        if all(self._image_stamps.get(s, -float('inf')) >= self._pending for s in self.streams):
            self._pending = None
            self._on_control()

    def _on_guard(self) -> None:
        """Between control steps: the moment an input goes stale or bad, send the hold action (not a period later)."""
        if self._was_fresh and (self.refusals.bad or not self.guard.check(self._now()).fresh):
            self._on_control()

    def _on_control(self) -> None:
        t0 = time.perf_counter()
        now = self._now()
        check = self.guard.check(now)
        action = chunk = None
        c = self.counters
        if check.fresh and not self.refusals.bad:
            try:
                action, chunk = self.runner.step(self.joints, {s: self.images[s] for s in self.streams})
            except Exception as exc:  # noqa: BLE001 - whatever inference raises: hold, count, keep running
                c['step_errors'] += 1
                self.get_logger().error(f'step failed ({type(exc).__name__}: {exc}): hold action',
                                        throttle_duration_sec=5.0)
                self.runner.reset()
        else:
            c['stale_steps'] += not check.fresh
            if self._was_fresh:
                self.get_logger().warning(f'{self._describe(check)}: hold action', throttle_duration_sec=1.0)
            self.runner.reset()  # a stale or bad gap breaks the chunks' continuity
        self._was_fresh = action is not None
        hold_q = self.joints if self.joints is not None else np.zeros(4)
        out, flags = safe_action(action, self.mode, action is not None, hold_q, self._qmin, self._qmax)
        c['steps'] += 1
        c['held_steps'] += flags.held
        c['non_finite'] += flags.non_finite
        c['clamped'] += flags.clamped
        if self.mode == 'valve':
            self._out.publish(valve_msg(out, now))
        elif self.joints is not None:
            self._out.publish(joint_state_msg(out, now))
        if chunk is not None:
            msg = ActionChunk(mode=ActionChunk.MODE_VALVE if self.mode == 'valve' else ActionChunk.MODE_JOINT,
                              chunk_length=len(chunk), period=float(self.period),
                              values=[float(v) for v in np.asarray(chunk).reshape(-1)],
                              ensembled=[float(v) for v in out], inference_time=float(self.runner.last_forward_s))
            msg.header.stamp = to_time(now)
            self._chunk_pub.publish(msg)
        dt = time.perf_counter() - t0
        self.step_times.append(dt)
        if dt > self.period:
            c['deadline_overruns'] += 1
            self.get_logger().warning(f'step took {1e3 * dt:.1f} ms > {1e3 * self.period:.0f} ms period',
                                      throttle_duration_sec=5.0)

    def _describe(self, check) -> str:
        return check.describe() + (f'; {self.refusals.describe()}' if self.refusals.bad else '')

    def _on_status(self) -> None:
        times = np.asarray(self.step_times[-100:]) * 1e3
        kv = {**{k: str(v) for k, v in {**self.counters, **self.refusals.counters()}.items()},
              'refused_inputs': self.refusals.flags(),
              'step_ms_p50': f'{np.percentile(times, 50):.2f}' if len(times) else 'nan',
              'step_ms_p99': f'{np.percentile(times, 99):.2f}' if len(times) else 'nan', 'backend': self.backend}
        warn = self.refusals.bad or self.counters['deadline_overruns']
        msg = DiagnosticStatus(level=DiagnosticStatus.WARN if warn else DiagnosticStatus.OK, name='act_policy',
                               message=self._describe(self.guard.check(self._now())),
                               values=[KeyValue(key=k, value=v) for k, v in kv.items()])
        self._status_pub.publish(msg)
        msg.name = f'{self.get_name()}: policy'
        msg.hardware_id = 'act_policy'
        array = DiagnosticArray(status=[msg])
        array.header.stamp = to_time(self._now())
        self._diag_pub.publish(array)


def main(args=None) -> int:
    return run_node(ActPolicy, 'act_policy', args, (ValueError, OSError, KeyError))


if __name__ == '__main__':
    raise SystemExit(main())
