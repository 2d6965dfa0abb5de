"""Latency from a joint-state publication to the CAN frame carrying the policy's answer, over DDS. Prints numbers.

    tools/run.sh python tools/bench_e2e.py [--checkpoint FILE] [--steps 200]

In one process (the python-can virtual bus links threads of one process): act_policy (cpu config, or the given
checkpoint) and can_bridge (virtual bus, armed). A sensor node publishes joint states and camera images at 10 Hz;
act_policy runs on its own 10 Hz control timer as on the machine, so the latency includes the wait for the next
control tick (0-100 ms, a fixed phase during one run) on top of DDS, inference and the bridge's 10 ms tick; a peer
bus reads the frames. For each joint state the latency is measured to the first CAN frame whose values equal the
ValveCommand act_policy published after it (the bridge's envelope and slew ramp are opened so values pass unchanged).
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
import uuid
from pathlib import Path

os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
os.environ.setdefault('ROS_DOMAIN_ID', str(120 + os.getpid() % 50))

import can  # noqa: E402
import numpy as np  # noqa: E402
import rclpy  # noqa: E402
from rclpy.context import Context  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from sensor_msgs.msg import Image, JointState  # noqa: E402

from exact.bridge.codec import ValveCodec  # noqa: E402
from exact_msgs.msg import ValveCommand  # noqa: E402
from exact_ros.convert import joint_state_msg, to_time  # noqa: E402
from exact_ros.nodes.act_policy import ActPolicy  # noqa: E402
from exact_ros.nodes.can_bridge import CanBridge  # noqa: E402


def cpu_checkpoint(path: Path) -> Path:
    """An untrained checkpoint of params/policy/cpu.yaml (latency does not depend on the weights)."""
    import torch

    from exact.constants import NEUTRAL
    from exact.policy.checkpoint import save_checkpoint
    from exact.policy.config import load_policy_config
    from exact.policy.model.act import build_act
    from exact.policy.normalize import Normalizer

    torch.manual_seed(0)
    cfg = load_policy_config(Path(__file__).resolve().parents[1] / 'params/policy/cpu.yaml')
    rng = np.random.default_rng(0)
    norm = Normalizer.fit([rng.normal(size=(50, 4))], [NEUTRAL + 1500 * rng.normal(size=(50, 4))])
    save_checkpoint(path, build_act(cfg), norm, extra={'task': 'reach'})
    return path


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--checkpoint', default=None)
    ap.add_argument('--steps', type=int, default=200)
    ap.add_argument('--trigger', choices=('timer', 'joints'), default='timer',
                    help="act_policy's trigger: its own 10 Hz timer (default) or each joint state")
    args = ap.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix='exact-bench-'))
    ckpt = Path(args.checkpoint) if args.checkpoint else cpu_checkpoint(tmp / 'cpu.pt')
    channel = f'bench_{uuid.uuid4().hex[:8]}'
    ctx = Context()
    rclpy.init(context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    bridge = CanBridge(context=ctx, parameter_overrides=[
        Parameter('can_interface', value='virtual'), Parameter('can_channel', value=channel),
        Parameter('auto_arm', value=True), Parameter('slew_rate', value=[1e7] * 4),
        Parameter('envelope_min', value=[0] * 4), Parameter('envelope_max', value=[16380] * 4)])
    policy = ActPolicy(context=ctx, parameter_overrides=[Parameter('checkpoint', value=str(ckpt)),
                                                          Parameter('rate_hz', value=10.0),
                                                          Parameter('trigger', value=args.trigger)])
    sensors = rclpy.create_node('bench_sensors', context=ctx)
    for n in (bridge, policy, sensors):
        ex.add_node(n)
    bridge.trigger_configure()
    bridge.trigger_activate()
    cfg = policy.runner.config
    js_pub = sensors.create_publisher(JointState, '/excavator/joint_states', 10)
    cam_pub = sensors.create_publisher(Image, '/camera/front/preprocessed', 10)
    bus = can.Bus(interface='virtual', channel=channel, receive_own_messages=False)
    codec = ValveCodec()
    pending: dict[tuple, float] = {}   # valve values -> wall time of the joint state they answer
    sent_js: list[float] = []
    latencies, dds_part = [], []

    def on_cmd(msg: ValveCommand) -> None:
        if sent_js:
            pending[(msg.swing, msg.boom, msg.stick, msg.bucket)] = sent_js[-1]
            dds_part.append(time.perf_counter() - sent_js[-1])

    sensors.create_subscription(ValveCommand, '/excavator/valve_cmd', on_cmd, 10)
    img = np.random.default_rng(1).integers(0, 255, (cfg.image_height, cfg.image_width, 3), dtype=np.uint8)
    rng = np.random.default_rng(2)
    while js_pub.get_subscription_count() == 0 or cam_pub.get_subscription_count() == 0:
        ex.spin_once(timeout_sec=0.05)
    t_next = time.perf_counter()
    step = 0
    while step < args.steps:
        now_wall = time.perf_counter()
        if now_wall >= t_next:
            stamp = sensors.get_clock().now().nanoseconds * 1e-9
            q = rng.normal(0.0, 0.3, 4) + np.array([0.0, 0.3, 1.4, 0.8])
            js_pub.publish(joint_state_msg(q, stamp))
            m = Image(height=cfg.image_height, width=cfg.image_width, encoding='rgb8', step=3 * cfg.image_width,
                      data=img.tobytes())
            m.header.stamp = to_time(stamp)
            cam_pub.publish(m)
            sent_js.append(time.perf_counter())
            t_next += 0.1
            step += 1
        ex.spin_once(timeout_sec=0.002)
        while (f := bus.recv(timeout=0.0)) is not None:
            d = codec.decode(f)
            if d is not None and getattr(d, 'kind', '') == 'valve':
                key = tuple(int(v) for v in d.values)
                if key in pending:
                    latencies.append(time.perf_counter() - pending.pop(key))
    bus.shutdown()
    ex.shutdown()
    for n in (sensors, policy, bridge):
        n.destroy_node()
    rclpy.try_shutdown(context=ctx)
    lat = np.asarray(latencies) * 1e3
    dds = np.asarray(dds_part) * 1e3
    pol = np.asarray(policy.step_times) * 1e3
    print(f'trigger {args.trigger}, checkpoint {ckpt} ({cfg.image_height}x{cfg.image_width}, '
          f'streams {list(cfg.image_streams)}), '
          f'{args.steps} joint states at 10 Hz, {len(lat)} matched CAN frames')
    print(f'joint state -> CAN frame: p50 {np.percentile(lat, 50):.1f} ms, p99 {np.percentile(lat, 99):.1f} ms '
          f'= {np.percentile(lat, 50) / 100:.2f} / {np.percentile(lat, 99) / 100:.2f} of the 100 ms control period')
    print(f'  of which joint state -> ValveCommand (DDS + waiting for the policy timer + inference): '
          f'p50 {np.percentile(dds, 50):.1f} ms, p99 {np.percentile(dds, 99):.1f} ms')
    print(f'  policy step (inference + ensembling): p50 {np.percentile(pol, 50):.1f} ms, '
          f'p99 {np.percentile(pol, 99):.1f} ms')


if __name__ == '__main__':
    main()
