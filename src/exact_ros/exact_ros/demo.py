"""The main job: the reach task closed loop over DDS and CAN against the simulated excavator.

    python -m exact_ros.demo [--checkpoint FILE | --retrain] [--seed S] [--max-steps N]

1. A policy: the shipped one (``params/policies/reach_cpu``, an ``exact export`` of the ``cpu.yaml`` reach recipe's
   3 members), one given (an export, a checkpoint or a run directory), or ``--retrain``: 8 reach demonstrations
   generated with the virtual excavator, then ``exact train`` with ``params/policy/cpu.yaml`` (its 3 members,
   about 20 min on 2 idle cores). The policy runs on onnxruntime (``--backend torch``: the reference).
2. The graph ``params/graphs/reach_sim.yaml`` comes up as processes (``exact_ros.bringup``): simulated excavator +
   CAN bridge (virtual bus), camera preprocessor, ACT policy; DDS on loopback only, a domain of its own.
3. This process watches the joint states, valve commands and node status: a progress bar per control step, the
   episode ends when the machine stood still 2 s after moving (the evaluation's rule) or at the step limit; the
   outcome uses the scripted operators' criterion (bucket tip within 0.3 m of the cone top).
4. It prints the outcome and the measured latencies: joint-state stamp -> ValveCommand at the bridge input (DDS
   path through the policy), the policy's step time (p50/p99) and their ratio to the 100 ms control period.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

SHIPPED = 'params/policies/reach_cpu'
#: The demo's start state: a start no demonstration used, one of the shipped policy's 49 successes on seeds
#: 2,000,000-2,000,049 (2,000,001, the earlier default, is its one miss: the tip stopped 0.42 m from the cone).
DEFAULT_SEED = 2_000_000


def ensure_policy(root: Path, args: argparse.Namespace) -> Path:
    if args.checkpoint:
        return Path(args.checkpoint)
    if not args.retrain and (root / SHIPPED / 'policy.json').is_file():
        return root / SHIPPED
    out = root / 'runs' / 'demo'
    print(f'[demo] training a reach policy into {out} (8 demonstrations, params/policy/cpu.yaml: 3 trainings of '
          f'about 6 min, averaged)', flush=True)
    data = out / 'data'
    run = [sys.executable, '-m', 'exact']
    subprocess.run(run + ['generate', '--task', 'reach', '--out', str(data), '--resolution', '96x128',
                          '--overwrite'], check=True)
    subprocess.run(run + ['train', '--task', 'reach', '--data', str(data), '--config', 'params/policy/cpu.yaml',
                          '--out', str(out / 'policy')], check=True, cwd=root)
    return out / 'policy'  # the run directory: act_policy averages its members


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--checkpoint', help='policy checkpoint or run directory, e.g. an exact train --members run '
                    '(default: the shipped one)')
    ap.add_argument('--retrain', action='store_true', help='generate demonstrations and train a policy first')
    ap.add_argument('--seed', type=int, default=DEFAULT_SEED, help='start state (never seen in training; default '
                    f'{DEFAULT_SEED})')
    ap.add_argument('--backend', choices=('onnxruntime', 'torch'), default='onnxruntime', help='act_policy\'s '
                    'inference runtime (default onnxruntime; torch is the reference)')
    ap.add_argument('--max-steps', type=int, default=600, help='step limit (10 Hz)')
    ap.add_argument('--domain', type=int, default=None, help='ROS_DOMAIN_ID (default: 150 + pid % 50)')
    args = ap.parse_args(argv)

    from exact_ros.bringup import Graph, find_root, load_graph

    root = find_root()
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    os.environ['ROS_DOMAIN_ID'] = str(args.domain if args.domain is not None else 150 + os.getpid() % 50)
    ckpt = ensure_policy(root, args).resolve()

    from exact.machine import kinematics
    from exact.operators.criteria import REACH_TOLERANCE
    from exact.operators.tasks import ScriptedOperator
    from exact.policy.checkpoint import CheckpointError, load_checkpoint, run_checkpoints
    from exact.sim.excavator import SimConfig, VirtualExcavator

    try:
        cfg = load_checkpoint(run_checkpoints(ckpt)[0]).config  # a --members run: its members share the inputs
    except (CheckpointError, OSError) as exc:
        print(f'demo: --checkpoint: {exc}', file=sys.stderr)
        return 2
    h, w = cfg.image_height, cfg.image_width
    sim = VirtualExcavator(SimConfig(resolution=(h, w)))
    q0 = ScriptedOperator('reach', sim).start_pose(np.random.default_rng(args.seed))
    cone = sim.terrain.cone
    target = np.array([cone.x, cone.y, sim.terrain.cone_base_z + cone.height])
    overrides = {'machine': {'sim_excavator': {'initial_joints': [float(v) for v in q0], 'resolution': [h, w]}},
                 'camera': {'height': h, 'width': w},
                 'policy': {'checkpoint': str(ckpt), 'backend': args.backend}}
    specs = load_graph(root / 'params/graphs/reach_sim.yaml', overrides)
    print(f"[demo] ROS_DOMAIN_ID={os.environ['ROS_DOMAIN_ID']} (discovery LOCALHOST), policy {ckpt}, "
          f'start joints {np.round(q0, 3).tolist()}', flush=True)
    log_dir = root / 'log' / 'demo'
    log_dir.mkdir(parents=True, exist_ok=True)
    with Graph(specs, echo=False, log_dir=log_dir) as graph:
        result = watch(graph, sim.machine, target, args.max_steps, kinematics)
    tip_err = float(np.linalg.norm(result['tip'] - target)) if result['tip'] is not None else float('nan')
    ok = tip_err <= REACH_TOLERANCE
    print(f"\n[demo] outcome: {'SUCCESS' if ok else 'FAILURE'}: bucket tip {tip_err:.2f} m from the cone top "
          f"(<= {REACH_TOLERANCE}) after {result['steps']} steps, ended by {result['reason']}")
    lat = np.asarray(result['latency'])
    if len(lat):
        p50, p99 = np.percentile(lat, [50, 99]) * 1e3
        print(f'[demo] joint state -> valve command at the bridge (DDS through the policy): p50 {p50:.1f} ms, '
              f'p99 {p99:.1f} ms = {p50 / 100:.2f} / {p99 / 100:.2f} of the 100 ms period')
    if result['policy']:
        d = result['policy']
        print(f"[demo] policy step (inference + ensembling, {d.get('backend')}): p50 {d.get('step_ms_p50')} ms, "
              f"p99 {d.get('step_ms_p99')} ms; stale steps {d.get('stale_steps')}, "
              f"deadline overruns {d.get('deadline_overruns')}")
    print(f'[demo] node logs in {log_dir}')
    return 0 if result['reason'] != 'error' else 1


def watch(graph, machine, target, max_steps, kinematics) -> dict:
    """Follow the episode over DDS from this process; returns steps, reason, final tip, latencies."""
    import rclpy
    from diagnostic_msgs.msg import DiagnosticStatus
    from rclpy.qos import qos_profile_sensor_data
    from sensor_msgs.msg import JointState
    from tqdm import tqdm

    from exact_msgs.msg import ValveCommand
    from exact_ros.convert import from_time, joint_positions
    from exact_ros.node_main import try_shutdown

    rclpy.init()
    node = rclpy.create_node('exact_demo_monitor')
    state = {'joints': [], 'stamps': [], 'latency': [], 'policy': {}, 'last_js_stamp': None}

    def on_js(msg):
        state['joints'].append(joint_positions(msg))
        state['stamps'].append(from_time(msg.header.stamp))
        state['last_js_stamp'] = from_time(msg.header.stamp)

    def on_cmd(msg):
        if state['last_js_stamp'] is not None and [msg.swing, msg.boom, msg.stick, msg.bucket] != [8190] * 4:
            state['latency'].append(node.get_clock().now().nanoseconds * 1e-9 - state['last_js_stamp'])

    def on_status(msg):
        state['policy'] = {kv.key: kv.value for kv in msg.values}

    node.create_subscription(JointState, '/excavator/joint_states', on_js, qos_profile_sensor_data)
    node.create_subscription(ValveCommand, '/excavator/valve_cmd', on_cmd, 10)
    node.create_subscription(DiagnosticStatus, '/act_policy/status', on_status, 10)
    bar = tqdm(total=max_steps, desc='reach closed loop', unit='step')
    reason, still, moved = 'step_limit', 0, False
    t_start = time.monotonic()
    try:
        while True:
            rclpy.spin_once(node, timeout_sec=0.05)
            n = len(state['joints'])
            if n > bar.n:
                bar.update(n - bar.n)
                if n >= 2:
                    qd = np.max(np.abs(state['joints'][-1] - state['joints'][-2])) / 0.1
                    if qd >= 0.02:
                        moved, still = True, 0
                    else:
                        still += 1
                    tip = kinematics.bucket_tip(machine, state['joints'][-1])
                    bar.set_postfix(tip_to_cone=f'{np.linalg.norm(tip - target):.2f} m')
                if moved and still >= 20:
                    reason = 'still'
                    break
                if n >= max_steps:
                    break
            if graph.dead():
                reason = 'error'
                print(f'\n[demo] a process died: {graph.dead()}; see the node logs', flush=True)
                break
            if n == 0 and time.monotonic() - t_start > 120:
                reason = 'error'
                print('\n[demo] no joint states after 120 s; see the node logs', flush=True)
                break
    finally:
        bar.close()
        node.destroy_node()
        try_shutdown()
    tip = kinematics.bucket_tip(machine, state['joints'][-1]) if state['joints'] else None
    return {'steps': len(state['joints']), 'reason': reason, 'tip': tip, 'latency': state['latency'],
            'policy': state['policy']}


if __name__ == '__main__':
    raise SystemExit(main())
