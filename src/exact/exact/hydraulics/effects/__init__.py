"""The effects of a valve model: :mod:`.base` (``Effect``, ``Param``, the registry), :mod:`.builtin` (shipped).

``base`` is what a plugin subclasses (also exported by ``exact.hydraulics``); ``builtin`` holds the physical
effects of the library, registered under their YAML ``type`` names when this package is imported.
"""

from exact.hydraulics.effects.base import (
    EFFECTS,
    FULL,
    STAGES,
    Effect,
    NoOptions,
    Param,
    default_name,
    register_effect,
)
from exact.hydraulics.effects.builtin import (
    Asymmetry,
    DeadZone,
    Delay,
    FlowSharing,
    Geometry,
    Payload,
    Saturation,
    SensorNoise,
    SlewLimit,
    SpoolLag,
)

__all__ = [
    'EFFECTS', 'FULL', 'STAGES',
    'Asymmetry', 'DeadZone', 'Delay', 'Effect', 'FlowSharing', 'Geometry', 'NoOptions', 'Param', 'Payload',
    'Saturation', 'SensorNoise', 'SlewLimit', 'SpoolLag',
    'default_name', 'register_effect',
]
