"""The three tasks of the paper and their scripted operators.

| task | control | what the operator does |
|---|---|---|
| reach | valve | from a varied start pose: bucket above the traffic cone, then down onto it |
| dig_dump | valve | from above the dig zone: penetrate, drag, curl, lift, swing to the dump zone, dump |
| dig_dump_return | joint targets | dig_dump, then swing back over the dig zone (the return pose) |

An operator plans tip waypoints with inverse kinematics at the start of an episode (varied per episode: dig
point, depth, heights), then follows them. In the valve tasks a :class:`~exact.operators.human.HumanHand`
pushes the levers; in the joint task the operator moves joint-position targets at a human pace and the
:class:`~exact.control.servo.JointTracker` turns them into valve commands through the hydraulics.
Success criteria are in :mod:`exact.operators.criteria` (shared with policy evaluation).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from exact.constants import TASK_ACTION_MODE, TASKS
from exact.control.servo import JointTracker, ValveMap
from exact.machine import kinematics
from exact.operators.criteria import return_tip
from exact.operators.human import HumanConfig, HumanHand

#: action space of each task (``exact.constants.TASK_ACTION_MODE``)
TASK_MODE = TASK_ACTION_MODE
#: the paper's Table I: (episodes, mean episode length [steps])
PAPER_TABLE1 = {'reach': (8, 180.5), 'dig_dump': (12, 361.0), 'dig_dump_return': (12, 397.8)}


@dataclass
class Waypoint:
    """A target of the operator: joints ``q`` (from IK of ``tip``/``pitch``) and how it is finished."""

    name: str
    q: np.ndarray
    tip: np.ndarray
    tol: float = 0.08  #: [m] tip distance at which the waypoint counts as reached
    through: bool = False  #: keep moving (no stop, no pause) when reached
    until: str | None = None  #: extra condition: 'poured' (payload nearly empty)
    hold_s: float = 0.0  #: stay still this long after reaching it [s]
    max_s: float = 25.0  #: give up on this waypoint after this long [s]
    fine: bool = False  #: final positioning: the operator slows down (lower gain and pace)
    pace: float = 1.0  #: multiplies the operator's pace (a quick bucket flick when dumping)
    joint_tol: np.ndarray = field(default_factory=lambda: np.array([0.02, 0.015, 0.015, 0.03]))


class ScriptedOperator:
    """Scripted demonstrator for one task on a :class:`~exact.sim.excavator.VirtualExcavator`."""

    def __init__(self, task: str, sim, human: HumanConfig | None = None, valve_map: ValveMap | None = None) -> None:
        if task not in TASKS:
            raise ValueError(f'unknown task {task!r}; known: {list(TASKS)}')
        self.task = task
        self.mode = TASK_MODE[task]
        self.sim = sim
        self.machine = sim.machine
        self.map = valve_map if valve_map is not None else ValveMap.probe(sim.plant)
        if human is None:  # digging operators work the levers harder than the careful reach operator; joint
            # targets are slid at a steadier pace
            human = {'reach': HumanConfig(pace=(0.28, 0.40), pause_s=(0.8, 2.2)),
                     'dig_dump': HumanConfig(pace=(0.5, 0.65), pause_s=(0.1, 0.4)),
                     'dig_dump_return': HumanConfig(pace=(0.22, 0.29))}[task]
        self.hand = HumanHand(self.map, human, sim.config.dt)
        self.tracker = JointTracker(self.map, dt=sim.config.dt)
        self.dt = sim.config.dt

    # ------------------------------------------------------------------ geometry helpers
    def _ik(self, tip, pitch: float, swing_hint: float) -> np.ndarray:
        res = kinematics.inverse_kinematics(self.machine, np.asarray(tip, dtype=np.float64), pitch,
                                            swing_hint=swing_hint, adjust_pitch=True)
        return np.asarray(res.q, dtype=np.float64)

    def _wp(self, name: str, tip, pitch: float, swing_hint: float, **kw) -> Waypoint:
        q = self._ik(tip, pitch, swing_hint)
        return Waypoint(name, q, kinematics.bucket_tip(self.machine, q), **kw)

    def _wp_q(self, name: str, q: np.ndarray, **kw) -> Waypoint:
        q = kinematics.clip_to_limits(self.machine, np.asarray(q, dtype=np.float64))
        return Waypoint(name, q, kinematics.bucket_tip(self.machine, q), **kw)

    def cone_top(self) -> np.ndarray:
        cone = self.sim.terrain.cone
        return np.array([cone.x, cone.y, self.sim.terrain.cone_base_z + cone.height])

    # ------------------------------------------------------------------ episode
    def start_pose(self, rng: np.random.Generator) -> np.ndarray:
        """A varied start pose for the task (joints [rad]): a function of ``rng`` alone.

        Drawn over the site's original surface, which every episode starts on (``sim.reset``), not over the
        surface the previous episode left: otherwise a dig task's start i depends on what ran before it in the
        process (the worker count of ``exact generate``, the chunking of ``exact eval``, the policy's own digging).
        """
        ter = self.sim.terrain
        for _ in range(200):
            if self.task == 'reach':
                r = rng.uniform(4.5, 8.5)
                az = rng.choice([-1, 1]) * rng.uniform(0.45, 1.2) + math.atan2(ter.cone.y, ter.cone.x)
                z = rng.uniform(1.5, 3.5)
                pitch = rng.uniform(-2.2, -1.3)
            else:
                dz = ter.dig_zone
                r = math.hypot(dz.center_x, dz.center_y) + rng.uniform(-0.6, 0.6)
                az = math.atan2(dz.center_y, dz.center_x) + rng.uniform(-0.2, 0.2)
                z = float(ter.height_at(r * math.cos(az), r * math.sin(az), ter.original)) + rng.uniform(0.9, 1.5)
                pitch = rng.uniform(-1.9, -1.4)
            tip = np.array([r * math.cos(az), r * math.sin(az), z])
            res = kinematics.inverse_kinematics(self.machine, tip, pitch, swing_hint=az, adjust_pitch=True)
            if bool(np.all(res.ok)):
                return np.asarray(res.q, dtype=np.float64)
        raise RuntimeError(f'{self.task}: no reachable start pose found')

    def reset(self, rng: np.random.Generator) -> None:
        """Plan the episode from the simulator's current state (call after ``sim.reset``)."""
        self.rng = rng
        q0 = self.sim.q.copy()
        self.start_tip = kinematics.bucket_tip(self.machine, q0)
        self.hand.reset(rng, self.sim.measure_joints())
        self.tracker.reset()
        self.plan = self._plan(q0, rng)
        self.index = 0
        self.phase_steps = 0
        self.pause = self.hand.pause_steps() + int(rng.integers(3, 10))  # operator settles in first
        self.hold = 0
        self.done = False
        self.target = q0.copy()  # joint task: the moving joint-position target
        self.steps = 0

    def _plan(self, q0: np.ndarray, rng: np.random.Generator) -> list[Waypoint]:
        ter = self.sim.terrain
        if self.task == 'reach':
            top = self.cone_top()
            az = math.atan2(top[1], top[0])
            pitch = rng.uniform(-1.75, -1.45)
            above = top + np.array([0, 0, rng.uniform(1.2, 1.8)])
            return [
                self._wp('align above cone', above, pitch, az, tol=0.15),
                self._wp('down to cone', top + np.array([0, 0, rng.uniform(0.05, 0.15)]), pitch, az, tol=0.12,
                         hold_s=rng.uniform(2.0, 3.5), fine=True),
            ]
        dz, dp = ter.dig_zone, ter.dump_zone
        az_dig = math.atan2(dz.center_y, dz.center_x) + rng.uniform(-0.12, 0.12)
        r0 = math.hypot(dz.center_x, dz.center_y) + rng.uniform(0.3, 0.9)
        surf = float(ter.height_at(r0 * math.cos(az_dig), r0 * math.sin(az_dig)))
        depth = rng.uniform(0.40, 0.55)
        drag = rng.uniform(1.8, 2.3)
        ux = np.array([math.cos(az_dig), math.sin(az_dig), 0.0])

        def at(r, z):
            return np.array([r * ux[0], r * ux[1], z])

        carry_z = rng.uniform(2.6, 3.2)
        az_dump = math.atan2(dp.center_y, dp.center_x) + rng.uniform(-0.1, 0.1)
        # carried curled, the tip points back at the machine ~1.5 m inside the bucket pin; opened, the bucket
        # pours ~0.7 m outside the pin: the carry tip stops ~2.2 m short of the zone centre
        r_dump = math.hypot(dp.center_x, dp.center_y) - 2.2 + rng.uniform(-0.3, 0.3)
        dump_tip = np.array([r_dump * math.cos(az_dump), r_dump * math.sin(az_dump), carry_z])
        dig_pitch = rng.uniform(-1.7, -1.5)
        plan = [
            self._wp('above dig point', at(r0, surf + 0.5), dig_pitch, az_dig, tol=0.12, through=True),
            self._wp('penetrate', at(r0 - 0.2, surf - depth), dig_pitch - 0.2, az_dig, tol=0.12, through=True),
        ]
        n_drag = 4
        for k in range(1, n_drag + 1):
            f = k / n_drag
            plan.append(self._wp(f'drag {k}/{n_drag}', at(r0 - 0.2 - drag * f, surf - depth),
                                 dig_pitch - 0.2 - 0.9 * f, az_dig, tol=0.15, through=True, pace=1.3))
        r_end = r0 - 0.2 - drag
        plan += [
            self._wp('curl', at(r_end, surf - depth + 0.3), -3.0, az_dig, tol=0.15, through=True),
            self._wp('lift', at(r_end, carry_z), -3.0, az_dig, tol=0.2, through=True, pace=1.3),
            self._wp('swing to dump', dump_tip, -3.0, az_dump, tol=0.2, pace=1.3),
        ]
        # dump: keep the arm, open the bucket (pitch towards horizontal-outward: the mouth points down)
        q_dump = plan[-1].q.copy()
        q_dump[3] = self.machine.joint_min[3] + rng.uniform(0.05, 0.2)
        loose = np.array([0.05, 0.05, 0.05, 0.12])  # a flick of the bucket, not a precise pose
        plan.append(self._wp_q('dump', q_dump, tol=0.4, until='poured', hold_s=rng.uniform(0.2, 0.5), pace=3.0,
                               joint_tol=loose))
        if self.task == 'dig_dump':
            q_close = q_dump.copy()
            q_close[3] = rng.uniform(0.6, 1.2)
            plan.append(self._wp_q('close bucket', q_close, tol=0.4, hold_s=rng.uniform(0.2, 0.5), pace=3.0,
                                   joint_tol=loose))
        else:
            home = return_tip(ter)  # the dig zone, where the next cycle starts (exact.operators.criteria)
            az_home = math.atan2(home[1], home[0])
            plan += [
                self._wp('back over dig zone', home + np.array([0, 0, 0.6]), -1.9, az_home, tol=0.25, through=True),
                self._wp('return to dig pose', home, -1.65, az_home, tol=0.1, hold_s=rng.uniform(0.8, 1.5),
                         fine=True),
            ]
        return plan

    # ------------------------------------------------------------------ acting
    def act(self, q_meas: np.ndarray) -> dict[str, np.ndarray | None]:
        """One control step: {'valve': (4,) counts, 'joint_target': (4,) rad or None}."""
        self.steps += 1
        seen = self.hand.perceive(q_meas)
        wp = self.plan[min(self.index, len(self.plan) - 1)]
        goal = wp.q
        # while holding at a waypoint the operator keeps correcting; pauses and the end release the levers
        moving = not self.done and self.pause <= 0
        if self.pause > 0:
            self.pause -= 1
        if not self.done and self.pause <= 0:
            self.phase_steps += 1
            tip_seen = kinematics.bucket_tip(self.machine, seen)
            reached = np.linalg.norm(tip_seen - wp.tip) < wp.tol and bool(np.all(
                np.abs(seen - wp.q) < (4 if wp.through else 1.5) * wp.joint_tol)) or (
                wp.through and np.linalg.norm(tip_seen - wp.tip) < wp.tol)
            if wp.until == 'poured':
                reached = reached and self.sim.payload < 0.02
            if self.hold > 0:
                self.hold -= 1
                if self.hold == 0:
                    self._next()
            elif reached or self.phase_steps * self.dt > wp.max_s:
                if wp.hold_s > 0:
                    self.hold = max(1, int(round(wp.hold_s / self.dt)))
                else:
                    self._next(pause=not wp.through)
        if self.mode == 'joint':
            return self._act_joint(q_meas, goal, moving)
        wanted = self.hand.wanted_lever(seen, goal, tolerance=np.asarray(wp.joint_tol) * 0.5,
                                        fine=wp.fine, pace=wp.pace) if moving else np.zeros(4)
        return {'valve': self.hand.hand(wanted), 'joint_target': None}

    def _next(self, pause: bool = True) -> None:
        self.index += 1
        self.phase_steps = 0
        if self.index >= len(self.plan):
            self.done = True
        elif pause:
            self.pause = self.hand.pause_steps()

    def _act_joint(self, q_meas: np.ndarray, goal: np.ndarray, moving: bool) -> dict[str, np.ndarray | None]:
        # the operator slides the joint targets towards the goal at its own pace (a rate limit per joint)
        if moving:
            wp = self.plan[min(self.index, len(self.plan) - 1)]
            step = np.minimum(1.0, wp.pace * self.hand.pace) * self.map.max_speed() * self.dt
            self.target = self.target + np.clip(goal - self.target, -step, step)
        valve = self.tracker.command(self.target, q_meas)
        return {'valve': valve, 'joint_target': self.target.copy()}

    @property
    def phase(self) -> str:
        return 'done' if self.done else self.plan[min(self.index, len(self.plan) - 1)].name
