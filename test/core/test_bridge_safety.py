"""Safety envelope, slew limit, watchdog and state machine of the valve bridge, at every boundary."""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np
import pytest

from exact.bridge.safety import (
    NEUTRAL4,
    STATE_ARMED,
    STATE_DISARMED,
    STATE_ESTOP,
    STATE_FAULT,
    STATE_WATCHDOG_NEUTRAL,
    SafetyConfig,
    SafetyStateMachine,
    limit_command,
)
from exact.config import ConfigError, from_dict, to_dict
from exact.constants import NEUTRAL

N = NEUTRAL
#: 200 counts per 10 ms tick on every joint, envelope 8190 +- 6000 (2190..14190)
CFG = SafetyConfig.symmetric(6000, 20000.0)
STEP = 200
LO, HI = N - 6000, N + 6000
#: slew so fast that only the envelope acts (one tick reaches any value)
FAST = SafetyConfig.symmetric(6000, 2.0e6)
T0 = 1000.0
DT = 0.01


def armed(cfg: SafetyConfig = CFG, t: float = T0) -> SafetyStateMachine:
    sm = SafetyStateMachine(cfg)
    assert sm.tick(t).state == STATE_DISARMED
    assert sm.arm(t)
    return sm


def follow(sm: SafetyStateMachine, values, t: float, stamp: float | None = None):
    res = sm.submit(values, t if stamp is None else stamp, t)
    assert res, res.reason
    return sm.tick(t)


# ---------------------------------------------------------------- configuration
def test_config_defaults_and_yaml_round_trip():
    cfg = SafetyConfig()
    assert cfg.watchdog_timeout_s == 0.2 and cfg.envelope_min == (2190,) * 4 and cfg.envelope_max == (14190,) * 4
    assert cfg.max_step(0.01) == (200,) * 4 and cfg.max_step(0.005) == (100,) * 4
    assert cfg.max_step(1.0) == (200,) * 4 and cfg.max_step(0.0) == (0,) * 4 and cfg.max_step(math.nan) == (0,) * 4
    assert from_dict(SafetyConfig, to_dict(cfg)) == cfg
    assert SafetyConfig(envelope_min=[100, 200, 300, 400]).envelope_min == (100, 200, 300, 400)


@pytest.mark.parametrize(
    'kwargs, match',
    [
        (dict(envelope_min=(8191, 0, 0, 0)), 'envelope_min.swing'),
        (dict(envelope_min=(0, -1, 0, 0)), 'envelope_min.boom'),
        (dict(envelope_max=(16380, 16380, 8189, 16380)), 'envelope_max.stick'),
        (dict(envelope_max=(16380, 16380, 16380, 16381)), 'envelope_max.bucket'),
        (dict(envelope_min=(0, 0, 0)), 'envelope_min: expected 4'),
        (dict(envelope_min=(0.5, 0, 0, 0)), 'expected an integer'),
        (dict(slew_rate=(0.0, 1.0, 1.0, 1.0)), 'slew_rate.swing'),
        (dict(slew_rate=(1.0, math.inf, 1.0, 1.0)), 'slew_rate.boom'),
        (dict(watchdog_timeout_s=0.0), 'watchdog_timeout_s'),
        (dict(watchdog_timeout_s=math.nan), 'watchdog_timeout_s'),
        (dict(control_period_s=-0.01), 'control_period_s'),
        (dict(control_period_s=0.3), 'must not exceed watchdog_timeout_s'),
        (dict(max_stamp_age_s=0.0), 'max_stamp_age_s'),
        (dict(max_future_s=-0.1), 'max_future_s'),
    ],
)
def test_config_checks_name_the_field(kwargs, match):
    with pytest.raises(ValueError, match=match):
        SafetyConfig(**kwargs)


def test_config_from_yaml_errors_name_the_key(tmp_path):
    with pytest.raises(ConfigError, match='watchdog_timeout_s'):
        from_dict(SafetyConfig, {'watchdog_timeout_s': 'fast'}, 'bridge.yaml')
    with pytest.raises(ConfigError, match='bridge.yaml.*watchdog'):
        from_dict(SafetyConfig, {'watchdog': 0.2}, 'bridge.yaml')
    with pytest.raises(ConfigError, match=r'bridge.yaml.*envelope_max\.swing'):
        from_dict(SafetyConfig, {'envelope_max': [100, 9000, 9000, 9000]}, 'bridge.yaml')


# ---------------------------------------------------------------- limit_command (pure)
def test_limit_envelope_edges():
    p = np.array(NEUTRAL4)
    out, f = limit_command([HI, LO, HI - 1, LO + 1], p, FAST, DT)
    assert out.tolist() == [HI, LO, HI - 1, LO + 1] and not f.any_clamped and out.dtype == np.uint16
    out, f = limit_command([HI + 1, LO - 1, 16380, 0], p, FAST, DT)
    assert out.tolist() == [HI, LO, HI, LO] and f.clamped == (True,) * 4 and not f.any_slewed


def test_limit_slew_exactly_at_and_one_above_the_limit():
    p = NEUTRAL4
    out, f = limit_command([N + STEP, N - STEP, N, N], p, CFG, DT)
    assert out.tolist() == [N + STEP, N - STEP, N, N] and not f.any_slewed
    out, f = limit_command([N + STEP + 1, N - STEP - 1, N + 1, N - 1], p, CFG, DT)
    assert out.tolist() == [N + STEP, N - STEP, N + 1, N - 1] and f.slewed == (True, True, False, False)
    # from a deflected position: growth limited by the same step
    out, _ = limit_command([N + 3000] * 4, [N + 1000, N + 1000, N - 1000, N], CFG, DT)
    assert out.tolist() == [N + 1200, N + 1200, N + 200, N + 200]


def test_limit_ramp_down_fast_and_crossing_neutral():
    prev = [N + 5000, N - 5000, N + 5000, N - 40]
    out, f = limit_command([N + 1, N - 4999, N, N - 39], prev, CFG, DT)
    assert out.tolist() == [N + 1, N - 4999, N, N - 39] and not f.any_slewed  # toward neutral: at once
    # across neutral: to neutral at once, then at most one step on the other side
    out, f = limit_command([N - 3000, N + 3000, N - 150, N + 200], prev, CFG, DT)
    assert out.tolist() == [N - STEP, N + STEP, N - 150, N + 200]
    assert f.slewed == (True, True, False, False)


def test_limit_dt_scaling_and_bad_inputs():
    assert limit_command([N + 1000] * 4, NEUTRAL4, CFG, 0.005)[0].tolist() == [N + 100] * 4
    assert limit_command([N + 1000] * 4, NEUTRAL4, CFG, 0.5)[0].tolist() == [N + 200] * 4  # dt capped at the period
    for dt in (0.0, -1.0, math.nan, math.inf):
        assert limit_command([N + 1000] * 4, NEUTRAL4, CFG, dt)[0].tolist() == [N] * 4
    assert limit_command([N - 1000] * 4, [N - 500] * 4, CFG, 0.0)[0].tolist() == [N - 500] * 4
    out, f = limit_command([math.nan, math.inf, -math.inf, N + 50.4], [N + 100] * 4, CFG, DT)
    assert out.tolist() == [N, N, N, N + 50] and f.invalid == (True, True, True, False)
    with pytest.raises(ValueError, match='4 values'):
        limit_command([N] * 3, NEUTRAL4, CFG, DT)
    with pytest.raises(ValueError, match='previous'):
        limit_command([N] * 4, [N, N, N, math.nan], CFG, DT)


def test_limit_per_joint_rates_and_envelopes():
    cfg = SafetyConfig(envelope_min=(0, 8000, 8190, 100), envelope_max=(16380, 8190, 9000, 16000),
                       slew_rate=(1e9, 1000.0, 1e9, 100.0))
    out, f = limit_command([0, 16380, 16380, 0], NEUTRAL4, cfg, DT)
    assert out.tolist() == [0, 8190, 9000, N - 1] and f.clamped == (False, True, True, True)


# ---------------------------------------------------------------- state machine
def test_neutral_at_start_and_commands_refused_until_armed():
    sm = SafetyStateMachine(CFG)
    r = sm.tick(T0)
    assert r.output.tolist() == [N] * 4 and r.state == STATE_DISARMED and r.neutral_reason == 'disarmed'
    res = sm.submit([N + 100] * 4, T0, T0)
    assert not res and res.reason == 'not_armed'
    assert sm.tick(T0 + DT).output.tolist() == [N] * 4
    assert sm.arm(T0 + DT) and sm.state == STATE_ARMED
    r = sm.tick(T0 + 2 * DT)
    assert r.output.tolist() == [N] * 4 and r.neutral_reason == 'no_command'
    assert sm.counters.commands_rejected == 1 and sm.counters.rejected_by_reason['not_armed'] == 1


def test_ramp_up_slow_then_hold():
    sm = armed()
    outs = [follow(sm, [N + 1000, N - 1000, N + 150, N], T0 + i * DT).output.tolist() for i in range(1, 8)]
    assert [o[0] for o in outs] == [N + 200, N + 400, N + 600, N + 800, N + 1000, N + 1000, N + 1000]
    assert [o[1] for o in outs][:2] == [N - 200, N - 400] and outs[0][2] == N + 150
    # each of the first four commands was held back by the slew limit (counted once per command)
    assert sm.counters.commands_clamped == 4 and sm.counters.ticks_slewed == 4


def test_envelope_edges_in_the_state_machine():
    sm = armed(FAST)
    r = follow(sm, [HI, LO, HI - 1, LO + 1], T0 + DT)
    assert r.output.tolist() == [HI, LO, HI - 1, LO + 1] and not r.clamped
    r = follow(sm, [HI + 1, LO - 1, 16380, 0], T0 + 2 * DT)
    assert r.output.tolist() == [HI, LO, HI, LO] and r.clamped
    assert sm.counters.commands_clamped == 1


def test_disarm_gives_neutral_at_once_and_rearm_ramps_from_neutral():
    sm = armed(FAST)
    assert follow(sm, [HI] * 4, T0 + DT).output.tolist() == [HI] * 4
    assert sm.disarm(T0 + 2 * DT)
    r = sm.tick(T0 + 2 * DT)
    assert r.output.tolist() == [N] * 4 and r.state == STATE_DISARMED and r.changed
    assert sm.arm(T0 + 3 * DT)
    assert sm.tick(T0 + 3 * DT).output.tolist() == [N] * 4  # the old target is gone
    assert sm.submit([HI] * 4, T0 + DT, T0 + 3 * DT).reason == 'duplicate_stamp'  # stamp order survives disarm
    sm = armed(CFG)
    follow(sm, [HI] * 4, T0 + DT)
    sm.disarm(T0 + 2 * DT)
    sm.arm(T0 + 2 * DT)
    assert follow(sm, [HI] * 4, T0 + 3 * DT).output.tolist() == [N + STEP] * 4


@pytest.mark.parametrize('eps', [1e-9, 1e-6, 1e-3])
def test_watchdog_at_timeout_minus_and_plus_eps(eps):
    sm = armed(FAST)
    t_cmd = T0 + DT
    follow(sm, [N + 3000] * 4, t_cmd)
    r = sm.tick(t_cmd + 0.2 - eps)
    assert r.state == STATE_ARMED and r.output.tolist() == [N + 3000] * 4 and not r.watchdog_tripped
    r = sm.tick(t_cmd + 0.2 + eps)
    assert r.state == STATE_WATCHDOG_NEUTRAL and r.output.tolist() == [N] * 4 and r.watchdog_tripped
    assert r.neutral_reason == 'watchdog' and sm.counters.watchdog_trips == 1 and 'watchdog' in sm.detail
    r = sm.tick(t_cmd + 1.0)
    assert r.state == STATE_WATCHDOG_NEUTRAL and not r.watchdog_tripped and sm.counters.watchdog_trips == 1
    # a new valid command re-enters ARMED and ramps from neutral
    sm2 = armed(CFG)
    follow(sm2, [N + 3000] * 4, T0 + DT)
    for i in range(2, 10):
        follow(sm2, [N + 3000] * 4, T0 + i * DT)
    assert sm2.output == (N + 1800,) * 4
    assert sm2.tick(T0 + 9 * DT + 0.2 + eps).state == STATE_WATCHDOG_NEUTRAL
    r = follow(sm2, [N + 3000] * 4, T0 + 9 * DT + 0.2 + 2 * eps)
    assert r.state == STATE_ARMED and r.output.tolist() == [N + min(STEP, int(20000 * eps + 1e-6))] * 4


def test_watchdog_exactly_at_the_timeout_is_still_fresh():
    cfg = SafetyConfig.symmetric(6000, 2.0e6, watchdog_timeout_s=0.25, control_period_s=0.015625)
    sm = armed(cfg, 1024.0)
    follow(sm, [N + 3000] * 4, 1024.0 + 0.015625)
    assert sm.tick(1024.0 + 0.015625 + 0.25).state == STATE_ARMED  # dyadic times: age == timeout exactly
    assert sm.tick(1024.0 + 0.015625 + 0.25 + 2**-30).state == STATE_WATCHDOG_NEUTRAL


def test_watchdog_trip_found_at_submit_restarts_from_neutral():
    sm = armed(CFG)
    for i in range(1, 6):
        follow(sm, [N + 3000] * 4, T0 + i * DT)
    assert sm.output == (N + 1000,) * 4
    t = T0 + 5 * DT + 0.25  # no tick ran in between (a stalled timer), then a command arrives
    assert sm.submit([N + 3000] * 4, t, t)
    assert sm.counters.watchdog_trips == 1
    assert sm.tick(t + DT).output.tolist() == [N + STEP] * 4  # not N + 1200


def test_tick_gap_longer_than_timeout_restarts_from_neutral():
    sm = armed(CFG)
    for i in range(1, 6):
        follow(sm, [N + 3000] * 4, T0 + i * DT)
    t = T0 + 5 * DT
    for k in range(1, 30):  # commands keep coming, but the tick timer stalls for 0.29 s
        assert sm.submit([N + 3000] * 4, t + k * DT, t + k * DT)
    r = sm.tick(t + 0.29)
    assert r.state == STATE_ARMED and r.output.tolist() == [N + STEP] * 4


def test_armed_without_commands_goes_to_watchdog_neutral():
    sm = armed(CFG, T0)
    assert sm.tick(T0 + 0.2 - 1e-9).state == STATE_ARMED
    r = sm.tick(T0 + 0.2 + 1e-9)
    assert r.state == STATE_WATCHDOG_NEUTRAL and r.watchdog_tripped and 'arming' in sm.detail
    assert follow(sm, [N - 100] * 4, T0 + 0.3).state == STATE_ARMED


def test_estop_latched_through_arm_and_commands_until_reset():
    sm = armed(FAST)
    follow(sm, [HI] * 4, T0 + DT)
    assert sm.estop(T0 + 2 * DT)
    t = T0 + 2 * DT
    for _ in range(20):
        t += DT
        assert not sm.arm(t) and 'estop' in sm.arm(t).reason
        res = sm.submit([HI] * 4, t, t)
        assert not res and res.reason == 'estop'
        r = sm.tick(t)
        assert r.state == STATE_ESTOP and r.output.tolist() == [N] * 4 and r.neutral_reason == 'estop'
        assert sm.disarm(t) and sm.state == STATE_ESTOP  # disarm does not clear the latch
    assert sm.estop(t) and sm.counters.estops == 1  # repeated estop: one latch
    assert sm.reset_estop(t)
    assert sm.state == STATE_DISARMED and sm.tick(t).output.tolist() == [N] * 4  # never straight to ARMED
    assert not sm.submit([HI] * 4, t + DT, t + DT)
    assert sm.arm(t + DT) and follow(sm, [HI] * 4, t + 2 * DT).output.tolist() == [HI] * 4
    assert sm.reset_estop(t + 2 * DT).reason == 'no estop latched' and sm.state == STATE_ARMED


def test_fault_and_estop_priority():
    sm = armed(FAST)
    follow(sm, [HI] * 4, T0 + DT)
    assert sm.fault('bus off', T0 + 2 * DT)
    r = sm.tick(T0 + 2 * DT)
    assert r.state == STATE_FAULT and r.output.tolist() == [N] * 4 and 'bus off' in sm.detail
    assert not sm.arm(T0 + 3 * DT) and sm.submit([N] * 4, T0 + 3 * DT, T0 + 3 * DT).reason == 'fault'
    sm.estop(T0 + 3 * DT)
    assert sm.state == STATE_ESTOP  # e-stop outranks the fault
    sm.reset_estop(T0 + 4 * DT)
    assert sm.state == STATE_FAULT  # the fault remains
    assert sm.clear_fault(T0 + 4 * DT) and sm.state == STATE_DISARMED
    assert sm.clear_fault(T0 + 4 * DT).reason == 'no fault' and sm.counters.faults == 1


def test_time_going_backwards_or_nan_faults():
    sm = armed(FAST)
    follow(sm, [HI] * 4, T0 + DT)
    r = sm.tick(T0)
    assert r.state == STATE_FAULT and r.output.tolist() == [N] * 4 and 'backwards' in sm.detail
    # clearing a clock fault re-bases the time (e.g. after a simulation-time reset)
    assert sm.clear_fault(1.0) and sm.arm(1.0) and follow(sm, [HI] * 4, 1.01).output.tolist() == [HI] * 4
    sm = armed(FAST)
    assert sm.tick(math.nan).state == STATE_FAULT and 'not finite' in sm.detail
    sm = armed(FAST)
    assert sm.submit([N] * 4, T0, math.inf).reason == 'bad_time' and sm.state == STATE_FAULT
    sm = armed(FAST)
    assert not sm.arm(T0 - 1.0) and sm.state == STATE_FAULT


@pytest.mark.parametrize(
    'values, reason',
    [
        ([math.nan, N, N, N], 'non_finite'),
        ([N, math.inf, N, N], 'non_finite'),
        ([N, N, -math.inf, N], 'non_finite'),
        ([N, N, N, -1], 'out_of_range'),
        ([N, N, N, 16381], 'out_of_range'),
        ([10**30, N, N, N], 'out_of_range'),
        ([1e300, N, N, N], 'out_of_range'),
        ([N, N, 8190.5, N], 'non_integer'),
        ([N, N, N, np.float32(0.25)], 'non_integer'),
        ([N, 16381, 8190.5, math.nan], 'non_finite'),  # the worst problem is reported
        ([N, 16381, 8190.5, N], 'non_integer'),
        ([True, N, N, N], 'bad_type'),
        ([N, None, N, N], 'bad_type'),
        ([N, N, '8190', N], 'bad_type'),
        ([N, N, N], 'bad_shape'),
        ([N] * 5, 'bad_shape'),
        (N, 'bad_shape'),
    ],
)
def test_bad_values_rejected(values, reason):
    sm = armed(FAST)
    res = sm.submit(values, T0 + DT, T0 + DT)
    assert not res and res.reason == reason
    assert sm.tick(T0 + DT).output.tolist() == [N] * 4
    assert sm.counters.rejected_by_reason[reason] == 1 and sm.counters.commands_accepted == 0


@pytest.mark.parametrize(
    'values',
    [[0, 1, 16379, 16380], [8190.0, 0.0, -0.0, 16380.0], np.array([1, 2, 3, 4], dtype=np.uint16),
     np.array([1.0, 2.0, 3.0, 4.0]), [np.int64(5), np.int16(6), Fraction(14, 2), 8]],
)
def test_good_value_types_accepted(values):
    sm = armed(FAST)
    assert sm.submit(values, T0 + DT, T0 + DT)
    assert sm.target == tuple(int(v) for v in values)


def test_stamp_rules():
    cfg = SafetyConfig.symmetric(6000, 20000.0, max_stamp_age_s=0.125, max_future_s=0.03125)
    sm = armed(cfg)
    t = 1024.0  # dyadic times: the boundaries are exact
    assert sm.submit([N] * 4, t - 0.125, t)  # exactly the max age: accepted
    assert sm.submit([N] * 4, t - 0.125, t).reason == 'duplicate_stamp'
    assert sm.submit([N] * 4, t - 0.125 - 1e-9, t).reason == 'stale_stamp'
    assert sm.submit([N] * 4, t - 0.0625, t)
    assert sm.submit([N] * 4, t - 0.0625 - 1e-9, t).reason == 'reordered_stamp'
    assert sm.submit([N] * 4, t + 0.03125, t)  # exactly the max future skew: accepted
    assert sm.submit([N] * 4, t + 0.03125 + 1e-9, t).reason == 'future_stamp'
    assert sm.submit([N] * 4, math.nan, t).reason == 'bad_stamp'
    assert sm.submit([N] * 4, None, t).reason == 'bad_stamp'
    assert sm.counters.commands_accepted == 3 and sm.counters.commands_received == 9


def test_burst_of_commands_in_one_tick_uses_the_latest():
    sm = armed(CFG)
    t = T0 + DT
    for k, v in enumerate([N + 100, N - 3000, N + 150]):
        assert sm.submit([v] * 4, t - 0.01 + k * 1e-4, t)
    assert sm.tick(t).output.tolist() == [N + 150] * 4


def test_counters_and_detail():
    sm = armed(FAST)
    sm.submit([math.nan] * 4, T0, T0)
    follow(sm, [HI + 5] * 4, T0 + DT)
    c = sm.counters
    assert (c.commands_received, c.commands_accepted, c.commands_rejected, c.commands_clamped) == (2, 1, 1, 1)
    assert sm.last_command_age(T0 + 0.05) == pytest.approx(0.05 - DT)
    assert SafetyStateMachine().last_command_age(T0) == -1.0
    assert sm.state_name == 'ARMED' and sm.detail == 'armed'
