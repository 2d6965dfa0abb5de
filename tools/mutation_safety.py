#!/usr/bin/env python3
"""Mutation testing of the bridge's safety code (``exact/bridge/safety.py``, ``core.py``, ``codec.py``) with mutmut.

Usage (slow: not part of CI; docs/mutation.md has the numbers and every surviving mutant)::

    tools/run.sh python tools/mutation_safety.py                  # all three files, 2 workers
    tools/run.sh python tools/mutation_safety.py --files codec     # one file
    tools/run.sh python tools/mutation_safety.py --report          # summary of the last run only
    tools/run.sh python tools/mutation_safety.py --with-property   # also the 14 s property test

Self-contained: nothing is written into the checkout. The script copies ``src/exact/exact`` (as ``src/exact``),
``params/`` and the bridge tests into a work directory (default ``/tmp/exact-mutation``), writes mutmut's
``setup.cfg`` and a ``pytest.ini`` there and runs ``mutmut run`` inside it (mutmut then works in
``<workdir>/mutants``). ``PYTHONPATH`` entries that provide the checkout's ``exact`` package are dropped, so
the tests can only import the mutated copy. mutmut (PyPI) is installed into the active environment on demand.

Every mutant ends as killed (a test failed; a timeout counts as killed), survived (every test passed; also
"no tests": no selected test calls the function), suspicious, or equivalent: a survivor whose change matches an
entry of ``EQUIVALENT`` below (function, removed line, added line), each one justified in docs/mutation.md. The
score is killed / (all - equivalent). The exit status is 1 if the score is below ``--min-score`` (95 %).
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import os
import re
import shutil
import subprocess
import sys
import time
from collections import defaultdict
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
FILES = {'safety': 'safety.py', 'core': 'core.py', 'codec': 'codec.py'}
#: Tests run against the mutants (those that exist when the script starts; the consent tests are optional).
TESTS = (
    'test/core/test_bridge_safety.py',
    'test/core/test_bridge_codec.py',
    'test/core/test_bridge_bus.py',
    'test/core/test_bridge_consent.py',
    'test/core/test_bridge_mutants.py',
)
#: 100,000 streams, ~14 s per run (much more under mutmut's trampolines): only with ``--with-property``.
PROPERTY_TEST = 'test/core/test_bridge_property.py'

#: Why a kind of surviving mutant cannot change behaviour (referenced by ``EQUIVALENT``).
WHY = {
    'field_max': 'raises the accepted raw maximum of a signal without a DBC range above (1 << length) - 1, the '
                 'largest value the field can hold: no frame can carry a larger value',
    'unused': '_Layout.counter_shift is never read (the codec reads the counter through cantools)',
    'strict_default': 'drops strict=True: it is the default of the cantools function',
    'falsy': 'None for False: cantools only tests the flag for truth',
    'dlc': 'python-can sets dlc = len(data) when dlc is None, and data is always lay.length bytes',
    'extended': 'drops is_extended_id=True: it is the default of can.Message',
    'int_div': 'COUNTER_MODULO / 2 is 8.0, and an int compares with 8.0 as with 8',
    # safety.py and core.py
    'int_branch': 'the line runs only for dc != 0 (dc == 0 is handled just before) and on integers, so dc >= 0, '
                  'dc <= 0 and dc < 1 select exactly what dc > 0 and dc < 0 select',
    'dp_zero': 'differs only for dp == 0 (previous output at neutral), where both branches allow s: abs(dp) + s = s',
    'at_equality': 'differs only when the value equals the bound, where both branches give the same output '
                   '(c == n + allowed, or the envelope edge equals the value)',
    'reshape': 'with the installed numpy (2.4), reshape(-2) flattens exactly like reshape(-1)',
    'kind_float': '_four converts to float for every kind other than int: None takes the float branch',
    'step_zero': 'for dt == 0 both give a step of 0: floor(rate * 0 + 1e-6) = 0',
    'falsy_flag': 'None for False in a flag that is only tested for truth (never compared with is, returned or '
                  'counted)',
    'numpy_bool': "None for False in numpy's flags.writeable: the setter takes the truth value, the array is read-only",
    'set_before_use': 'the value is overwritten before it is ever read: arm() sets _armed_at, _stale and '
                      '_target_time, submit() sets _target_flagged, every branch of arm() sets why; _stale and '
                      '_target_time are read only while armed and not stale',
    'dead_attr': '_stamp_last_now is written once and never read',
    'out_cache': 'output-array cache: a neutral output takes _NEUTRAL_ARRAY before the cache is consulted (so its '
                 'initial entry is never used), and a neutral tuple that is not NEUTRAL4 itself gets a new '
                 'read-only uint16 array with the same values',
    'clock_fast_eq': 'an equal time now goes to the slow path, which records and accepts it the same way',
    'clock_slow': 'the slow path is reached only by a time that is not finite, earlier than the last one, or not '
                  'comparable with a float (TypeError): an equal time never gets there, and its last two lines '
                  '(record, accept) are reached by no real number',
    'same_time': 'now > last instead of now >= last: when equal, the assignment would write the value already there',
    'clock_done': 'submit() has already recorded now with _clock(now) (and returned on a bad time), so '
                  'foreign_source(..., None) leaves the clock where foreign_source(..., now) does',
    'no_consent_prev': '_enable_prev is read only with require_consent, which never changes for a machine (frozen '
                       'config): the value written in the no-consent branch is never read',
    'type_fast_path': 'type(v) is only a fast path: without it ints reach the numbers.Integral branch and floats '
                      'the numbers.Real branch, with the same result',
    'worst_max': 'break after a bad_type value: worst is already 4, the maximum, so the command is refused with '
                 'bad_type either way',
    'unused_index': 'the tuple entry is never selected: worst 0 is no rejection; state ARMED (index 1) takes the '
                    "'no_command' branch before; state OPERATOR (index 5) exists only with require_consent, which "
                    "takes the 'rc_lost' branch before",
    'dup_first': 'stamp == last was refused as duplicate_stamp just before, so stamp <= last selects what '
                 'stamp < last selects',
    'relock_same': 'when both a source and a locked one exist they are equal here (another one was refused as '
                   'foreign_source), so assigning again changes nothing; without a source both keep the lock',
    'dt_unused': 'dt of a tick whose time was refused: the refusal faulted the bridge, so the tick is not ARMED and '
                 'never uses dt',
    'nominal': 'for dt >= control_period_s, max_step(dt) caps dt at the period: it equals the precomputed step',
    'sources_init': 'the first identify() that names a publisher replaces both initial values (a publisher named '
                    "'' keeps _seq at its initial None: the same); an empty list returns before reading them",
    'clock_done_step': 'step() has ticked at now (tick records the time) before sending, so fault(error, None) '
                       'leaves the clock where fault(error, now) does',
    'step_observe_now': 'observe_operator uses now only to arm on a new enable press and to latch a new RC e-stop; '
                        'on_frame sees both edges when the frame arrives (with its time), so in step() it only '
                        'repeats the last input or reports it lost, and tick(now) records the time right after',
    'published_unarmed': "source '' instead of None is passed only while the bridge is not armed; submit() then "
                         'refuses the command (not_armed, estop, fault or earlier) before any source is locked',
}

#: Surviving mutants that cannot change behaviour: (function, line removed, line added) exactly as the
#: report prints them (stripped, several lines joined with ' / ', '' for none) -> key of ``WHY``.
EQUIVALENT: dict[tuple[str, str, str], str] = {
    # codec.py
    ('_layout', 'hi = (1 << sig.length) - 1 if sig.maximum is None else round((sig.maximum - sig.offset) / sig.scale)',
     'hi = (1 << sig.length) + 1 if sig.maximum is None else round((sig.maximum - sig.offset) / sig.scale)'):
        'field_max',
    ('_layout', 'hi = (1 << sig.length) - 1 if sig.maximum is None else round((sig.maximum - sig.offset) / sig.scale)',
     'hi = (2 << sig.length) - 1 if sig.maximum is None else round((sig.maximum - sig.offset) / sig.scale)'):
        'field_max',
    ('_layout', 'counter_shift=shifts[COUNTER_SIGNAL],', 'counter_shift=None,'): 'unused',
    ('ValveCodec.__init__',
     "self.db = cantools.database.load_file(str(self.dbc_path), database_format='dbc', strict=True)",
     "self.db = cantools.database.load_file(str(self.dbc_path), database_format='dbc', )"): 'strict_default',
    ('ValveCodec.check', 'fields = lay.message.decode(data, decode_choices=False, scaling=False)',
     'fields = lay.message.decode(data, decode_choices=None, scaling=False)'): 'falsy',
    ('ValveCodec.check', 'fields = lay.message.decode(data, decode_choices=False, scaling=False)',
     'fields = lay.message.decode(data, decode_choices=False, scaling=None)'): 'falsy',
    ('ValveCodec.check', 'if step >= COUNTER_MODULO // 2:', 'if step >= COUNTER_MODULO / 2:'): 'int_div',
    # safety.py and core.py (generated from the report, reviewed one by one)
    ('_limit_values',
     'if (dc > 0 and dp > 0) or (dc < 0 and dp < 0):',
     'if (dc >= 0 and dp > 0) or (dc < 0 and dp < 0):'): 'int_branch',
    ('_limit_values',
     'if (dc > 0 and dp > 0) or (dc < 0 and dp < 0):',
     'if (dc > 0 and dp > 0) or (dc <= 0 and dp < 0):'): 'int_branch',
    ('_limit_values',
     'if dc > 0:',
     'if dc >= 0:'): 'int_branch',
    ('_limit_values',
     'if (dc > 0 and dp > 0) or (dc < 0 and dp < 0):',
     'if (dc > 0 and dp > 0) or (dc < 1 and dp < 0):'): 'int_branch',
    ('_limit_values',
     'if (dc > 0 and dp > 0) or (dc < 0 and dp < 0):',
     'if (dc > 0 and dp >= 0) or (dc < 0 and dp < 0):'): 'dp_zero',
    ('_limit_values',
     'if (dc > 0 and dp > 0) or (dc < 0 and dp < 0):',
     'if (dc > 0 and dp > 0) or (dc < 0 and dp <= 0):'): 'dp_zero',
    ('_limit_values',
     'allowed = (dp if dp > 0 else -dp) + s',
     'allowed = (dp if dp >= 0 else -dp) + s'): 'dp_zero',
    ('_limit_values',
     'if (dc > 0 and dp > 0) or (dc < 0 and dp < 0):',
     'if (dc > 0 and dp > 0) or (dc < 0 and dp < 1):'): 'dp_zero',
    ('_limit_values',
     'o = c if dc <= allowed else n + allowed',
     'o = c if dc < allowed else n + allowed'): 'at_equality',
    ('_limit_values',
     'o = c if -dc <= allowed else n - allowed',
     'o = c if -dc < allowed else n - allowed'): 'at_equality',
    ('SafetyStateMachine._operator_output',
     'out.append(a if v < a else b if v > b else v)',
     'out.append(a if v <= a else b if v > b else v)'): 'at_equality',
    ('SafetyStateMachine._operator_output',
     'out.append(a if v < a else b if v > b else v)',
     'out.append(a if v < a else b if v >= b else v)'): 'at_equality',
    ('limit_command',
     't = np.asarray(target, dtype=np.float64).reshape(-1)',
     't = np.asarray(target, dtype=np.float64).reshape(-2)'): 'reshape',
    ('limit_command',
     'p = np.asarray(previous, dtype=np.float64).reshape(-1)',
     'p = np.asarray(previous, dtype=np.float64).reshape(-2)'): 'reshape',
    ('SafetyConfig.__post_init__',
     "rate = _four(self.slew_rate, 'slew_rate', float)",
     "rate = _four(self.slew_rate, 'slew_rate', None)"): 'kind_float',
    ('SafetyConfig.max_step',
     'if not math.isfinite(dt) or dt <= 0:',
     'if not math.isfinite(dt) or dt < 0:'): 'step_zero',
    ('SafetyStateMachine.__init__',
     'self._armed = False',
     'self._armed = None'): 'falsy_flag',
    ('SafetyStateMachine.__init__',
     'self._stale = False',
     'self._stale = None'): 'falsy_flag',
    ('SafetyStateMachine.__init__',
     'self._target_flagged = False',
     'self._target_flagged = None'): 'falsy_flag',
    ('SafetyStateMachine.__init__',
     'self._clock_fault = False',
     'self._clock_fault = None'): 'falsy_flag',
    ('SafetyStateMachine.__init__',
     'self._takeover = False  # the operator took over: OPERATOR until re-armed',
     'self._takeover = None  # the operator took over: OPERATOR until re-armed'): 'falsy_flag',
    ('SafetyStateMachine.__init__',
     'self._enable_prev = False',
     'self._enable_prev = None'): 'falsy_flag',
    ('SafetyStateMachine._clock',
     'ok = False',
     'ok = None'): 'falsy_flag',
    ('SafetyStateMachine._unarm',
     'self._armed = False',
     'self._armed = None'): 'falsy_flag',
    ('SafetyStateMachine._unarm',
     'self._stale = False',
     'self._stale = None'): 'falsy_flag',
    ('SafetyStateMachine.arm',
     'self._takeover = False',
     'self._takeover = None'): 'falsy_flag',
    ('SafetyStateMachine.arm',
     'self._stale = False',
     'self._stale = None'): 'falsy_flag',
    ('SafetyStateMachine.clear_fault',
     'self._clock_fault = False',
     'self._clock_fault = None'): 'falsy_flag',
    ('SafetyStateMachine.observe_operator',
     'self._rearm_block = False',
     'self._rearm_block = None'): 'falsy_flag',
    ('SafetyStateMachine.observe_operator',
     'self._takeover = False',
     'self._takeover = None'): 'falsy_flag',
    ('SafetyStateMachine.submit',
     'self._stale = False',
     'self._stale = None'): 'falsy_flag',
    ('SafetyStateMachine.submit',
     'flagged = False',
     'flagged = None'): 'falsy_flag',
    ('SafetyStateMachine.tick',
     'arr.flags.writeable = False',
     'arr.flags.writeable = None'): 'numpy_bool',
    ('SafetyStateMachine.__init__',
     'self._armed_at = 0.0',
     'self._armed_at = None'): 'set_before_use',
    ('SafetyStateMachine.__init__',
     'self._armed_at = 0.0',
     'self._armed_at = 1.0'): 'set_before_use',
    ('SafetyStateMachine.__init__',
     'self._stale = False',
     'self._stale = True'): 'set_before_use',
    ('SafetyStateMachine.__init__',
     'self._target_time: float | None = None  # receipt time of the target (watchdog reference)',
     'self._target_time: float | None = ""  # receipt time of the target (watchdog reference)'): 'set_before_use',
    ('SafetyStateMachine.__init__',
     'self._target_flagged = False',
     'self._target_flagged = True'): 'set_before_use',
    ('SafetyStateMachine._unarm',
     'self._stale = False',
     'self._stale = True'): 'set_before_use',
    ('SafetyStateMachine._unarm',
     'self._target_time = None',
     'self._target_time = ""'): 'set_before_use',
    ('SafetyStateMachine._update_watchdog',
     'self._target_time = None',
     'self._target_time = ""'): 'set_before_use',
    ('SafetyStateMachine.arm',
     "why = ''",
     'why = None'): 'set_before_use',
    ('SafetyStateMachine.arm',
     "why = ''",
     "why = 'XXXX'"): 'set_before_use',
    ('SafetyStateMachine.__init__',
     ('self._stamp_last_now = -math.inf  # latest ``stamp_now`` seen (the stamp clock '
      'may stop, never matters)'),
     ('self._stamp_last_now = None  # latest ``stamp_now`` seen (the stamp clock may stop, '
      'never matters)')): 'dead_attr',
    ('SafetyStateMachine.__init__',
     ('self._stamp_last_now = -math.inf  # latest ``stamp_now`` seen (the stamp clock '
      'may stop, never matters)'),
     ('self._stamp_last_now = +math.inf  # latest ``stamp_now`` seen (the stamp clock '
      'may stop, never matters)')): 'dead_attr',
    ('SafetyStateMachine.__init__',
     'self._out_array = _NEUTRAL_ARRAY',
     'self._out_array = None'): 'out_cache',
    ('SafetyStateMachine.__init__',
     'self._out_array_of: tuple[int, ...] = NEUTRAL4',
     'self._out_array_of: tuple[int, ...] = None'): 'out_cache',
    ('SafetyStateMachine.tick',
     'if out is NEUTRAL4 or out == NEUTRAL4:',
     'if out is NEUTRAL4 and out == NEUTRAL4:'): 'out_cache',
    ('SafetyStateMachine._clock',
     'if self._last_now <= now < math.inf:  # fast path (False for NaN)',
     'if self._last_now < now < math.inf:  # fast path (False for NaN)'): 'clock_fast_eq',
    ('SafetyStateMachine._clock',
     'if now < self._last_now:',
     'if now <= self._last_now:'): 'clock_slow',
    ('SafetyStateMachine._clock',
     'self._last_now = now',
     'self._last_now = None'): 'clock_slow',
    ('SafetyStateMachine._clock',
     'return True',
     'return False'): 'clock_slow',
    ('SafetyStateMachine.estop',
     'if now is not None and math.isfinite(now) and now >= self._last_now:',
     'if now is not None and math.isfinite(now) and now > self._last_now:'): 'same_time',
    ('SafetyStateMachine.fault',
     'if now is not None and math.isfinite(now) and now >= self._last_now:',
     'if now is not None and math.isfinite(now) and now > self._last_now:'): 'same_time',
    ('SafetyStateMachine.submit',
     ("return self.foreign_source(f'command from {source!r} while locked to {self._source!r}', "
      'now)'),
     ("return self.foreign_source(f'command from {source!r} while locked to {self._source!r}', "
      'None)')): 'clock_done',
    ('SafetyStateMachine.submit',
     ("return self.foreign_source(f'command from {source!r} while locked to {self._source!r}', "
      'now)'),
     "return self.foreign_source(f'command from {source!r} while locked to {self._source!r}', )"): 'clock_done',
    ('SafetyStateMachine.observe_operator',
     'self._enable_prev = enable',
     'self._enable_prev = None'): 'no_consent_prev',
    ('SafetyStateMachine.submit',
     'tv = type(v)',
     'tv = None'): 'type_fast_path',
    ('SafetyStateMachine.submit',
     'tv = type(v)',
     'tv = type(None)'): 'type_fast_path',
    ('SafetyStateMachine.submit',
     'continue',
     'break'): 'worst_max',
    ('SafetyStateMachine.submit',
     "return self._reject(('', 'out_of_range', 'non_integer', 'non_finite', 'bad_type')[worst])",
     ("return self._reject(('XXXX', 'out_of_range', 'non_integer', 'non_finite', 'bad_type')[worst])")): 'unused_index',
    ('SafetyStateMachine.tick',
     "reason = ('disarmed', '', 'watchdog', 'estop', 'fault', 'rc_lost')[state]",
     "reason = ('disarmed', 'XXXX', 'watchdog', 'estop', 'fault', 'rc_lost')[state]"): 'unused_index',
    ('SafetyStateMachine.tick',
     "reason = ('disarmed', '', 'watchdog', 'estop', 'fault', 'rc_lost')[state]",
     "reason = ('disarmed', '', 'watchdog', 'estop', 'fault', 'XXrc_lostXX')[state]"): 'unused_index',
    ('SafetyStateMachine.tick',
     "reason = ('disarmed', '', 'watchdog', 'estop', 'fault', 'rc_lost')[state]",
     "reason = ('disarmed', '', 'watchdog', 'estop', 'fault', 'RC_LOST')[state]"): 'unused_index',
    ('SafetyStateMachine.submit',
     'if stamp < self._last_stamp:',
     'if stamp <= self._last_stamp:'): 'dup_first',
    ('SafetyStateMachine.submit',
     'if source is not None and self._source is None:',
     'if source is not None or self._source is None:'): 'relock_same',
    ('SafetyStateMachine.tick',
     'dt = 0.0',
     'dt = None'): 'dt_unused',
    ('SafetyStateMachine.tick',
     'dt = 0.0',
     'dt = 1.0'): 'dt_unused',
    ('SafetyStateMachine.tick',
     'steps = self._nominal_steps if dt >= self._period else self.config.max_step(dt)',
     ('steps = self._nominal_steps if (dt >= self._period) and False else self.config.max_step(dt)')): 'nominal',
    ('SafetyStateMachine.tick',
     'steps = self._nominal_steps if dt >= self._period else self.config.max_step(dt)',
     'steps = self._nominal_steps if dt > self._period else self.config.max_step(dt)'): 'nominal',
    ('CommandSources.__init__',
     'self._gid: str | None = None',
     'self._gid: str | None = ""'): 'sources_init',
    ('CommandSources.__init__',
     'self._seq: int | None = None',
     'self._seq: int | None = ""'): 'sources_init',
    ('ValveBridge.step',
     'self.safety.fault(error, now)',
     'self.safety.fault(error, None)'): 'clock_done_step',
    ('ValveBridge.step',
     'self.safety.fault(error, now)',
     'self.safety.fault(error, )'): 'clock_done_step',
    ('ValveBridge.step',
     'self.safety.observe_operator(self.rc.view(now), now)',
     'self.safety.observe_operator(self.rc.view(now), None)'): 'step_observe_now',
    ('ValveBridge.submit_published',
     'source = None',
     'source = ""'): 'published_unarmed',
}
for _f in ('ValveCodec._encode_valves', 'ValveCodec.encode_heartbeat', 'ValveCodec.encode_rc_status'):
    _enc = 'payload = lay.message.encode(data, scaling=False, strict=True)'
    EQUIVALENT[(_f, _enc, 'payload = lay.message.encode(data, scaling=None, strict=True)')] = 'falsy'
    EQUIVALENT[(_f, _enc, 'payload = lay.message.encode(data, scaling=False, )')] = 'strict_default'
for _f in ('ValveCodec._encode_valves', 'ValveCodec.encode_heartbeat'):
    EQUIVALENT[(_f, 'dlc=lay.length,', 'dlc=None,')] = 'dlc'
    EQUIVALENT[(_f, 'dlc=lay.length,', '')] = 'dlc'
    EQUIVALENT[(_f, 'is_extended_id=True,', '')] = 'extended'
_rcs = 'return can.Message(timestamp=timestamp, arbitration_id=lay.frame_id, is_extended_id=True, dlc=lay.length,'
EQUIVALENT[('ValveCodec.encode_rc_status', _rcs, _rcs.replace('dlc=lay.length', 'dlc=None'))] = 'dlc'
EQUIVALENT[('ValveCodec.encode_rc_status', _rcs, _rcs.replace(' is_extended_id=True,', ''))] = 'extended'
EQUIVALENT[('ValveCodec.encode_rc_status', _rcs + ' / data=self._seal(lay, payload))',
            _rcs.replace(' dlc=lay.length,', ' data=self._seal(lay, payload))'))] = 'dlc'


def _ensure_mutmut() -> None:
    if importlib.util.find_spec('mutmut') is not None:
        return
    print('mutmut is not installed in this environment: installing it now (pip install mutmut) ...', flush=True)
    rc = subprocess.call([sys.executable, '-m', 'pip', 'install', '--quiet', 'mutmut'])
    if rc != 0 or importlib.util.find_spec('mutmut') is None:
        sys.exit('could not install mutmut: run `tools/run.sh pip install mutmut` and try again')


def _prepare(workdir: Path, files: list[str], tests: list[str], fresh: bool) -> list[str]:
    """Fill ``workdir`` with a copy of the package, params and tests plus the mutmut and pytest config.

    Returns the tests that fail on the unmutated code: they cannot judge a mutant, so mutmut deselects them.
    """
    if fresh and workdir.exists():
        shutil.rmtree(workdir)
    workdir.mkdir(parents=True, exist_ok=True)
    for sub in ('src', 'params', 'test', 'clean'):
        if (workdir / sub).exists():
            shutil.rmtree(workdir / sub)
    ignore = shutil.ignore_patterns('__pycache__', '*.pyc')
    shutil.copytree(ROOT / 'src' / 'exact' / 'exact', workdir / 'src' / 'exact', ignore=ignore)
    shutil.copytree(ROOT / 'params', workdir / 'params', ignore=ignore)
    (workdir / 'test' / 'core').mkdir(parents=True)
    shutil.copy2(ROOT / 'test' / 'conftest.py', workdir / 'test' / 'conftest.py')
    for t in tests:
        shutil.copy2(ROOT / t, workdir / t)
    (workdir / 'pytest.ini').write_text(
        '[pytest]\ntestpaths = test\naddopts = -p no:cacheprovider\nfilterwarnings =\n'
        "    ignore:module 'sre_parse' is deprecated:DeprecationWarning\n"
        "    ignore:module 'sre_constants' is deprecated:DeprecationWarning\n"
    )
    # The clean run mirrors mutmut's layout (<workdir>/mutants/src/exact): the codec finds the DBC four levels
    # above its file, i.e. in <workdir>/params, exactly as the mutants will.
    print('clean run of the tests on the unmutated copy ...', flush=True)
    clean = workdir / 'clean'
    if clean.exists():
        shutil.rmtree(clean)
    shutil.copytree(workdir / 'src', clean / 'src')
    shutil.copytree(workdir / 'test', clean / 'test')
    shutil.copy2(workdir / 'pytest.ini', clean / 'pytest.ini')
    env = _env(workdir)
    env['PYTHONPATH'] = os.pathsep.join(p for p in (str(clean / 'src'), env['PYTHONPATH']) if p)
    res = subprocess.run([sys.executable, '-m', 'pytest', '-q', '-rf', '--tb=no', *tests], cwd=clean, env=env,
                         capture_output=True, text=True)
    failing = re.findall(r'^FAILED (\S+)', res.stdout, flags=re.M)
    if res.returncode not in (0, 1) or (res.returncode == 1 and not failing):
        sys.exit(f'the tests do not run on the unmutated code (pytest exit {res.returncode}):\n{res.stdout[-3000:]}')
    for f in failing:
        print(f'WARNING: fails on the unmutated code, left out of the mutation run: {f}', flush=True)
    lines = ['[mutmut]', 'source_paths = src/', 'only_mutate =']
    lines += [f'    src/exact/bridge/{FILES[f]}' for f in files]
    lines += ['pytest_add_cli_args_test_selection =']
    lines += [f'    {t}' for t in tests]
    if failing:
        lines += ['pytest_add_cli_args =']
        lines += [f'    --deselect={f}' for f in failing]
    lines += ['also_copy =', '    params/', '    pytest.ini', 'use_git_change_detection = false', '']
    (workdir / 'setup.cfg').write_text('\n'.join(lines))
    (workdir / 'deselected.txt').write_text(''.join(f + '\n' for f in failing))
    return failing


def _env(workdir: Path) -> dict[str, str]:
    """The environment of the mutmut run: no PYTHONPATH entry that provides the checkout's ``exact``."""
    env = dict(os.environ)
    paths = env.get('PYTHONPATH', '').split(os.pathsep)
    keep = [p for p in paths if p and not (Path(p) / 'exact' / '__init__.py').exists()]
    env['PYTHONPATH'] = os.pathsep.join(keep)
    env['EXACT_ROOT'] = str(workdir)
    return env


def _status_names() -> dict:
    from mutmut.stats import status_by_exit_code

    return status_by_exit_code


def _diff(workdir: Path, name: str, path: str) -> str:
    cwd = os.getcwd()
    os.chdir(workdir)
    try:
        from mutmut.configuration import reset_config
        from mutmut.mutation.diff_apply import get_diff_for_mutant

        reset_config()
        return get_diff_for_mutant(name, path=path)
    finally:
        os.chdir(cwd)


def _changed_lines(diff: str) -> tuple[str, str]:
    removed = [ln[1:].strip() for ln in diff.splitlines() if ln.startswith('-') and not ln.startswith('---')]
    added = [ln[1:].strip() for ln in diff.splitlines() if ln.startswith('+') and not ln.startswith('+++')]
    return ' / '.join(removed), ' / '.join(added)


def _function_of(name: str) -> str:
    """``exact.bridge.safety.xǁSafetyStateMachineǁtick__mutmut_12`` -> ``SafetyStateMachine.tick``."""
    short = re.sub(r'__mutmut_\d+$', '', name.rpartition('.')[-1])
    if short.startswith('x\u01c1'):
        cls, _, method = short[2:].partition('\u01c1')
        return f'{cls}.{method}'
    return short[2:] if short.startswith('x_') else short


def _report(workdir: Path, files: list[str], show: bool, markdown: bool, min_score: float) -> int:
    status_by_exit_code = _status_names()
    mutants_dir = workdir / 'mutants'
    rows = []
    survivors = []
    equivalents = []
    totals: dict[str, int] = defaultdict(int)
    for f in files:
        rel = f'src/exact/bridge/{FILES[f]}'
        meta = mutants_dir / (rel + '.meta')
        if not meta.exists():
            print(f'{rel}: no results (not run yet?)')
            continue
        data = json.loads(meta.read_text())
        counts: dict[str, int] = defaultdict(int)
        for name, code in sorted(data['exit_code_by_key'].items(), key=lambda kv: _natural(kv[0])):
            status = status_by_exit_code[code]
            if status in ('survived', 'no tests', 'suspicious', 'segfault', 'not checked'):
                removed, added = _changed_lines(_diff(workdir, name, rel))
                func = _function_of(name)
                why = EQUIVALENT.get((func, removed, added))
                if status in ('survived', 'no tests') and why is not None:
                    status = 'equivalent'
                    equivalents.append((f, name, func, removed, added, why))
                else:
                    survivors.append((f, name, status, func, removed, added))
            counts[status] += 1
        total = sum(counts.values())
        killed = counts['killed'] + counts['timeout']
        equivalent = counts['equivalent']
        survived = counts['survived'] + counts['no tests']
        other = total - killed - equivalent - survived
        scored = total - equivalent
        score = 100.0 * killed / scored if scored else 100.0
        rows.append((FILES[f], total, counts['killed'], counts['timeout'], survived, counts['suspicious'], other -
                     counts['suspicious'], equivalent, score))
        for k, v in (('total', total), ('killed', killed), ('equivalent', equivalent), ('survived', survived),
                     ('other', other)):
            totals[k] += v
    if not rows:
        return 2
    deselected = workdir / 'deselected.txt'
    for f in deselected.read_text().split() if deselected.exists() else []:
        print(f'(left out: fails on the unmutated code: {f})')
    header = ('file', 'mutants', 'killed', 'timeout', 'survived', 'suspicious', 'other', 'equivalent', 'score')
    print()
    print(' | '.join(header))
    print(' | '.join('---' for _ in header))
    for r in rows:
        print(' | '.join(str(x) for x in r[:-1]) + f' | {r[-1]:.1f} %')
    scored = totals['total'] - totals['equivalent']
    score = 100.0 * totals['killed'] / scored if scored else 100.0
    print(f"**all** | {totals['total']} | {totals['killed']} (incl. timeouts) | | {totals['survived']} | | "
          f"{totals['other']} | {totals['equivalent']} | **{score:.1f} %**")
    print(f'\nscore: {score:.1f} % of {scored} non-equivalent mutants killed (minimum {min_score:.0f} %)')
    if markdown:  # the equivalent mutants grouped by reason, for docs/mutation.md
        by_why: dict[str, list] = defaultdict(list)
        for f, name, _func, removed, added, why in equivalents:
            by_why[why].append((f, name, removed, added))
        print(f'\n### Equivalent mutants ({len(equivalents)})')
        for why, rows in sorted(by_why.items(), key=lambda kv: list(WHY).index(kv[0])):
            print(f'\n**{why}** ({len(rows)}): {WHY[why]}.\n')
            print('| file | mutant | line | mutated |\n| --- | --- | --- | --- |')
            for f, name, removed, added in rows:
                print(f'| {FILES[f]} | `{_short(name)}` | `{_md(removed)}` | `{_md(added)}` |')
    if survivors and (show or markdown):
        print('\nsurvivors (not in EQUIVALENT):')
        for f, name, status, _func, removed, added in survivors:
            if markdown:
                print(f'| {FILES[f]} | `{_short(name)}` | `{_md(removed)}` | `{_md(added)}` | {status} |')
            else:
                print(f'  {name} [{status}]\n      - {removed}\n      + {added}')
    elif survivors:
        print(f'{len(survivors)} survivor(s): --report --show lists them, `mutmut show NAME` in {workdir} shows one')
    return 0 if score >= min_score else 1


def _short(name: str) -> str:
    """The mutant's name without the module (``x__layout__mutmut_37``)."""
    return name.rpartition('.')[-1]


def _md(text: str) -> str:
    return text.replace('|', '\\|').replace('`', "'") or '(nothing)'


def _natural(name: str) -> tuple:
    m = re.search(r'__mutmut_(\d+)$', name)
    return (name[: m.start()] if m else name, int(m.group(1)) if m else 0)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--files', default='safety,core,codec', help='comma list of safety, core, codec')
    parser.add_argument('--workdir', type=Path, default=Path('/tmp/exact-mutation'))
    parser.add_argument('--max-children', type=int, default=2, help='parallel mutmut workers (default 2)')
    parser.add_argument('--with-property', action='store_true', help=f'also run {PROPERTY_TEST} (slow)')
    parser.add_argument('--resume', action='store_true', help='keep the results of a previous run in --workdir '
                        '(mutmut reruns only what changed)')
    parser.add_argument('--report', action='store_true', help='only print the summary of the last run')
    parser.add_argument('--show', action='store_true', help='list every survivor with its diff')
    parser.add_argument('--markdown', action='store_true', help='list the survivors as a markdown table')
    parser.add_argument('--min-score', type=float, default=95.0)
    parser.add_argument('mutants', nargs='*', help='only these mutants (names as mutmut prints them)')
    args = parser.parse_args()
    files = [f.strip() for f in args.files.split(',') if f.strip()]
    unknown = [f for f in files if f not in FILES]
    if unknown:
        parser.error(f'unknown file(s) {unknown}: choose from {sorted(FILES)}')
    _ensure_mutmut()
    workdir = args.workdir.resolve()
    if not args.report:
        tests = [t for t in TESTS if (ROOT / t).is_file()]
        if args.with_property:
            tests.append(PROPERTY_TEST)
        print(f'mutating {", ".join(FILES[f] for f in files)} in {workdir}\ntests: {" ".join(tests)}', flush=True)
        _prepare(workdir, files, tests, fresh=not (args.resume or args.mutants))
        cmd = [sys.executable, '-m', 'mutmut', 'run', '--max-children', str(args.max_children), *args.mutants]
        t0 = time.perf_counter()
        rc = subprocess.call(cmd, cwd=workdir, env=_env(workdir))
        print(f'\nmutmut run: exit {rc}, {time.perf_counter() - t0:.0f} s wall', flush=True)
        if rc != 0:
            return rc
    return _report(workdir, files, args.show, args.markdown, args.min_score)


if __name__ == '__main__':
    sys.exit(main())
