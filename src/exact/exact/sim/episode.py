"""Run one episode of a task on the virtual excavator, optionally recording it as a bag in the schema."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from exact.data import bagio, schema
from exact.operators.criteria import Outcome, evaluate
from exact.operators.tasks import ScriptedOperator
from exact.sim.excavator import VirtualExcavator

#: safety net: no episode runs longer than this [steps]
MAX_STEPS = {'reach': 600, 'dig_dump': 1000, 'dig_dump_return': 1100}


@dataclass
class EpisodeLog:
    """Arrays of an episode (what the bag holds, without the images)."""

    t: np.ndarray
    joints: np.ndarray  #: measured (4,) per step [rad]
    valve: np.ndarray  #: valve command per step [counts]
    joint_target: np.ndarray | None
    tip: np.ndarray  #: true bucket tip per step (3,) [m]
    payload: np.ndarray  #: [m^3]
    outcome: Outcome
    phases: list[str] = field(default_factory=list)


def run_episode(task: str, sim: VirtualExcavator, operator: ScriptedOperator, rng: np.random.Generator,
                bag: str | Path | None = None, render: bool = True, t0: float = 1_700_000_000.0,
                on_step: Callable[[int], None] | None = None, jpeg_quality: int = 90,
                lidar_every: int = 10) -> EpisodeLog:
    """One episode of ``task`` driven by ``operator``; writes ``bag`` (one bag, schema topics) if given.

    The dig tasks record the dig/dump elevation images every step (built from a LiDAR scan each step); the
    raw point cloud goes into the bag every ``lidar_every`` steps (default 1 Hz; 0 = never) to keep bags small.

    Each step k at time t = t0 + k * dt: read the sensors, let the operator decide, record what was measured and
    commanded with header stamp t, then apply the command for one period.
    """
    sim.reset(operator.start_pose(rng), t0=0.0, seed=int(rng.integers(2**31)))
    operator.reset(rng)
    start_tip = operator.start_tip.copy()
    dt = sim.config.dt
    writer = bagio.BagWriter(bag) if bag is not None else None
    ts, js, vs, jt, tips, pls, phases = [], [], [], [], [], [], []
    try:
        for k in range(MAX_STEPS[task]):
            t = t0 + k * dt
            q_meas = sim.measure_joints()
            act = operator.act(q_meas)
            valve = act['valve']
            ts.append(t)
            js.append(q_meas)
            vs.append(valve)
            tips.append(sim.tip())
            pls.append(sim.payload)
            phases.append(operator.phase)
            if act['joint_target'] is not None:
                jt.append(act['joint_target'])
            if writer is not None:
                writer.write(schema.JOINT_STATES, bagio.make_joint_state(t, q_meas, sim.qdot))
                writer.write(schema.VALVE_CMD, bagio.make_valve_command(t, valve))
                writer.write(schema.OIL_TEMPERATURE, bagio.make_temperature(t, sim.oil_temperature))
                if operator.mode == 'valve':
                    writer.write(schema.RC_VALVE_CMD, bagio.make_valve_command(t, valve))
                else:
                    writer.write(schema.JOINT_TARGET, bagio.make_joint_state(t, act['joint_target']))
                if render:
                    digs = task != 'reach'
                    record_lidar = lidar_every > 0 and k % lidar_every == 0
                    obs = sim.observe(camera=True, lidar=digs or record_lidar)
                    writer.write(schema.CAMERA_FRONT, bagio.make_compressed_image(t, obs.camera,
                                                                                  quality=jpeg_quality))
                    if record_lidar:
                        writer.write(schema.LIDAR_POINTS, bagio.make_point_cloud(t, obs.lidar.points))
                    if digs:
                        writer.write(schema.ELEVATION_DIG, bagio.make_image(t, obs.elevation['dig']))
                        writer.write(schema.ELEVATION_DUMP, bagio.make_image(t, obs.elevation['dump']))
            sim.step(valve)
            if on_step is not None:
                on_step(k)
            if operator.done:
                break
    finally:
        if writer is not None:
            writer.close()
    outcome = evaluate(task, sim, start_tip, len(ts))
    return EpisodeLog(np.array(ts), np.array(js), np.array(vs), np.array(jt) if jt else None, np.array(tips),
                      np.array(pls), outcome, phases)
