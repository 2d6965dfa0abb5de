"""Hydraulic oil temperature of the virtual excavator: warm-up with work, cool-down by the cooler, a thermostat.

A lumped heat balance of the oil (tank, hoses, cylinders), stepped with the control period dt::

    C dT/dt = P_idle + P_work - UA_tank (T - T_ambient) - P_cooler
    P_work  = Q * p_loss,   Q = min(sum_j c_j |qdot_j|, pump)  [L/min]   (the flow the joints take, c_j from
                                                               the plant's flow sharing when it has one)

- ``P_idle``: heat of the running pump at idle (standby flow, pilot pump): a parked machine with the engine
  running warms up slowly, as real ones do.
- ``P_work``: the share of the hydraulic power lost as heat (metering, leakage, relief), as a pressure drop
  ``loss_bar`` on the delivered flow.
- The thermostat: below ``thermostat_c`` the cooler is bypassed; at and above it the cooler removes up to
  ``cooler_kw``. The thermostat holds the oil exactly at ``thermostat_c`` whenever the cooler can take the
  excess (T never falls through the setpoint from above while it is open, never rises through it from below
  while the cooler has capacity). With the defaults (start at the 50 degC setpoint, idle heat above the tank's
  loss there, a cooler larger than the full pump's loss) the oil stays at 50 degC exactly: the realistic plant's
  gains (its ``oil_temperature`` effect, neutral at ``ref_c`` = 50 degC) are exactly as without temperature, and
  demonstrations, policies and their results are unchanged. A cold start (``start_c`` = 15) warms up with work;
  an overheated start, or a cooler too small for heavy work (hot climate), cools down / heats up around it.

Defaults: 300 L of ISO VG 46 oil plus steel (C = 800 kJ/K), 4 kW idle heat, 60 bar of the delivered pressure
lost as heat (43 kW at the full 430 L/min pump), tank and hoses 0.1 kW/K to 15 degC air: a cold machine working
hard (about a third of the pump's flow) reaches 50 degC in about half an hour.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Flow each joint takes per rad/s when the plant has no flow-sharing effect [L/min per rad/s] (realistic plant).
DEFAULT_FLOW = (200.0, 700.0, 420.0, 180.0)


@dataclass(frozen=True)
class OilConfig:
    """The oil's heat balance (module docstring).

    Attributes:
        start_c: Oil temperature at reset [degC] (default: warm, at the thermostat).
        ambient_c: Air temperature [degC].
        thermostat_c: Setpoint of the cooler's thermostat [degC].
        heat_capacity_kj_per_k: Heat capacity of oil and the steel it warms [kJ/K].
        idle_kw: Heat of the running pump at idle [kW].
        loss_bar: Pressure lost as heat on the delivered flow [bar].
        tank_kw_per_k: Heat lost by tank and hoses to the air [kW/K].
        cooler_kw: Most heat the cooler removes with the thermostat open [kW].
        pump_lpm: The pump's largest delivery [L/min]: the flow heating the oil is at most this.
    """

    start_c: float = 50.0
    ambient_c: float = 15.0
    thermostat_c: float = 50.0
    heat_capacity_kj_per_k: float = 800.0
    idle_kw: float = 4.0
    loss_bar: float = 60.0
    tank_kw_per_k: float = 0.1
    cooler_kw: float = 60.0
    pump_lpm: float = 430.0

    def __post_init__(self) -> None:
        for name in ('start_c', 'ambient_c', 'thermostat_c'):
            if not -40.0 <= getattr(self, name) <= 150.0:
                raise ValueError(f'{name}: {getattr(self, name)} degC outside [-40, 150]')
        for name in ('heat_capacity_kj_per_k', 'pump_lpm'):
            if not getattr(self, name) > 0:
                raise ValueError(f'{name}: must be > 0, got {getattr(self, name)}')
        for name in ('idle_kw', 'loss_bar', 'tank_kw_per_k', 'cooler_kw'):
            if not getattr(self, name) >= 0:
                raise ValueError(f'{name}: must be >= 0, got {getattr(self, name)}')


class OilTemperatureModel:
    """The oil temperature state: ``reset(start_c)``, ``step(qdot, dt)`` -> new temperature [degC]."""

    def __init__(self, config: OilConfig = OilConfig(), flow_lpm_per_rad_s=DEFAULT_FLOW) -> None:
        self.config = config
        self.flow = np.asarray(flow_lpm_per_rad_s, dtype=float).reshape(4)
        self.reset()

    def reset(self, start_c: float | None = None) -> None:
        """Back to ``start_c`` [degC] (default ``config.start_c``)."""
        t = self.config.start_c if start_c is None else float(start_c)
        if not -40.0 <= t <= 150.0:
            raise ValueError(f'oil start temperature {t} degC outside [-40, 150]')
        self.temperature = t

    def heat_kw(self, qdot: np.ndarray) -> float:
        """Heat put into the oil [kW] while the joints move at ``qdot`` (4,) [rad/s]: idle + work."""
        c = self.config
        q_lpm = min(float(np.abs(np.asarray(qdot, dtype=float)) @ self.flow), c.pump_lpm)
        return c.idle_kw + q_lpm / 60000.0 * c.loss_bar * 1e5 / 1000.0

    def step(self, qdot: np.ndarray, dt: float) -> float:
        """Advance one step of ``dt`` [s] with joint velocities ``qdot`` (4,) [rad/s]; returns the temperature."""
        c = self.config
        t = self.temperature
        open_ = t >= c.thermostat_c
        net = self.heat_kw(qdot) - c.tank_kw_per_k * (t - c.ambient_c) - (c.cooler_kw if open_ else 0.0)
        new = t + dt * net / c.heat_capacity_kj_per_k
        if open_ and new < c.thermostat_c:
            # cooling down from above: the thermostat closes at its setpoint; at the setpoint the cooler takes
            # exactly the excess, so a warm machine stays there
            new = c.thermostat_c
        elif not open_ and new > c.thermostat_c:
            new = c.thermostat_c  # warming through the setpoint: the thermostat opens there
        self.temperature = float(new)
        return self.temperature
