"""The offline pretest of a policy against one machine: fit the machine's valve model from its bags, run the
policy closed loop on the fitted model in the virtual excavator, predict its success and decide go / no-go.

    pretest('runs/ship/export', ['data/worn_sysid'], 'out/pretest_worn', PretestConfig(episodes=20, adapt=True))

Stages, each timed (``steps_s`` in the result):

1. ``load_policy``: the policy (a run, a run of members, an export directory), its task and inputs, as
   ``exact eval`` loads it (``exact.policy.eval.evaluate.load_policy``; the same runners, so the pretest and an
   evaluation on the machine run identical code).
2. ``load_bags``: the machine's measurements, any bags with ``/excavator/valve_cmd`` and
   ``/excavator/joint_states`` (an ``exact model excite`` session over the RC bridge, or ordinary work), read and
   checked by the workbench (``exact.workbench.load_dataset``: 25 % of the episodes held out for scoring).
3. ``fit``: the machine's valve model. With a spec (``linear+delay+dead_zone``, a model YAML) it is fitted once;
   with ``auto`` the workbench builds it: ``STANDARD_SPEC`` fitted (round 0), then per round ``diagnose`` and the
   fit of its suggestion, until nothing is missing, the held-out free-run error stops falling (< 1 %) or
   ``rounds`` are done; last, the kept structure fitted once more with the joint sensors' ``noise`` (its std from
   the residual; the motion's parameters come out the same): the policy and the machine's joint controller see
   noisy positions on the machine, and that noise dithers commands out of the dead zones (without it the worn
   stand-in's dig_dump_return ended 0.01 m further from the return pose, 2/5 successes against the machine's 4/5).
   Written as ``fitted.yaml`` (and ``eq1.yaml``, Eq. 1 fitted to the same bags: the paper's model of the machine).
   With ``spread`` also the model's uncertainty (``jackknife_models``): the fitted structure refitted without each
   fit episode in turn, each refit's deviation from their mean scaled by sqrt(n - 1) and added to the fitted
   parameters (n models whose spread is the jackknife estimate of the fitted parameters' standard error), written
   as ``spread_I.yaml``.
4. ``closed_loop_*``: the policy in the virtual excavator from ``episodes`` start states (the seeds ``exact eval``
   uses, 1_000_000 + i) on ``fitted`` (the prediction), on ``eq1`` (for comparison: what a pretest on the paper's
   linear model would predict), with ``adapt`` also ``fitted_adapted`` (valve commands decoded for the fitted model,
   ``exact.policy.decoding``, as ``act_policy -p machine_model:=fitted.yaml`` would run), with ``spread`` on each
   jackknife model (``spread_I``), and with ``truth`` (a plant; validation only, a real pretest has no such thing)
   the machine itself, as it is and adapted.
5. ``open_loop`` (with ``data``, the policy's demonstration bags): the paper's protocol on the held-out
   demonstration, joints integrated by the published Eq. 1 and by the fitted model (``exact.policy.eval.protocols``);
   a joint-target policy's targets are followed as given (no valve model enters): one row, ``targets``.

Prediction: successes / episodes by the task's criterion with the 95 % Wilson interval; the failure modes of the
others (``failure_mode``); the decision ``go`` when the interval's lower end is at least ``threshold``, ``no-go``
when its upper end is below it, else ``undecided`` (more episodes would decide; not a go). The interval is the
episodes' (binomial) only; ``spread`` adds the model's: the count on each jackknife model, their range and the
decisions it allows (``verdict.model_spread``; ``fragile`` when they differ).
"""

from __future__ import annotations

import dataclasses
import json
import math
import shutil
import time
from collections.abc import Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from exact.data import bagio, schema
from exact.hydraulics import save_model
from exact.jsonutil import json_safe
from exact.operators.criteria import REACH_TOLERANCE
from exact.policy.decoding import TRAINING_PLANT, machine_decoding
from exact.policy.eval.evaluate import (
    Row,
    closed_loop_metrics,
    load_held_out,
    load_policy,
    offline_metrics,
)
from exact.policy.eval.metrics import wilson_interval
from exact.policy.eval.protocols import ClosedLoop, ClosedLoopConfig, ClosedLoopEpisode, offline_protocol
from exact.policy.execution import Execution, parse_execution

FORMAT = 'exact-pretest-1'
#: ``model`` value that lets the workbench build the model (diagnose rounds).
AUTO = 'auto'
#: Eq. 1, fitted: the paper's model structure.
EQ1_SPEC = 'linear'
#: Round 0 of ``AUTO``: the effects every excavator's valves show (``realistic.yaml``'s structure less payload and
#: oil temperature, which need signals, and the sensor noise, added after the rounds). Starting from Eq. 1 instead,
#: the diagnose rounds add one effect per joint a round and stalled at 0.44 rad swing free-run error on a worn
#: machine's 120 s (this start: 0.03 rad).
STANDARD_SPEC = 'linear+delay+lag+dead_zone+saturation+asymmetry+flow_sharing'
#: A round must cut the mean held-out free-run error by this fraction to be kept.
MIN_GAIN = 0.01
RESULT_FILE = 'pretest.json'
#: Excitation that predicts a policy whose episodes end near a tolerance: on a dig_dump policy ending 0.1-0.2 m^3
#: from the criterion, 120 s fitted the boom's dead zone 0.0009 narrow and predicted 0.10-0.15 m^3 more soil on
#: every start (5/15 for the machine's 1/15); 300 s predicted every start within 0.025 m^3 (0/15; on the home
#: plant 15/20 for 13/20 where 120 s said 16/20; docs/pretest.md, campaign 11).
NEAR_TOLERANCE_EXCITATION_S = 300.0
#: Closed-loop rows ``PretestConfig.skip_rows`` may leave out (the prediction, 'fitted', always runs).
SKIPPABLE = ('fitted_adapted', 'eq1', 'machine', 'machine_adapted')
#: Name prefix of the closed-loop rows on the jackknife models (``spread_0``, ``spread_1``, ...).
SPREAD_ROW = 'spread'
#: A fitted parameter is loose (``loose_parameters``) when its jackknife standard error is at least this share of
#: its value (dropping one fit episode then moves it by about its own size) and, for a bounded parameter, at least
#: ``LOOSE_RANGE_SHARE`` of its range: the second keeps out the near-zero terms of an effect the machine lacks
#: (a payload gain of 0.001 +- 0.007 on [-1, 10], a sensor noise of 0.0005 +- 0.0003 on [0, 1]) that change nothing.
LOOSE_RATIO = 0.5
LOOSE_RANGE_SHARE = 0.01
#: Failure modes (``failure_mode``) and what each means.
MODES: dict[str, str] = {
    'success': 'met the task criterion',
    'overshot': 'came within the tolerance of the target but did not end there',
    'stalled': 'stood still away from the target (commands inside the dead zones, or the policy stopped)',
    'step_limit': 'still moving at the step limit without reaching the target',
}


@dataclass(frozen=True)
class PretestConfig:
    """Settings of a pretest.

    Attributes:
        model: Valve-model spec fitted to the bags, a model YAML used as given, or ``AUTO`` (diagnose rounds).
        rounds: Most diagnose-and-fit rounds with ``AUTO``.
        episodes: Closed-loop start states per row.
        seed_base: Episode i starts from seed ``seed_base + i`` (``exact eval``'s default: the same starts).
        threshold: Success rate the policy needs for a go.
        adapt: Also run the policy decoded for the fitted model (``fitted_adapted``).
        hold_drift: With ``adapt``: the decoding holds the fitted model's drift at neutral (a leak) with the valve.
        training_plant: The plant the policy's demonstrations were recorded on (the decoding's reference).
        eq1: Also run on Eq. 1 fitted to the same bags (``eq1``).
        truth: A plant to run as the machine itself (validation of the pretest; never part of a real one).
        signals: Measured signals of the bags (``NAME=TOPIC[:FIELD]``, as ``exact model --signal``).
        holdout: Fraction of the bags' episodes held out for scoring the models.
        max_steps, still_s, render_resolution, jpeg_quality: closed-loop settings (``ClosedLoopConfig``);
            render_resolution None: the recorded demonstrations' size with ``data``, else the policy's input size.
        backend, threads, device: Inference (as ``exact eval``).
        skip_rows: Closed-loop rows not to run (``SKIPPABLE``; e.g. the machine's own row, known from an earlier
            pretest of the same policy, starts and machine).
        execution: How the policy's chunks are executed in every row (``exact.policy.execution`` spec, as
            ``act_policy -p execution:=SPEC``, e.g. 'ensemble:m=0.01' of the dig tasks' recipe); None: the
            checkpoint's own.
        candidates: Extra effects the ``AUTO`` rounds' diagnosis tries besides the library's (spec terms of user
            effects, 'my_effects.py:Stiction', as ``exact model diagnose --candidate``).
        spread: Also run the jackknife models (``jackknife_models``): the prediction's spread from the model's
            parameter uncertainty (one more closed-loop row per fit episode).
    """

    model: str = AUTO
    rounds: int = 6
    episodes: int = 20
    seed_base: int = 1_000_000
    threshold: float = 0.7
    adapt: bool = False
    hold_drift: bool = True
    training_plant: str = TRAINING_PLANT
    eq1: bool = True
    truth: str | None = None
    signals: tuple[str, ...] = ()
    holdout: float = 0.25
    max_steps: int | None = None
    still_s: float = 2.0
    render_resolution: tuple[int, int] | None = None
    jpeg_quality: int = 90
    backend: str = 'torch'
    threads: int | None = None
    device: str = 'cpu'
    skip_rows: tuple[str, ...] = ()
    execution: str | None = None
    candidates: tuple[str, ...] = ()
    spread: bool = False

    def __post_init__(self) -> None:
        if self.execution is not None:
            parse_execution(self.execution)  # ValueError naming the spec
        if self.candidates:
            from exact.workbench.spec import parse_term

            for term in self.candidates:
                parse_term(term, 'candidate')  # ConfigError naming the term (a file that is not there, say)
            if self.model != AUTO:
                raise ValueError(f'candidates: only the {AUTO!r} model rounds diagnose, got model {self.model!r}')
        bad = sorted(set(self.skip_rows) - set(SKIPPABLE))
        if bad:
            raise ValueError(f'skip_rows: {bad} not among the rows that can be skipped {list(SKIPPABLE)}')
        if self.episodes < 1:
            raise ValueError(f'episodes: must be >= 1, got {self.episodes}')
        if self.rounds < 0:
            raise ValueError(f'rounds: must be >= 0, got {self.rounds}')
        if not 0.0 < self.threshold <= 1.0:
            raise ValueError(f'threshold: a success rate in (0, 1], got {self.threshold}')
        if not self.model:
            raise ValueError(f"model: give a spec, a model YAML or {AUTO!r}")


@dataclass
class Timings:
    """Wall time of each stage [s] (``with timings('fit'): ...``)."""

    steps: dict[str, float] = field(default_factory=dict)

    @contextmanager
    def __call__(self, name: str):
        start = time.perf_counter()
        try:
            yield
        finally:
            self.steps[name] = self.steps.get(name, 0.0) + time.perf_counter() - start


# ----------------------------------------------------------------------------------------------------------
# the machine's valve model


def load_measurements(bags: Sequence[str | Path], signals: Sequence[str] = (), holdout: float = 0.25) -> Any:
    """The machine's bags as a workbench ``Dataset`` (checked; errors name the bag and topic). The payload
    (``schema.PAYLOAD``, the onboard weighing) is read where the first bag has it and ``signals`` name none."""
    from exact.workbench.data import LoadOptions, SignalSpec, load_dataset

    specs = [SignalSpec.parse(s) for s in signals]
    paths = bagio.bag_paths(bags)
    if paths and not any(s.name == 'payload' for s in specs) and schema.PAYLOAD in bagio.bag_topics(paths[0]):
        specs.append(SignalSpec('payload', schema.PAYLOAD, 'data'))
    return load_dataset(list(bags), LoadOptions(holdout=holdout, signals=tuple(specs)))


def standard_spec(ds: Any) -> str:
    """Round 0 of ``AUTO`` for these data: ``STANDARD_SPEC``, with ``payload`` where the bags measured a load
    (an unmeasured load biases the boom: a dead zone 0.6 points wide and a weaker lift on ``heavy_bucket``)."""
    if ds.has_payload and any(float(np.nanmax(seg.payload, initial=0.0)) > 0.0 for seg in ds.segments):
        return STANDARD_SPEC.replace('+flow_sharing', '+payload+flow_sharing')
    return STANDARD_SPEC


def heldout_rmse(model: Any, ds: Any) -> list[float]:
    """Held-out free-run joint RMSE per joint [rad] (the workbench's score)."""
    from exact.workbench import evaluate

    return [float(v) for v in evaluate(model, ds.view('heldout')).free_run.rmse]


def fit_machine(ds: Any, spec: str, rounds: int, out: Path, progress: bool = False,
                candidates: Sequence[str] = ()) -> tuple[Path, list[dict]]:
    """Fit the machine's model (module docstring, stage 3) -> (``out/fitted.yaml``, the rounds: spec, held-out
    free-run RMSE per joint, seconds, the diagnosis' suggestion); ``candidates``: user effects the rounds'
    diagnosis tries too."""
    from exact.workbench import diagnose, fit_model

    history: list[dict] = []

    def fit(text: str, name: str) -> tuple[Path, float]:
        start = time.perf_counter()
        outcome = fit_model(text, ds)
        path = out / f'{name}.yaml'
        save_model(outcome.model, path)
        rmse = heldout_rmse(outcome.model, ds)
        history.append({'round': len(history), 'spec': text, 'file': str(path), 'heldout_rmse_rad': rmse,
                        'fit_s': outcome.seconds, 'seconds': time.perf_counter() - start, 'notes': outcome.notes,
                        'kept': True})
        return path, float(np.mean(rmse))

    if spec != AUTO:
        path, _ = fit(spec, 'fitted')
        return path, history
    kept = standard_spec(ds)
    path, best = fit(kept, 'round0')
    with tqdm(total=rounds, desc='fit (diagnose rounds)', unit='round', disable=not progress,
              dynamic_ncols=True) as bar:
        for r in range(1, rounds + 1):
            start = time.perf_counter()
            suggestion = diagnose(ds, str(path), candidates).suggestion()
            history[-1]['diagnose_s'] = time.perf_counter() - start
            history[-1]['suggestion'] = suggestion
            bar.update(1)
            if suggestion is None:
                break
            new_path, score = fit(suggestion, f'round{r}')
            bar.set_postfix(rmse=f'{score:.4f}')
            if score > best * (1 - MIN_GAIN):
                history[-1]['kept'] = False
                break
            path, best, kept = new_path, score, suggestion
    if 'noise' not in kept.split('+'):
        path, _ = fit(f'{kept}+noise', 'sensor_noise')
        history[-1]['step'] = 'sensor noise'
    shutil.copyfile(path, out / 'fitted.yaml')
    return out / 'fitted.yaml', history


def final_spec(history: list[dict]) -> str:
    """The spec of the model ``fit_machine`` wrote as ``fitted.yaml`` (its last kept fit)."""
    return next(h['spec'] for h in reversed(history) if h['kept'])


def jackknife_models(ds: Any, spec: str, fitted: Path, out: Path, progress: bool = False) -> list[dict[str, Any]]:
    """The fitted model's parameter uncertainty as models (module docstring, stage 3): ``spec`` refitted on the
    fit episodes less one, for each; refit i's deviation from the refits' mean, times sqrt(n - 1), added to the
    fitted parameters (clipped into their bounds) -> ``out/spread_I.yaml``. The n models average to the fitted one
    and their spread is the jackknife standard error: a policy whose count moves between them depends on a
    parameter the measurements do not pin down. -> [{file, without (the episode left out)}]; ValueError when
    fewer than 2 episodes are fitted."""
    from exact.hydraulics import load_model
    from exact.workbench import fit_model

    episodes = [b for b in ds.sources if any(s.source == b and not s.heldout for s in ds.segments)]
    if len(episodes) < 2:
        raise ValueError(f'spread: the jackknife needs at least 2 fit episodes, these bags give {len(episodes)} '
                         '(record more episodes, or lower --holdout)')
    full = load_model(fitted)
    names = full.param_names()
    theta, (lo, hi) = full.get_params(names), full.param_bounds(names)
    refits = []
    for bag in tqdm(episodes, desc='fit (jackknife)', unit='refit', disable=not progress, dynamic_ncols=True):
        less = dataclasses.replace(ds, segments=[dataclasses.replace(s, heldout=True) if s.source == bag else s
                                                 for s in ds.segments])
        refits.append(fit_model(spec, less).model.get_params(names))
    dev = math.sqrt(len(refits) - 1) * (np.array(refits) - np.mean(refits, axis=0))
    models = []
    for i, (bag, d) in enumerate(zip(episodes, dev)):
        m = full.copy()
        m.set_params(np.clip(theta + d, lo, hi), names)
        save_model(m, out / f'{SPREAD_ROW}_{i}.yaml')
        models.append({'file': str(out / f'{SPREAD_ROW}_{i}.yaml'), 'without': bag.name})
    return models


def parameter_spread(fitted: Path, spread: Sequence[dict]) -> dict[str, dict[str, float]]:
    """Each fitted parameter with its jackknife standard error (the RMS of the jackknife models' deviations from
    it; a deviation clipped at a bound counts as clipped): {name: {value, std, bounds}}."""
    from exact.hydraulics import load_model

    full = load_model(fitted)
    names = full.param_names()
    dev = np.array([load_model(m['file']).get_params(names) for m in spread]) - full.get_params(names)
    std = np.sqrt(np.mean(dev ** 2, axis=0))
    lo, hi = full.param_bounds(names)
    return {n: {'value': float(v), 'std': float(e), 'bounds': [float(a), float(b)]}
            for n, v, e, a, b in zip(names, full.get_params(names), std, lo, hi)}


def spread_verdict(closed: dict[str, dict], spread: Sequence[dict], threshold: float) -> dict[str, Any]:
    """The predicted count on the fitted model and on each jackknife model, their range and the decisions they
    give (``fragile`` when those differ); empty without jackknife models."""
    rows = [f'{SPREAD_ROW}_{i}' for i in range(len(spread))]
    if not rows or any(r not in closed for r in rows):
        return {}
    n = closed['fitted']['episodes']
    counts = [closed['fitted']['successes'], *(closed[r]['successes'] for r in rows)]
    decisions = sorted({decide(k, n, threshold)['decision'] for k in counts})
    done = [closed[r].get('mean_done_step') for r in ('fitted', *rows)]  # None/NaN: no success on that model
    return {'models': len(rows), 'without': [m['without'] for m in spread], 'counts': counts,
            'count_range': [min(counts), max(counts)], 'decisions': decisions, 'fragile': len(decisions) > 1,
            'done_steps': [None if d is None or math.isnan(d) else float(d) for d in done]}


def loose_parameters(parameters: dict[str, dict[str, Any]]) -> list[str]:
    """The fitted parameters the measurements hardly determine (``LOOSE_RATIO``, ``LOOSE_RANGE_SHARE``; from
    ``parameter_spread``), loosest first. A joint that never reached its top speed in the excitation leaves its
    ``max_speed`` loose, for one (campaign 15: swing 0.97 +- 1.3 rad/s from 120 s of `new`)."""
    rel = {}
    for name, p in parameters.items():
        value, std = abs(p['value']), p['std']
        lo, hi = p.get('bounds') or (None, None)  # an unbounded side: inf, None once in JSON
        bounded = all(b is not None and math.isfinite(b) for b in (lo, hi))
        wide = not bounded or std >= LOOSE_RANGE_SHARE * (hi - lo)
        if value > 0 and std >= LOOSE_RATIO * value and wide:
            rel[name] = std / value
    return sorted(rel, key=rel.get, reverse=True)


def loose_text(result: dict[str, Any]) -> str:
    """One sentence on ``loose_parameters`` (empty without ``--spread`` or when none is loose)."""
    params = result.get('parameters') or {}
    loose = loose_parameters(params)
    if not loose:
        return ''
    named = ', '.join(f'{n} {params[n]["value"]:.3g} +- {params[n]["std"]:.2g}' for n in loose[:4])
    more = f' and {len(loose) - 4} more' if len(loose) > 4 else ''
    return (f'{named}{more} (jackknife standard error at least {LOOSE_RATIO:.0%} of the value): the bags hardly '
            'determine them; record excitation that drives those joints through them (a top speed needs the '
            'joint saturated) before trusting a prediction that depends on them')


def spread_text(v: dict[str, Any]) -> str:
    """One sentence on ``spread_verdict`` (empty without it)."""
    ms = v.get('model_spread')
    if not ms:
        return ''
    lo, hi = ms['count_range']
    counts = ', '.join(str(k) for k in ms['counts'][1:])
    text = (f'on the {ms["models"]} jackknife models (the fit repeated without each fit episode) the count is '
            f'{counts} of {v["episodes"]} (fitted: {ms["counts"][0]}), range {lo}-{hi}')
    text += (f': the decision could be {" or ".join(ms["decisions"])}' if ms['fragile']
             else f': every one {ms["decisions"][0]}')
    done = ms.get('done_steps') or []
    if len(done) > 1 and done[0] is not None:
        others = ', '.join('-' if d is None else f'{d:.0f}' for d in done[1:])
        text += f'; steps to the task done {others} (fitted: {done[0]:.0f})'
    return text


# ----------------------------------------------------------------------------------------------------------
# closed loop


def failure_mode(task: str, ep: ClosedLoopEpisode, loop: ClosedLoop) -> str:
    """How an episode ended (``MODES``), judged on ``loop``'s simulator right after the episode."""
    if ep.success:
        return 'success'
    if task == 'reach':
        cone, terrain = loop.sim.terrain.cone, loop.sim.terrain
        target = np.array([cone.x, cone.y, terrain.cone_base_z + cone.height])
        if float(np.min(np.linalg.norm(ep.tips - target, axis=1))) <= REACH_TOLERANCE:
            return 'overshot'
    return 'stalled' if ep.reason == 'still' else 'step_limit'


def decide(successes: int, episodes: int, threshold: float) -> dict[str, Any]:
    """Go / no-go from the 95 % Wilson interval of the success rate against ``threshold``."""
    lo, hi = wilson_interval(successes, episodes)
    if lo >= threshold:
        decision, why = 'go', f'the 95 % interval [{lo:.2f}, {hi:.2f}] lies above {threshold:.2f}'
    elif hi < threshold:
        decision, why = 'no-go', f'the 95 % interval [{lo:.2f}, {hi:.2f}] lies below {threshold:.2f}'
    else:
        decision, why = 'undecided', (f'the 95 % interval [{lo:.2f}, {hi:.2f}] contains {threshold:.2f}: more '
                                      'episodes would decide (not a go)')
    return {'decision': decision, 'reason': why, 'successes': successes, 'episodes': episodes,
            'success_rate': successes / episodes, 'success_ci95': [lo, hi], 'threshold': threshold}


def run_row(policy: Any, row: Row, loop: ClosedLoop, device: str, progress: bool) -> tuple[list, dict]:
    """One row's closed loop -> (episodes, metrics with the failure modes)."""
    modes: list[str] = []
    runner = row.runner(device)
    eps = loop.run(runner, progress=progress, desc=f'closed loop {row.name}',
                   on_episode=lambda ep: modes.append(failure_mode(policy.task, ep, loop)))
    metrics = closed_loop_metrics(eps, [])
    metrics['failure_modes'] = {m: modes.count(m) for m in MODES if modes.count(m)}
    for detail, mode in zip(metrics['episodes_detail'], modes):
        detail['mode'] = mode
    return eps, metrics


def row_execution(config: PretestConfig) -> Execution:
    """The execution of every row: ``config.execution``, else the checkpoint's own."""
    return parse_execution(config.execution) if config.execution else Execution('config')


def closed_loop_rows(policy: Any, fitted: Path, eq1: Path | None, config: PretestConfig,
                     spread: Sequence[dict] = ()) -> list[tuple[Row, str]]:
    """(row, plant) pairs of stage 4, in report order (``spread``: the jackknife models)."""
    ckpt = policy.checkpoint
    decoding = None
    if config.adapt:
        if ckpt.config.action_mode != 'valve':
            raise ValueError(f'adapt: the policy outputs {ckpt.config.action_mode!r} actions, not valve commands')
        decoding = machine_decoding(fitted, config.training_plant, dead_zone=ckpt.config.valve_dead_zone,
                                    hold_drift=config.hold_drift)
    runtime = {'backend': config.backend, 'threads': config.threads, 'autocast': None, 'input_size': None}

    def row(name: str, label: str, dec: Any = None) -> Row:
        return Row(name, label, ckpt, row_execution(config), policy.members, dict(runtime), dec)

    rows = [(row('fitted', 'fitted model (the prediction)'), str(fitted))]
    if decoding is not None:
        rows.append((row('fitted_adapted', 'fitted model, decoded for it', decoding), str(fitted)))
    for i, m in enumerate(spread):
        rows.append((row(f'{SPREAD_ROW}_{i}', f'jackknife model {i + 1} (refit without {m["without"]})'), m['file']))
    if eq1 is not None:
        rows.append((row('eq1', 'Eq. 1 fitted (the paper\'s model)'), str(eq1)))
    if config.truth:
        rows.append((row('machine', f'the machine itself ({config.truth}; validation)'), config.truth))
        if decoding is not None:
            rows.append((row('machine_adapted', 'the machine, decoded for the fitted model', decoding),
                         config.truth))
    return [(r, plant) for r, plant in rows if r.name not in config.skip_rows]


def run_closed_loop(policy: Any, rows: list[tuple[Row, str]], config: PretestConfig, resolution: tuple[int, int],
                    timings: Timings, progress: bool) -> tuple[dict, dict]:
    """Every row of stage 4 -> (episodes by row, metrics by row)."""
    cfg = policy.checkpoint.config
    episodes, metrics = {}, {}
    for row, plant in rows:
        with timings(f'closed_loop_{row.name}'):
            loop = ClosedLoop(policy.task, ClosedLoopConfig(
                episodes=config.episodes, seed_base=config.seed_base, plant=plant, render_resolution=resolution,
                jpeg_quality=config.jpeg_quality, max_steps=config.max_steps, still_s=config.still_s),
                cfg.image_streams, cfg.action_mode, (cfg.image_height, cfg.image_width))
            episodes[row.name], metrics[row.name] = run_row(policy, row, loop, config.device, progress)
            metrics[row.name].update({'label': row.label, 'plant': plant,
                                      'decoding': row.decoding.summary() if row.decoding is not None else None,
                                      **decide(metrics[row.name]['successes'], config.episodes, config.threshold)})
    return episodes, metrics


# ----------------------------------------------------------------------------------------------------------
# the paper's open-loop protocol


def open_loop(policy: Any, data: Sequence[str | Path], fitted: Path, config: PretestConfig) -> tuple[dict, Any]:
    """Stage 5: the held-out demonstration integrated by the published Eq. 1 and by the fitted model -> (metrics by
    model, the held-out data)."""
    from exact.hydraulics import load_model

    out: dict[str, Any] = {}
    held = load_held_out(data, policy, None, 'paper_linear')
    models = (('paper_eq1', held.valve_model), ('fitted', load_model(fitted)))
    if held.action_mode != 'valve':  # joint targets are followed as given: no valve model, one row
        models = (('targets', None),)
    for name, model in models:
        held = dataclasses.replace(held, valve_model=model, valve_model_name=str(fitted) if name == 'fitted'
                                   else held.valve_model_name if model is not None else None)
        runner = Row('act', 'act', policy.checkpoint, row_execution(config), policy.members,
                     {'backend': config.backend, 'threads': config.threads}).runner(config.device)
        a = held.arrays
        res = offline_protocol(runner, a.joints, a.actions, a.images, a.streams, held.action_mode,
                               held.valve_model, held.machine, held.dt)
        m = offline_metrics(res, policy.checkpoint.normalizer, held.machine)
        keep = ('joint_rmse_rad', 'joint_rmse_mean_rad', 'reference_joint_rmse_mean_rad', 'tip_error_mean_m',
                'tip_error_final_m', 'action_l1_normalised', 'steps')
        out[name] = {k: m[k] for k in keep}
        out[name].update({'valve_model': held.valve_model_name, 'episode': held.episode.name,
                          'passes': bool(m['tip_error_final_m'] <= REACH_TOLERANCE)})
    return out, held


# ----------------------------------------------------------------------------------------------------------
# the pretest


def pretest(policy_source: str | Path | Sequence[str | Path], bags: Sequence[str | Path], out_dir: str | Path,
            config: PretestConfig = PretestConfig(), data: Sequence[str | Path] | None = None,
            task: str | None = None, progress: bool = False, report: bool = True) -> dict[str, Any]:
    """Run the pretest (module docstring) -> the result, also written to ``out_dir/pretest.json`` (and
    ``report.html`` with ``report``)."""
    import torch

    wall = time.perf_counter()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    timings = Timings()
    if config.threads:
        torch.set_num_threads(int(config.threads))
    with timings('load_policy'):
        policy = load_policy(policy_source, task, config.device)
    with timings('load_bags'):
        ds = load_measurements(bags, config.signals, config.holdout)
    with timings('fit'):
        fitted, history = fit_machine(ds, config.model, config.rounds, out, progress, config.candidates)
    spread: list[dict] = []
    if config.spread:
        with timings('fit_spread'):
            spread = jackknife_models(ds, final_spec(history), fitted, out, progress)
    eq1 = None
    if config.eq1:
        with timings('fit_eq1'):
            eq1 = _eq1(history, ds, out)
    offline, held = {}, None
    if data:
        with timings('open_loop'):
            offline, held = open_loop(policy, data, fitted, config)
    cfg = policy.checkpoint.config
    resolution = config.render_resolution or (held.recorded_size if held is not None
                                              else (cfg.image_height, cfg.image_width))
    rows = closed_loop_rows(policy, fitted, eq1, config, spread)
    episodes, closed = run_closed_loop(policy, rows, config, tuple(resolution), timings, progress)
    result = _assemble(policy, bags, ds, fitted, eq1, history, closed, offline, config, resolution)
    if spread:
        result['verdict']['model_spread'] = spread_verdict(closed, spread, config.threshold)
        result['spread_models'] = spread
        result['parameters'] = parameter_spread(fitted, spread)
    result['steps_s'] = timings.steps
    result['wall_time_s'] = time.perf_counter() - wall
    result = json_safe(result)
    result['files'] = {'result': str(out / RESULT_FILE), 'fitted_model': str(fitted)}
    if report:
        from exact.policy.pretest.report import write_html

        with timings('report'):
            result['files']['report'] = str(write_html(out / 'report.html', result, episodes))
        result['steps_s'] = timings.steps
    (out / RESULT_FILE).write_text(json.dumps(result, indent=2) + '\n')
    return result


def _eq1(history: list[dict], ds: Any, out: Path) -> Path:
    """Eq. 1 fitted to the bags (the round of a spec that is Eq. 1 itself is reused)."""
    from exact.workbench import fit_model

    if history and history[0]['spec'] == EQ1_SPEC:
        path = out / 'eq1.yaml'
        shutil.copyfile(history[0]['file'], path)
        return path
    save_model(fit_model(EQ1_SPEC, ds).model, out / 'eq1.yaml')
    return out / 'eq1.yaml'


def _assemble(policy: Any, bags: Sequence[str | Path], ds: Any, fitted: Path, eq1: Path | None, history: list[dict],
              closed: dict, offline: dict, config: PretestConfig, resolution: Sequence[int]) -> dict[str, Any]:
    """The result (what ``pretest.json`` holds, less the timings and files)."""
    from exact.hydraulics import load_model

    models = {'fitted': heldout_rmse(load_model(fitted), ds)}
    if eq1 is not None:
        models['eq1'] = heldout_rmse(load_model(eq1), ds)
    pred = closed['fitted']
    verdict = {k: pred[k] for k in ('decision', 'reason', 'successes', 'episodes', 'success_rate', 'success_ci95',
                                    'threshold')}
    verdict.update(fragility(pred, config.threshold))
    if 'fitted_adapted' in closed:
        adapted = closed['fitted_adapted']
        verdict['adapted'] = {k: adapted[k] for k in ('decision', 'reason', 'successes', 'success_rate',
                                                      'success_ci95')}
        verdict['recommendation'] = ('run with the machine model (act_policy -p machine_model:=fitted.yaml)'
                                     if adapted['success_rate'] > pred['success_rate'] else 'run as trained')
    summary = ds.summary()
    return {
        'format': FORMAT, 'task': policy.task, 'policy': str(policy.source), 'checkpoints': policy.paths,
        'bags': [str(b) for b in bags], 'measurements': summary, 'excitation_s': excitation_seconds(summary),
        'model_spec': config.model, 'candidates': list(config.candidates), 'fitted_model': str(fitted),
        'eq1_model': str(eq1) if eq1 else None,
        'fit_rounds': history, 'heldout_free_run_rmse_rad': models,
        'config': {k: (list(v) if isinstance(v, tuple) else v) for k, v in config.__dict__.items()},
        'render_resolution': list(resolution), 'verdict': verdict, 'closed_loop': closed, 'open_loop': offline,
        'modes': MODES,
    }


def fragility(row: dict[str, Any], threshold: float) -> dict[str, Any]:
    """How firm a row's predicted count is: its episodes near a tolerance (``near_tolerance``), the decisions
    their count range allows, and ``fragile`` when one of those differs from the row's decision."""
    near = row.get('near_tolerance')
    if not near:
        return {}
    n = row['episodes']
    allowed = sorted({decide(k, n, threshold)['decision'] for k in near['count_range']} | {row['decision']})
    return {'near_tolerance': {**near, 'decisions': allowed}, 'fragile': len(allowed) > 1}


def fragility_text(v: dict[str, Any]) -> str:
    """One sentence on ``fragility`` (empty when no episode ended near a tolerance)."""
    near = v.get('near_tolerance')
    if not near or not near['episodes']:
        return ''
    lo, hi = near['count_range']
    text = (f'{near["episodes"]} of {v["episodes"]} predicted episodes ended within {100 * near["band"]:.0f} % of '
            f'a tolerance ({near["successes"]} inside, {near["failures"]} outside): an error of the model that size '
            f'puts the count anywhere in {lo}-{hi}')
    return text + (f', so the decision could be {" or ".join(near["decisions"])}' if v.get('fragile') else '')


def excitation_advice(result: dict[str, Any]) -> str:
    """What to record when episodes ended near a tolerance on a short excitation (empty otherwise)."""
    near, seconds = result['verdict'].get('near_tolerance'), result.get('excitation_s', math.nan)
    if not near or not near['episodes'] or not seconds < NEAR_TOLERANCE_EXCITATION_S:
        return ''
    return (f'these episodes hinge on the model\'s smallest errors (a dead-zone edge, a top speed): record at least '
            f'{NEAR_TOLERANCE_EXCITATION_S:.0f} s of excitation on the machine (this fit had {seconds:.0f} s) and '
            f'run the pretest again')


def format_result(result: dict[str, Any]) -> str:
    """The result as text (what ``exact pretest`` prints)."""
    v = result['verdict']
    lo, hi = v['success_ci95']
    lines = [f'pretest of {result["policy"]} ({result["task"]}) on {result["excitation_s"]:.0f} s of measurements '
             f'({result["measurements"]["bags"]} bags); model {result["model_spec"]} -> {result["fitted_model"]}',
             f'{"row":<16}{"plant":<22}{"success":>10}{"95 % CI":>14}{"done at":>9}{"steps":>7}  {"decision":<10} '
             'failure modes']
    for name, row in result['closed_loop'].items():
        modes = ', '.join(f'{m} {n}' for m, n in row['failure_modes'].items() if m != 'success') or '-'
        ci = f'[{row["success_ci95"][0]:.2f}, {row["success_ci95"][1]:.2f}]'
        done = row.get('mean_done_step')  # mean steps to the task done (successes; None: none); 'steps': to the end
        done = '-' if done is None or math.isnan(done) else f'{done:.0f}'
        lines.append(f'{name:<16}{Path(row["plant"]).name:<22}{row["successes"]:>5}/{row["episodes"]:<4}{ci:>14}'
                     f'{done:>9}{row["mean_steps"]:>7.0f}  '
                     f'{row["decision"]:<10} {modes}')
    for name, o in result['open_loop'].items():
        lines.append(f'open loop, {name}: joint RMSE {o["joint_rmse_mean_rad"]:.3f} rad, final tip error '
                     f'{o["tip_error_final_m"]:.2f} m ({"passes" if o["passes"] else "fails"})')
    lines.append('times [s]: ' + ', '.join(f'{k} {t:.1f}' for k, t in result['steps_s'].items())
                 + f'; total {result["wall_time_s"]:.1f}')
    lines.append(f'DECISION: {v["decision"].upper()} (predicted success {v["successes"]}/{v["episodes"]}, 95 % '
                 f'interval [{lo:.2f}, {hi:.2f}], threshold {v["threshold"]:.2f})'
                 + (f'; {v["recommendation"]}' if 'recommendation' in v else ''))
    if fragility_text(v):
        lines.append('NEAR THE TOLERANCE: ' + fragility_text(v))
    if excitation_advice(result):
        lines.append('MORE EXCITATION: ' + excitation_advice(result))
    if spread_text(v):
        lines.append('MODEL UNCERTAINTY: ' + spread_text(v))
    if loose_text(result):
        lines.append('LOOSE PARAMETERS: ' + loose_text(result))
    lines.append(f'wrote {result["files"].get("report", "")} and {result["files"]["result"]}')
    return '\n'.join(lines)


def excitation_seconds(summary: dict[str, Any]) -> float:
    """Seconds of measurements a dataset summary counts (fit + held out)."""
    n = sum(summary.get(k, {}).get('samples', 0) for k in ('fit', 'heldout'))
    return float(n) * float(summary.get('dt', 0.1)) if n else math.nan


__all__ = ['AUTO', 'EQ1_SPEC', 'FORMAT', 'LOOSE_RANGE_SHARE', 'LOOSE_RATIO', 'MODES', 'NEAR_TOLERANCE_EXCITATION_S',
           'STANDARD_SPEC', 'PretestConfig', 'SPREAD_ROW', 'Timings', 'closed_loop_rows', 'decide',
           'excitation_advice', 'excitation_seconds', 'failure_mode', 'final_spec', 'fit_machine', 'format_result',
           'fragility', 'fragility_text', 'heldout_rmse', 'jackknife_models', 'load_measurements',
           'loose_parameters', 'loose_text', 'open_loop', 'parameter_spread', 'pretest', 'run_closed_loop',
           'spread_text', 'spread_verdict']
