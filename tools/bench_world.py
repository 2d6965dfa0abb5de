#!/usr/bin/env python3
"""Benchmark the simulated world: kinematics, soil steps, camera, LiDAR and elevation maps (one core).

Run: tools/run.sh python tools/bench_world.py [--seconds 1.0]
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable

import cv2
import numpy as np

from exact.machine import ExcavatorParams, forward_kinematics, inverse_kinematics
from exact.machine.motion import joint_path, tip_line_path, tip_path_to
from exact.world import Camera, CameraConfig, ElevationMapper, Lidar, Worksite

DT = 0.1


def rate(fn: Callable[[], object], seconds: float, min_calls: int = 3) -> float:
    """Calls per second of ``fn`` over about ``seconds``."""
    fn()  # warm up (caches)
    n, t0 = 0, time.perf_counter()
    while n < min_calls or time.perf_counter() - t0 < seconds:
        fn()
        n += 1
    return n / (time.perf_counter() - t0)


def dig_dump_path(p: ExcavatorParams) -> np.ndarray:
    """One scripted dig-carry-dump-return cycle (joint positions every DT)."""
    q = np.array(p.rest_pose)
    segs = []
    for kind, tip, pitch in (('to', (7.9, 0.0, 0.8), -1.6), ('to', (7.9, 0.0, -0.3), -1.8),
                             ('line', (5.9, 0.0, -0.3), -2.3), ('to', (5.9, 0.0, 0.2), -3.0),
                             ('to', (5.9, 0.0, 2.6), -3.0), ('to', (0.0, 6.5, 2.6), -3.0),
                             ('to', (0.0, 6.5, 2.6), 0.0)):
        seg = (tip_line_path(p, q, tip, pitch, DT, tip_speed=0.6) if kind == 'line'
               else tip_path_to(p, q, tip, pitch, DT))
        segs.append(seg)
        q = seg[-1]
    segs.append(np.repeat(q[None, :], 15, axis=0))
    segs.append(joint_path(p, q, np.array(p.rest_pose), DT))
    return np.concatenate(segs)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--seconds', type=float, default=1.0, help='time per measurement [s]')
    ap.add_argument('--threads', type=int, default=1, help='cv2 threads (1: one core)')
    args = ap.parse_args()
    cv2.setNumThreads(args.threads)
    p = ExcavatorParams()
    q = np.array(p.rest_pose)
    print(f'{"item":44s} {"rate":>12s}')

    def show(name: str, r: float, unit: str) -> None:
        print(f'{name:44s} {r:12.1f} {unit}')

    show('FK, one pose', rate(lambda: forward_kinematics(p, q), args.seconds), '/s')
    qs = np.tile(q, (1000, 1))
    show('FK, 1000 poses per call', 1000 * rate(lambda: forward_kinematics(p, qs), args.seconds), 'poses/s')
    tip = forward_kinematics(p, q)[4]
    show('IK, one pose', rate(lambda: inverse_kinematics(p, tip, -2.6), args.seconds), '/s')

    path = dig_dump_path(p)
    site = Worksite(p)

    def cycle() -> None:
        site.reset()
        for qq in path:
            site.step(qq, DT)

    cyc = rate(cycle, args.seconds, min_calls=2)
    show(f'soil step (+FK), dig-dump cycle of {len(path)}', cyc * len(path), 'steps/s')
    air = joint_path(p, q, np.array([1.0, 0.6, 1.3, 1.5]), DT)
    i = [0]

    def air_step() -> None:
        site.step(air[i[0] % len(air)], DT)
        i[0] += 1

    site.reset()
    show('soil step (+FK), bucket in the air', rate(air_step, args.seconds), 'steps/s')

    site.reset()
    for qq in path[:60]:  # mid-dig: a trench, soil in the bucket
        site.step(qq, DT)
    qv = path[59]
    for w, h in ((640, 480), (160, 120)):
        cam = Camera(p, CameraConfig(width=w, height=h))

        def frame(cam: Camera = cam) -> None:
            site.terrain.revision += 1  # as in a running simulation: the colour map is rebuilt
            cam.render(site.terrain, qv, site.soil.payload)

        show(f'camera {h}x{w}', rate(frame, args.seconds), 'frames/s')

    lidar = Lidar(p)
    show(f'LiDAR {lidar.config.channels}x{lidar.config.azimuth_samples} beams',
         rate(lambda: lidar.scan(site.terrain, qv, payload=site.soil.payload), args.seconds), 'scans/s')
    scan = lidar.scan(site.terrain, qv, payload=site.soil.payload)
    pts = scan.world_points()
    mapper = ElevationMapper(site.zones)
    show(f'elevation grids + 2 crops 480x640 ({len(pts)} pts)', rate(lambda: mapper.images(pts), args.seconds),
         '/s')


if __name__ == '__main__':
    main()
