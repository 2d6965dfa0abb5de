"""ExACT core: hydraulics -- the one valve-to-joint-velocity model library of the project.

Used by the virtual excavator simulator, the model workbench (fits and diagnoses models on recorded bags)
and the simulated-excavator ROS node. Joint arrays are always ordered (swing, boom, stick, bucket), shape
(..., 4); valve commands are in counts (neutral 8190, range 0..16380); velocities in rad/s; positions in rad.

A model (``ValveModel``) is the paper's linear valve line (Eq. 1, ``exact.hydraulics.base``, with its
velocity unit an explicit option) followed by a chain of small physical effects, each with named, bounded
parameters (``exact.hydraulics.effects``: ``effects.base`` the Effect class and its registry, ``effects.builtin``
the shipped effects): delay, spool lag, slew limit, dead zone, saturation, direction asymmetry, payload, oil
temperature, joint-angle geometry, flow sharing between joints on one pump, and sensor noise. Effects may read
measured signals by name (``exact.hydraulics.signals``: payload, time, oil temperature, pressures, ...). Models
are YAML files (format: ``exact.hydraulics.io``); two plants ship in ``params/plants/``: ``paper_linear``
(Eq. 1 only) and ``realistic`` (the default).

Quick use::

    from exact.hydraulics import load_plant
    model = load_plant('realistic')
    qdot = model.step(valve, q, payload)                 # one 0.1 s step, stateful [rad/s]
    qdot = model.step(valve, q, signals={'oil_temperature': 35.0})   # measured signals by name
    qdot = model.predict_velocity(valves, qs, payloads)  # (N, 4) at once, from the reset state
    q, qdot = model.simulate(valves, q0)                 # free run, explicit Euler
    q_meas = model.measure(q)                            # + seeded sensor noise

Fitting: every parameter has a name ('base.boom.a', 'dead_zone.boom.width', 'flow_sharing.pump_lpm');
``model.get_params(which)``, ``set_params(x, which)`` and ``param_bounds(which)`` take names or glob
patterns, so the one fitting engine (``exact.hydraulics.fit.least_squares``, bounded Levenberg-Marquardt)
fits any combination (``fit_params``; a delay is continuous, interpolated between control steps, and its
error has a local minimum per step: ``sweep_param`` over the whole steps first). ``fit_linear`` is the
closed-form Eq. 1 fit.

Adding a physical effect (a plugin) in one file
-----------------------------------------------
Subclass ``Effect``: declare the stage, the parameters and ``apply``; nothing in the library changes::

    # my_effects.py
    import numpy as np

    from exact.hydraulics import Effect, Param


    class Stiction(Effect):
        '''Static friction: a joint commanded slower than ``breakaway`` [rad/s] does not move.'''

        stage = 'velocity'       # 'command' (x = V - 8190 [counts]), 'velocity' (x [rad/s]) or 'measurement'
        uses_position = False    # ignores q: simulate() may run as one vectorised batch
        inputs = ()              # measured signals it reads, e.g. ('oil_temperature',): then s.oil_temperature
        params = (Param('breakaway', 0.02, 0.0, 1.0, unit='rad/s', doc='speed below which the joint sticks'),)

        def apply(self, x, q, s):
            # x, q: (..., 4) in joint order; s: the signals (s.payload, s.time, the inputs), each (..., 1);
            # self.p.breakaway: (4,), one value per joint.
            # Works for one step (x (4,)) and a whole sequence (x (N, 4)); joints the effect does not act on
            # are restored by the model.
            return np.where(np.abs(x) < self.p.breakaway, 0.0, x)

and name it in a model YAML by import path (or by a file path relative to the YAML)::

    effects:
      - plugin: my_effects:Stiction        # or: plugin: my_effects.py:Stiction
        joints: {boom: {breakaway: 0.03}, stick: {breakaway: 0.02}}

Its parameters are then 'stiction.boom.breakaway' etc. (the effect's name defaults to the class name in
snake case; ``name:`` in the YAML overrides it). Setting ``type_name = 'stiction'`` and decorating the class
with ``@register_effect`` also allows ``type: stiction`` once the module is imported.

Rules: ``apply`` must be stateless and vectorised over the leading axes. A stateful effect instead
overrides ``batch(x, q, s)`` (whole sequence from the reset state), ``step(x, q, s)`` (one step,
advancing the state) and ``reset()``, which must agree exactly. Derived quantities go in ``prepare()``
(called after every parameter change; ``self.dt`` is the control period [s]). Non-fitted settings go in a
frozen dataclass assigned to ``Options`` (YAML key ``options``); a parameter with ``per_joint=False`` is
one global value (YAML key ``params``). Do not override ``__init__``.
"""

from exact.hydraulics.base import PAPER_COEFFS, UNITS, BaseOptions, LinearBase, paper_base
from exact.hydraulics.effects.base import EFFECTS, FULL, Effect, NoOptions, Param, register_effect
from exact.hydraulics.effects.builtin import (
    Asymmetry,
    DeadZone,
    Delay,
    FlowSharing,
    Geometry,
    OilTemperature,
    Payload,
    Saturation,
    SensorNoise,
    SlewLimit,
    SpoolLag,
)
from exact.hydraulics.fit import FitData, FitResult, SweepResult, fit_linear, fit_params, residuals, rmse, sweep_param
from exact.hydraulics.io import (
    DEFAULT_PLANT,
    effect_from_dict,
    load_model,
    load_plant,
    model_from_dict,
    plant_path,
    plants_dir,
    resolve_plugin,
    save_model,
)
from exact.hydraulics.model import PAYLOAD_UNITS, ValveModel
from exact.hydraulics.signals import Signals

__all__ = [
    'DEFAULT_PLANT', 'EFFECTS', 'FULL', 'PAPER_COEFFS', 'PAYLOAD_UNITS', 'UNITS',
    'Asymmetry', 'BaseOptions', 'DeadZone', 'Delay', 'Effect', 'FitData', 'FitResult', 'FlowSharing', 'Geometry',
    'LinearBase', 'NoOptions', 'OilTemperature', 'Param', 'Payload', 'Saturation', 'SensorNoise', 'Signals',
    'SlewLimit', 'SpoolLag', 'SweepResult', 'ValveModel',
    'effect_from_dict', 'fit_linear', 'fit_params', 'load_model', 'load_plant', 'model_from_dict', 'paper_base',
    'plant_path', 'plants_dir', 'register_effect', 'residuals', 'resolve_plugin', 'rmse', 'save_model',
    'sweep_param',
]
