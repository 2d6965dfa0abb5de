"""Property test of the bridge safety state machine: >= 100,000 random and adversarial event streams.

The streams are generated with numpy at once (shape (streams, events)); the ONE state machine the node
uses (``SafetyStateMachine``) is driven event by event; the expected behaviour is then computed by an
independent, vectorised oracle (running maxima / last-event indices along each stream) and every tick
is checked against it:

- output inside the envelope, always;
- state equals the oracle's (latched e-stop outranks fault, then disarmed, then watchdog);
- output exactly neutral whenever not ARMED with an accepted command of age <= watchdog timeout, i.e.
  on every tick with ``now - t_cmd > 0.2 s`` (so on the bus at the latest 0.2 s + one tick period after
  the last valid command);
- deviation from neutral grows by at most ``floor(rate * min(dt, period))`` per tick (a crossing of
  neutral counts from neutral), moves toward neutral are immediate, and the output moves exactly as far
  toward the clamped target as the limit allows (no stall);
- every submit accepted/rejected with the reason the oracle expects, every arm refused while latched.
"""

from __future__ import annotations

import gc
import math
import time

import numpy as np

from exact.bridge.safety import (
    STATE_ARMED,
    STATE_DISARMED,
    STATE_ESTOP,
    STATE_FAULT,
    STATE_WATCHDOG_NEUTRAL,
    SafetyConfig,
    SafetyStateMachine,
)
from exact.constants import NEUTRAL

N_STREAMS = 100_000
L_MIN, L_MAX = 10, 30
PAD, TICK, SUBMIT, ARM, DISARM, ESTOP, RESET, FAULT, CLEAR = -1, 0, 1, 2, 3, 4, 5, 6, 7

# Joints differ so that short streams reach every regime: swing realistic (+-6000, 200 counts per 10 ms),
# boom fast (+-5000 at 3000 per tick), stick at the valve limits (190..16190 at 10000 per tick: one tick
# from neutral to the edge), bucket narrow and slow (+-1000 at 80 per tick).
CFG = SafetyConfig(
    envelope_min=(2190, 3190, 190, 7190),
    envelope_max=(14190, 13190, 16190, 9190),
    slew_rate=(20000.0, 300000.0, 1000000.0, 8000.0),
    watchdog_timeout_s=0.2,
    control_period_s=0.01,
    max_stamp_age_s=0.15,
    max_future_s=0.05,
)


def _generate(rng: np.random.Generator) -> dict[str, np.ndarray]:
    """Streams as a padded (streams, L_MAX) grid of events; submit payloads as (K, ...) in row-major order."""
    n, m = N_STREAMS, L_MAX
    length = rng.integers(L_MIN, L_MAX + 1, size=n)
    col = np.arange(m)[None, :]
    kind = rng.choice(
        np.array([TICK, SUBMIT, ARM, DISARM, ESTOP, RESET, FAULT, CLEAR], dtype=np.int8),
        p=[0.46, 0.36, 0.07, 0.03, 0.03, 0.03, 0.01, 0.01],
        size=(n, m),
    )
    kind[:, 0] = np.where(rng.random(n) < 0.85, ARM, kind[:, 0])
    kind[col >= length[:, None]] = PAD
    # time increments: bursts (0), nominal ticks, random, around the watchdog timeout, silence gaps
    dt_mode = rng.choice(5, p=[0.25, 0.40, 0.20, 0.10, 0.05], size=(n, m))
    dt = np.select(
        [dt_mode == 0, dt_mode == 1, dt_mode == 2, dt_mode == 3],
        [0.0, 0.01, rng.uniform(0.0, 0.05, (n, m)), rng.uniform(0.18, 0.22, (n, m))],
        rng.uniform(0.2, 1.5, (n, m)),
    )
    now = rng.uniform(0.0, 2.0e6, n)[:, None] + np.cumsum(dt, axis=1)
    # stamps: normal ages, exact now, too old, future (some within the skew), reordered, duplicates, NaN
    submit = kind == SUBMIT
    s_mode = rng.choice(7, p=[0.55, 0.10, 0.06, 0.07, 0.10, 0.10, 0.02], size=(n, m))
    base = now - rng.uniform(0.0, 0.12, (n, m))
    prev_sub = np.maximum.accumulate(np.where(submit, col, -1), axis=1)
    prev_sub = np.concatenate([np.full((n, 1), -1), prev_sub[:, :-1]], axis=1)
    prev_base = np.where(prev_sub >= 0, np.take_along_axis(base, np.maximum(prev_sub, 0), 1), base)
    stamp = np.select(
        [s_mode == 0, s_mode == 1, s_mode == 2, s_mode == 3, s_mode == 4, s_mode == 5],
        [base, now, now - rng.uniform(0.15, 1.0, (n, m)), now + rng.uniform(0.0, 0.1, (n, m)),
         prev_base - rng.uniform(0.0, 0.05, (n, m)), prev_base],
        np.nan,
    )
    # command values of the K submits
    rows = np.nonzero(submit)[0]
    k = len(rows)
    v_mode = rng.choice(5, p=[0.30, 0.20, 0.22, 0.10, 0.18], size=k)
    lo = np.array(CFG.envelope_min, dtype=np.float64)
    hi = np.array(CFG.envelope_max, dtype=np.float64)
    edge_pool = np.stack(
        [np.full(4, x, dtype=np.float64) for x in (0, 1, 8189, 8190, 8191, 16379, 16380)]
        + [lo - 1, lo, lo + 1, hi - 1, hi, hi + 1]
    )  # (13, 4)
    values = np.where(
        (v_mode == 0)[:, None],
        rng.integers(0, 16381, (k, 4)),
        NEUTRAL + rng.integers(-400, 401, (k, 4)),
    ).astype(np.float64)
    edge = edge_pool[rng.integers(0, len(edge_pool), (k, 4)), np.arange(4)]
    values = np.where((v_mode == 2)[:, None], edge, values)
    same_row = np.concatenate([[False], rows[1:] == rows[:-1]])
    rep = np.where(same_row[:, None], np.roll(values, 1, axis=0), values)  # repeat the previous command
    values = np.where((v_mode == 3)[:, None], rep, values)
    bad_pool = np.array([np.nan, np.inf, -np.inf, -1.0, 16381.0, 1e9, 1e300, 8190.5, -0.0, 0.25])
    inject = (v_mode == 4)[:, None] & (rng.random((k, 4)) < 0.5)
    values = np.where(inject, bad_pool[rng.integers(0, len(bad_pool), (k, 4))], values)
    as_int = rng.random(k) < 0.5  # pass integral values as Python ints half of the time
    return dict(length=length, kind=kind, now=now, stamp=stamp, values=values, as_int=as_int)


def _drive(g: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Run the real state machine over every stream; record tick outputs/states and event results."""
    kind_l = g['kind'].tolist()
    now_l = g['now'].tolist()
    submit = g['kind'] == SUBMIT
    stamps = g['stamp'][submit].tolist()
    vals = g['values']
    fin = np.isfinite(vals) & (np.abs(vals) < 1e15)
    integral = np.all(fin & (np.floor(np.where(fin, vals, 0)) == np.where(fin, vals, 0)), axis=1)
    use_int = g['as_int'] & integral
    payload = vals.tolist()
    for i, row in zip(np.nonzero(use_int)[0].tolist(), vals[use_int].astype(np.int64).tolist()):
        payload[i] = row
    outs: list[tuple[int, ...]] = []
    states: list[int] = []
    sub_ok: list[bool] = []
    sub_reason: list[str] = []
    arm_ok: list[bool] = []
    ki = 0
    gc.disable()  # millions of small tuples: keep the cyclic collector out of the timing
    try:
        for s, n_ev in enumerate(g['length'].tolist()):
            sm = SafetyStateMachine(CFG)
            krow, trow = kind_l[s], now_l[s]
            for j in range(n_ev):
                k = krow[j]
                t = trow[j]
                if k == TICK:
                    states.append(sm.tick(t).state)
                    outs.append(sm.output)
                elif k == SUBMIT:
                    res = sm.submit(payload[ki], stamps[ki], t)
                    ki += 1
                    sub_ok.append(res.ok)
                    sub_reason.append(res.reason)
                elif k == ARM:
                    arm_ok.append(sm.arm(t).ok)
                elif k == DISARM:
                    sm.disarm(t)
                elif k == ESTOP:
                    sm.estop(t)
                elif k == RESET:
                    sm.reset_estop(t)
                elif k == FAULT:
                    sm.fault('injected', t)
                else:
                    sm.clear_fault(t)
    finally:
        gc.enable()
    return dict(
        out=np.array(outs, dtype=np.int64).reshape(-1, 4),
        state=np.array(states, dtype=np.int64),
        sub_ok=np.array(sub_ok, dtype=bool),
        sub_reason=np.array(sub_reason),
        arm_ok=np.array(arm_ok, dtype=bool),
    )


def _last(mask: np.ndarray, inclusive: bool = True) -> np.ndarray:
    """Column of the last True along each row up to (``inclusive``: at) each column; -1 if none."""
    n, m = mask.shape
    acc = np.maximum.accumulate(np.where(mask, np.arange(m, dtype=np.int64)[None, :], -1), axis=1)
    if inclusive:
        return acc
    return np.concatenate([np.full((n, 1), -1), acc[:, :-1]], axis=1)


def _before(a: np.ndarray) -> np.ndarray:
    """State before each event: ``a`` shifted right by one column, False at the start."""
    return np.concatenate([np.zeros((a.shape[0], 1), dtype=bool), a[:, :-1]], axis=1)


def _oracle_and_check(g: dict[str, np.ndarray], r: dict[str, np.ndarray]) -> dict[str, float]:
    kind, now = g['kind'], g['now']
    n, m = kind.shape
    rows_all = np.arange(n)[:, None]
    # arming, latch and fault along each stream (state after each event)
    latched = _last(kind == ESTOP) > _last(kind == RESET)
    faulted = _last(kind == FAULT) > _last(kind == CLEAR)
    latched_before, faulted_before = _before(latched), _before(faulted)
    arm_ok = (kind == ARM) & ~latched_before & ~faulted_before
    armed = _last(arm_ok) > _last((kind == DISARM) | (kind == ESTOP) | (kind == FAULT))
    armed_before = _before(armed)
    last_arm = _last(arm_ok & ~armed_before)  # an arm while armed changes nothing
    assert np.array_equal(r['arm_ok'], arm_ok[kind == ARM]), 'arm result differs (latch/fault)'
    # submits (K, row-major): value and stamp checks, acceptance by running max of accepted stamps
    submit = kind == SUBMIT
    values = g['values']
    fin = np.isfinite(values)
    v0 = np.where(fin, values, 0.0)
    non_finite = ~np.all(fin, axis=1)
    non_integer = ~non_finite & ~np.all(np.floor(v0) == v0, axis=1)
    out_of_range = ~non_finite & ~non_integer & ~np.all((v0 >= 0) & (v0 <= 16380), axis=1)
    good = np.zeros((n, m), dtype=bool)
    good[submit] = ~(non_finite | non_integer | out_of_range)
    stamp = g['stamp']
    stamp_fin = np.isfinite(stamp)
    s0 = np.where(stamp_fin, stamp, 0.0)
    stale = stamp_fin & (now - s0 > CFG.max_stamp_age_s)
    future = stamp_fin & ~stale & (s0 - now > CFG.max_future_s)
    cond = submit & good & stamp_fin & ~stale & ~future & armed_before
    mx_before = np.concatenate(
        [np.full((n, 1), -np.inf), np.maximum.accumulate(np.where(cond, s0, -np.inf), axis=1)[:, :-1]], axis=1
    )
    accepted = cond & (s0 > mx_before)
    exp_reason = np.select(
        [non_finite, non_integer, out_of_range, ~stamp_fin[submit], stale[submit], future[submit],
         (s0 == mx_before)[submit], (s0 < mx_before)[submit], latched_before[submit], faulted_before[submit],
         ~armed_before[submit]],
        ['non_finite', 'non_integer', 'out_of_range', 'bad_stamp', 'stale_stamp', 'future_stamp',
         'duplicate_stamp', 'reordered_stamp', 'estop', 'fault', 'not_armed'],
        'accepted',
    )
    assert np.array_equal(r['sub_ok'], accepted[submit]), 'submit acceptance differs from the oracle'
    assert np.array_equal(r['sub_reason'], exp_reason), 'reject reason differs from the oracle'
    # watchdog reference and state at each event
    last_acc = _last(accepted)
    has_cmd = armed & (last_acc > last_arm)
    ref = np.where(has_cmd, now[rows_all, np.maximum(last_acc, 0)], now[rows_all, np.maximum(last_arm, 0)])
    wd = armed & (now - ref > CFG.watchdog_timeout_s)
    exp_state = np.select(
        [latched, faulted, ~armed, wd], [STATE_ESTOP, STATE_FAULT, STATE_DISARMED, STATE_WATCHDOG_NEUTRAL],
        STATE_ARMED,
    )
    tick = kind == TICK
    assert np.array_equal(r['state'], exp_state[tick]), 'state differs from the oracle'
    # per tick (T, row-major)
    out = r['out']  # (T, 4)
    follow = (exp_state == STATE_ARMED)[tick] & has_cmd[tick]
    lo, hi = np.array(CFG.envelope_min), np.array(CFG.envelope_max)
    assert np.all((out >= lo) & (out <= hi)), 'output outside the envelope'
    assert np.all(out[~follow] == NEUTRAL), 'output not neutral while not ARMED with a fresh command'
    assert np.all(out[latched[tick]] == NEUTRAL)
    # previous tick of the same stream (ticks are consecutive in T when in the same row)
    t_rows = np.nonzero(tick)[0]
    t_now = now[tick]
    has_prev = np.concatenate([[False], t_rows[1:] == t_rows[:-1]])
    p = np.where(has_prev[:, None], np.roll(out, 1, axis=0), NEUTRAL)
    dt = np.where(has_prev, t_now - np.roll(t_now, 1), CFG.control_period_s)
    dt_eff = np.minimum(np.maximum(dt, 0.0), CFG.control_period_s)
    step = np.floor(np.array(CFG.slew_rate) * dt_eff[:, None] + 1e-6).astype(np.int64)
    step[dt <= 0] = 0
    dev_o, dev_p = out - NEUTRAL, p - NEUTRAL
    same = np.sign(dev_o) * np.sign(dev_p) > 0
    assert np.all(np.abs(dev_o) <= np.where(same, np.abs(dev_p), 0) + step), 'slew limit broken'
    # following a command: on the segment [neutral, clamped target], exactly as far as allowed
    sub_index = np.cumsum(submit.reshape(-1)).reshape(n, m) - 1  # index into K of the latest submit
    tgt_k = sub_index[rows_all, np.maximum(last_acc, 0)][tick]
    c = np.clip(v0[np.maximum(tgt_k, 0)], lo, hi).astype(np.int64)
    dc = c - NEUTRAL
    on_seg = (np.sign(dev_o) * np.sign(dc) >= 0) & (np.abs(dev_o) <= np.abs(dc))
    assert np.all(on_seg[follow]), 'output not between neutral and the clamped target'
    same_t = np.sign(dc) * np.sign(dev_p) > 0
    want = np.minimum(np.abs(dc), np.where(same_t, np.abs(dev_p), 0) + step)
    # after a silence > timeout, or with a submit since the previous tick (a watchdog trip found there, or a
    # disarm/arm in between), the ramp restarts from neutral
    n_sub = np.cumsum(submit, axis=1)[tick]
    between = n_sub - np.where(has_prev, np.roll(n_sub, 1), 0)
    gap = (dt > CFG.watchdog_timeout_s)[:, None]
    reset_ok = gap | (between > 0)[:, None]
    from_neutral = np.abs(dev_o) == np.minimum(np.abs(dc), step)
    assert np.all(from_neutral[follow & gap[:, 0]]), 'no restart from neutral after a tick gap > timeout'
    exact = (np.abs(dev_o) == want) | (reset_ok & from_neutral)
    assert np.all(exact[follow]), 'output did not move as far toward the target as the limit allows'
    ramp_down = follow[:, None] & same_t & (np.abs(dc) <= np.abs(dev_p)) & ~reset_ok
    assert np.all(out[ramp_down] == c[ramp_down]), 'move toward neutral not applied at once'
    at_edge = np.any((out == lo) | (out == hi), axis=1)
    # latency: age of the command behind every non-neutral output
    nonneutral = np.any(out != NEUTRAL, axis=1)
    age = (t_now - now[rows_all, np.maximum(last_acc, 0)][tick])[nonneutral]
    assert np.all(age <= CFG.watchdog_timeout_s)
    return dict(
        events=int(np.sum(kind != PAD)),
        ticks=int(tick.sum()),
        submits=int(submit.sum()),
        accepted=int(accepted.sum()),
        following=int(follow.sum()),
        watchdog_ticks=int((exp_state[tick] == STATE_WATCHDOG_NEUTRAL).sum()),
        estop_ticks=int(latched[tick].sum()),
        ramp_down=int(ramp_down.sum()),
        at_edge=int(at_edge.sum()),
        max_age=float(age.max()) if age.size else math.nan,
    )


def test_safety_property_100k_streams():
    t_start = time.perf_counter()
    g = _generate(np.random.default_rng(20240607))
    t_gen = time.perf_counter()
    r = _drive(g)
    t_drive = time.perf_counter()
    stats = _oracle_and_check(g, r)
    t_end = time.perf_counter()
    assert g['kind'].shape[0] >= 100_000
    # the generator must really exercise every branch
    assert stats['following'] > 100_000 and stats['watchdog_ticks'] > 10_000 and stats['estop_ticks'] > 10_000
    assert stats['ramp_down'] > 1000 and stats['at_edge'] > 10_000
    reasons = set(r['sub_reason'].tolist())
    assert {'accepted', 'non_finite', 'non_integer', 'out_of_range', 'bad_stamp', 'stale_stamp', 'future_stamp',
            'duplicate_stamp', 'reordered_stamp', 'estop', 'fault', 'not_armed'} <= reasons
    print(
        f'\nproperty: {g["kind"].shape[0]} streams, {stats["events"]} events ({stats["ticks"]} ticks, '
        f'{stats["submits"]} submits, {stats["accepted"]} accepted, {stats["following"]} ticks following a '
        f'command, {stats["at_edge"]} at an envelope edge, {stats["ramp_down"]} immediate ramp-down joints, '
        f'{stats["watchdog_ticks"]} watchdog ticks, {stats["estop_ticks"]} e-stop ticks); '
        f'max age of a command behind a non-neutral output {stats["max_age"]:.4f} s <= '
        f'{CFG.watchdog_timeout_s} s; time: generate {t_gen - t_start:.1f} s, drive {t_drive - t_gen:.1f} s, '
        f'check {t_end - t_drive:.1f} s'
    )
