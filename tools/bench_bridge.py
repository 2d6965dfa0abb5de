#!/usr/bin/env python3
"""Benchmark the valve bridge core: safety submit/tick, codec encode/decode, a full step on a virtual bus.

Usage: tools/run.sh python tools/bench_bridge.py [--n 20000]
Prints microseconds per call; the bridge needs one step per 10 ms cycle, so anything far below 10,000 us
leaves the cycle to the rest of the node.
"""

from __future__ import annotations

import argparse
import time
import uuid

import can

from exact.bridge import SafetyConfig, SafetyStateMachine, ValveBridge, ValveCodec
from exact.constants import NEUTRAL


def _per_call(fn, n: int) -> float:
    t = time.perf_counter()
    for i in range(n):
        fn(i)
    return (time.perf_counter() - t) / n * 1e6


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--n', type=int, default=20000, help='calls per measurement')
    n = parser.parse_args().n
    cfg = SafetyConfig()
    sm = SafetyStateMachine(cfg)
    sm.arm(0.0)
    dt = cfg.control_period_s
    results = {}
    results['safety.submit'] = _per_call(lambda i: sm.submit([NEUTRAL + i % 5000] * 4, i * dt, i * dt), n)
    sm2 = SafetyStateMachine(cfg)
    sm2.arm(0.0)

    def tick(i: int) -> None:
        if i % 10 == 0:
            sm2.submit([NEUTRAL + (i * 37) % 6000] * 4, i * dt, i * dt)
        sm2.tick(i * dt)

    results['safety.tick (+1 submit per 10)'] = _per_call(tick, n)
    codec = ValveCodec(check_counter=False)
    results['codec.encode_valve'] = _per_call(lambda i: codec.encode_valve((i % 16381, 8190, 0, 16380), i % 16), n)
    msg = codec.encode_valve((1, 8190, 0, 16380), 3)
    results['codec.decode'] = _per_call(lambda i: codec.decode(msg), n)
    channel = f'bench-{uuid.uuid4().hex}'
    with can.Bus(interface='virtual', channel=channel) as tx, can.Bus(interface='virtual', channel=channel) as rx:
        bridge = ValveBridge(cfg)
        bridge.arm(0.0)

        def step(i: int) -> None:
            if i % 10 == 0:
                bridge.submit([NEUTRAL + (i * 37) % 6000] * 4, i * dt, i * dt)
            bridge.step(i * dt, tx)
            rx.recv(timeout=0.0)

        results['ValveBridge.step + virtual bus send/recv'] = _per_call(step, n)
    for name, us in results.items():
        print(f'{name:45s} {us:8.2f} us/call')


if __name__ == '__main__':
    main()
