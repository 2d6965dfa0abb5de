"""System-identification sessions on the virtual excavator: the data the workbench is tested on.

An operator identifying a machine moves every lever through holds and ramps of random level, small
(around the dead zone) and large (into saturation), several levers at once (flow sharing), over each joint's
range (angle dependence), returning to neutral now and then. ``excite`` does that on
``exact.sim.excavator.VirtualExcavator`` with any plant (a shipped plant, a model YAML, a spec such as
``paper_linear+delay@boom(delay_s=0.3)``) and records one bag per episode in the schema
(``/excavator/joint_states`` with the measured positions, ``/excavator/valve_cmd``,
``/excavator/oil_temperature``, ``/excavator/payload``: the soil the bucket picked up on the way, as an onboard
weighing system reports it), exactly as a recording of the real machine would look. The payload matters: the
bucket scoops soil when it sweeps through the terrain and carries it for the rest of the episode, and a machine
whose boom slows with load is fitted with a wider dead zone and a weaker boom when the fit cannot see it (0.156
for 0.150 on ``heavy_bucket``; ``exact pretest`` reads the topic). The oil temperature
follows the virtual excavator's heat balance (``exact.sim.oil``, ``ExcitationConfig.oil``); ``oil_start_c``
spreads the episodes' start temperatures over a range (a session over a warm-up: the first episode coldest).
The operator keeps every joint clear of its limits: it knows which way each lever moves its joint (probed once
on the plant) and turns a joint around once it is within
``margin + top speed * lookahead_s`` of a limit, so no recorded motion is cut by a limit stop.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from exact.constants import NEUTRAL, VALVE_MAX, VALVE_MIN
from exact.data import bagio, schema
from exact.hydraulics import FULL, ValveModel
from exact.sim.oil import OilConfig


@dataclass(frozen=True)
class ExcitationConfig:
    """One identification session.

    Attributes:
        episodes: Number of episodes (one bag each).
        steps: Control steps per episode.
        hold_s: (shortest, longest) duration of one lever level [s].
        neutral_p: Probability that a new level is neutral.
        ramp_p: Probability that the lever ramps to the new level instead of stepping.
        small_p: Probability that a non-neutral level is small (|d| < 35 % of full, around dead zones).
        margin: Distance kept from every joint limit [rad], plus ``lookahead_s`` of top speed.
        lookahead_s: Seconds of top speed added to the margin (covers input delays) [s].
        seed: Seed of the session (levels, durations, start poses).
        oil: The oil's heat balance of the virtual excavator (default: warm, held at the 50 degC thermostat).
        oil_start_c: (first, last) oil temperature at the start of the episodes [degC], evenly spread in episode
            order; None: ``oil.start_c`` for every episode.
    """

    episodes: int = 8
    steps: int = 300
    hold_s: tuple[float, float] = (0.4, 2.5)
    neutral_p: float = 0.25
    ramp_p: float = 0.3
    small_p: float = 0.45
    margin: float = 0.08
    lookahead_s: float = 1.0
    seed: int = 0
    oil: OilConfig = OilConfig()
    oil_start_c: tuple[float, float] | None = None

    def __post_init__(self) -> None:
        if self.episodes < 1 or self.steps < 10:
            raise ValueError(f'episodes >= 1 and steps >= 10 required, got {self.episodes}, {self.steps}')
        lo, hi = self.hold_s
        if not 0 < lo <= hi:
            raise ValueError(f'hold_s: need 0 < shortest <= longest [s], got {self.hold_s}')
        for name in ('neutral_p', 'ramp_p', 'small_p'):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f'{name}: must be in [0, 1], got {getattr(self, name)}')


#: The oil of a warm-up session (``oil_session``): a small heat capacity (a test rig's tank, so the oil warms by a
#: few degrees per episode) and the thermostat above the range, so the temperature follows the work.
WARMUP_OIL = OilConfig(heat_capacity_kj_per_k=100.0, thermostat_c=95.0)


def oil_session(start_c: tuple[float, float] | None) -> dict:
    """``ExcitationConfig`` fields of a session whose episodes start at oil temperatures spread over ``start_c``
    [degC] (None: none; the default warm machine)."""
    if start_c is None:
        return {}
    return {'oil': WARMUP_OIL, 'oil_start_c': (float(start_c[0]), float(start_c[1]))}


@dataclass
class SessionLog:
    """What ``excite`` recorded: the bags, the steps a joint touched a limit (0 when all went well)."""

    bags: list[Path]
    steps: int
    limit_steps: int


def lever_directions(plant: ValveModel) -> tuple[np.ndarray, np.ndarray]:
    """(sign of joint motion for a positive deflection (4,), top speed at full deflection (4,) [rad/s])."""
    m = plant.copy()
    q = np.zeros((40, 4))
    up = m.predict_velocity(np.full((40, 4), float(VALVE_MAX)), q)[-1]
    down = m.predict_velocity(np.full((40, 4), float(VALVE_MIN)), q)[-1]
    sign = np.sign(up - down)
    sign[sign == 0] = 1.0
    return sign, np.maximum(np.abs(up), np.abs(down))


class _Lever:
    """One joint's lever: a sequence of holds and ramps."""

    def __init__(self, rng: np.random.Generator, cfg: ExcitationConfig, dt: float) -> None:
        self.rng, self.cfg, self.dt = rng, cfg, dt
        self.level = 0.0
        self.start = 0.0
        self.target = 0.0
        self.left = 0
        self.total = 1
        self.ramp = False

    def new(self, allowed: int) -> None:
        """Pick a new level; ``allowed``: +1 only positive motion, -1 only negative, 0 either."""
        cfg, rng = self.cfg, self.rng
        if rng.random() < cfg.neutral_p:
            mag = 0.0
        elif rng.random() < cfg.small_p:
            mag = rng.uniform(0.01, 0.35)
        else:
            mag = rng.uniform(0.35, 1.0)
        sign = allowed if allowed else (1.0 if rng.random() < 0.5 else -1.0)
        self.start = self.level
        self.target = sign * mag
        self.total = max(1, int(round(rng.uniform(*cfg.hold_s) / self.dt)))
        self.left = self.total
        self.ramp = rng.random() < cfg.ramp_p

    def next(self) -> float:
        if self.ramp:
            f = 1.0 - (self.left - 1) / self.total
            self.level = self.start + (self.target - self.start) * min(1.0, 2.0 * f)
        else:
            self.level = self.target
        self.left -= 1
        return self.level


def excite(plant: ValveModel | str, out_dir: str | Path, config: ExcitationConfig = ExcitationConfig(),
           prefix: str = 'sysid', overwrite: bool = False) -> SessionLog:
    """Record an identification session on the virtual excavator, one bag per episode in ``out_dir``.

    Args:
        plant: The valve model the virtual excavator runs (a ``ValveModel``, a plant name, a YAML or a spec).
        out_dir: Folder for the bags (``<prefix>_000`` ...).
        config: The session.
        prefix: Bag name prefix.
        overwrite: Replace existing bags of the same name.
    """
    from exact.sim.excavator import SimConfig, VirtualExcavator
    from exact.workbench.spec import parse_spec

    model = plant if isinstance(plant, ValveModel) else parse_spec(plant).model
    sim = VirtualExcavator(SimConfig(plant='paper_linear', dt=model.dt, resolution=(8, 8), seed=config.seed,
                                     oil=config.oil), plant=model)
    dt = sim.config.dt
    sign, top = lever_directions(sim.plant)
    lo, hi = sim.qmin.copy(), sim.qmax.copy()
    lo[0], hi[0] = max(lo[0], -1.6), min(hi[0], 1.6)  # keep the swing in front of the machine
    keep = config.margin + top * config.lookahead_s
    rng = np.random.default_rng(config.seed)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    bags: list[Path] = []
    limit_steps = steps = 0
    starts = [None] * config.episodes if config.oil_start_c is None else \
        np.linspace(*config.oil_start_c, config.episodes).tolist()
    for ep in range(config.episodes):
        room = np.maximum(hi - lo - 2 * keep, 0.0)
        q0 = lo + keep + rng.random(4) * room
        sim.reset(q0, t0=0.0, seed=config.seed * 1000 + ep,  # sensor noise of its own per episode
                  oil_temperature=starts[ep])
        levers = [_Lever(rng, config, dt) for _ in range(4)]
        path = out_dir / f'{prefix}_{ep:03d}'
        t0 = 1_700_000_000.0 + 1000.0 * ep
        with bagio.BagWriter(path, overwrite=overwrite) as bag:
            for k in range(config.steps):
                t = t0 + k * dt
                q_meas = sim.measure_joints()
                valve = np.empty(4)
                for j, lever in enumerate(levers):
                    # +1: joint must move up (near the lower limit), -1: down, 0: free
                    allowed = 1 if sim.q[j] < lo[j] + keep[j] else -1 if sim.q[j] > hi[j] - keep[j] else 0
                    moving = np.sign(lever.level) * sign[j]
                    if lever.left <= 0 or (allowed and moving == -allowed):
                        lever.new(int(allowed * sign[j]) if allowed else 0)
                    valve[j] = NEUTRAL + FULL * lever.next()
                valve = np.clip(np.rint(valve), VALVE_MIN, VALVE_MAX)
                bag.write(schema.JOINT_STATES, bagio.make_joint_state(t, q_meas))
                bag.write(schema.VALVE_CMD, bagio.make_valve_command(t, valve))
                bag.write(schema.OIL_TEMPERATURE, bagio.make_temperature(t, sim.oil_temperature))
                bag.write(schema.PAYLOAD, bagio.make_float64(sim.payload), log_time_ns=int(round(t * 1e9)),
                          msgtype=schema.FLOAT64_TYPE)
                info = sim.step(valve)
                limit_steps += int(info.at_limit.any())
                steps += 1
        bags.append(path)
    return SessionLog(bags, steps, limit_steps)
