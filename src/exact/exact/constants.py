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
#: Number of joints (arrays of joint values are (..., N_JOINTS)).
N_JOINTS: int = len(JOINT_NAMES)

#: Tasks of the paper: what the scripted operators demonstrate, the simulator generates and a policy is trained for.
TASKS: tuple[str, ...] = ('reach', 'dig_dump', 'dig_dump_return')
#: Action space of each task: valve commands [counts] or joint targets [rad].
TASK_ACTION_MODE: dict[str, str] = {'reach': 'valve', 'dig_dump': 'valve', 'dig_dump_return': 'joint'}

#: How a policy's chunks are executed by its own settings (``PolicyConfig.temporal_ensemble_mode``): ACT's temporal
#: ensembling or open-loop chunks (``exact.policy.execution``).
ENSEMBLE_MODES: tuple[str, ...] = ('ensemble', 'off')
