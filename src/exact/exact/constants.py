"""Constants shared by every part of ExACT (one place for each)."""

#: Joint order used everywhere: arrays, JointState names, ValveCommand fields, CAN signals.
JOINT_NAMES: tuple[str, ...] = ('swing', 'boom', 'stick', 'bucket')

#: Valve command that holds a joint still [counts] (ValveCommand.NEUTRAL).
NEUTRAL: int = 8190
#: Smallest and largest valve command [counts]: NEUTRAL -/+ full deflection.
VALVE_MIN: int = 0
VALVE_MAX: int = 2 * NEUTRAL

#: Control and recording rate of the paper's data [Hz] and its period [s].
CONTROL_RATE_HZ: float = 10.0
CONTROL_PERIOD_S: float = 1.0 / CONTROL_RATE_HZ
