"""Self-tests of the workbench on data with a hidden effect (the must-show checks of the tests and of
``tools/bench_workbench.py --must-show``).

A scenario hides one effect (or two) with random parameters in the paper's linear plant (Eq. 1, rad per
0.1 s step) plus sensor noise, records a random identification session on the virtual excavator
(``exact.workbench.excitation``, its seed drawn too: the operator's commands), and asks ``diagnose`` about
the linear model fitted to it, without telling it anything. A draw passes when

- on every joint the hidden effect acts on, it is the first-ranked significant candidate, and its fitted
  parameter is within ``tolerance`` (10 %) of the hidden one;
- adding it cuts the held-out free-run joint-position RMSE at least ``min_factor`` (5) times on the joint it
  affects most (the one with the largest linear-model error; for flow sharing, a slow joint on the shared
  pump, such as the boom at 0.11 rad/s, can be affected by less than 5x the noise floor). ``factor_all``
  keeps the smallest factor over all affected joints.

Hidden parameters and what "the fitted parameter" is (the identifiable quantity, see
``exact.workbench.candidates``):

| effect | joint(s) | hidden parameter | compared |
|---|---|---|---|
| delay | any | 0.1..0.5 s (whole steps) | delay_s |
| fractional_delay | any | 0.15..0.45 s (any value: between control steps) | delay_s |
| oil_temperature | all four | n 0.12..0.35 per joint (speed ~ viscosity^-n), the episodes | n |
|  |  | starting at 15..70 degC (a warm-up session, signal oil_temperature) | |
| dead_zone | any | width 0.05..0.25 of full command | width |
| saturation | any | max speed 0.4..0.8 of the joint's full-command speed | max_speed |
| asymmetry | any | gain_pos = 1 + s a, gain_neg = 1 - s a, a 0.12..0.3, s = +-1 | gain_pos / gain_neg |
| flow_sharing | 2 or 3 joints | each needs 0.5..0.9 of the pump at full speed | lpm_per_rad_s / pump_lpm |
| geometry | boom, stick or bucket | 1 + c1 cos q + s1 sin q varying by 0.3..0.6 over the | the gain's shape |
|  |  | operating range, random phase | (``geometry_error``) |
| leak | boom, stick or bucket | drift 0.003..0.008 rad/s either way, at any command (worn seals) | drift |
"""

from __future__ import annotations

import math
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from exact.constants import JOINT_NAMES
from exact.data import schema
from exact.hydraulics import PAPER_COEFFS
from exact.workbench.data import LoadOptions, SignalSpec, load_dataset
from exact.workbench.diagnosis import Diagnosis, diagnose
from exact.workbench.excitation import ExcitationConfig, excite, oil_session
from exact.workbench.fitting import fit_model
from exact.workbench.metrics import evaluate

EFFECTS = ('delay', 'dead_zone', 'saturation', 'asymmetry', 'flow_sharing', 'geometry', 'fractional_delay',
           'oil_temperature', 'leak')
#: Oil temperatures the episodes of an oil-temperature scenario start at [degC] (first, last)
OIL_START = (15.0, 70.0)
#: Sensor noise of the scenarios [rad] (as the realistic plant: encoder on the swing, inclinometers elsewhere)
NOISE = 'noise(swing.std=0.0005,boom.std=0.001,stick.std=0.001,bucket.std=0.001)'
#: Full-deflection speed of each joint in the paper's linear model [rad/s]
FULL_SPEED = {j: abs(a) * 8190 / 0.1 for j, (a, _) in PAPER_COEFFS.items()}
PUMP_LPM = 430.0
#: Angles the identification sessions cover (joint limits less the operator's margin) [rad]
OPERATING_RANGE = {'boom': (-0.86, 0.6), 'stick': (0.96, 2.48), 'bucket': (-0.4, 1.63)}


@dataclass
class Hidden:
    """One hidden effect: its spec term, the joints it acts on and the value to recover per joint; ``signals``:
    the measured signals the recording must carry for it."""

    effect: str
    term: str
    joints: tuple[str, ...]
    truth: dict[str, float | tuple[float, float]]
    signals: tuple[str, ...] = ()


def draw(effect: str, rng: np.random.Generator) -> Hidden:
    """Random parameters of a hidden ``effect`` (table in the module docstring)."""
    j = JOINT_NAMES[int(rng.integers(4))]
    if effect == 'delay':
        d = 0.1 * int(rng.integers(1, 6))
        return Hidden(effect, f'delay@{j}(delay_s={d:.1f})', (j,), {j: d})
    if effect == 'fractional_delay':
        d = round(float(rng.uniform(0.15, 0.45)), 3)
        return Hidden('delay', f'delay@{j}(delay_s={d})', (j,), {j: d})
    if effect == 'oil_temperature':
        n = {jj: round(float(rng.uniform(0.12, 0.35)), 3) for jj in JOINT_NAMES}
        sets = ','.join(f'{jj}.n={v}' for jj, v in n.items())
        return Hidden('oil_temperature', f'oil_temperature({sets})', JOINT_NAMES, n, ('oil_temperature',))
    if effect == 'dead_zone':
        w = float(rng.uniform(0.05, 0.25))
        return Hidden(effect, f'dead_zone@{j}(width={w:.4f})', (j,), {j: round(w, 4)})
    if effect == 'saturation':
        m = float(rng.uniform(0.4, 0.8)) * FULL_SPEED[j]
        return Hidden(effect, f'saturation@{j}(max_speed={m:.5f})', (j,), {j: round(m, 5)})
    if effect == 'asymmetry':
        a = float(rng.uniform(0.12, 0.3)) * (1 if rng.random() < 0.5 else -1)
        gp, gn = round(1 + a, 4), round(1 - a, 4)
        return Hidden(effect, f'asymmetry@{j}(gain_pos={gp},gain_neg={gn})', (j,), {j: gp / gn})
    if effect == 'geometry':
        j = ('boom', 'stick', 'bucket')[int(rng.integers(3))]
        lo, hi = OPERATING_RANGE[j]
        q = np.linspace(lo, hi, 50)
        while True:
            phase, p2p = float(rng.uniform(0, 2 * math.pi)), float(rng.uniform(0.3, 0.6))
            shape = np.cos(q - phase)
            amp = p2p / float(np.ptp(shape))
            if amp <= 0.6:
                break
        c1, s1 = round(amp * math.cos(phase), 4), round(amp * math.sin(phase), 4)
        return Hidden(effect, f'geometry@{j}(c1={c1},s1={s1})', (j,), {j: (c1, s1)})
    if effect == 'leak':
        j = ('boom', 'stick', 'bucket')[int(rng.integers(3))]
        d = round(float(rng.uniform(0.003, 0.008)) * (1 if rng.random() < 0.5 else -1), 5)
        return Hidden(effect, f'leak@{j}(drift={d})', (j,), {j: d})
    if effect == 'flow_sharing':
        k = int(rng.integers(2, 4))
        joints = tuple(JOINT_NAMES[i] for i in sorted(rng.choice(4, size=k, replace=False)))
        shares = {jj: float(rng.uniform(0.5, 0.9)) / FULL_SPEED[jj] for jj in joints}  # pumps per rad/s
        sets = ','.join(f'{jj}.lpm_per_rad_s={shares[jj] * PUMP_LPM:.2f}' for jj in joints)
        truth = {jj: round(shares[jj] * PUMP_LPM, 2) / PUMP_LPM for jj in joints}
        return Hidden(effect, f'flow_sharing@{",".join(joints)}(pump_lpm={PUMP_LPM},{sets})', joints, truth)
    raise ValueError(f'unknown effect {effect!r}; known: {list(EFFECTS)}')


def fitted_value(effect: str, params: dict[str, float]) -> float | tuple[float, float]:
    """The identifiable fitted quantity of a candidate's parameters (what ``Hidden.truth`` holds)."""
    if effect == 'delay':
        return params['delay_s']
    if effect == 'dead_zone':
        return params['width']
    if effect == 'saturation':
        return params['max_speed']
    if effect == 'asymmetry':
        return params['ratio']
    if effect == 'flow_sharing':
        return params['share']
    if effect == 'geometry':
        return params['c1'], params['s1']
    if effect == 'oil_temperature':
        return params['n']
    if effect == 'leak':
        return params['drift']
    raise ValueError(effect)


def geometry_error(truth: tuple[float, float], value: tuple[float, float], joint: str) -> float:
    """Error of a fitted angle dependence: the largest difference of the mean-normalised gains
    g(q) / mean(g) over the joint's operating range, relative to the hidden gain's peak-to-peak variation.

    The base gain and the constant part of 1 + c1 cos q + s1 sin q cannot be told apart well over a joint's
    limited range (cos q and 1 are nearly collinear for the boom), so the shape of the dependence, not the
    raw (c1, s1), is what the data determine.
    """
    q = np.linspace(*OPERATING_RANGE[joint], 200)

    def shape(c: tuple[float, float]) -> np.ndarray:
        g = 1.0 + c[0] * np.cos(q) + c[1] * np.sin(q)
        return g / g.mean()

    t, v = shape(truth), shape(value)
    return float(np.max(np.abs(v - t)) / max(float(np.ptp(t)), 1e-12))


def relative_error(truth: float | tuple[float, float], value: float | tuple[float, float]) -> float:
    """|value - truth| / |truth| (vectors: Euclidean norms)."""
    t, v = np.atleast_1d(np.asarray(truth, float)), np.atleast_1d(np.asarray(value, float))
    return float(np.linalg.norm(v - t) / max(np.linalg.norm(t), 1e-12))


@dataclass
class JointCheck:
    """The must-show checks of one affected joint."""

    joint: str
    first: str | None
    factor: float
    error: float
    value: float | tuple[float, float] | None
    before: float = 0.0  #: free-run RMSE of the linear model [rad]


@dataclass
class ScenarioResult:
    """Outcome of one draw."""

    hidden: list[Hidden]
    seed: int
    checks: list[JointCheck]
    diagnosis: Diagnosis
    seconds: float
    passed: bool = False
    ranked_first: bool = False
    accurate: bool = False
    cut: bool = False
    factor: float = 0.0
    factor_all: float = 0.0

    def line(self) -> str:
        parts = []
        for c in self.checks:
            val = c.value if not isinstance(c.value, tuple) else '(' + ', '.join(f'{v:.3f}' for v in c.value) + ')'
            val = f'{val:.4g}' if isinstance(val, float) else val
            parts.append(f'{c.joint}: first={c.first} x{c.factor:.1f} fitted={val} err={100 * c.error:.1f}%')
        return f'{"PASS" if self.passed else "FAIL"} {" + ".join(h.term for h in self.hidden)} seed={self.seed}: ' + \
            '; '.join(parts) + f' ({self.seconds:.1f} s)'


def record(plant_spec: str, seed: int, folder: str | Path, episodes: int = 8, steps: int = 300,
           oil_start: tuple[float, float] | None = None) -> Path:
    """Record an identification session of ``plant_spec`` (+ sensor noise) into ``folder``; ``oil_start``: the
    episodes start at oil temperatures spread over it [degC] (``exact.workbench.excitation.oil_session``)."""
    folder = Path(folder)
    excite(f'{plant_spec}+{NOISE}', folder, ExcitationConfig(episodes=episodes, steps=steps, seed=seed,
                                                             **oil_session(oil_start)))
    return folder


#: How the scenarios read the oil temperature of their bags
OIL_SIGNAL = SignalSpec('oil_temperature', schema.OIL_TEMPERATURE, 'temperature')


def load_options(hidden: Hidden) -> LoadOptions:
    """How a scenario's bags are read: with the signals its hidden effect needs."""
    return LoadOptions(signals=(OIL_SIGNAL,) if 'oil_temperature' in hidden.signals else ())


def check(hidden: Hidden, diag: Diagnosis) -> list[JointCheck]:
    """The must-show checks of ``hidden`` on ``diag`` (a diagnosis of a model without it)."""
    out = []
    for j in hidden.joints:
        jd = diag.joint(j)
        first = jd.missing
        cand = next((c for c in jd.candidates if c.effect == hidden.effect), None)
        value = fitted_value(hidden.effect, cand.params) if cand is not None else None
        if value is None:
            err = math.inf
        elif hidden.effect == 'geometry':
            err = geometry_error(hidden.truth[j], value, j)
        else:
            err = relative_error(hidden.truth[j], value)
        before = cand.rmse_before if cand else 0.0
        out.append(JointCheck(j, None if first is None else first.effect, cand.factor if cand else 0.0, err, value,
                              before))
    return out


def run_draw(effect: str, seed: int, episodes: int = 8, steps: int = 300, min_factor: float = 5.0,
             tolerance: float = 0.1, workdir: str | Path | None = None) -> ScenarioResult:
    """One random draw of a hidden ``effect`` (parameters and commands from ``seed``), diagnosed from linear."""
    rng = np.random.default_rng(seed)
    hidden = draw(effect, rng)
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(dir=workdir) as tmp:
        record(f'paper_linear+{hidden.term}', seed, tmp, episodes, steps,
               OIL_START if 'oil_temperature' in hidden.signals else None)
        ds = load_dataset(tmp, load_options(hidden))
        diag = diagnose(ds, 'linear')
    checks = check(hidden, diag)
    res = ScenarioResult([hidden], seed, checks, diag, time.perf_counter() - t0)
    res.ranked_first = all(c.first == hidden.effect for c in checks)
    res.accurate = all(c.error <= tolerance for c in checks)
    # the error cut is checked on the joint the effect affects most (largest linear-model error): a joint
    # that shares a pump but hardly moves (the slow boom) may be affected by less than 5x the noise floor
    main = max(checks, key=lambda c: c.before)
    res.factor = main.factor
    res.factor_all = min(c.factor for c in checks)
    res.cut = res.factor >= min_factor
    res.passed = res.ranked_first and res.accurate and res.cut
    return res


def run_rounds(terms: list[str], seed: int, episodes: int = 8, steps: int = 300, max_rounds: int = 3,
               workdir: str | Path | None = None) -> tuple[list[str], list[Diagnosis], list[np.ndarray]]:
    """Diagnose -> add rounds from the linear model on data with the hidden ``terms``.

    Returns the effects found per round (the first-ranked significant candidate over all joints), the
    diagnoses and the held-out free-run RMSE (4,) [rad] of each round's model.
    """
    found: list[str] = []
    diags: list[Diagnosis] = []
    errors: list[np.ndarray] = []
    with tempfile.TemporaryDirectory(dir=workdir) as tmp:
        record('+'.join(['paper_linear'] + terms), seed, tmp, episodes, steps)
        ds = load_dataset(tmp, LoadOptions())
        spec = 'linear'
        for _ in range(max_rounds):
            fitted = fit_model(spec, ds)
            errors.append(evaluate(fitted.model, ds).free_run.rmse)
            diag = diagnose(ds, fitted.model)
            diags.append(diag)
            ranked = diag.ranked()
            if not ranked:
                break
            top = ranked[0]
            found.append(top.term)
            spec = f'{spec}+{top.term}'
    return found, diags, errors
